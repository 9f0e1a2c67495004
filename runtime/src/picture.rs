//! Pictures of a swarm: a PNG of drone positions and an animated GIF of a flight.
//!
//! A simple pinhole camera looks at the swarm from an orbit around it; drones are drawn as
//! glowing dots (a bright core and a soft halo, smaller with distance) added onto a night sky,
//! and a shape's surface can be shown as faint dust from surface samples.

use crate::distribute::surface_samples;
use crate::engine::events::Recording;
use crate::field::{Aabb, Field, Point};
use crate::rng::Rng;
use image::codecs::gif::{GifEncoder, Repeat};
use image::{Delay, Frame, ImageEncoder, RgbImage, RgbaImage};
use serde::{Deserialize, Serialize};
use std::io::Write;

/// Why a picture could not be made.
#[derive(Debug, thiserror::Error)]
pub enum PictureError {
    /// Encoding or writing the image failed.
    #[error("cannot write the picture: {0}")]
    Image(#[from] image::ImageError),
    /// There was nothing to draw.
    #[error("the recording has no frames")]
    Empty,
}

/// A pinhole camera orbiting a target.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Camera {
    /// The point looked at.
    pub target: Point,
    /// Distance from the target.
    pub distance_m: f64,
    /// Angle around the vertical axis, radians from +x.
    pub azimuth_rad: f64,
    /// Angle above the horizontal, radians.
    pub elevation_rad: f64,
    /// The vertical field of view in degrees.
    pub fov_deg: f64,
}

impl Camera {
    /// A camera that frames every finite point of `points` from a slightly raised view.
    pub fn framing(points: &[Point]) -> Camera {
        let mut lo = [f64::INFINITY; 3];
        let mut hi = [f64::NEG_INFINITY; 3];
        for p in points.iter().filter(|p| p.iter().all(|x| x.is_finite())) {
            for a in 0..3 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
        if lo[0] > hi[0] {
            lo = [-1.0, -1.0, 0.0];
            hi = [1.0, 1.0, 2.0];
        }
        let target = std::array::from_fn(|a| 0.5 * (lo[a] + hi[a]));
        let half = (0..3).map(|a| 0.5 * (hi[a] - lo[a])).fold(0.5, f64::max);
        // The bounding sphere overstates a round swarm's size; 1.3 × the half-extent frames
        // both spheres and flat take-off grids without cropping.
        let radius = 1.3 * half;
        let fov_deg: f64 = 45.0;
        let distance_m = radius / (0.5 * fov_deg.to_radians()).tan() + 0.5 * radius;
        Camera {
            target,
            distance_m,
            azimuth_rad: -1.2,
            elevation_rad: 0.25,
            fov_deg,
        }
    }

    fn basis(&self) -> (Point, Point, Point, Point) {
        let (ce, se) = (self.elevation_rad.cos(), self.elevation_rad.sin());
        let (ca, sa) = (self.azimuth_rad.cos(), self.azimuth_rad.sin());
        let eye = [
            self.target[0] + self.distance_m * ce * ca,
            self.target[1] + self.distance_m * ce * sa,
            self.target[2] + self.distance_m * se,
        ];
        let f = normalize([
            self.target[0] - eye[0],
            self.target[1] - eye[1],
            self.target[2] - eye[2],
        ]);
        let r = normalize(cross(f, [0.0, 0.0, 1.0]));
        let u = cross(r, f);
        (eye, f, r, u)
    }
}

fn cross(a: Point, b: Point) -> Point {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn normalize(a: Point) -> Point {
    let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    if n > 0.0 {
        [a[0] / n, a[1] / n, a[2] / n]
    } else {
        [1.0, 0.0, 0.0]
    }
}

/// Picture settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PictureOptions {
    /// Width in pixels (default 480).
    pub width: u32,
    /// Height in pixels (default 360).
    pub height: u32,
    /// The dot core radius in pixels at the target distance (default 1.6).
    pub dot_radius_px: f64,
    /// The camera; `None` frames the points automatically (the default).
    pub camera: Option<Camera>,
    /// Seed for the stars (default 1).
    pub seed: u64,
}

impl Default for PictureOptions {
    fn default() -> Self {
        PictureOptions {
            width: 480,
            height: 360,
            dot_radius_px: 1.6,
            camera: None,
            seed: 1,
        }
    }
}

struct Canvas {
    w: usize,
    h: usize,
    px: Vec<[f32; 3]>,
}

impl Canvas {
    fn sky(w: usize, h: usize, seed: u64) -> Self {
        let mut px = vec![[0.0f32; 3]; w * h];
        for y in 0..h {
            let t = y as f32 / h.max(1) as f32;
            let c = [0.01 + 0.04 * t, 0.015 + 0.05 * t, 0.05 + 0.10 * t];
            px[y * w..(y + 1) * w].fill(c);
        }
        let mut r = Rng::new(seed);
        for _ in 0..(w * h / 900) {
            let (x, y) = (r.index(w), r.index(h * 3 / 4 + 1).min(h - 1));
            let b = (0.15 + 0.5 * r.uniform() * r.uniform()) as f32;
            let p = &mut px[y * w + x];
            for c in p.iter_mut() {
                *c += b;
            }
        }
        Canvas { w, h, px }
    }

