//! Cross-sections: where a plane cuts the field, as ASCII art or a picture (`flockc slice`).

use image::Rgb;
use nalgebra::Point3;
use rayon::prelude::*;

use super::camera::valid_bounds;
use super::raytrace::{clamp_size, mix3, nice_step, smoothstep};
use super::{MAX_SIZE, RgbImage};
use crate::field::{Aabb, Field};

/// An axis perpendicular to a cross-section.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    /// The x axis: the section shows y to the right and z up.
    X,
    /// The y axis: the section shows x to the right and z up.
    Y,
    /// The z axis: the section shows x to the right and y up.
    Z,
}

impl std::str::FromStr for Axis {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "x" => Ok(Axis::X),
            "y" => Ok(Axis::Y),
            "z" => Ok(Axis::Z),
            other => Err(format!("unknown axis `{other}`: expected x, y or z")),
        }
    }
}

/// Maps a section picture's pixels to points on the plane, fitting the bounds' rectangle.
struct SlicePlane {
    u: usize,
    v: usize,
    axis: usize,
    at: f64,
    cu: f64,
    cv: f64,
    pw: f64,
    ph: f64,
    cols: f64,
    rows: f64,
    extent: f64,
}

impl SlicePlane {
    fn new(
        bounds: Aabb,
        axis: Axis,
        at: f64,
        cols: usize,
        rows: usize,
        pixel_aspect: f64,
    ) -> SlicePlane {
        let (axis, u, v) = match axis {
            Axis::X => (0, 1, 2),
            Axis::Y => (1, 0, 2),
            Axis::Z => (2, 0, 1),
        };
        let b = if valid_bounds(&bounds) {
            bounds.expanded(0.04 * nalgebra::Vector3::from(bounds.size()).norm())
        } else {
            Aabb::new([-1.0; 3], [1.0; 3])
        };
        let (su, sv) = (
            (b.max[u] - b.min[u]).max(1e-9),
            (b.max[v] - b.min[v]).max(1e-9),
        );
        let (c, r) = (cols.max(1) as f64, rows.max(1) as f64);
        let ph = (su / (c * pixel_aspect)).max(sv / r);
        SlicePlane {
            u,
            v,
            axis,
            at: if at.is_finite() { at } else { 0.0 },
            cu: 0.5 * (b.min[u] + b.max[u]),
            cv: 0.5 * (b.min[v] + b.max[v]),
            pw: ph * pixel_aspect,
            ph,
            cols: c,
            rows: r,
            extent: su.max(sv),
        }
    }

    fn point(&self, x: usize, y: usize) -> Point3<f64> {
        let mut p = Point3::origin();
        p[self.axis] = self.at;
        p[self.u] = self.cu + (x as f64 + 0.5 - 0.5 * self.cols) * self.pw;
        p[self.v] = self.cv - (y as f64 + 0.5 - 0.5 * self.rows) * self.ph;
        p
    }

    fn sample(&self, field: &dyn Field, y: usize, cols: usize) -> Vec<f64> {
        let pts: Vec<Point3<f64>> = (0..cols).map(|x| self.point(x, y)).collect();
        let mut d = vec![0.0; cols];
        field.distance_batch(&pts, &mut d);
        d
    }
}

/// A cross-section of `field` through the plane `axis` = `at`, framed on `bounds`, as
/// `cols` x `rows` characters: `#` inside, `o` on the outline, and alternating bands of `.`
/// and space outside, each band a round distance wide. Rows end with a newline.
pub fn slice_ascii(
    field: &dyn Field,
    bounds: Aabb,
    axis: Axis,
    at: f64,
    cols: usize,
    rows: usize,
) -> String {
    let (cols, rows) = (cols.min(MAX_SIZE as usize), rows.min(MAX_SIZE as usize));
    let plane = SlicePlane::new(bounds, axis, at, cols, rows, 0.5);
    let band = nice_step(plane.extent / 8.0);
    let mut s = String::with_capacity((cols + 1) * rows);
    for y in 0..rows {
        for d in plane.sample(field, y, cols) {
            s.push(if d.is_nan() {
                '?'
            } else if d <= 0.0 {
                '#'
            } else if d < 0.5 * plane.ph {
                'o'
            } else if ((d / band) as u64) % 2 == 1 {
                '.'
            } else {
                ' '
            });
        }
        s.push('\n');
    }
    s
}

/// A cross-section of `field` through the plane `axis` = `at`, framed on `bounds`: warm inside,
/// cool outside, darker bands every round distance, and a white outline.
pub fn slice_image(
    field: &dyn Field,
    bounds: Aabb,
    axis: Axis,
    at: f64,
    width: u32,
    height: u32,
) -> RgbImage {
    let (w, h) = (clamp_size(width), clamp_size(height));
    let mut img = RgbImage::new(w as u32, h as u32);
    if w == 0 || h == 0 {
        return img;
    }
    let plane = SlicePlane::new(bounds, axis, at, w, h, 1.0);
    let band = nice_step(plane.extent / 10.0);
    let rows: Vec<Vec<[u8; 3]>> = (0..h)
        .into_par_iter()
        .map(|y| {
            plane
                .sample(field, y, w)
                .into_iter()
                .map(|d| {
                    if d.is_nan() {
                        return [255, 0, 255];
                    }
                    let base = if d > 0.0 {
                        [0.55, 0.70, 0.90]
                    } else {
                        [0.95, 0.62, 0.32]
                    };
                    let ph = (d.abs() / band).fract();
                    let stripe = 0.86 + 0.14 * smoothstep(0.0, 0.12, ph.min(1.0 - ph) * 2.0);
                    let shade = (1.0 - 0.5 * (d.abs() / plane.extent).min(1.0)) * stripe;
                    let mut c = base.map(|v| v * shade);
                    let outline = 1.0 - smoothstep(0.5 * plane.ph, 1.5 * plane.ph, d.abs());
                    c = mix3(c, [1.0, 1.0, 1.0], outline);
                    c.map(|v| (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8)
                })
                .collect()
        })
        .collect();
    for (y, row) in rows.iter().enumerate() {
        for (x, c) in row.iter().enumerate() {
            img.put_pixel(x as u32, y as u32, Rgb(*c));
        }
    }
    img
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::field::Sphere;

    #[test]
    fn slices_show_inside_and_outside() {
        let s = Sphere::new([0.0; 3], 1.0);
        let b = Aabb::new([-1.0; 3], [1.0; 3]);
        let art = slice_ascii(&s, b, Axis::Z, 0.0, 41, 21);
        let lines: Vec<&str> = art.lines().collect();
        assert_eq!(lines.len(), 21);
        assert_eq!(lines[10].as_bytes()[20], b'#');
        assert_ne!(lines[0].as_bytes()[0], b'#');
        // Above the sphere there is nothing inside.
        assert!(!slice_ascii(&s, b, Axis::X, 1.5, 20, 10).contains('#'));
        let img = slice_image(&s, b, Axis::Y, 0.0, 64, 48);
        let (c, corner) = (img.get_pixel(32, 24), img.get_pixel(0, 0));
        assert!(c[0] > c[2] && corner[2] > corner[0]);
        let nan_field = crate::field::FnField(|_| f64::NAN);
        let _ = slice_ascii(&nan_field, b, Axis::X, f64::NAN, 10, 5);
    }
}
