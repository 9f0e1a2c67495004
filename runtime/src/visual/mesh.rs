//! Triangle meshes from signed distance fields.
//!
//! [`mesh`] samples a field on a regular grid and extracts the zero level set with marching
//! cubes. The case table is generated (not typed in) from one rule applied to every cube face —
//! on an ambiguous face the inside corners are kept apart — so neighbouring cubes always agree on
//! the contour of the face they share and the result is watertight. Vertices are interpolated on
//! the grid edges and welded through an edge → vertex map, so the mesh is manifold and
//! consistently oriented (normals point out of the solid).
//!
//! Sampling is sparse: the grid is processed in z-slabs in parallel, and coarse tiles and blocks
//! whose centre is farther from the surface than twice their half-diagonal are skipped, which is
//! sound for a signed distance field (1-Lipschitz) and leaves room for the inexact distances of
//! operators such as `extrude_to`, `twist` and non-uniform `scale`. Samples on the outer layer of the grid are
//! treated as outside, so a solid cut by the bounds is capped there and the mesh stays closed.
//!
//! [`bounds_from_samples`] finds a tight box around a solid that has no analytic bounds.

use std::collections::{BinaryHeap, HashMap};
use std::io::{self, Write};
use std::sync::OnceLock;

use rayon::prelude::*;

use crate::field::{Aabb, Field};
use nalgebra::{Point3, Vector3};

/// fogleman/sdf's default sample count within the bounds: 2^22.
pub const DEFAULT_SAMPLES: u64 = 1 << 22;

/// The default largest grid [`mesh`] accepts, in cells: 2^30 (1024^3).
pub const DEFAULT_CELL_LIMIT: u64 = 1 << 30;

/// How finely to sample the field.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MeshResolution {
    /// A grid step in metres.
    Step(f64),
    /// About this many grid samples within the bounds (step = cbrt(volume / n)).
    Samples(u64),
}

impl Default for MeshResolution {
    fn default() -> Self {
        MeshResolution::Samples(DEFAULT_SAMPLES)
    }
}

/// Why a mesh could not be made or written.
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    /// The grid would be larger than the memory budget.
    #[error(
        "the grid would have {cells} cells, more than the limit of {limit}; use a coarser resolution or smaller bounds"
    )]
    TooLarge {
        /// Cells the grid would have.
        cells: u64,
        /// The largest number of cells allowed.
        limit: u64,
    },
    /// The field has no surface within the bounds.
    #[error("the shape has no surface within the bounds")]
    NoSurface,
    /// The bounds are empty, flat or not finite.
    #[error("invalid mesh bounds: {0}")]
    InvalidBounds(String),
    /// The resolution is zero, negative or not finite.
    #[error("invalid mesh resolution: {0}")]
    InvalidResolution(String),
}

/// An indexed triangle mesh, in metres. Triangles wind counter-clockwise seen from outside.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    /// Vertex positions.
    pub vertices: Vec<[f32; 3]>,
    /// Triangles as indices into `vertices`.
    pub triangles: Vec<[u32; 3]>,
}

/// The sampling grid [`mesh`] uses for some bounds and resolution.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeshGrid {
    /// The position of sample (0, 0, 0), near the bounds' minimum corner: the grid is the
    /// largest whole number of cells that fits, centred in the bounds.
    pub origin: Point3<f64>,
    /// The distance between neighbouring samples, in metres.
    pub step: f64,
    /// Samples along x, y and z (at least 2 each).
    pub samples: [usize; 3],
}

impl MeshGrid {
    /// Plans the grid covering `bounds` at `resolution`, checking it against `cell_limit`.
    pub fn plan(
        bounds: Aabb,
        resolution: MeshResolution,
        cell_limit: u64,
    ) -> Result<MeshGrid, MeshError> {
        let size = bounds.size();
        if bounds
            .min
            .iter()
            .chain(bounds.max.iter())
            .any(|v| !v.is_finite())
        {
            return Err(MeshError::InvalidBounds(format!(
                "{:?} to {:?} is not finite",
                bounds.min, bounds.max
            )));
        }
        if size.iter().any(|&s| s <= 0.0) {
            return Err(MeshError::InvalidBounds(format!(
                "{:?} to {:?} is empty or flat",
                bounds.min, bounds.max
            )));
        }
        let step = match resolution {
            MeshResolution::Step(s) => s,
            MeshResolution::Samples(n) => {
                if n == 0 {
                    return Err(MeshError::InvalidResolution("zero samples".into()));
                }
                (size[0] * size[1] * size[2] / n as f64).cbrt()
            }
        };
        if !(step.is_finite() && step > 0.0) {
            return Err(MeshError::InvalidResolution(format!(
                "step {step} m must be positive and finite"
            )));
        }
        // As many whole cells as fit, centred in the bounds.
        let cells_f: Vec<f64> = size
            .iter()
            .map(|s| (s / step + 1e-9).floor().max(1.0))
            .collect();
        let total = cells_f[0] * cells_f[1] * cells_f[2];
        if total > cell_limit as f64 {
            return Err(MeshError::TooLarge {
                cells: if total >= u64::MAX as f64 {
                    u64::MAX
                } else {
                    total as u64
                },
                limit: cell_limit,
            });
        }
        let origin = Point3::from(Vector3::from_fn(|a, _| {
            bounds.min[a] + 0.5 * (size[a] - cells_f[a] * step)
        }));
        Ok(MeshGrid {
            origin,
            step,
            samples: [
                cells_f[0] as usize + 1,
                cells_f[1] as usize + 1,
                cells_f[2] as usize + 1,
            ],
        })
    }

    /// The number of grid cells.
    pub fn cells(&self) -> u64 {
        self.samples.iter().map(|&n| (n - 1) as u64).product()
    }

    fn point(&self, i: usize, j: usize, k: usize) -> Point3<f64> {
        Point3::new(
            self.origin[0] + i as f64 * self.step,
            self.origin[1] + j as f64 * self.step,
            self.origin[2] + k as f64 * self.step,
        )
    }
}

