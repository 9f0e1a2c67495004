//! Sphere-traced pictures of fields: shaded renders, drone shows over a faint shape (the PNG of
//! a flight), frames of drones alone over a floor (the GIF of a flight) and terminal previews.
//!
//! [`render`] sphere traces the field from a camera outside the bounds (the step is the distance,
//! which is safe because a signed distance field is 1-Lipschitz). Rays start where they enter
//! the bounding box; each 8x8 pixel tile first marches one cone that encloses all its rays, so
//! the per-pixel march starts close to the surface, and all rays of a band of rows are evaluated
//! together through [`Field::distance_batch`]. Bands are rendered in parallel.
//!
//! Shading: a warm key light with a short soft shadow, a cool fill, a sky/ground ambient term
//! with ambient occlusion from a few distance samples along the normal, and a floor with a grid
//! and a soft contact shadow. With drones given, the shape is drawn faintly under a night sky
//! and every drone is an additive glow.

use nalgebra::Point3;
use std::sync::OnceLock;

use rayon::prelude::*;

use super::camera::{Camera, Vec3, View, usable, valid_bounds};
use super::{MAX_SIZE, RgbImage};
use crate::field::{Aabb, Field};

/// How to draw a picture with [`render`].
#[derive(Clone, Debug, PartialEq)]
pub struct RenderOptions {
    /// Picture width in pixels (at most [`MAX_SIZE`]).
    pub width: u32,
    /// Picture height in pixels (at most [`MAX_SIZE`]).
    pub height: u32,
    /// The camera direction.
    pub view: View,
    /// Drone positions: when given, they are drawn as glowing dots over a night sky with the
    /// shape faint behind them.
    pub drones: Option<Vec<Point3<f64>>>,
    /// Draws a floor with a grid and a contact shadow at the bottom of the bounds.
    pub floor: bool,
    /// The drones' glow colour (sRGB).
    pub drone_color: [u8; 3],
    /// The glow radius of a drone at the centre's distance, in pixels; 0 picks one from the
    /// picture size.
    pub drone_radius_px: f64,
    /// The most sphere-tracing steps per ray.
    pub max_steps: u32,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            width: 800,
            height: 600,
            view: View::Iso,
            drones: None,
            floor: true,
            drone_color: [255, 196, 120],
            drone_radius_px: 0.0,
            max_steps: 128,
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Colour helpers.

pub(crate) fn smoothstep(e0: f64, e1: f64, x: f64) -> f64 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}
pub(crate) fn mix3(a: [f64; 3], b: [f64; 3], t: f64) -> [f64; 3] {
    [
        a[0] + (b[0] - a[0]) * t,
        a[1] + (b[1] - a[1]) * t,
        a[2] + (b[2] - a[2]) * t,
    ]
}
/// An sRGB-ish display colour (0..1) to linear light.
fn lin(c: [f64; 3]) -> [f64; 3] {
    c.map(|v| v.powf(2.2))
}
/// Linear light to display bytes: a soft shoulder above 0.8 so bright glows saturate
/// gracefully, then gamma 2.2, through a table indexed by the square root of the light (fine
/// steps in the darks, no per-pixel `powf` or `exp`).
struct ToBytes(&'static [u8]);

impl ToBytes {
    /// Table entries per unit of sqrt(light); the table covers light 0 to 4.
    const N: usize = 4096;

    fn new() -> ToBytes {
        static LUT: OnceLock<Vec<u8>> = OnceLock::new();
        ToBytes(LUT.get_or_init(|| {
            (0..=2 * Self::N)
                .map(|i| {
                    let s = i as f64 / Self::N as f64;
                    let v = s * s;
                    let v = if v < 0.8 {
                        v
                    } else {
                        0.8 + 0.2 * (1.0 - (-(v - 0.8) / 0.2).exp())
                    };
                    (v.powf(1.0 / 2.2) * 255.0 + 0.5).min(255.0) as u8
                })
                .collect()
        }))
    }

    #[inline]
    fn byte(&self, v: f64) -> u8 {
        // `as usize` saturates: negative and NaN light give 0.
        let i = (v.max(0.0).sqrt() * Self::N as f64 + 0.5) as usize;
        self.0[i.min(2 * Self::N)]
    }

    fn write(&self, bytes: &mut [u8], colours: &[[f64; 3]]) {
        for (px, c) in bytes.chunks_exact_mut(3).zip(colours) {
            px[0] = self.byte(c[0]);
            px[1] = self.byte(c[1]);
            px[2] = self.byte(c[2]);
        }
    }
}

/// A round step (1, 2 or 5 times a power of ten) near `x`.
pub(crate) fn nice_step(x: f64) -> f64 {
    if !(x.is_finite() && x > 0.0) {
        return 1.0;
    }
    let p = 10f64.powf(x.log10().floor());
    let m = x / p;
    p * if m < 1.5 {
        1.0
    } else if m < 3.5 {
        2.0
    } else if m < 7.5 {
        5.0
    } else {
        10.0
    }
}

// ---------------------------------------------------------------------------------------------
// Sphere tracing.

/// Pixels per tile edge for the cone pre-pass; also the height of a band of rows.
const TILE: usize = 8;

struct Tracer<'a> {
    /// The solid; `None` draws only the floor and the sky.
    field: Option<&'a dyn Field>,
    cam: Camera,
    bounds: Aabb,
    centre: Vec3,
    /// Half the size of the bounds along each axis.
    half: Vec3,
    radius: f64,
    max_steps: u32,
}

