//! The runtime's view of a shape: a signed distance field it can query, and its bounds.
//!
//! The runtime does not know how a field was made. `flockc` adapts a compiled Flock program to
//! [`Field`]; tests use the analytic fields in this module.

/// A point or vector in metres, `[x, y, z]`, z up.
pub type Point = [f64; 3];

/// A signed distance field: negative inside, positive outside, zero on the surface.
///
/// Implementations must be pure (the same point always gives the same distance) and cheap to call
/// from several threads at once.
pub trait Field: Send + Sync {
    /// The signed distance at `p`, in metres.
    fn distance(&self, p: Point) -> f64;

    /// The signed distance and its gradient at `p`.
    ///
    /// The default uses central differences; compiled fields override it with exact gradients.
    fn distance_and_gradient(&self, p: Point) -> (f64, Point) {
        const H: f64 = 1e-6;
        let d = self.distance(p);
        let mut g = [0.0; 3];
        for (axis, slot) in g.iter_mut().enumerate() {
            let mut a = p;
            let mut b = p;
            a[axis] += H;
            b[axis] -= H;
            *slot = (self.distance(a) - self.distance(b)) / (2.0 * H);
        }
        (d, g)
    }

    /// Distances for many points at once; compiled fields override it with a SIMD kernel.
    fn distance_batch(&self, points: &[Point], out: &mut [f64]) {
        for (p, o) in points.iter().zip(out.iter_mut()) {
            *o = self.distance(*p);
        }
    }
}

/// An axis-aligned box, `min` to `max`, in metres.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Aabb {
    /// The corner with the smallest coordinates.
    pub min: Point,
    /// The corner with the largest coordinates.
    pub max: Point,
}

impl Aabb {
    /// The box from `min` to `max`.
    pub fn new(min: Point, max: Point) -> Self {
        Aabb { min, max }
    }

    /// The size along each axis.
    pub fn size(&self) -> Point {
        [
            self.max[0] - self.min[0],
            self.max[1] - self.min[1],
            self.max[2] - self.min[2],
        ]
    }

    /// The centre point.
    pub fn center(&self) -> Point {
        [
            0.5 * (self.min[0] + self.max[0]),
            0.5 * (self.min[1] + self.max[1]),
            0.5 * (self.min[2] + self.max[2]),
        ]
    }

    /// The box grown by `margin` on every side.
    pub fn expanded(&self, margin: f64) -> Self {
        Aabb {
            min: [
                self.min[0] - margin,
                self.min[1] - margin,
                self.min[2] - margin,
            ],
            max: [
                self.max[0] + margin,
                self.max[1] + margin,
                self.max[2] + margin,
            ],
        }
    }
}

/// A field given by a closure, for tests and analytic shapes.
pub struct FnField<F>(pub F);

impl<F: Fn(Point) -> f64 + Send + Sync> Field for FnField<F> {
    fn distance(&self, p: Point) -> f64 {
        (self.0)(p)
    }
}

/// A sphere of `radius_m` around `center`: the simplest exact field, for tests.
#[derive(Clone, Copy, Debug)]
pub struct Sphere {
    /// The centre.
    pub center: Point,
    /// The radius in metres.
    pub radius_m: f64,
}

impl Field for Sphere {
    fn distance(&self, p: Point) -> f64 {
        let d = [
            p[0] - self.center[0],
            p[1] - self.center[1],
            p[2] - self.center[2],
        ];
        (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt() - self.radius_m
    }
}

/// A field moved by `offset_m` and scaled by `scale` about `pivot` (for `--offset` and `--fit`).
pub struct Placed<'a> {
    /// The original field.
    pub inner: &'a dyn Field,
    /// The uniform scale factor.
    pub scale: f64,
    /// The point the scale is about.
    pub pivot: Point,
    /// The translation applied after scaling, metres.
    pub offset_m: Point,
}

impl Placed<'_> {
    fn source_point(&self, p: Point) -> Point {
        let mut q = [0.0; 3];
        for i in 0..3 {
            q[i] = (p[i] - self.offset_m[i] - self.pivot[i]) / self.scale + self.pivot[i];
        }
        q
    }

    /// Where a point of the original field ends up.
    pub fn place(&self, p: Point) -> Point {
        let mut q = [0.0; 3];
        for i in 0..3 {
            q[i] = (p[i] - self.pivot[i]) * self.scale + self.pivot[i] + self.offset_m[i];
        }
        q
    }
}

impl Field for Placed<'_> {
    fn distance(&self, p: Point) -> f64 {
        self.inner.distance(self.source_point(p)) * self.scale
    }

    fn distance_and_gradient(&self, p: Point) -> (f64, Point) {
        let (d, g) = self.inner.distance_and_gradient(self.source_point(p));
        (d * self.scale, g)
    }

    fn distance_batch(&self, points: &[Point], out: &mut [f64]) {
        let moved: Vec<Point> = points.iter().map(|&p| self.source_point(p)).collect();
        self.inner.distance_batch(&moved, out);
        for o in out.iter_mut() {
            *o *= self.scale;
        }
    }
}