/// Meshes the surface of `field` within `bounds`, with the default cell limit.
///
/// `progress`, if given, is called on the calling thread with the fraction done (0 to 1).
pub fn mesh(
    field: &dyn Field,
    bounds: Aabb,
    resolution: MeshResolution,
    progress: Option<&dyn Fn(f64)>,
) -> Result<Mesh, MeshError> {
    mesh_with_limit(field, bounds, resolution, progress, DEFAULT_CELL_LIMIT)
}

/// [`mesh`] with an explicit memory budget: grids of more than `cell_limit` cells are refused.
pub fn mesh_with_limit(
    field: &dyn Field,
    bounds: Aabb,
    resolution: MeshResolution,
    progress: Option<&dyn Fn(f64)>,
    cell_limit: u64,
) -> Result<Mesh, MeshError> {
    let grid = MeshGrid::plan(bounds, resolution, cell_limit)?;
    let slabs = (grid.samples[2] - 1).div_ceil(SLAB);
    // Slab buffers are big (a few grid planes) and clean after each slab: share them through a
    // pool so each thread allocates at most one.
    let pool: std::sync::Mutex<Vec<Scratch>> = std::sync::Mutex::new(Vec::new());
    let run = |tx: Option<std::sync::mpsc::Sender<()>>| -> Vec<SlabMesh> {
        (0..slabs)
            .into_par_iter()
            .map(|s| {
                let taken = pool.lock().ok().and_then(|mut p| p.pop());
                let mut scratch = taken.unwrap_or_else(|| Scratch::new(&grid));
                let out = march_slab(field, &grid, s, &mut scratch);
                if let Ok(mut p) = pool.lock() {
                    p.push(scratch);
                }
                if let Some(tx) = &tx {
                    // The receiver only goes away once every slab is done.
                    let _ = tx.send(());
                }
                out
            })
            .collect()
    };
    let parts = match progress {
        None => run(None),
        Some(report) => {
            let (tx, rx) = std::sync::mpsc::channel();
            std::thread::scope(|scope| {
                let worker = scope.spawn(move || run(Some(tx)));
                let mut done = 0usize;
                for () in rx {
                    done += 1;
                    report(done as f64 / slabs as f64);
                }
                worker
                    .join()
                    .unwrap_or_else(|e| std::panic::resume_unwind(e))
            })
        }
    };
    let mesh = weld(parts);
    if mesh.triangles.is_empty() {
        return Err(MeshError::NoSurface);
    }
    Ok(mesh)
}

// ---------------------------------------------------------------------------------------------
// Marching cubes case table.
//
// Corner c of a cube sits at (c & 1, c >> 1 & 1, c >> 2 & 1). Edge e joins corner EDGES[e].0 to
// the corner one step along axis EDGES[e].1.

const EDGES: [(usize, usize); 12] = [
    (0, 0),
    (2, 0),
    (4, 0),
    (6, 0),
    (0, 1),
    (1, 1),
    (4, 1),
    (5, 1),
    (0, 2),
    (1, 2),
    (2, 2),
    (3, 2),
];

#[derive(Clone, Copy, Default)]
struct Case {
    tris: [[u8; 3]; 12],
    len: u8,
}

fn corner_pos(c: usize) -> [f64; 3] {
    [(c & 1) as f64, (c >> 1 & 1) as f64, (c >> 2 & 1) as f64]
}

fn edge_between(a: usize, b: usize) -> usize {
    let lo = a.min(b);
    let axis = (a ^ b).trailing_zeros() as usize;
    EDGES
        .iter()
        .position(|&e| e == (lo, axis))
        .unwrap_or_else(|| unreachable!("corners {a} and {b} are not adjacent"))
}

fn share_face(e1: usize, e2: usize) -> bool {
    let ((a1, x1), (a2, x2)) = (EDGES[e1], EDGES[e2]);
    (0..3).any(|k| k != x1 && k != x2 && (a1 >> k & 1) == (a2 >> k & 1))
}

fn edge_mid(e: usize) -> [f64; 3] {
    let (a, axis) = EDGES[e];
    let mut p = corner_pos(a);
    p[axis] += 0.5;
    p
}

fn build_case(config: usize) -> Case {
    let inside = |c: usize| config >> c & 1 == 1;
    let mut next = [usize::MAX; 12];
    for k in 0..3 {
        for side in 0..2 {
            let (u, v) = ((k + 1) % 3, (k + 2) % 3);
            let base = side << k;
            let cyc = [base, base | 1 << u, base | 1 << u | 1 << v, base | 1 << v];
            let mut n = [0.0; 3];
            n[k] = if side == 1 { 1.0 } else { -1.0 };
            let ins: Vec<bool> = cyc.iter().map(|&c| inside(c)).collect();
            let e: Vec<usize> = (0..4)
                .map(|i| edge_between(cyc[i], cyc[(i + 1) % 4]))
                .collect();
            let crossing: Vec<usize> = (0..4).filter(|&i| ins[i] != ins[(i + 1) % 4]).collect();
            let mut segs: Vec<(usize, usize, [f64; 3])> = Vec::new();
            if crossing.len() == 2 {
                // From the centroid of the inside corners to that of the outside ones.
                let n_in = ins.iter().filter(|&&b| b).count() as f64;
                let mut g = [0.0; 3];
                for (i, &c) in cyc.iter().enumerate() {
                    let w = if ins[i] {
                        -1.0 / n_in
                    } else {
                        1.0 / (4.0 - n_in)
                    };
                    let p = corner_pos(c);
                    for a in 0..3 {
                        g[a] += w * p[a];
                    }
                }
                segs.push((e[crossing[0]], e[crossing[1]], g));
            } else if crossing.len() == 4 {
                // Ambiguous face: cut each inside corner off on its own.
                let centre = {
                    let mut m = [0.0; 3];
                    for &c in &cyc {
                        let p = corner_pos(c);
                        for a in 0..3 {
                            m[a] += 0.25 * p[a];
                        }
                    }
                    m
                };
                for i in (0..4).filter(|&i| ins[i]) {
                    let p = corner_pos(cyc[i]);
                    let g = [centre[0] - p[0], centre[1] - p[1], centre[2] - p[2]];
                    segs.push((e[(i + 3) % 4], e[i], g));
                }
            }
            for (ea, eb, g) in segs {
                // The surface's boundary runs along g x n, g pointing from inside to outside.
                let t = Vector3::from(g).cross(&Vector3::from(n));
                let (pa, pb) = (Vector3::from(edge_mid(ea)), Vector3::from(edge_mid(eb)));
                if (pb - pa).dot(&t) > 0.0 {
                    next[ea] = eb;
                } else {
                    next[eb] = ea;
                }
            }
        }
    }
    if cfg!(test) {
        let mut incoming = [0; 12];
        for &n in next.iter().filter(|&&n| n != usize::MAX) {
            incoming[n] += 1;
        }
        for e in 0..12 {
            let (a, axis) = EDGES[e];
            let crossing = inside(a) != inside(a | 1 << axis);
            assert_eq!(
                (crossing, crossing),
                (next[e] != usize::MAX, incoming[e] == 1),
                "config {config:08b} edge {e} next {next:?}"
            );
        }
    }
    let mut case = Case::default();
    let mut used = [false; 12];
    for start in 0..12 {
        if next[start] == usize::MAX || used[start] {
            continue;
        }
        let mut lp = Vec::new();
        let mut e = start;
        while e != usize::MAX && !used[e] {
            used[e] = true;
            lp.push(e);
            e = next[e];
        }
        // Fan from an apex whose diagonals never join two vertices on one cube face: such a
        // pair lies on an ambiguous face, and the cube on the other side of it could make the
        // same diagonal, giving an edge with four triangles.
        let k = lp.len();
        let apex = (0..k)
            .find(|&a| (2..k.saturating_sub(1)).all(|o| !share_face(lp[a], lp[(a + o) % k])))
            .unwrap_or_else(|| unreachable!("config {config:08b}: no apex for loop {lp:?}"));
        for o in 1..k.saturating_sub(1) {
            let (b, c) = (lp[(apex + o) % k], lp[(apex + o + 1) % k]);
            case.tris[case.len as usize] = [lp[apex] as u8, b as u8, c as u8];
            case.len += 1;
        }
    }
    case
}