/// What a pixel's ray found.
#[derive(Clone, Copy)]
struct Hit {
    /// Distance along the ray; infinite for a miss.
    t: f64,
    normal: Vec3,
    ao: f64,
    shadow: f64,
}

fn miss() -> Hit {
    Hit {
        t: f64::INFINITY,
        normal: Vec3::zeros(),
        ao: 1.0,
        shadow: 1.0,
    }
}

impl<'a> Tracer<'a> {
    fn new(field: Option<&'a dyn Field>, bounds: Aabb, cam: Camera, max_steps: u32) -> Tracer<'a> {
        let radius = (0.5 * bounds.size().norm()).max(1e-9);
        Tracer {
            field,
            cam,
            bounds: bounds.expanded(1e-4 * radius),
            centre: bounds.center().coords,
            half: bounds.size() * 0.5,
            radius,
            max_steps: max_steps.clamp(1, 10_000),
        }
    }

    /// The ray's span inside the bounds, if it enters them.
    fn clip(&self, dir: Vec3) -> Option<(f64, f64)> {
        self.field?;
        let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
        for (a, &da) in dir.iter().enumerate() {
            let o = self.cam.eye[a];
            if da.abs() < 1e-15 {
                if o < self.bounds.min[a] || o > self.bounds.max[a] {
                    return None;
                }
            } else {
                let inv = 1.0 / da;
                let (ta, tb) = (
                    (self.bounds.min[a] - o) * inv,
                    (self.bounds.max[a] - o) * inv,
                );
                t0 = t0.max(ta.min(tb));
                t1 = t1.min(ta.max(tb));
            }
        }
        (t0 <= t1).then_some((t0, t1))
    }

    /// Traces `rows` of a `width`-pixel picture, returning ray directions and hits.
    fn trace_band(
        &self,
        y0: usize,
        rows: usize,
        width: usize,
        shade: bool,
    ) -> (Vec<Vec3>, Vec<Hit>) {
        let n = rows * width;
        let mut dirs = Vec::with_capacity(n);
        for y in y0..y0 + rows {
            for x in 0..width {
                dirs.push(self.cam.ray(x as f64 + 0.5, y as f64 + 0.5));
            }
        }
        let mut hits = vec![miss(); n];
        let spans: Vec<Option<(f64, f64)>> = dirs.iter().map(|&d| self.clip(d)).collect();
        let Some(field) = self.field.filter(|_| spans.iter().any(Option::is_some)) else {
            return (dirs, hits);
        };
        let eye = self.cam.eye;
        let pix = self.cam.pixel_angle();
        let mut pts: Vec<Point3<f64>> = Vec::with_capacity(n);
        let mut ds: Vec<f64> = Vec::with_capacity(n);

        // Cone pre-pass: one cone per tile, enclosing every ray of the tile.
        let tiles = width.div_ceil(TILE);
        let mut cone_t = vec![0.0f64; tiles];
        {
            let ec = (self.centre - eye).norm();
            let start = (ec - self.radius * 1.01).max(0.0);
            let end = ec + self.radius * 1.01;
            let mut axis = Vec::with_capacity(tiles);
            let mut slope = Vec::with_capacity(tiles);
            let mut active: Vec<usize> = Vec::with_capacity(tiles);
            for (tile, ct) in cone_t.iter_mut().enumerate() {
                let x0 = (tile * TILE) as f64;
                let x1 = ((tile + 1) * TILE).min(width) as f64;
                let y1 = (y0 + rows) as f64;
                let c = self.cam.ray(0.5 * (x0 + x1), 0.5 * (y0 as f64 + y1));
                let mut k = 0.0f64;
                for (cx, cy) in [(x0, y0 as f64), (x1, y0 as f64), (x0, y1), (x1, y1)] {
                    let r = self.cam.ray(cx, cy);
                    let cos = c.dot(&r).clamp(-1.0, 1.0);
                    k = k.max(c.cross(&r).norm() / cos.max(1e-6));
                }
                axis.push(c);
                slope.push(k * 1.02 + 1e-9);
                *ct = start;
                let tile_hits = (tile * TILE..(tile * TILE + TILE).min(width))
                    .any(|x| (0..rows).any(|r| spans[r * width + x].is_some()));
                if tile_hits {
                    active.push(tile);
                }
            }
            for _ in 0..64 {
                if active.is_empty() {
                    break;
                }
                pts.clear();
                pts.extend(
                    active
                        .iter()
                        .map(|&i| Point3::from(eye + axis[i] * cone_t[i])),
                );
                ds.resize(pts.len(), 0.0);
                field.distance_batch(&pts, &mut ds);
                let mut keep = 0;
                for j in 0..active.len() {
                    let i = active[j];
                    let step = ds[j] - slope[i] * cone_t[i];
                    if step.is_nan() || step < 2.0 * pix * cone_t[i] {
                        continue;
                    }
                    cone_t[i] += step;
                    if cone_t[i] < end {
                        active[keep] = i;
                        keep += 1;
                    }
                }
                active.truncate(keep);
            }
        }

        // Per-pixel sphere tracing, all rays of the band in lockstep.
        let mut t = vec![0.0f64; n];
        let mut active: Vec<usize> = Vec::with_capacity(n);
        for (i, span) in spans.iter().enumerate() {
            if let Some((t0, t1)) = span {
                t[i] = t0.max(cone_t[(i % width) / TILE]);
                if t[i] <= *t1 {
                    active.push(i);
                }
            }
        }
        let min_eps = 1e-6 * self.radius;
        let mut last_d = vec![f64::INFINITY; n];
        for _ in 0..self.max_steps {
            if active.is_empty() {
                break;
            }
            pts.clear();
            pts.extend(active.iter().map(|&i| Point3::from(eye + dirs[i] * t[i])));
            ds.resize(pts.len(), 0.0);
            field.distance_batch(&pts, &mut ds);
            let mut keep = 0;
            for j in 0..active.len() {
                let i = active[j];
                let d = ds[j];
                let eps = (0.5 * pix * t[i]).max(min_eps);
                if d < eps {
                    hits[i].t = t[i];
                    continue;
                }
                if d.is_nan() {
                    continue;
                }
                t[i] += d;
                last_d[i] = d;
                let t1 = spans[i].map_or(0.0, |s| s.1);
                if t[i] <= t1 {
                    active[keep] = i;
                    keep += 1;
                }
            }
            active.truncate(keep);
        }
        // Out of steps: grazing rays close to the surface count as hits.
        for &i in &active {
            if last_d[i] < 8.0 * (pix * t[i]).max(min_eps) {
                hits[i].t = t[i];
            }
        }
        if shade {
            self.shade_hits(field, width, &dirs, &mut hits, &mut pts, &mut ds);
        }
        (dirs, hits)
    }

    /// Normals, ambient occlusion and key-light shadow for every hit, in batches.
    fn shade_hits(
        &self,
        field: &dyn Field,
        width: usize,
        dirs: &[Vec3],
        hits: &mut [Hit],
        pts: &mut Vec<Point3<f64>>,
        ds: &mut Vec<f64>,
    ) {
        let eye = self.cam.eye;
        let pix = self.cam.pixel_angle();
        let hit_idx: Vec<usize> = (0..hits.len()).filter(|&i| hits[i].t.is_finite()).collect();
        if hit_idx.is_empty() {
            return;
        }
        const TETRA: [[f64; 3]; 4] = [
            [1.0, -1.0, -1.0],
            [-1.0, -1.0, 1.0],
            [-1.0, 1.0, -1.0],
            [1.0, 1.0, 1.0],
        ];
        pts.clear();
        for &i in &hit_idx {
            let p = eye + dirs[i] * hits[i].t;
            let e = (pix * hits[i].t).max(1e-5 * self.radius);
            for k in TETRA {
                pts.push((p + Vec3::from(k) * e).into());
            }
        }
        ds.resize(pts.len(), 0.0);
        field.distance_batch(pts, ds);
        for (j, &i) in hit_idx.iter().enumerate() {
            let mut g = Vec3::zeros();
            for (k, dir) in TETRA.iter().enumerate() {
                g += Vec3::from(*dir) * ds[4 * j + k];
            }
            let n = g.try_normalize(0.0).unwrap_or_else(Vec3::z);
            // Face the camera even if the gradient is noisy.
            hits[i].normal = if n.dot(&dirs[i]) > 0.3 { -n } else { n };
        }
        // Ambient occlusion along the normal and shadow toward the key light vary slowly: work
        // them out once per 2x2 block and share them with the block's pixels on the same
        // surface (similar depth and normal).
        let mut source = vec![usize::MAX; hits.len()];
        let mut own: Vec<usize> = Vec::with_capacity(hit_idx.len() / 3 + 1);
        for &i in &hit_idx {
            let (r, x) = (i / width, i % width);
            let b = (r & !1) * width + (x & !1);
            let mut chosen = None;
            let right = (x & !1) + 1 < width;
            for c in [
                Some(b),
                right.then_some(b + 1),
                Some(b + width),
                right.then_some(b + width + 1),
            ]
            .into_iter()
            .flatten()
            {
                if c >= i {
                    break;
                }
                if source[c] == c
                    && (hits[c].t - hits[i].t).abs() < 0.01 * self.radius
                    && hits[c].normal.dot(&hits[i].normal) > 0.9
                {
                    chosen = Some(c);
                    break;
                }
            }
            match chosen {
                Some(c) => source[i] = c,
                None => {
                    source[i] = i;
                    own.push(i);
                }
            }
        }
        const AO: [(f64, f64); 3] = [(0.02, 1.0), (0.06, 0.7), (0.14, 0.45)];
        const SH: [f64; 3] = [0.05, 0.17, 0.45];
        let key = key_light(&self.cam);
        pts.clear();
        for &i in &own {
            let h = hits[i];
            let p = eye + dirs[i] * h.t;
            for (s, _) in AO {
                pts.push((p + h.normal * (s * self.radius)).into());
            }
            let lift = p + h.normal * (0.01 * self.radius);
            for s in SH {
                pts.push((lift + key * (s * self.radius)).into());
            }
        }
        ds.resize(pts.len(), 0.0);
        field.distance_batch(pts, ds);
        let wsum: f64 = AO.iter().map(|a| a.1).sum();
        for (j, &i) in own.iter().enumerate() {
            let base = (AO.len() + SH.len()) * j;
            let mut occ = 0.0;
            for (k, (s, w)) in AO.iter().enumerate() {
                let h = s * self.radius;
                occ += w * ((h - ds[base + k]) / h).clamp(0.0, 1.0);
            }
            let ao = (1.0 - 1.1 * occ / wsum).clamp(0.0, 1.0);
            hits[i].ao = if ao.is_nan() { 1.0 } else { ao };
            let mut sh = 1.0f64;
            for (k, s) in SH.iter().enumerate() {
                let d = ds[base + AO.len() + k];
                sh = sh.min((6.0 * d / (s * self.radius + 0.01 * self.radius)).clamp(0.0, 1.0));
            }
            hits[i].shadow = if sh.is_nan() { 1.0 } else { sh };
        }
        for &i in &hit_idx {
            let c = source[i];
            if c != i {
                hits[i].ao = hits[c].ao;
                hits[i].shadow = hits[c].shadow;
            }
        }
    }
}

fn key_light(cam: &Camera) -> Vec3 {
    (cam.right * -0.55 + Vec3::z() * 0.9 + cam.forward * -0.55)
        .try_normalize(0.0)
        .unwrap_or_else(Vec3::z)
}

fn fill_light(cam: &Camera) -> Vec3 {
    (cam.right * 0.8 + cam.up * -0.15 + cam.forward * -0.5)
        .try_normalize(0.0)
        .unwrap_or_else(Vec3::z)
}

/// The light directions for a camera.
struct Lights {
    key: Vec3,
    fill: Vec3,
}

impl Lights {
    fn new(cam: &Camera) -> Lights {
        Lights {
            key: key_light(cam),
            fill: fill_light(cam),
        }
    }
}

/// Lit surface colour (linear) for a hit.
fn shade_surface(lights: &Lights, dir: Vec3, h: &Hit) -> [f64; 3] {
    let n = h.normal;
    let albedo = [0.718, 0.612, 0.486]; // lin([0.86, 0.80, 0.72])
    let diff = n.dot(&lights.key).max(0.0) * h.shadow;
    let fill_d = n.dot(&lights.fill).max(0.0);
    let hemi = 0.5 + 0.5 * n[2];
    // lin([0.42, 0.38, 0.36]) to lin([0.72, 0.80, 0.95]).
    let amb = mix3([0.148, 0.119, 0.106], [0.485, 0.612, 0.893], hemi);
    let half = (lights.key - dir)
        .try_normalize(0.0)
        .unwrap_or_else(Vec3::z);
    let spec = n.dot(&half).max(0.0).powi(48) * 0.22 * h.shadow;
    let rim = (1.0 + n.dot(&dir)).clamp(0.0, 1.0).powi(3) * 0.12 * h.ao;
    let key_col = [1.0, 0.93, 0.82];
    let fill_col = [0.55, 0.65, 0.85];
    let mut c = [0.0; 3];
    for a in 0..3 {
        c[a] = albedo[a]
            * (key_col[a] * diff * 0.95 + fill_col[a] * fill_d * 0.28 + amb[a] * 0.5 * h.ao)
            + spec
            + rim * amb[a];
    }
    c
}

/// Where the ray meets the floor plane, if it does.
fn floor_hit(cam: &Camera, dir: Vec3, floor_z: f64) -> Option<(f64, Vec3)> {
    if dir[2] > -1e-9 {
        return None;
    }
    let t = (floor_z - cam.eye[2]) / dir[2];
    (t > 0.0).then(|| (t, cam.eye + dir * t))
}

#[derive(Clone, Copy, PartialEq)]
enum Palette {
    Day,
    Night,
}

/// Background and floor colours (linear) for one band, with contact shadows in batches.
fn background_band(
    tr: &Tracer,
    y0: usize,
    width: usize,
    dirs: &[Vec3],
    hits: &[Hit],
    floor_z: Option<f64>,
    palette: Palette,
) -> Vec<[f64; 3]> {
    let cam = &tr.cam;
    let (top, bottom, floor_col, line_col) = match palette {
        Palette::Day => (
            lin([0.74, 0.80, 0.88]),
            lin([0.96, 0.96, 0.965]),
            lin([0.93, 0.925, 0.915]),
            lin([0.76, 0.78, 0.82]),
        ),
        Palette::Night => (
            lin([0.012, 0.016, 0.045]),
            lin([0.05, 0.06, 0.12]),
            lin([0.045, 0.05, 0.09]),
            lin([0.10, 0.12, 0.22]),
        ),
    };
    let mut out = Vec::with_capacity(dirs.len());
    let mut floor_pts: Vec<(usize, Vec3, f64)> = Vec::new();
    let grid = nice_step(tr.radius / 2.0);
    let pix = cam.pixel_angle();
    let rows = dirs.len() / width.max(1);
    let skies: Vec<[f64; 3]> = (0..rows)
        .map(|r| {
            mix3(
                top,
                bottom,
                smoothstep(0.0, 1.0, ((y0 + r) as f64 + 0.5) / cam.height),
            )
        })
        .collect();
    for (i, (&dir, h)) in dirs.iter().zip(hits).enumerate() {
        let sky = skies[i / width];
        if h.t.is_finite() {
            out.push(sky);
            continue;
        }
        let Some(fz) = floor_z else {
            out.push(sky);
            continue;
        };
        let Some((t, p)) = floor_hit(cam, dir, fz) else {
            out.push(sky);
            continue;
        };
        let r = (p[0] - tr.centre[0]).hypot(p[1] - tr.centre[1]);
        let fade = 1.0 - smoothstep(1.0 * tr.radius, 2.6 * tr.radius, r);
        if fade <= 0.0 {
            out.push(sky);
            continue;
        }
        // Anti-aliased grid lines about a pixel wide.
        let w = (pix * t / dir[2].abs().max(0.05)).max(1e-9);
        let line = |v: f64| {
            let f = (v / grid).rem_euclid(1.0);
            let dist = f.min(1.0 - f) * grid;
            1.0 - smoothstep(0.3 * w, 1.2 * w, dist)
        };
        let l = line(p[0]).max(line(p[1])) * 0.8 * smoothstep(0.0, 0.6, grid / (8.0 * w));
        let c = mix3(floor_col, line_col, l);
        out.push(mix3(sky, c, fade));
        // Contact shadows only near the footprint of the bounds.
        let (ox, oy) = (
            ((p[0] - tr.centre[0]).abs() - tr.half[0]).max(0.0),
            ((p[1] - tr.centre[1]).abs() - tr.half[1]).max(0.0),
        );
        if tr.field.is_some() && ox * ox + oy * oy < (0.35 * tr.radius).powi(2) {
            floor_pts.push((i, p, fade));
        }
    }
    // Contact shadow: how close the solid is above each floor point.
    const UP: [f64; 2] = [0.06, 0.3];
    if let (Some(field), false) = (tr.field, floor_pts.is_empty()) {
        let mut pts = Vec::with_capacity(floor_pts.len() * UP.len());
        for (_, p, _) in &floor_pts {
            for s in UP {
                pts.push(Point3::new(p[0], p[1], p[2] + s * tr.radius));
            }
        }
        let mut ds = vec![0.0; pts.len()];
        field.distance_batch(&pts, &mut ds);
        for (j, (i, _, fade)) in floor_pts.iter().enumerate() {
            let mut occ = 0.0;
            for (k, s) in UP.iter().enumerate() {
                let h = s * tr.radius;
                occ += (1.0 - ds[UP.len() * j + k] / (1.5 * h)).clamp(0.0, 1.0) / UP.len() as f64;
            }
            if occ.is_nan() {
                continue;
            }
            let dark = 1.0 - 0.55 * occ * fade;
            out[*i] = out[*i].map(|v| v * dark);
        }
    }
    out
}

pub(crate) fn clamp_size(v: u32) -> usize {
    v.min(MAX_SIZE) as usize
}

/// Renders `field` inside `bounds` as a shaded picture (or, with drones, a night-sky drone show).
///
/// `bounds` should contain the solid; rays only look for the surface inside them.
pub fn render(field: &dyn Field, bounds: Aabb, options: &RenderOptions) -> RgbImage {
    let (w, h) = (clamp_size(options.width), clamp_size(options.height));
    if w == 0 || h == 0 {
        return RgbImage::new(w as u32, h as u32);
    }
    let cam = Camera::new(usable(&bounds), options.view, w as u32, h as u32);
    render_from(Some(field), bounds, &cam, options)
}

/// [`render`] from a given camera (a turned [`View::Orbit`], say), in a picture of the
/// camera's size; without a field, only the floor, the sky and the drones are drawn (the
/// frames of a flight's GIF). `options`' size and view are ignored.
pub fn render_from(
    field: Option<&dyn Field>,
    bounds: Aabb,
    cam: &Camera,
    options: &RenderOptions,
) -> RgbImage {
    let painter = Painter::new(field, bounds, cam, options);
    let (w, h) = (painter.w, painter.h);
    let mut img = RgbImage::new(w as u32, h as u32);
    if w == 0 || h == 0 {
        return img;
    }
    match &options.drones {
        None => {
            // By day nothing is drawn over the shape: bands go straight to bytes.
            let to_bytes = ToBytes::new();
            img.par_chunks_mut(3 * w * TILE)
                .enumerate()
                .for_each(|(b, bytes)| {
                    let (colours, _) = painter.band(b * TILE);
                    to_bytes.write(bytes, &colours);
                });
            img
        }
        Some(drones) => painter.backdrop().with_drones(drones, options),
    }
}

/// What draws the bands of one picture.
struct Painter<'a> {
    tr: Tracer<'a>,
    lights: Lights,
    floor_z: Option<f64>,
    night: bool,
    w: usize,
    h: usize,
}

