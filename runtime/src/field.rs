//! The runtime's view of a shape: a signed distance field it can query, and its bounds.
//!
//! The runtime does not know how a field was made. `flockc` adapts a compiled Flock program to
//! [`Field`]; tests use the analytic fields in this module.

use nalgebra::{Point3, Vector3};

/// A signed distance field: negative inside, positive outside, zero on the surface.
///
/// Implementations must be pure (the same point always gives the same distance) and cheap to call
/// from several threads at once.
pub trait Field: Send + Sync {
    /// The signed distance at `p`, in metres.
    fn distance(&self, p: Point3<f64>) -> f64;

    /// The signed distance and its gradient at `p`.
    ///
    /// The default uses central differences; compiled fields override it with exact gradients.
    fn distance_and_gradient(&self, p: Point3<f64>) -> (f64, Vector3<f64>) {
        const H: f64 = 1e-6;
        let d = self.distance(p);
        let mut g = Vector3::zeros();
        for axis in 0..3 {
            let mut step = Vector3::zeros();
            step[axis] = H;
            g[axis] = (self.distance(p + step) - self.distance(p - step)) / (2.0 * H);
        }
        (d, g)
    }

    /// Distances for many points at once; compiled fields override it with a SIMD kernel.
    fn distance_batch(&self, points: &[Point3<f64>], out: &mut [f64]) {
        for (p, o) in points.iter().zip(out.iter_mut()) {
            *o = self.distance(*p);
        }
    }
}

/// An axis-aligned box, `min` to `max`, in metres.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Aabb {
    /// The corner with the smallest coordinates.
    pub min: Point3<f64>,
    /// The corner with the largest coordinates.
    pub max: Point3<f64>,
}

impl Aabb {
    /// The box from `min` to `max` (points, or `[x, y, z]` arrays).
    ///
    /// ```
    /// use flock_runtime::field::Aabb;
    /// let b = Aabb::new([-1.0, -1.0, 0.0], [1.0, 1.0, 2.0]);
    /// assert_eq!(b.size().z, 2.0);
    /// assert_eq!(b.center().z, 1.0);
    /// ```
    pub fn new(min: impl Into<Point3<f64>>, max: impl Into<Point3<f64>>) -> Self {
        Aabb {
            min: min.into(),
            max: max.into(),
        }
    }

    /// The size along each axis.
    pub fn size(&self) -> Vector3<f64> {
        self.max - self.min
    }

    /// The centre point.
    pub fn center(&self) -> Point3<f64> {
        nalgebra::center(&self.min, &self.max)
    }

    /// The box grown by `margin` on every side.
    pub fn expanded(&self, margin: f64) -> Self {
        let m = Vector3::repeat(margin);
        Aabb {
            min: self.min - m,
            max: self.max + m,
        }
    }
}

/// A field given by a closure, for tests and analytic shapes.
pub struct FnField<F>(pub F);

impl<F: Fn(Point3<f64>) -> f64 + Send + Sync> Field for FnField<F> {
    fn distance(&self, p: Point3<f64>) -> f64 {
        (self.0)(p)
    }
}

/// A sphere of `radius_m` around `center`: the simplest exact field, for tests.
#[derive(Clone, Copy, Debug)]
pub struct Sphere {
    /// The centre.
    pub center: Point3<f64>,
    /// The radius in metres.
    pub radius_m: f64,
}

impl Sphere {
    /// The sphere of `radius_m` around `center` (a point, or an `[x, y, z]` array).
    pub fn new(center: impl Into<Point3<f64>>, radius_m: f64) -> Self {
        Sphere {
            center: center.into(),
            radius_m,
        }
    }
}

impl Field for Sphere {
    fn distance(&self, p: Point3<f64>) -> f64 {
        (p - self.center).norm() - self.radius_m
    }
}

/// A field moved by `offset_m` and scaled by `scale` about `pivot` (for `--offset` and `--fit`).
pub struct Placed<'a> {
    /// The original field.
    pub inner: &'a dyn Field,
    /// The uniform scale factor.
    pub scale: f64,
    /// The point the scale is about.
    pub pivot: Point3<f64>,
    /// The translation applied after scaling, metres.
    pub offset_m: Vector3<f64>,
}

impl Placed<'_> {
    fn source_point(&self, p: Point3<f64>) -> Point3<f64> {
        self.pivot + (p - self.offset_m - self.pivot) / self.scale
    }

    /// Where a point of the original field ends up.
    pub fn place(&self, p: Point3<f64>) -> Point3<f64> {
        self.pivot + (p - self.pivot) * self.scale + self.offset_m
    }
}

impl Field for Placed<'_> {
    fn distance(&self, p: Point3<f64>) -> f64 {
        self.inner.distance(self.source_point(p)) * self.scale
    }

    fn distance_and_gradient(&self, p: Point3<f64>) -> (f64, Vector3<f64>) {
        let (d, g) = self.inner.distance_and_gradient(self.source_point(p));
        (d * self.scale, g)
    }

    fn distance_batch(&self, points: &[Point3<f64>], out: &mut [f64]) {
        let moved: Vec<Point3<f64>> = points.iter().map(|&p| self.source_point(p)).collect();
        self.inner.distance_batch(&moved, out);
        for o in out.iter_mut() {
            *o *= self.scale;
        }
    }
}