fn cases() -> &'static [Case; 256] {
    static CASES: OnceLock<[Case; 256]> = OnceLock::new();
    CASES.get_or_init(|| std::array::from_fn(build_case))
}

// ---------------------------------------------------------------------------------------------
// Sparse slab marching.

/// How much faster than 1 per metre a field's distance may change before skipping loses surface.
const LIPSCHITZ_MARGIN: f64 = 2.0;

/// Cells per block edge; blocks are the unit of empty-space skipping.
const BLOCK: usize = 4;
/// Cells per slab in z (a multiple of `BLOCK`); slabs are the unit of parallel work.
const SLAB: usize = 8;
/// Blocks per tile edge in x and y; tiles are skipped before their blocks are looked at.
const TILE: usize = 4;
/// Points per `distance_batch` call.
const BATCH: usize = 2048;
/// Marks an unsampled grid point in a slab's sample buffer.
const UNSAMPLED: f32 = f32::NAN;

struct SlabMesh {
    vertices: Vec<[f32; 3]>,
    triangles: Vec<[u32; 3]>,
    /// Vertices on the slab's bottom plane (shared with the slab below): global edge key, index.
    bottom: Vec<(u64, u32)>,
    /// Vertices on the slab's top plane (owned by the slab above): index, global edge key.
    top: Vec<(u32, u64)>,
}

struct Scratch {
    samples: Vec<f32>,
    verts: Vec<u32>,
    touched: Vec<usize>,
    vkeys: Vec<usize>,
    points: Vec<Point3<f64>>,
    out: Vec<f64>,
}

impl Scratch {
    fn new(grid: &MeshGrid) -> Scratch {
        let plane = grid.samples[0] * grid.samples[1];
        let n = plane * (SLAB + 1).min(grid.samples[2]);
        Scratch {
            samples: vec![UNSAMPLED; n],
            verts: vec![u32::MAX; 3 * n],
            touched: Vec::new(),
            vkeys: Vec::new(),
            points: Vec::with_capacity(BATCH),
            out: vec![0.0; BATCH],
        }
    }
}

/// A box of cells `[lo, hi)` per axis.
#[derive(Clone, Copy)]
struct CellBox {
    lo: [usize; 3],
    hi: [usize; 3],
}

/// Keeps the boxes that may contain surface (or, on the grid's outer layer, solid).
fn filter_boxes(
    field: &dyn Field,
    grid: &MeshGrid,
    boxes: &[CellBox],
    scratch: &mut Scratch,
) -> Vec<bool> {
    let cells = [
        grid.samples[0] - 1,
        grid.samples[1] - 1,
        grid.samples[2] - 1,
    ];
    let mut keep = Vec::with_capacity(boxes.len());
    for chunk in boxes.chunks(BATCH) {
        scratch.points.clear();
        for b in chunk {
            let p = Point3::from(Vector3::from_fn(|a, _| {
                grid.origin[a] + 0.5 * (b.lo[a] + b.hi[a]) as f64 * grid.step
            }));
            scratch.points.push(p);
        }
        let out = &mut scratch.out[..chunk.len()];
        field.distance_batch(&scratch.points, out);
        for (b, &d) in chunk.iter().zip(out.iter()) {
            let mut diag2 = 0.0;
            let mut edge = false;
            for (a, &n) in cells.iter().enumerate() {
                let s = (b.hi[a] - b.lo[a]) as f64;
                diag2 += s * s;
                edge |= b.lo[a] == 0 || b.hi[a] == n;
            }
            // Distances of inexact operators (extrude_to, twist, non-uniform scale) may change
            // faster than 1 per metre: skip only blocks well clear of the surface.
            let half = LIPSCHITZ_MARGIN * 0.5 * diag2.sqrt() * grid.step * (1.0 + 1e-6);
            // NaN distances are kept: the samples decide.
            let skip = if edge { d > half } else { d.abs() > half };
            keep.push(!skip);
        }
    }
    keep
}