impl<'a> Painter<'a> {
    fn new(
        field: Option<&'a dyn Field>,
        bounds: Aabb,
        cam: &Camera,
        options: &RenderOptions,
    ) -> Painter<'a> {
        let (w, h) = (clamp_size(cam.width as u32), clamp_size(cam.height as u32));
        let ok = valid_bounds(&bounds);
        let bounds = usable(&bounds);
        let field = field.filter(|_| ok);
        Painter {
            tr: Tracer::new(field, bounds, *cam, options.max_steps),
            lights: Lights::new(cam),
            floor_z: options.floor.then_some(bounds.min[2]),
            night: options.drones.is_some(),
            w,
            h,
        }
    }

    /// The linear colours and the hits of the band of rows from `y0`.
    fn band(&self, y0: usize) -> (Vec<[f64; 3]>, Vec<Hit>) {
        let (w, rows) = (self.w, TILE.min(self.h - y0));
        let palette = if self.night {
            Palette::Night
        } else {
            Palette::Day
        };
        let (dirs, hits) = self.tr.trace_band(y0, rows, w, true);
        let mut colours = background_band(&self.tr, y0, w, &dirs, &hits, self.floor_z, palette);
        for (i, hit) in hits.iter().enumerate() {
            if hit.t.is_finite() {
                let c = shade_surface(&self.lights, dirs[i], hit);
                colours[i] = if self.night {
                    // Faint and cool: the shape is only a ghost behind the drones.
                    let l = 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2];
                    let ghost = [0.022, 0.032, 0.075];
                    mix3(colours[i], ghost.map(|g| g * (0.3 + 1.4 * l)), 0.9)
                } else {
                    c
                };
            }
        }
        (colours, hits)
    }

    /// The whole picture before drones, with each pixel's depth.
    fn backdrop(&self) -> Backdrop {
        let (w, h) = (self.w, self.h);
        let mut colours = vec![[0.0f64; 3]; w * h];
        let mut depth = vec![f64::INFINITY; w * h];
        if w > 0 && h > 0 {
            colours
                .par_chunks_mut(w * TILE)
                .zip(depth.par_chunks_mut(w * TILE))
                .enumerate()
                .for_each(|(b, (cs, ds))| {
                    let (band, hits) = self.band(b * TILE);
                    cs.copy_from_slice(&band);
                    for (d, h) in ds.iter_mut().zip(&hits) {
                        *d = h.t;
                    }
                });
        }
        Backdrop {
            cam: self.tr.cam,
            centre: self.tr.centre,
            radius: self.tr.radius,
            w,
            h,
            colours,
            depth,
        }
    }
}

