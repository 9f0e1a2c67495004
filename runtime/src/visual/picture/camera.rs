//! The one camera every picture uses: where it looks from ([`View`]) and how points map to
//! pixels ([`Camera`]).

use nalgebra::Point3;
use nalgebra::Vector3;

use crate::field::Aabb;

/// A direction or position in the renderer's own maths.
pub(crate) type Vec3 = Vector3<f64>;

/// Where the camera looks from. z is up in every view but [`View::Top`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum View {
    /// From the front, right and above (-y, +x, +z).
    #[default]
    Iso,
    /// From the front (-y), x to the right.
    Front,
    /// From the right (+x), y to the right.
    Side,
    /// From above (+z), x to the right and y up the picture.
    Top,
    /// Slightly raised and circling the scene: a flight's GIF turns about the vertical axis
    /// ([`ORBIT_DEG_PER_S`]); a still picture is the orbit's first frame.
    Orbit,
}

/// How fast the [`View::Orbit`] camera of a flight's GIF turns, in degrees per second of
/// flight.
pub const ORBIT_DEG_PER_S: f64 = 6.0;

/// A shape is *flat* along an axis when its extent there is below this share of its largest
/// extent: text (about 4.2 x 0.2 x 1.2 m for `hello`) is flat in y.
pub const FLAT_RATIO: f64 = 0.25;

impl View {
    /// Every view, in the order the command line lists them.
    pub const ALL: [View; 5] = [View::Orbit, View::Front, View::Side, View::Top, View::Iso];

    /// The view's word on the command line.
    pub fn word(self) -> &'static str {
        match self {
            View::Iso => "iso",
            View::Front => "front",
            View::Side => "side",
            View::Top => "top",
            View::Orbit => "orbit",
        }
    }

    /// The view that shows `bounds` best: a flat shape is seen face on (flat in y, such as
    /// text standing up: [`View::Front`]; flat in x: [`View::Side`]; flat in z:
    /// [`View::Top`]); anything else from `otherwise`. See [`FLAT_RATIO`].
    pub fn auto(bounds: &Aabb, otherwise: View) -> View {
        let s = bounds.size();
        if !s.iter().all(|v| v.is_finite() && *v >= 0.0) {
            return otherwise;
        }
        let largest = s[0].max(s[1]).max(s[2]);
        if largest <= 0.0 {
            return otherwise;
        }
        // The thinnest axis decides; only one can be "the" flat one.
        let thin = (0..3).min_by(|&a, &b| s[a].total_cmp(&s[b])).unwrap_or(1);
        if s[thin] >= FLAT_RATIO * largest {
            return otherwise;
        }
        match thin {
            0 => View::Side,
            1 => View::Front,
            _ => View::Top,
        }
    }
}

/// A view the command line could not read.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown camera `{0}`: expected orbit, front, side, top or iso")]
pub struct UnknownView(pub String);

impl std::str::FromStr for View {
    type Err = UnknownView;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        View::ALL
            .into_iter()
            .find(|v| v.word().eq_ignore_ascii_case(s.trim()))
            .ok_or_else(|| UnknownView(s.to_string()))
    }
}

impl std::fmt::Display for View {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.word())
    }
}

/// The orbit's first direction toward the eye: front right of the scene (radians from +x)...
const ORBIT_AZIMUTH_RAD: f64 = -1.2;
/// ...and slightly raised, as a spectator on the ground sees a show.
const ORBIT_ELEVATION_RAD: f64 = 0.25;

/// A perspective camera framing some bounds from a [`View`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// The eye position (as a vector from the origin: the tracer's arithmetic is on vectors).
    pub eye: Vector3<f64>,
    /// The unit viewing direction.
    pub forward: Vector3<f64>,
    /// The unit vector to the right of the picture.
    pub right: Vector3<f64>,
    /// The unit vector up the picture.
    pub up: Vector3<f64>,
    /// Tangent of half the horizontal field of view.
    pub tan_x: f64,
    /// Tangent of half the vertical field of view.
    pub tan_y: f64,
    /// Picture width in pixels.
    pub width: f64,
    /// Picture height in pixels.
    pub height: f64,
}

/// `bounds` if usable, else a unit box at the origin.
pub(crate) fn usable(bounds: &Aabb) -> Aabb {
    if valid_bounds(bounds) {
        *bounds
    } else {
        Aabb::new([-0.5; 3], [0.5; 3])
    }
}

/// Finite, and not inside out.
pub(crate) fn valid_bounds(b: &Aabb) -> bool {
    b.min.iter().chain(b.max.iter()).all(|v| v.is_finite()) && (0..3).all(|a| b.max[a] >= b.min[a])
}

/// The unit direction from the scene toward the eye, and the picture's up hint.
fn direction(view: View, turn_rad: f64) -> (Vec3, Vec3) {
    let z = Vec3::z();
    match view {
        View::Iso => (Vec3::new(1.0, -1.25, 0.9).normalize(), z),
        View::Front => (-Vec3::y(), z),
        View::Side => (Vec3::x(), z),
        View::Top => (z, Vec3::y()),
        View::Orbit => {
            let (a, e) = (ORBIT_AZIMUTH_RAD + turn_rad, ORBIT_ELEVATION_RAD);
            (Vec3::new(e.cos() * a.cos(), e.cos() * a.sin(), e.sin()), z)
        }
    }
}