fn march_slab(field: &dyn Field, grid: &MeshGrid, s: usize, scratch: &mut Scratch) -> SlabMesh {
    let [nx, ny, nz] = grid.samples;
    let (cx, cy, cz) = (nx - 1, ny - 1, nz - 1);
    let z0 = s * SLAB;
    let z1 = (z0 + SLAB).min(cz);
    let top_plane = z1 - z0;
    let plane = nx * ny;
    let mut out = SlabMesh {
        vertices: Vec::new(),
        triangles: Vec::new(),
        bottom: Vec::new(),
        top: Vec::new(),
    };

    // Tiles, then the blocks of the tiles that may hold surface.
    let (bx, by) = (cx.div_ceil(BLOCK), cy.div_ceil(BLOCK));
    let bz = (z1 - z0).div_ceil(BLOCK);
    let mut tiles = Vec::new();
    for ty in 0..by.div_ceil(TILE) {
        for tx in 0..bx.div_ceil(TILE) {
            tiles.push(CellBox {
                lo: [tx * TILE * BLOCK, ty * TILE * BLOCK, z0],
                hi: [
                    ((tx + 1) * TILE * BLOCK).min(cx),
                    ((ty + 1) * TILE * BLOCK).min(cy),
                    z1,
                ],
            });
        }
    }
    let keep = filter_boxes(field, grid, &tiles, scratch);
    let mut blocks = Vec::new();
    for (t, _) in tiles.iter().zip(&keep).filter(|(_, k)| **k) {
        for kb in 0..bz {
            let mut j = t.lo[1];
            while j < t.hi[1] {
                let mut i = t.lo[0];
                while i < t.hi[0] {
                    blocks.push(CellBox {
                        lo: [i, j, z0 + kb * BLOCK],
                        hi: [
                            (i + BLOCK).min(cx),
                            (j + BLOCK).min(cy),
                            (z0 + (kb + 1) * BLOCK).min(z1),
                        ],
                    });
                    i += BLOCK;
                }
                j += BLOCK;
            }
        }
    }
    let keep = filter_boxes(field, grid, &blocks, scratch);
    let blocks: Vec<CellBox> = blocks
        .into_iter()
        .zip(keep)
        .filter(|(_, k)| *k)
        .map(|(b, _)| b)
        .collect();
    if blocks.is_empty() {
        return out;
    }

    // Sample every grid point of the active blocks once.
    scratch.touched.clear();
    for b in &blocks {
        for k in b.lo[2]..=b.hi[2] {
            for j in b.lo[1]..=b.hi[1] {
                let row = ((k - z0) * ny + j) * nx;
                for i in b.lo[0]..=b.hi[0] {
                    let lp = row + i;
                    if scratch.samples[lp].is_nan() {
                        scratch.samples[lp] = f32::INFINITY;
                        scratch.touched.push(lp);
                    }
                }
            }
        }
    }
    let clamp = (1e-6 * grid.step) as f32;
    for start in (0..scratch.touched.len()).step_by(BATCH) {
        let end = (start + BATCH).min(scratch.touched.len());
        scratch.points.clear();
        for &lp in &scratch.touched[start..end] {
            let (i, j, k) = (lp % nx, lp / nx % ny, z0 + lp / plane);
            scratch.points.push(grid.point(i, j, k));
        }
        let n = end - start;
        field.distance_batch(&scratch.points, &mut scratch.out[..n]);
        for idx in start..end {
            let lp = scratch.touched[idx];
            let (i, j, k) = (lp % nx, lp / nx % ny, z0 + lp / plane);
            let mut d = scratch.out[idx - start] as f32;
            if d.is_nan() {
                d = f32::MAX;
            }
            if (i == 0 || i == cx || j == 0 || j == cy || k == 0 || k == cz) && d <= 0.0 {
                d = clamp;
            }
            scratch.samples[lp] = d;
        }
    }

    // March the cells of the active blocks.
    let table = cases();
    let offsets: [usize; 8] =
        std::array::from_fn(|c| (c & 1) + (c >> 1 & 1) * nx + (c >> 2) * plane);
    scratch.vkeys.clear();
    for b in &blocks {
        for k in b.lo[2]..b.hi[2] {
            for j in b.lo[1]..b.hi[1] {
                for i in b.lo[0]..b.hi[0] {
                    let base = ((k - z0) * ny + j) * nx + i;
                    let mut vals = [0f32; 8];
                    let mut config = 0usize;
                    for c in 0..8 {
                        vals[c] = scratch.samples[base + offsets[c]];
                        config |= ((vals[c] < 0.0) as usize) << c;
                    }
                    if config == 0 || config == 255 {
                        continue;
                    }
                    let case = &table[config];
                    for tri in &case.tris[..case.len as usize] {
                        let mut idx = [0u32; 3];
                        for (slot, &e) in idx.iter_mut().zip(tri) {
                            let (a, axis) = EDGES[e as usize];
                            let key = (base + offsets[a]) * 3 + axis;
                            let mut v = scratch.verts[key];
                            if v == u32::MAX {
                                let b_corner = a | 1 << axis;
                                let (va, vb) = (vals[a] as f64, vals[b_corner] as f64);
                                let t = va / (va - vb);
                                let (ai, aj, ak) = (i + (a & 1), j + (a >> 1 & 1), k + (a >> 2));
                                let mut p = grid.point(ai, aj, ak);
                                p[axis] += t * grid.step;
                                v = out.vertices.len() as u32;
                                out.vertices.push([p[0] as f32, p[1] as f32, p[2] as f32]);
                                scratch.verts[key] = v;
                                scratch.vkeys.push(key);
                                if axis != 2 {
                                    let gkey = (((ak * ny + aj) * nx + ai) * 3 + axis) as u64;
                                    if ak - z0 == top_plane && z1 < cz {
                                        out.top.push((v, gkey));
                                    } else if ak == z0 && z0 > 0 {
                                        out.bottom.push((gkey, v));
                                    }
                                }
                            }
                            *slot = v;
                        }
                        out.triangles.push(idx);
                    }
                }
            }
        }
    }

    for &lp in &scratch.touched {
        scratch.samples[lp] = UNSAMPLED;
    }
    for &key in &scratch.vkeys {
        scratch.verts[key] = u32::MAX;
    }
    out
}