/// A night picture before its drones are drawn: the linear colours and each pixel's depth.
/// A GIF seen from a still camera draws every frame's drones over one backdrop.
pub(crate) struct Backdrop {
    cam: Camera,
    centre: Vec3,
    radius: f64,
    w: usize,
    h: usize,
    colours: Vec<[f64; 3]>,
    depth: Vec<f64>,
}

impl Backdrop {
    /// The night backdrop [`render_from`] draws its drones over.
    pub(crate) fn new(
        field: Option<&dyn Field>,
        bounds: Aabb,
        cam: &Camera,
        options: &RenderOptions,
    ) -> Backdrop {
        let night = RenderOptions {
            drones: Some(Vec::new()),
            ..options.clone()
        };
        Painter::new(field, bounds, cam, &night).backdrop()
    }

    /// The picture with `drones` glowing over the backdrop.
    pub(crate) fn with_drones(&self, drones: &[Point3<f64>], options: &RenderOptions) -> RgbImage {
        let (w, h) = (self.w, self.h);
        let mut img = RgbImage::new(w as u32, h as u32);
        if w == 0 || h == 0 {
            return img;
        }
        let mut buf = self.colours.clone();
        draw_drones(&mut buf, &self.depth, self, drones, options);
        let to_bytes = ToBytes::new();
        img.par_chunks_mut(3 * w * TILE)
            .zip(buf.par_chunks(w * TILE))
            .for_each(|(bytes, cs)| to_bytes.write(bytes, cs));
        img
    }
}