/// The eye and basis looking at `bounds` along `-to_eye`.
fn basis(bounds: &Aabb, to_eye: Vec3, up_hint: Vec3) -> (Vec3, Vec3, Vec3, Vec3) {
    let centre = bounds.center().coords;
    let radius = 0.5 * bounds.size().norm();
    let radius = if radius > 0.0 { radius } else { 1.0 };
    let eye = centre + to_eye * (3.5 * radius);
    let forward = -to_eye;
    let right = forward
        .cross(&up_hint)
        .try_normalize(1e-12)
        .unwrap_or_else(Vec3::x);
    let up = right.cross(&forward);
    (eye, forward, right, up)
}

/// The largest |x/z| and |y/z| of the box's corners seen from the eye.
fn extent(b: &Aabb, eye: Vec3, forward: Vec3, right: Vec3, up: Vec3) -> (f64, f64) {
    let (mut sx, mut sy) = (1e-9f64, 1e-9f64);
    for c in 0..8 {
        let corner = Vec3::new(
            if c & 1 == 0 { b.min[0] } else { b.max[0] },
            if c & 2 == 0 { b.min[1] } else { b.max[1] },
            if c & 4 == 0 { b.min[2] } else { b.max[2] },
        );
        let v = corner - eye;
        let z = v.dot(&forward).max(1e-9);
        sx = sx.max((v.dot(&right) / z).abs());
        sy = sy.max((v.dot(&up) / z).abs());
    }
    (sx, sy)
}

impl Camera {
    /// A camera outside `bounds` looking at its centre from `view`, framing the whole box in a
    /// `width` x `height` picture of square pixels.
    pub fn new(bounds: Aabb, view: View, width: u32, height: u32) -> Camera {
        Camera::with_pixel_aspect(bounds, view, width, height, 1.0)
    }

    /// [`Camera::new`] for pixels `pixel_aspect` times as wide as they are tall (0.5 for
    /// terminal character cells).
    pub fn with_pixel_aspect(
        bounds: Aabb,
        view: View,
        width: u32,
        height: u32,
        pixel_aspect: f64,
    ) -> Camera {
        Camera::turned(bounds, view, 0.0, width, height, pixel_aspect)
    }

    /// The [`View::Orbit`] camera turned by `turn_rad` about the vertical axis (any other view
    /// does not turn). The field of view fits the box at every turn, so the picture does not
    /// zoom in and out as the camera circles.
    pub fn orbit(bounds: Aabb, view: View, turn_rad: f64, width: u32, height: u32) -> Camera {
        Camera::turned(bounds, view, turn_rad, width, height, 1.0)
    }

    fn turned(
        bounds: Aabb,
        view: View,
        turn_rad: f64,
        width: u32,
        height: u32,
        pixel_aspect: f64,
    ) -> Camera {
        let (w, h) = (f64::from(width.max(1)), f64::from(height.max(1)));
        let b = usable(&bounds);
        let turn = if turn_rad.is_finite() { turn_rad } else { 0.0 };
        let (to_eye, up_hint) = direction(view, turn);
        let (eye, forward, right, up) = basis(&b, to_eye, up_hint);
        let (mut sx, mut sy) = extent(&b, eye, forward, right, up);
        if view == View::Orbit {
            for k in 0..16 {
                let (d, u) = direction(view, f64::from(k) * std::f64::consts::TAU / 16.0);
                let (e, f, r, u) = basis(&b, d, u);
                let (x, y) = extent(&b, e, f, r, u);
                sx = sx.max(x);
                sy = sy.max(y);
            }
        }
        let aspect = w * pixel_aspect.clamp(0.05, 20.0) / h;
        let tan_y = sy.max(sx / aspect) * 1.08;
        Camera {
            eye,
            forward,
            right,
            up,
            tan_x: tan_y * aspect,
            tan_y,
            width: w,
            height: h,
        }
    }

    /// The unit direction of the ray through picture position (`x`, `y`) in pixels from the
    /// top-left corner (pixel centres are at +0.5).
    pub fn ray(&self, x: f64, y: f64) -> Vector3<f64> {
        let nx = 2.0 * x / self.width - 1.0;
        let ny = 1.0 - 2.0 * y / self.height;
        (self.forward + self.right * (nx * self.tan_x) + self.up * (ny * self.tan_y))
            .try_normalize(0.0)
            .unwrap_or(self.forward)
    }

    /// The picture position (`x`, `y` in pixels from the top-left) and distance from the eye of
    /// `p`, or `None` when `p` is behind the camera.
    pub fn project(&self, p: Point3<f64>) -> Option<(f64, f64, f64)> {
        let v = p.coords - self.eye;
        let z = v.dot(&self.forward);
        if z.is_nan() || z <= 1e-12 {
            return None;
        }
        let nx = v.dot(&self.right) / z / self.tan_x;
        let ny = v.dot(&self.up) / z / self.tan_y;
        Some((
            (nx + 1.0) * 0.5 * self.width,
            (1.0 - ny) * 0.5 * self.height,
            v.norm(),
        ))
    }