/// Joins slab meshes, merging the vertices each pair of neighbouring slabs both made.
fn weld(parts: Vec<SlabMesh>) -> Mesh {
    let mut mesh = Mesh::default();
    let mut shared: HashMap<u64, u32> = HashMap::new();
    let mut remaps: Vec<Vec<u32>> = Vec::with_capacity(parts.len());
    // Pass 1: every vertex a slab owns gets its global index.
    for part in &parts {
        let mut remap = vec![u32::MAX; part.vertices.len()];
        let mut foreign = vec![false; part.vertices.len()];
        for &(v, _) in &part.top {
            foreign[v as usize] = true;
        }
        for (v, p) in part.vertices.iter().enumerate() {
            if !foreign[v] {
                remap[v] = mesh.vertices.len() as u32;
                mesh.vertices.push(*p);
            }
        }
        for &(key, v) in &part.bottom {
            shared.insert(key, remap[v as usize]);
        }
        remaps.push(remap);
    }
    // Pass 2: vertices on a slab's top plane are the slab above's bottom vertices.
    for (part, remap) in parts.iter().zip(remaps.iter_mut()) {
        for &(v, key) in &part.top {
            remap[v as usize] = match shared.get(&key) {
                Some(&g) => g,
                None => {
                    // Only reachable for fields that are not 1-Lipschitz: keep the vertex.
                    let g = mesh.vertices.len() as u32;
                    mesh.vertices.push(part.vertices[v as usize]);
                    shared.insert(key, g);
                    g
                }
            };
        }
    }
    let total: usize = parts.iter().map(|p| p.triangles.len()).sum();
    mesh.triangles.reserve(total);
    for (part, remap) in parts.iter().zip(&remaps) {
        mesh.triangles.extend(part.triangles.iter().map(|t| {
            [
                remap[t[0] as usize],
                remap[t[1] as usize],
                remap[t[2] as usize],
            ]
        }));
    }
    mesh
}

// ---------------------------------------------------------------------------------------------
// Mesh measures and files.

impl Mesh {
    fn corners(&self, t: &[u32; 3]) -> [Vector3<f64>; 3] {
        t.map(|i| Vector3::from(self.vertices[i as usize].map(f64::from)))
    }

    /// The surface area, in square metres.
    pub fn area(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = self.corners(t);
                0.5 * (b - a).cross(&(c - a)).norm()
            })
            .sum()
    }

    /// The enclosed volume in cubic metres, by the divergence theorem: positive for a closed mesh
    /// wound counter-clockwise seen from outside.
    pub fn volume(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = self.corners(t);
                a.dot(&b.cross(&c)) / 6.0
            })
            .sum()
    }

    /// The axis-aligned box around the vertices, or `None` for an empty mesh.
    pub fn bounds(&self) -> Option<Aabb> {
        let first = self.vertices.first()?;
        let mut b = Aabb::new(first.map(f64::from), first.map(f64::from));
        for v in &self.vertices {
            for (a, &x) in v.iter().enumerate() {
                b.min[a] = b.min[a].min(f64::from(x));
                b.max[a] = b.max[a].max(f64::from(x));
            }
        }
        Some(b)
    }

    /// Whether the mesh is closed and consistently oriented: every edge is used by exactly two
    /// triangles, once in each direction. An empty mesh is not watertight.
    ///
    /// The directed edges are sorted (in parallel): the mesh is watertight when no directed
    /// edge repeats and the sorted edges, each turned around and sorted again, are the same
    /// list. (Counting them in a hash map took most of `flockc mesh`'s time; see
    /// docs/performance.md.)
    pub fn is_watertight(&self) -> bool {
        if self.triangles.is_empty() {
            return false;
        }
        let n = self.vertices.len() as u32;
        let valid =
            |t: &[u32; 3]| t.iter().all(|&i| i < n) && t[0] != t[1] && t[1] != t[2] && t[0] != t[2];
        if !self.triangles.par_iter().all(valid) {
            return false;
        }
        let edge = |a: u32, b: u32| (u64::from(a) << 32) | u64::from(b);
        let mut forward: Vec<u64> = self
            .triangles
            .par_iter()
            .flat_map_iter(|t| [edge(t[0], t[1]), edge(t[1], t[2]), edge(t[2], t[0])])
            .collect();
        forward.par_sort_unstable();
        if forward.par_windows(2).any(|w| w[0] == w[1]) {
            return false;
        }
        let mut backward: Vec<u64> = forward.par_iter().map(|e| e.rotate_left(32)).collect();
        backward.par_sort_unstable();
        forward == backward
    }

    /// Writes the mesh as a binary STL file to `w` (the caller chooses where, and how to replace
    /// a file: `flockc` replaces files atomically).
    pub fn write_stl(&self, w: &mut dyn Write) -> io::Result<()> {
        {
            let count = u32::try_from(self.triangles.len()).map_err(|_| {
                io::Error::new(io::ErrorKind::InvalidData, "too many triangles for STL")
            })?;
            let mut header = [0u8; 80];
            let text = b"binary STL written by Flock";
            header[..text.len()].copy_from_slice(text);
            w.write_all(&header)?;
            w.write_all(&count.to_le_bytes())?;
            for t in &self.triangles {
                let [a, b, c] = self.corners(t);
                let n = (b - a).cross(&(c - a));
                let len = n.norm();
                let n = if len > 0.0 { n / len } else { Vector3::zeros() };
                for &x in n.iter() {
                    w.write_all(&(x as f32).to_le_bytes())?;
                }
                for &i in t {
                    for x in self.vertices[i as usize] {
                        w.write_all(&x.to_le_bytes())?;
                    }
                }
                w.write_all(&[0, 0])?;
            }
            Ok(())
        }
    }

    /// Writes the mesh as a Wavefront OBJ file to `w`.
    pub fn write_obj(&self, w: &mut dyn Write) -> io::Result<()> {
        {
            writeln!(
                w,
                "# written by Flock: {} vertices, {} triangles",
                self.vertices.len(),
                self.triangles.len()
            )?;
            for v in &self.vertices {
                writeln!(w, "v {} {} {}", v[0], v[1], v[2])?;
            }
            for t in &self.triangles {
                writeln!(
                    w,
                    "f {} {} {}",
                    t[0] as u64 + 1,
                    t[1] as u64 + 1,
                    t[2] as u64 + 1
                )?;
            }
            Ok(())
        }
    }

    /// Writes the mesh as a binary little-endian PLY file to `w`.
    pub fn write_ply(&self, w: &mut dyn Write) -> io::Result<()> {
        {
            if i32::try_from(self.vertices.len()).is_err() {
                return Err(io::Error::new(
                    io::ErrorKind::InvalidData,
                    "too many vertices for PLY",
                ));
            }
            write!(
                w,
                "ply\nformat binary_little_endian 1.0\ncomment written by Flock\nelement vertex {}\n\
                 property float x\nproperty float y\nproperty float z\nelement face {}\n\
                 property list uchar int vertex_indices\nend_header\n",
                self.vertices.len(),
                self.triangles.len()
            )?;
            for v in &self.vertices {
                for x in v {
                    w.write_all(&x.to_le_bytes())?;
                }
            }
            for t in &self.triangles {
                w.write_all(&[3])?;
                for &i in t {
                    w.write_all(&(i as i32).to_le_bytes())?;
                }
            }
            Ok(())
        }
    }
}