fn draw_drones(
    buf: &mut [[f64; 3]],
    depth: &[f64],
    scene: &Backdrop,
    drones: &[Point3<f64>],
    options: &RenderOptions,
) {
    let (w, h, cam) = (scene.w, scene.h, &scene.cam);
    let ref_depth = (scene.centre - cam.eye).norm().max(1e-9);
    let base = if options.drone_radius_px > 0.0 && options.drone_radius_px.is_finite() {
        options.drone_radius_px
    } else {
        (0.009 * w.min(h) as f64).max(1.5)
    };
    let colour = lin(options.drone_color.map(|c| f64::from(c) / 255.0));
    let mut projected: Vec<(f64, f64, f64)> = drones
        .iter()
        .filter(|p| p.iter().all(|v| v.is_finite()))
        .filter_map(|&p| cam.project(p))
        .collect();
    // Far to near, with each glow's size and reach.
    projected.sort_by(|a, b| b.2.total_cmp(&a.2));
    let sprites: Vec<(f64, f64, f64, f64)> = projected
        .into_iter()
        .map(|(x, y, d)| (x, y, d, (base * ref_depth / d).clamp(0.6, 64.0)))
        .filter(|&(x, y, _, s)| {
            let reach = 2.6 * s;
            x + reach >= 0.0 && x - reach <= w as f64 && y + reach >= 0.0 && y - reach <= h as f64
        })
        .collect();
    let occlusion_margin = 0.02 * scene.radius;
    // Bands of rows in parallel; every band draws the glows that reach it, far to near.
    buf.par_chunks_mut(w * TILE)
        .zip(depth.par_chunks(w * TILE))
        .enumerate()
        .for_each(|(band, (cs, ds))| {
            let y0 = band * TILE;
            let y1 = y0 + cs.len() / w;
            for &(x, y, d, s) in &sprites {
                let reach = 2.6 * s;
                let ya = ((y - reach).floor().max(y0 as f64)) as usize;
                let yb = ((y + reach).ceil().min(y1 as f64)).max(0.0) as usize;
                let xa = (x - reach).floor().max(0.0) as usize;
                let xb = (x + reach).ceil().clamp(0.0, w as f64) as usize;
                let inv = 1.0 / (s * s);
                for py in ya..yb {
                    let dy = py as f64 + 0.5 - y;
                    for px in xa..xb {
                        let dx = px as f64 + 0.5 - x;
                        let r2 = (dx * dx + dy * dy) * inv;
                        if r2 > 6.8 {
                            continue;
                        }
                        let core = if r2 < 1.0 {
                            (-r2 * 9.0).exp() * 2.2
                        } else {
                            0.0
                        };
                        let halo = (-r2 * 1.6).exp() * 0.55 + (-r2.sqrt() * 1.4).exp() * 0.08;
                        let i = (py - y0) * w + px;
                        // Drones behind the (faint) shape show through dimmed.
                        let vis = if ds[i] < d - occlusion_margin {
                            0.35
                        } else {
                            1.0
                        };
                        for a in 0..3 {
                            cs[i][a] += vis * (core * (0.55 + 0.45 * colour[a]) + halo * colour[a]);
                        }
                    }
                }
            }
        });
}