    fn splat(&mut self, sx: f64, sy: f64, radius: f64, color: [f32; 3], gain: f32) {
        let reach = (3.0 * radius).ceil() as i64 + 1;
        let (cx, cy) = (sx.round() as i64, sy.round() as i64);
        for y in (cy - reach).max(0)..=(cy + reach).min(self.h as i64 - 1) {
            for x in (cx - reach).max(0)..=(cx + reach).min(self.w as i64 - 1) {
                let d2 = (x as f64 - sx).powi(2) + (y as f64 - sy).powi(2);
                let core = (-d2 / (radius * radius)).exp();
                let halo = 0.12 * (-d2 / (9.0 * radius * radius)).exp();
                let k = gain * (core + halo) as f32;
                let p = &mut self.px[y as usize * self.w + x as usize];
                for c in 0..3 {
                    p[c] += k * color[c];
                }
            }
        }
    }

    fn to_rgb(&self) -> RgbImage {
        let mut img = RgbImage::new(self.w as u32, self.h as u32);
        for (i, p) in img.pixels_mut().enumerate() {
            let v = self.px[i];
            // Exponential tone mapping keeps overlapping glows from clipping harshly.
            p.0 = std::array::from_fn(|c| ((1.0 - (-1.6 * v[c]).exp()) * 255.0 + 0.5) as u8);
        }
        img
    }
}

fn draw(points: &[Point], dust: &[Point], cam: &Camera, o: &PictureOptions) -> RgbImage {
    let (w, h) = (o.width.max(1) as usize, o.height.max(1) as usize);
    let mut canvas = Canvas::sky(w, h, o.seed);
    let (eye, f, r, u) = cam.basis();
    let focal = 0.5 * h as f64 / (0.5 * cam.fov_deg.clamp(1.0, 170.0).to_radians()).tan();
    let project = |p: &Point| -> Option<(f64, f64, f64)> {
        if !p.iter().all(|x| x.is_finite()) {
            return None;
        }
        let d = [p[0] - eye[0], p[1] - eye[1], p[2] - eye[2]];
        let z = d[0] * f[0] + d[1] * f[1] + d[2] * f[2];
        if z < 0.05 {
            return None;
        }
        let x = d[0] * r[0] + d[1] * r[1] + d[2] * r[2];
        let y = d[0] * u[0] + d[1] * u[1] + d[2] * u[2];
        Some((
            0.5 * w as f64 + focal * x / z,
            0.5 * h as f64 - focal * y / z,
            z,
        ))
    };
    for p in dust {
        if let Some((sx, sy, _)) = project(p) {
            canvas.splat(sx, sy, 0.7, [0.35, 0.45, 0.8], 0.05);
        }
    }
    for p in points {
        if let Some((sx, sy, z)) = project(p) {
            let radius = (o.dot_radius_px * cam.distance_m / z).clamp(0.6, 8.0);
            canvas.splat(sx, sy, radius, [1.0, 0.82, 0.55], 1.3);
        }
    }
    canvas.to_rgb()
}

/// Renders `points` as glowing dots; with `shape`, its surface appears as faint dust.
pub fn render(
    points: &[Point],
    shape: Option<(&dyn Field, &Aabb)>,
    options: &PictureOptions,
) -> RgbImage {
    let cam = options.camera.unwrap_or_else(|| Camera::framing(points));
    let dust = shape
        .and_then(|(f, b)| surface_samples(f, b, 40_000, 3).ok())
        .map(|s| s.points.into_iter().take(6000).collect::<Vec<_>>())
        .unwrap_or_default();
    draw(points, &dust, &cam, options)
}

/// Renders `points` (see [`render`]) and writes it as PNG to `out`.
pub fn write_png(
    points: &[Point],
    shape: Option<(&dyn Field, &Aabb)>,
    options: &PictureOptions,
    out: &mut dyn Write,
) -> Result<(), PictureError> {
    let img = render(points, shape, options);
    image::codecs::png::PngEncoder::new(out).write_image(
        img.as_raw(),
        img.width(),
        img.height(),
        image::ExtendedColorType::Rgb8,
    )?;
    Ok(())
}

/// Animation settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct GifOptions {
    /// The frame settings (default 320 × 240; the camera frames the whole flight).
    pub picture: PictureOptions,
    /// Frames per second of flight time (default 10).
    pub fps: f64,
    /// Playback speed-up over real time (default 2).
    pub speedup: f64,
    /// The camera orbit rate in degrees per second of flight (default 6).
    pub orbit_deg_per_s: f64,
    /// At most this many frames; longer flights are sampled more sparsely (default 240).
    pub max_frames: usize,
}

impl Default for GifOptions {
    fn default() -> Self {
        GifOptions {
            picture: PictureOptions {
                width: 320,
                height: 240,
                ..Default::default()
            },
            fps: 10.0,
            speedup: 2.0,
            orbit_deg_per_s: 6.0,
            max_frames: 240,
        }
    }
}