// ---------------------------------------------------------------------------------------------
// Bounds by sampling.

/// A box found by [`bounds_from_samples`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SampledBounds {
    /// A box containing the solid (where distance <= 0) within the search box, at most about
    /// `tolerance_m` larger than the solid on each side.
    pub bounds: Aabb,
    /// Whether the solid reaches the search box's boundary, so that it probably extends beyond
    /// it (an unbounded shape such as a bare cylinder or plane).
    pub touches_search_box: bool,
    /// The refinement cell size: how loose `bounds` may be on each side, in metres.
    pub tolerance_m: f64,
}

#[derive(Clone, Copy)]
struct SearchCell {
    centre: Point3<f64>,
    level: u32,
}

struct Ranked {
    key: f64,
    cell: SearchCell,
}

impl PartialEq for Ranked {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == std::cmp::Ordering::Equal
    }
}
impl Eq for Ranked {}
impl PartialOrd for Ranked {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Ranked {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        // Highest key first; among equal keys, the finest cell first (depth-first descent).
        self.key
            .total_cmp(&other.key)
            .then(self.cell.level.cmp(&other.cell.level))
    }
}

/// Finds a tight axis-aligned box around the solid of `field` inside `search`.
///
/// Samples a `grid`^3 lattice of cell centres (clamped to 4..=256; 64 is a good choice), keeps
/// the cells that may hold solid (distance at the centre <= the cell's half-diagonal, which is
/// sound for a 1-Lipschitz field), then for each of the six directions refines the outermost
/// cells best-first down to 1/16 of a coarse cell. Returns `None` when no cell can hold solid.
pub fn bounds_from_samples(field: &dyn Field, search: Aabb, grid: usize) -> Option<SampledBounds> {
    let n = grid.clamp(4, 256);
    let size = search.size();
    if size.iter().any(|s| !(s.is_finite() && *s > 0.0))
        || search.min.iter().any(|v| !v.is_finite())
    {
        return None;
    }
    let cell = size.map(|s| s / n as f64);
    const LEVELS: u32 = 4;
    let half_diag =
        |level: u32| 0.5 * Vector3::from(cell).norm() / f64::from(1u32 << level) * (1.0 + 1e-6);
    // Coarse pass, parallel over z layers.
    let candidates: Vec<SearchCell> = (0..n)
        .into_par_iter()
        .flat_map_iter(|k| {
            let mut pts = Vec::with_capacity(n * n);
            for j in 0..n {
                for i in 0..n {
                    pts.push(Point3::new(
                        search.min[0] + (i as f64 + 0.5) * cell[0],
                        search.min[1] + (j as f64 + 0.5) * cell[1],
                        search.min[2] + (k as f64 + 0.5) * cell[2],
                    ));
                }
            }
            let mut d = vec![0.0; pts.len()];
            field.distance_batch(&pts, &mut d);
            let h = half_diag(0);
            pts.into_iter()
                .zip(d)
                .filter(move |(_, d)| *d <= h)
                .map(|(centre, _)| SearchCell { centre, level: 0 })
                .collect::<Vec<_>>()
        })
        .collect();
    if candidates.is_empty() {
        return None;
    }
    let extreme = |axis: usize, sign: f64| -> Option<f64> {
        let key = |c: &SearchCell| {
            let half = 0.5 * cell[axis] / f64::from(1u32 << c.level);
            sign * c.centre[axis] + half
        };
        let mut heap: BinaryHeap<Ranked> = candidates
            .iter()
            .map(|&c| Ranked {
                key: key(&c),
                cell: c,
            })
            .collect();
        let mut pts = [Point3::origin(); 8];
        let mut d = [0.0; 8];
        while let Some(Ranked { key: k, cell: c }) = heap.pop() {
            if c.level >= LEVELS {
                return Some(sign * k);
            }
            let quarter = cell.map(|s| 0.25 * s / f64::from(1u32 << c.level));
            for (o, p) in pts.iter_mut().enumerate() {
                for a in 0..3 {
                    let s = if o >> a & 1 == 1 { 1.0 } else { -1.0 };
                    p[a] = c.centre[a] + s * quarter[a];
                }
            }
            field.distance_batch(&pts, &mut d);
            let h = half_diag(c.level + 1);
            for (p, &dist) in pts.iter().zip(&d) {
                if dist <= h {
                    let child = SearchCell {
                        centre: *p,
                        level: c.level + 1,
                    };
                    heap.push(Ranked {
                        key: key(&child),
                        cell: child,
                    });
                }
            }
        }
        None
    };
    let mut bounds = Aabb::new([0.0; 3], [0.0; 3]);
    for axis in 0..3 {
        bounds.max[axis] = extreme(axis, 1.0)?;
        bounds.min[axis] = extreme(axis, -1.0)?;
    }
    let tol = cell.iter().fold(0.0f64, |m, &c| m.max(c)) / f64::from(1u32 << LEVELS);
    let touches = (0..3).any(|a| {
        bounds.min[a] <= search.min[a] + 0.5 * tol || bounds.max[a] >= search.max[a] - 0.5 * tol
    });
    Some(SampledBounds {
        bounds,
        touches_search_box: touches,
        tolerance_m: tol,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::field::{FnField, Sphere};
    use std::f64::consts::PI;

    fn unit_sphere() -> Sphere {
        Sphere::new([0.0; 3], 1.0)
    }

    fn cube_bounds(h: f64) -> Aabb {
        Aabb::new([-h; 3], [h; 3])
    }

    fn box_field(half: [f64; 3]) -> impl Fn(Point3<f64>) -> f64 + Send + Sync {
        move |p: Point3<f64>| {
            let q = [
                p[0].abs() - half[0],
                p[1].abs() - half[1],
                p[2].abs() - half[2],
            ];
            let out = q.map(|v| v.max(0.0));
            Vector3::from(out).norm() + q[0].max(q[1]).max(q[2]).min(0.0)
        }
    }

    /// fogleman/sdf's README example: sphere(1) & box(1.5) - three cylinders of radius 0.5.
    pub(crate) fn readme_field(p: Point3<f64>) -> f64 {
        let sphere = p.coords.norm() - 1.0;
        let q = p.coords.map(|v| v.abs() - 0.75);
        let cube = q.map(|v| v.max(0.0)).norm() + q.max().min(0.0);
        let cx = (p[1] * p[1] + p[2] * p[2]).sqrt() - 0.5;
        let cy = (p[0] * p[0] + p[2] * p[2]).sqrt() - 0.5;
        let cz = (p[0] * p[0] + p[1] * p[1]).sqrt() - 0.5;
        sphere.max(cube).max(-cx.min(cy).min(cz))
    }

    #[test]
    fn every_case_closes_into_loops() {
        for config in 0..256usize {
            let case = &cases()[config];
            // Every crossing edge carries a vertex of the patch, and no other edge does.
            let crossing = EDGES
                .iter()
                .filter(|&&(a, axis)| (config >> a & 1) != (config >> (a | 1 << axis) & 1))
                .count();
            let used: std::collections::HashSet<u8> = case.tris[..case.len as usize]
                .iter()
                .flatten()
                .copied()
                .collect();
            assert_eq!(used.len(), crossing, "config {config}");
        }
    }

    #[test]
    fn corner_case_faces_away_from_the_inside_corner() {
        let case = &cases()[1];
        assert_eq!(case.len, 1);
        let t = case.tris[0];
        let [a, b, c] = t.map(|e| Vector3::from(edge_mid(e as usize)));
        let n = (b - a).cross(&(c - a));
        assert!(n.dot(&Vector3::repeat(1.0)) > 0.0);
    }

    #[test]
    fn sphere_area_volume_and_watertight() {
        let m = mesh(
            &unit_sphere(),
            cube_bounds(1.1),
            MeshResolution::Step(0.02),
            None,
        )
        .unwrap();
        let (area, vol) = (m.area(), m.volume());
        assert!((area / (4.0 * PI) - 1.0).abs() < 0.01, "area {area}");
        assert!((vol / (4.0 / 3.0 * PI) - 1.0).abs() < 0.01, "volume {vol}");
        assert!(m.is_watertight());
        let b = m.bounds().unwrap();
        assert!((b.max[0] - 1.0).abs() < 0.02 && (b.min[2] + 1.0).abs() < 0.02);
    }

    /// A tetrahedron with outward normals, and its four vertices.
    fn tetrahedron() -> Mesh {
        Mesh {
            vertices: vec![[0.0; 3], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            triangles: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
        }
    }

    #[test]
    fn watertight_means_closed_and_consistently_oriented() {
        let closed = tetrahedron();
        assert!(closed.is_watertight());
        assert!(closed.volume() > 0.0, "outward normals");

        let mut open = tetrahedron();
        open.triangles.pop();
        assert!(!open.is_watertight(), "a missing face leaves a hole");

        let mut flipped = tetrahedron();
        flipped.triangles[3] = [1, 3, 2];
        assert!(!flipped.is_watertight(), "one face turned inside out");

        let mut doubled = tetrahedron();
        doubled.triangles.extend(tetrahedron().triangles);
        assert!(!doubled.is_watertight(), "every edge used four times");

        let mut degenerate = tetrahedron();
        degenerate.triangles.push([1, 1, 2]);
        assert!(
            !degenerate.is_watertight(),
            "a triangle with a repeated corner"
        );

        let mut dangling = tetrahedron();
        dangling.triangles[0] = [0, 2, 4];
        assert!(!dangling.is_watertight(), "an index past the vertices");

        assert!(!Mesh::default().is_watertight(), "an empty mesh");
    }

    #[test]
    fn box_mesh_matches_the_box() {
        let f = FnField(box_field([0.5, 0.3, 0.2]));
        let m = mesh(&f, cube_bounds(0.7), MeshResolution::Step(0.013), None).unwrap();
        assert!(m.is_watertight());
        // Marching cubes bevels sharp edges by about a cell.
        let area = 2.0 * (1.0 * 0.6 + 1.0 * 0.4 + 0.6 * 0.4);
        assert!((m.area() / area - 1.0).abs() < 0.03, "area {}", m.area());
        assert!(
            (m.volume() / 0.24 - 1.0).abs() < 0.01,
            "volume {}",
            m.volume()
        );
    }

    #[test]
    fn solid_cut_by_the_bounds_is_capped() {
        // A sphere larger than the bounds: the mesh is the bounds' box itself.
        let f = Sphere::new([0.0; 3], 5.0);
        let m = mesh(&f, cube_bounds(1.0), MeshResolution::Step(0.05), None).unwrap();
        assert!(m.is_watertight());
        assert!(
            (m.volume() / 8.0 - 1.0).abs() < 0.01,
            "volume {}",
            m.volume()
        );
    }

    #[test]
    fn readme_shape_is_watertight_with_progress() {
        let f = FnField(readme_field);
        let calls = std::cell::Cell::new(0);
        let last = std::cell::Cell::new(0.0);
        let report = |x: f64| {
            calls.set(calls.get() + 1);
            last.set(x);
        };
        let m = mesh(
            &f,
            cube_bounds(1.06),
            MeshResolution::Samples(1 << 18),
            Some(&report),
        )
        .unwrap();
        assert!(m.is_watertight());
        assert!(calls.get() > 1);
        assert_eq!(last.get(), 1.0);
        assert!(m.volume() > 0.5 && m.volume() < 8.0 / 3.0 * PI);
    }

    #[test]
    fn empty_field_has_no_surface() {
        let f = FnField(|_| 1.0);
        let e = mesh(&f, cube_bounds(1.0), MeshResolution::Step(0.05), None).unwrap_err();
        assert!(matches!(e, MeshError::NoSurface));
        let far = Sphere::new([10.0, 0.0, 0.0], 1.0);
        let e = mesh(&far, cube_bounds(1.0), MeshResolution::Step(0.05), None).unwrap_err();
        assert!(matches!(e, MeshError::NoSurface));
    }

    #[test]
    fn bad_inputs_are_errors() {
        let s = unit_sphere();
        let e = mesh(&s, cube_bounds(1.0), MeshResolution::Step(1e-5), None).unwrap_err();
        assert!(
            matches!(
                e,
                MeshError::TooLarge {
                    limit: DEFAULT_CELL_LIMIT,
                    ..
                }
            ),
            "{e}"
        );
        let e = mesh_with_limit(
            &s,
            cube_bounds(1.0),
            MeshResolution::Samples(1 << 22),
            None,
            1000,
        )
        .unwrap_err();
        assert!(matches!(e, MeshError::TooLarge { limit: 1000, .. }));
        for r in [
            MeshResolution::Step(0.0),
            MeshResolution::Step(f64::NAN),
            MeshResolution::Samples(0),
        ] {
            let e = mesh(&s, cube_bounds(1.0), r, None).unwrap_err();
            assert!(matches!(e, MeshError::InvalidResolution(_)), "{e}");
        }
        let flat = Aabb::new([0.0; 3], [1.0, 1.0, 0.0]);
        assert!(matches!(
            mesh(&s, flat, MeshResolution::Step(0.1), None),
            Err(MeshError::InvalidBounds(_))
        ));
        let nan = Aabb::new([f64::NAN; 3], [1.0; 3]);
        assert!(matches!(
            mesh(&s, nan, MeshResolution::Step(0.1), None),
            Err(MeshError::InvalidBounds(_))
        ));
        let g = MeshGrid::plan(
            cube_bounds(1.0),
            MeshResolution::Samples(1 << 22),
            DEFAULT_CELL_LIMIT,
        )
        .unwrap();
        assert!(
            (g.cells() as f64 / (1u64 << 22) as f64 - 1.0).abs() < 0.05,
            "{}",
            g.cells()
        );
    }

    #[test]
    fn random_field_is_watertight() {
        // Tiny random values: no block is skipped and every ambiguous face case occurs.
        let f = FnField(|p: Point3<f64>| {
            let mut h = ((p[0] * 1e3).round() as i64 * 73_856_093)
                ^ ((p[1] * 1e3).round() as i64 * 19_349_663)
                ^ ((p[2] * 1e3).round() as i64 * 83_492_791);
            h = h.wrapping_mul(0x5851_f42d_4c95_7f2d);
            ((h >> 20) & 1023) as f64 * 1e-6 - 5.12e-4
        });
        let m = mesh(&f, cube_bounds(1.0), MeshResolution::Step(0.1), None).unwrap();
        assert!(m.triangles.len() > 1000);
        assert!(m.is_watertight());
    }

    #[test]
    fn nan_field_does_not_panic() {
        let f = FnField(|p: Point3<f64>| {
            if p[0] > 0.0 {
                f64::NAN
            } else {
                p.coords.norm() - 0.5
            }
        });
        let _ = mesh(&f, cube_bounds(1.0), MeshResolution::Step(0.05), None);
    }

    #[test]
    fn files_are_written_and_parse() {
        let m = mesh(
            &unit_sphere(),
            cube_bounds(1.1),
            MeshResolution::Step(0.2),
            None,
        )
        .unwrap();
        let dir = std::env::temp_dir().join(format!("flock-mesh-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let stl = dir.join("s.stl");
        m.write_stl(&mut std::fs::File::create(&stl).unwrap())
            .unwrap();
        let bytes = std::fs::read(&stl).unwrap();
        assert_eq!(bytes.len(), 84 + 50 * m.triangles.len());
        assert_eq!(
            u32::from_le_bytes(bytes[80..84].try_into().unwrap()) as usize,
            m.triangles.len()
        );
        let obj = dir.join("s.obj");
        m.write_obj(&mut std::fs::File::create(&obj).unwrap())
            .unwrap();
        let text = std::fs::read_to_string(&obj).unwrap();
        assert_eq!(
            text.lines().filter(|l| l.starts_with("v ")).count(),
            m.vertices.len()
        );
        assert_eq!(
            text.lines().filter(|l| l.starts_with("f ")).count(),
            m.triangles.len()
        );
        let ply = dir.join("s.ply");
        m.write_ply(&mut std::fs::File::create(&ply).unwrap())
            .unwrap();
        let bytes = std::fs::read(&ply).unwrap();
        let header_end = bytes
            .windows(11)
            .position(|w| w == b"end_header\n")
            .unwrap()
            + 11;
        assert_eq!(
            bytes.len() - header_end,
            12 * m.vertices.len() + 13 * m.triangles.len()
        );
        // A failing writer's error comes back.
        let mut full = [0u8; 100];
        assert!(m.write_stl(&mut &mut full[..]).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn bounds_of_sphere_and_unbounded_cylinder() {
        let s = Sphere::new([0.3, -0.2, 0.5], 0.7);
        let b = bounds_from_samples(&s, cube_bounds(5.0), 64).unwrap();
        assert!(!b.touches_search_box);
        for a in 0..3 {
            assert!(b.bounds.min[a] <= s.center[a] - 0.7 + 1e-9, "{b:?}");
            assert!(b.bounds.max[a] >= s.center[a] + 0.7 - 1e-9, "{b:?}");
            assert!(
                b.bounds.min[a] >= s.center[a] - 0.7 - 2.0 * b.tolerance_m,
                "{b:?}"
            );
            assert!(
                b.bounds.max[a] <= s.center[a] + 0.7 + 2.0 * b.tolerance_m,
                "{b:?}"
            );
        }
        let cyl = FnField(|p: Point3<f64>| (p[0] * p[0] + p[1] * p[1]).sqrt() - 0.5);
        let b = bounds_from_samples(&cyl, cube_bounds(5.0), 64).unwrap();
        assert!(b.touches_search_box);
        assert!(b.bounds.max[0] < 0.5 + 2.0 * b.tolerance_m && b.bounds.max[2] > 4.9);
        let empty = FnField(|_| 1.0);
        assert!(bounds_from_samples(&empty, cube_bounds(5.0), 64).is_none());
    }
}