/// A small shaded terminal preview of `field` inside `bounds`, `cols` x `rows` characters from
/// the iso view, shaded with " .:-=+*#%@"; rows end with a newline.
pub fn render_ascii(field: &dyn Field, bounds: Aabb, cols: usize, rows: usize) -> String {
    const RAMP: &[u8] = b" .:-=+*#%@";
    let (cols, rows) = (cols.min(MAX_SIZE as usize), rows.min(MAX_SIZE as usize));
    let mut s = String::with_capacity((cols + 1) * rows);
    if cols == 0 || rows == 0 || !valid_bounds(&bounds) {
        for _ in 0..rows {
            s.extend(std::iter::repeat_n(' ', cols));
            s.push('\n');
        }
        return s;
    }
    let cam = Camera::with_pixel_aspect(bounds, View::Iso, cols as u32, rows as u32, 0.5);
    let tr = Tracer::new(Some(field), bounds, cam, 128);
    let key = key_light(&cam);
    for y0 in (0..rows).step_by(TILE) {
        let n = TILE.min(rows - y0);
        let (dirs, hits) = tr.trace_band(y0, n, cols, true);
        for r in 0..n {
            for x in 0..cols {
                let i = r * cols + x;
                let h = &hits[i];
                let ch = if h.t.is_finite() {
                    let l = (0.15 + 0.7 * h.normal.dot(&key).max(0.0) * h.shadow)
                        * (0.5 + 0.5 * h.ao)
                        + 0.15 * (1.0 - h.normal.dot(&-dirs[i]).max(0.0));
                    let idx = 1 + ((l.clamp(0.0, 1.0) * 8.999) as usize);
                    RAMP[idx.min(RAMP.len() - 1)] as char
                } else {
                    ' '
                };
                s.push(ch);
            }
            s.push('\n');
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::field::{FnField, Sphere};
    use image::Rgb;

    fn sphere() -> (Sphere, Aabb) {
        (Sphere::new([0.0; 3], 1.0), Aabb::new([-1.0; 3], [1.0; 3]))
    }

    fn lum(p: &Rgb<u8>) -> f64 {
        0.2126 * f64::from(p[0]) + 0.7152 * f64::from(p[1]) + 0.0722 * f64::from(p[2])
    }

    #[test]
    fn sphere_fills_the_centre_and_not_the_corners() {
        let (s, b) = sphere();
        for view in [View::Iso, View::Front, View::Side, View::Top] {
            let opts = RenderOptions {
                width: 96,
                height: 64,
                view,
                floor: false,
                ..Default::default()
            };
            let img = render(&s, b, &opts);
            let bg = render(&FnField(|_| 1.0), b, &opts);
            assert_eq!(img.dimensions(), (96, 64));
            // The centre differs from the empty picture; the corners do not.
            assert_ne!(img.get_pixel(48, 32), bg.get_pixel(48, 32), "{view:?}");
            for (x, y) in [(0, 0), (95, 0), (0, 63), (95, 63)] {
                assert_eq!(img.get_pixel(x, y), bg.get_pixel(x, y), "{view:?}");
            }
        }
    }

    #[test]
    fn drones_glow_where_they_project() {
        let (s, b) = sphere();
        // On or just outside the front of the sphere, and one beside it.
        let drones: Vec<Point3<f64>> = [[0.0, -1.0, 0.0], [0.75, -0.6, 0.3], [-0.9, -0.2, -0.5]]
            .map(Point3::from)
            .to_vec();
        let opts = RenderOptions {
            width: 120,
            height: 90,
            view: View::Front,
            drones: Some(drones.clone()),
            ..Default::default()
        };
        let img = render(&s, b, &opts);
        let dark = render(
            &s,
            b,
            &RenderOptions {
                drones: Some(vec![]),
                ..opts.clone()
            },
        );
        let cam = Camera::new(b, View::Front, 120, 90);
        for d in drones {
            let (x, y, _) = cam.project(d).unwrap();
            let (px, py) = (x as u32, y as u32);
            assert!(lum(img.get_pixel(px, py)) > 200.0, "{d:?} at {x},{y}");
            assert!(lum(dark.get_pixel(px, py)) < 100.0);
        }
        // The night sky is dark.
        assert!(lum(dark.get_pixel(0, 0)) < 30.0);
    }

    #[test]
    fn ascii_preview_has_the_shape_in_the_middle() {
        let (s, b) = sphere();
        let art = render_ascii(&s, b, 40, 20);
        let lines: Vec<&str> = art.lines().collect();
        assert_eq!(lines.len(), 20);
        assert!(lines.iter().all(|l| l.chars().count() == 40));
        assert_ne!(lines[10].as_bytes()[20], b' ');
        assert_eq!(lines[0].as_bytes()[0], b' ');
        assert_eq!(lines[19].as_bytes()[39], b' ');
    }

    #[test]
    fn degenerate_inputs_do_not_panic() {
        let (s, b) = sphere();
        let nan = Aabb::new([f64::NAN; 3], [1.0; 3]);
        assert_eq!(
            render(
                &s,
                nan,
                &RenderOptions {
                    width: 8,
                    height: 8,
                    ..Default::default()
                }
            )
            .width(),
            8
        );
        assert_eq!(
            render(
                &s,
                b,
                &RenderOptions {
                    width: 0,
                    height: 5,
                    ..Default::default()
                }
            )
            .width(),
            0
        );
        let nan_field = FnField(|_| f64::NAN);
        let _ = render(
            &nan_field,
            b,
            &RenderOptions {
                width: 16,
                height: 16,
                ..Default::default()
            },
        );
        let _ = render_ascii(&nan_field, b, 10, 5);
        assert_eq!(render_ascii(&s, nan, 4, 2), "    \n    \n");
        let far = RenderOptions {
            drones: Some(vec![
                Point3::new(0.0, -1e9, 0.0),
                Point3::new(f64::NAN, f64::NAN, f64::NAN),
            ]),
            width: 16,
            height: 16,
            ..Default::default()
        };
        let _ = render(&s, b, &far);
    }

    #[test]
    fn without_a_field_the_floor_and_the_drones_are_drawn() {
        let b = Aabb::new([-1.0, -1.0, 0.0], [1.0, 1.0, 2.0]);
        let cam = Camera::new(b, View::Iso, 96, 72);
        let opts = RenderOptions {
            drones: Some(vec![Point3::new(0.0, 0.0, 1.0)]),
            ..Default::default()
        };
        let img = render_from(None, b, &cam, &opts);
        assert_eq!(img.dimensions(), (96, 72));
        let (x, y, _) = cam.project(Point3::new(0.0, 0.0, 1.0)).unwrap();
        let bare = render_from(
            None,
            b,
            &cam,
            &RenderOptions {
                drones: Some(vec![]),
                ..opts.clone()
            },
        );
        let (x, y) = (x as u32, y as u32);
        assert!(lum(img.get_pixel(x, y)) > lum(bare.get_pixel(x, y)) + 100.0);
        let no_floor = render_from(
            None,
            b,
            &cam,
            &RenderOptions {
                drones: Some(vec![]),
                floor: false,
                ..opts
            },
        );
        // The floor's grid shows below the centre.
        assert!(
            (50..72).any(|y| (0..96).any(|x| bare.get_pixel(x, y) != no_floor.get_pixel(x, y)))
        );
    }
}