/// Writes an animated GIF of `recording` to `out`, the camera slowly orbiting the swarm.
pub fn write_gif(
    recording: &Recording,
    options: &GifOptions,
    out: &mut dyn Write,
) -> Result<(), PictureError> {
    let frames = &recording.frames;
    let (Some(first), Some(last)) = (frames.first(), frames.last()) else {
        return Err(PictureError::Empty);
    };
    let t0 = first.first().map_or(0.0, |s| s.t_s);
    let t1 = last.first().map_or(t0, |s| s.t_s);
    let all: Vec<Point> = frames
        .iter()
        .step_by(5)
        .flatten()
        .map(|s| s.position)
        .collect();
    let base = options
        .picture
        .camera
        .unwrap_or_else(|| Camera::framing(&all));
    let fps = if options.fps > 0.0 { options.fps } else { 10.0 };
    let mut step = 1.0 / fps;
    let wanted = ((t1 - t0) / step).ceil() as usize + 1;
    if wanted > options.max_frames.max(1) {
        step = (t1 - t0) / options.max_frames.max(1) as f64;
    }
    let speedup = if options.speedup > 0.0 {
        options.speedup
    } else {
        1.0
    };
    let delay_ms = (1000.0 * step / speedup).round().clamp(20.0, 10_000.0) as u32;
    let mut enc = GifEncoder::new_with_speed(out, 30);
    enc.set_repeat(Repeat::Infinite)?;
    let mut k = 0usize;
    let mut t = t0;
    while t <= t1 + 1e-9 {
        while k + 1 < frames.len() && frames[k + 1].first().map_or(f64::INFINITY, |s| s.t_s) <= t {
            k += 1;
        }
        let pts: Vec<Point> = frames[k].iter().map(|s| s.position).collect();
        let mut cam = base;
        cam.azimuth_rad += (t - t0) * options.orbit_deg_per_s.to_radians();
        let rgb = draw(&pts, &[], &cam, &options.picture);
        let rgba = RgbaImage::from_fn(rgb.width(), rgb.height(), |x, y| {
            let p = rgb.get_pixel(x, y).0;
            image::Rgba([p[0], p[1], p[2], 255])
        });
        enc.encode_frame(Frame::from_parts(
            rgba,
            0,
            0,
            Delay::from_numer_denom_ms(delay_ms, 1),
        ))?;
        t += step.max(1e-3);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::events::Sample;
    use crate::field::Sphere;

    fn ring(n: usize, z: f64) -> Vec<Point> {
        (0..n)
            .map(|i| {
                let a = i as f64 * std::f64::consts::TAU / n as f64;
                [a.cos(), a.sin(), z]
            })
            .collect()
    }

    #[test]
    fn png_has_bright_dots_on_dark_sky() {
        let pts = ring(20, 2.0);
        let s = Sphere {
            center: [0.0, 0.0, 2.0],
            radius_m: 1.0,
        };
        let b = Aabb::new([-1.0, -1.0, 1.0], [1.0, 1.0, 3.0]);
        let img = render(&pts, Some((&s, &b)), &PictureOptions::default());
        assert_eq!((img.width(), img.height()), (480, 360));
        let bright = img.pixels().filter(|p| p.0[0] > 200).count();
        let dark = img.pixels().filter(|p| p.0.iter().all(|c| *c < 60)).count();
        assert!(bright >= 20, "{bright}");
        assert!(dark > img.pixels().count() / 2, "{dark}");
        let mut png = Vec::new();
        write_png(&pts, None, &PictureOptions::default(), &mut png).unwrap();
        assert_eq!(&png[1..4], b"PNG");
    }

    #[test]
    fn gif_animates_a_recording() {
        let frames = (0..20)
            .map(|k| {
                ring(8, 1.0 + 0.05 * k as f64)
                    .into_iter()
                    .enumerate()
                    .map(|(i, p)| Sample {
                        t_s: 0.1 * k as f64,
                        id: i as u32,
                        position: p,
                        velocity: [0.0; 3],
                    })
                    .collect()
            })
            .collect();
        let rec = Recording { frames };
        let opts = GifOptions {
            picture: PictureOptions {
                width: 64,
                height: 48,
                ..Default::default()
            },
            ..Default::default()
        };
        let mut gif = Vec::new();
        write_gif(&rec, &opts, &mut gif).unwrap();
        assert_eq!(&gif[..3], b"GIF");
        assert!(matches!(
            write_gif(&Recording::default(), &opts, &mut Vec::new()),
            Err(PictureError::Empty)
        ));
    }

    #[test]
    fn non_finite_points_are_skipped() {
        let pts = vec![[f64::NAN, 0.0, 1.0], [0.0, 0.0, 1.0]];
        let img = render(
            &pts,
            None,
            &PictureOptions {
                width: 32,
                height: 24,
                ..Default::default()
            },
        );
        assert_eq!(img.width(), 32);
    }
}