    /// The angle one pixel spans at the picture centre, in radians (about).
    pub(crate) fn pixel_angle(&self) -> f64 {
        2.0 * self.tan_y / self.height
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit() -> Aabb {
        Aabb::new([-1.0; 3], [1.0; 3])
    }

    #[test]
    fn rays_project_back_to_their_pixels_in_every_view() {
        let b = unit();
        for view in View::ALL {
            let cam = Camera::new(b, view, 200, 100);
            let (x, y, _) = cam.project(b.center()).unwrap();
            assert!(
                (x - 100.0).abs() < 1e-6 && (y - 50.0).abs() < 1e-6,
                "{view}"
            );
            let d = cam.ray(30.5, 70.5);
            let (x, y, depth) = cam.project((cam.eye + d * 5.0).into()).unwrap();
            assert!(
                (x - 30.5).abs() < 1e-6 && (y - 70.5).abs() < 1e-6 && (depth - 5.0).abs() < 1e-9
            );
            // Every corner of the bounds is in the picture.
            for c in 0..8 {
                let p = Point3::new(
                    if c & 1 == 0 { -1.0 } else { 1.0 },
                    if c & 2 == 0 { -1.0 } else { 1.0 },
                    if c & 4 == 0 { -1.0 } else { 1.0 },
                );
                let (x, y, _) = cam.project(p).unwrap();
                assert!(
                    (0.0..=200.0).contains(&x) && (0.0..=100.0).contains(&y),
                    "{view:?} {p:?}"
                );
            }
        }
        // Front: x to the right, z up; top: x right, y up; side: y right.
        let front = Camera::new(b, View::Front, 100, 100);
        assert!(front.project(Point3::new(0.5, 0.0, 0.0)).unwrap().0 > 50.0);
        assert!(front.project(Point3::new(0.0, 0.0, 0.5)).unwrap().1 < 50.0);
        let top = Camera::new(b, View::Top, 100, 100);
        assert!(top.project(Point3::new(0.5, 0.0, 0.0)).unwrap().0 > 50.0);
        assert!(top.project(Point3::new(0.0, 0.5, 0.0)).unwrap().1 < 50.0);
        let side = Camera::new(b, View::Side, 100, 100);
        assert!(side.project(Point3::new(0.0, 0.5, 0.0)).unwrap().0 > 50.0);
    }

    #[test]
    fn the_orbit_keeps_its_zoom_and_every_corner_as_it_turns() {
        let b = Aabb::new([-2.0, -0.5, 0.0], [2.0, 0.5, 1.0]);
        let first = Camera::orbit(b, View::Orbit, 0.0, 160, 120);
        for k in 0..12 {
            let cam = Camera::orbit(b, View::Orbit, f64::from(k) * 0.5, 160, 120);
            assert_eq!(cam.tan_y, first.tan_y);
            assert!(
                ((cam.eye - b.center().coords).norm() - (first.eye - b.center().coords).norm())
                    .abs()
                    < 1e-9
            );
            for c in 0..8 {
                let p = Point3::new(
                    if c & 1 == 0 { b.min[0] } else { b.max[0] },
                    if c & 2 == 0 { b.min[1] } else { b.max[1] },
                    if c & 4 == 0 { b.min[2] } else { b.max[2] },
                );
                let (x, y, _) = cam.project(p).unwrap();
                assert!((0.0..=160.0).contains(&x) && (0.0..=120.0).contains(&y));
            }
        }
        // Other views do not turn.
        assert_eq!(
            Camera::orbit(b, View::Front, 1.0, 160, 120),
            Camera::new(b, View::Front, 160, 120)
        );
    }

    #[test]
    fn flat_shapes_are_seen_face_on() {
        let text = Aabb::new([-2.1, -0.1, 0.5], [2.1, 0.1, 1.7]);
        assert_eq!(View::auto(&text, View::Orbit), View::Front);
        let rug = Aabb::new([-1.0, -1.0, 0.0], [1.0, 1.0, 0.05]);
        assert_eq!(View::auto(&rug, View::Iso), View::Top);
        let wall = Aabb::new([0.0, -1.0, 0.0], [0.1, 1.0, 2.0]);
        assert_eq!(View::auto(&wall, View::Iso), View::Side);
        assert_eq!(View::auto(&unit(), View::Orbit), View::Orbit);
        let nan = Aabb::new([f64::NAN; 3], [1.0; 3]);
        assert_eq!(View::auto(&nan, View::Iso), View::Iso);
    }

    #[test]
    fn views_parse_from_their_words() {
        for v in View::ALL {
            assert_eq!(v.word().parse::<View>(), Ok(v));
        }
        assert_eq!("FRONT".parse::<View>(), Ok(View::Front));
        let e = "fron".parse::<View>().unwrap_err().to_string();
        assert!(e.contains("`fron`") && e.contains("orbit, front"), "{e}");
    }
}
