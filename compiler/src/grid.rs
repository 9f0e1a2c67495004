//! A shape evaluated on a regular grid of points, with its tape pruned region by region.
//!
//! Most of a shape's instructions do not matter in most of space: far from a union's second
//! operand, `min(a, b)` is `a`, and everything that only computes `b` is wasted work there.
//! [`PrunedEval`] walks the grid as an octree. At each box it evaluates its current tape over
//! the box with interval arithmetic ([`Tape::choices`]); the `min`/`max`/`abs`/`select`
//! instructions the box settles are cut ([`Tape::simplify`]) and the box's eight sub-boxes go
//! on with the shorter tape. Boxes of at most [`PrunedEval::leaf_points`] points are evaluated
//! by the box kernel of their tape ([`JitFunction::eval_box`]), which computes what does not
//! depend on x once per row and what depends on z alone once per layer. This is fidget's
//! tape simplification, on grids, where a grid's structure pays twice.
//!
//! Pruned tapes are compiled when a leaf first needs them and kept (at most
//! [`MAX_TAPES`] of them; past that, boxes keep the tape they have), keyed by the tape they
//! came from and the choices that made them (different paths to the same tape share one
//! compilation), so evaluating the grid again, or a grid over the same space, compiles
//! nothing; a tape less than [`MIN_SAVING_PERCENT`] % shorter than its parent is not worth a
//! compilation, and the parent's is used. Values agree with the unpruned kernel except where
//! the two differ by rounding alone (see [`Tape::choices`]).
//!
//! Measured (`flockc bench`, 100³ points, one core): the README example of fogleman/sdf 2.1x
//! the batch kernel's throughput, the smooth-union + twist model 2.0x; see
//! `docs/performance.md`.
//!
//! ```
//! use flock_compiler::grid::{Grid, PrunedEval};
//! use flock_compiler::ir::{Axis, BinaryOp, Graph, UnaryOp};
//!
//! // Two unit spheres, at x = -2 and at x = 2.
//! let mut g = Graph::new();
//! let (x, y, z) = (g.input(Axis::X), g.input(Axis::Y), g.input(Axis::Z));
//! let mut sphere = |cx: f64| {
//!     let c = g.constant(cx);
//!     let dx = g.binary(BinaryOp::Sub, x, c);
//!     let (dx2, y2, z2) = (g.unary(UnaryOp::Square, dx), g.unary(UnaryOp::Square, y), g.unary(UnaryOp::Square, z));
//!     let s = g.binary(BinaryOp::Add, dx2, y2);
//!     let s = g.binary(BinaryOp::Add, s, z2);
//!     let r = g.unary(UnaryOp::Sqrt, s);
//!     let one = g.constant(1.0);
//!     g.binary(BinaryOp::Sub, r, one)
//! };
//! let (left, right) = (sphere(-2.0), sphere(2.0));
//! let both = g.binary(BinaryOp::Min, left, right);
//! let tape = g.tape(both);
//!
//! let grid = Grid::new([-3.5, -1.5, -1.5], [3.5, 1.5, 1.5], [64, 32, 32]);
//! let eval = PrunedEval::new(&tape)?;
//! let mut out = vec![0.0; grid.len()];
//! let stats = eval.eval(&grid, &mut out);
//!
//! // Near either sphere only that sphere is computed: fewer instructions per point.
//! assert!(stats.instructions_per_point() < tape.len() as f64);
//! let p = grid.point(grid.index([5, 16, 16]));
//! let exact = tape.eval(p.map(f64::from));
//! assert!((f64::from(out[grid.index([5, 16, 16])]) - exact).abs() < 1e-6);
//! # Ok::<(), flock_compiler::jit::JitError>(())
//! ```

use std::ops::Range;
use std::sync::{Arc, Mutex, OnceLock, PoisonError};

use crate::interval::{Choice, ChoiceScratch, Interval};
use crate::ir::{Tape, TapeOp};
use crate::jit::{JitError, JitFunction, Tiers};
use rustc_hash::FxHashMap;

/// A regular grid of points from `min` to `max` (both included), `dims` points per axis,
/// stored with x varying fastest: point `[i, j, k]` is at index `(k * ny + j) * nx + i`.
#[derive(Clone, Debug, PartialEq)]
pub struct Grid {
    dims: [usize; 3],
    coords: [Vec<f32>; 3],
}

impl Grid {
    /// The grid of `dims` points per axis (at least 1) from `min` to `max`, metres. An axis of
    /// one point lies at `min`.
    pub fn new(min: [f64; 3], max: [f64; 3], dims: [usize; 3]) -> Self {
        let dims = dims.map(|n| n.max(1));
        let coords = std::array::from_fn(|a| {
            let n = dims[a];
            (0..n)
                .map(|i| {
                    let t = if n == 1 {
                        0.0
                    } else {
                        i as f64 / (n - 1) as f64
                    };
                    (min[a] + (max[a] - min[a]) * t) as f32
                })
                .collect()
        });
        Grid { dims, coords }
    }

    /// Points per axis.
    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    /// Number of points (saturating at `usize::MAX`).
    pub fn len(&self) -> usize {
        self.dims
            .iter()
            .try_fold(1usize, |n, &d| n.checked_mul(d))
            .unwrap_or(usize::MAX)
    }

    /// Whether the grid has no points (never: every axis has at least one).
    pub fn is_empty(&self) -> bool {
        false
    }

    /// The index of point `[i, j, k]` in an output array.
    pub fn index(&self, [i, j, k]: [usize; 3]) -> usize {
        (k * self.dims[1] + j) * self.dims[0] + i
    }

    /// The coordinates of the point at `index`.
    pub fn point(&self, index: usize) -> [f32; 3] {
        let [nx, ny, _] = self.dims;
        let (i, j, k) = (index % nx, (index / nx) % ny, index / (nx * ny));
        [self.coords[0][i], self.coords[1][j], self.coords[2][k]]
    }

    /// Every point's x, y and z, in index order: the grid as three arrays for
    /// [`JitFunction::eval_batch`].
    pub fn columns(&self) -> [Vec<f32>; 3] {
        let n = self.len();
        let mut columns: [Vec<f32>; 3] = std::array::from_fn(|_| Vec::with_capacity(n));
        for i in 0..n {
            for (column, v) in columns.iter_mut().zip(self.point(i)) {
                column.push(v);
            }
        }
        columns
    }

    /// The coordinates along `axis` (0, 1, 2 for x, y, z).
    pub fn coords(&self, axis: usize) -> &[f32] {
        &self.coords[axis]
    }
}

/// What one [`PrunedEval::eval`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PruneStats {
    /// Points evaluated.
    pub points: u64,
    /// Tape instructions executed, summed over the points.
    pub instructions: u64,
}

impl PruneStats {
    /// The mean length of the tapes the points were evaluated with.
    pub fn instructions_per_point(&self) -> f64 {
        self.instructions as f64 / self.points.max(1) as f64
    }
}

/// Tapes shorter than this are not pruned further: an interval pass would cost more than it
/// can save.
const MIN_PRUNE_LEN: usize = 8;

/// A pruned tape is kept only if it is at least this much shorter than the one it came from.
pub const MIN_SAVING_PERCENT: usize = 10;

/// Most tapes one [`PrunedEval`] keeps, its shape's own included.
pub const MAX_TAPES: usize = 1024;

/// How many boxes' choices one tape remembers (each maps to the tape they prune it to); past
/// that, new choices are simplified again each time they occur.
const MAX_CHILDREN: usize = 4096;

/// Remembers that the choices `key` prune a tape to tape number `child`, if there is room.
fn remember(children: &mut FxHashMap<Box<[u64]>, usize>, key: &[u64], child: usize) {
    if children.len() < MAX_CHILDREN {
        children.insert(key.into(), child);
    }
}

/// Rows of leaf boxes are at least this long where the grid allows, and cut at multiples of
/// it: one iteration of the box kernel's loop over x.
const MIN_ROW: usize = 4 * crate::jit::BOX_UNROLL;

/// One tape of the cache, and its native code once a leaf has needed it.
struct Pruned {
    tape: Tape,
    /// `None` if code generation failed: the root's code (same values) is used instead.
    jit: OnceLock<Option<JitFunction>>,
}

/// The tapes, and how they were derived. Keys are short and hashed with `FxHash`: looking
/// a box's choices up happens at every box of every evaluation.
#[derive(Default)]
struct Cache {
    tapes: Vec<Arc<Pruned>>,
    /// For each tape, its choices over a box (keys of [`push_choice`]) to the pruned tape.
    children: Vec<FxHashMap<Box<[u64]>, usize>>,
    /// Every tape by its contents, so that two paths to one tape share its code.
    by_contents: FxHashMap<Vec<u64>, usize>,
}

/// A settled choice as part of a short key: `index << 3 | kind`, followed by the constant or
/// slot where the kind has one.
fn push_choice(key: &mut Vec<u64>, index: usize, c: Choice) {
    let i = (index as u64) << 3;
    match c {
        Choice::Keep => {}
        Choice::First => key.push(i | 1),
        Choice::Second => key.push(i | 2),
        Choice::Negate => key.push(i | 3),
        Choice::Const(bits) => key.extend([i | 4, bits]),
        Choice::Slot(s) => key.extend([i | 5, u64::from(s)]),
    }
}

/// The choices of a key made by [`push_choice`], one per instruction of a tape of `len`.
fn dense(key: &[u64], len: usize, choices: &mut Vec<Choice>) {
    choices.clear();
    choices.resize(len, Choice::Keep);
    let mut words = key.iter();
    while let Some(&w) = words.next() {
        let i = (w >> 3) as usize;
        let mut next = || words.next().copied().unwrap_or(0);
        let c = match w & 7 {
            1 => Choice::First,
            2 => Choice::Second,
            3 => Choice::Negate,
            4 => Choice::Const(next()),
            5 => Choice::Slot(next() as u32),
            _ => Choice::Keep,
        };
        if let Some(slot) = choices.get_mut(i) {
            *slot = c;
        }
    }
}

/// A tape's contents as a hashable key.
fn contents(tape: &Tape) -> Vec<u64> {
    let mut key = Vec::with_capacity(2 * tape.len());
    for op in &tape.ops {
        let (tag, payload) = match *op {
            TapeOp::Input(axis) => (axis as u64, 0),
            TapeOp::Const(c) => (3, c.to_bits()),
            TapeOp::Unary(op, a) => (4 | (op as u64) << 8, u64::from(a)),
            TapeOp::Binary(op, a, b) => (5 | (op as u64) << 8, u64::from(a) << 32 | u64::from(b)),
            TapeOp::Select(c, a, b) => (6 | u64::from(c) << 8, u64::from(a) << 32 | u64::from(b)),
        };
        key.push(tag);
        key.push(payload);
    }
    key
}

/// Scratch space of one evaluation.
#[derive(Default)]
struct Scratch {
    slots: ChoiceScratch,
    choices: Vec<Choice>,
    key: Vec<u64>,
}

/// Evaluates one shape on grids, pruning its tape per region; see the [module](self) docs.
/// Shareable between threads (evaluate disjoint z-ranges of one grid in parallel with
/// [`PrunedEval::eval_z_range`]).
pub struct PrunedEval {
    root: Arc<Pruned>,
    cache: Mutex<Cache>,
    tiers: Tiers,
    leaf_points: usize,
    prune: bool,
}

impl PrunedEval {
    /// Prepares `tape` for pruned evaluation. Every tape, the shape's own now and pruned ones
    /// when first needed, is compiled to the quick tier at once and its box kernel on the
    /// background thread ([`JitFunction::prepare_boxes`]); boxes use the quick tier until
    /// then, with the same values.
    pub fn new(tape: &Tape) -> Result<Self, JitError> {
        Self::with_tiers(tape, Tiers::Background)
    }

    /// As [`PrunedEval::new`], with the box kernels compiled in the background
    /// ([`Tiers::Background`]), before each tape's first use ([`Tiers::Blocking`]), or never
    /// ([`Tiers::QuickOnly`]: the quick tier's batch kernel does every box).
    pub fn with_tiers(tape: &Tape, tiers: Tiers) -> Result<Self, JitError> {
        let jit = compile(tape, tiers)?;
        let root = Arc::new(Pruned {
            tape: tape.clone(),
            jit: OnceLock::from(Some(jit)),
        });
        let mut cache = Cache::default();
        cache.tapes.push(Arc::clone(&root));
        cache.children.push(FxHashMap::default());
        cache.by_contents.insert(contents(tape), 0);
        Ok(PrunedEval {
            root,
            cache: Mutex::new(cache),
            tiers,
            leaf_points: 16_384,
            prune: true,
        })
    }

    /// Largest box, in points, evaluated with one tape (default 16,384). Smaller boxes prune
    /// more and spend more time on interval arithmetic and kernel calls.
    pub fn leaf_points(&self) -> usize {
        self.leaf_points
    }

    /// Sets [`PrunedEval::leaf_points`] (at least 1).
    pub fn set_leaf_points(&mut self, points: usize) {
        self.leaf_points = points.max(1);
    }

    /// Turns pruning off (every point is evaluated with the shape's own tape, through the same
    /// boxes and row kernel) or back on: to measure what pruning gains.
    pub fn set_pruning(&mut self, on: bool) {
        self.prune = on;
    }

    /// Number of distinct tapes compiled or known so far, the shape's own included.
    pub fn tapes(&self) -> usize {
        self.lock().tapes.len()
    }

    /// Blocks until every tape compiled so far has its box kernel (for benchmarks; does
    /// nothing for [`Tiers::QuickOnly`]).
    pub fn wait_optimized(&self) {
        if self.tiers == Tiers::QuickOnly {
            return;
        }
        let tapes = self.lock().tapes.clone();
        for t in tapes {
            if let Some(Some(jit)) = t.jit.get() {
                // On failure the quick tier stays in use, with the same values.
                let _ = jit.compile_boxes();
            }
        }
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Cache> {
        // The cache is consistent between statements: a panic elsewhere cannot corrupt it.
        self.cache.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// `out[grid.index([i, j, k])]` = the distance at point `[i, j, k]`, for the whole grid.
    ///
    /// # Panics
    /// If `out.len()` differs from `grid.len()`.
    pub fn eval(&self, grid: &Grid, out: &mut [f32]) -> PruneStats {
        self.eval_z_range(grid, 0..grid.dims[2], out)
    }

    /// The layers `z` of the grid (`k` in `z`), into `out`, which holds exactly those layers
    /// (index `grid.index([i, j, k]) - grid.index([0, 0, z.start])`).
    ///
    /// # Panics
    /// If `z` reaches past the grid or `out` does not have the layers' length.
    pub fn eval_z_range(&self, grid: &Grid, z: Range<usize>, out: &mut [f32]) -> PruneStats {
        let [nx, ny, nz] = grid.dims;
        assert!(
            z.start <= z.end && z.end <= nz,
            "eval_z_range: layers {z:?} of {nz}"
        );
        assert_eq!(
            out.len(),
            nx * ny * (z.end - z.start),
            "eval_z_range: output length"
        );
        let mut stats = PruneStats::default();
        if z.is_empty() {
            return stats;
        }
        let mut scratch = Scratch::default();
        let region = Region {
            lo: [0, 0, z.start],
            hi: [nx, ny, z.end],
        };
        let base = z.start;
        self.eval_box(
            0,
            &self.root,
            grid,
            region,
            base,
            out,
            &mut scratch,
            &mut stats,
        );
        stats
    }

    #[allow(clippy::too_many_arguments)]
    fn eval_box(
        &self,
        id: usize,
        tape: &Arc<Pruned>,
        grid: &Grid,
        region: Region,
        base: usize,
        out: &mut [f32],
        scratch: &mut Scratch,
        stats: &mut PruneStats,
    ) {
        let (id, tape) = if self.prune && tape.tape.len() >= MIN_PRUNE_LEN {
            self.prune(id, tape, grid, region, scratch)
        } else {
            (id, Arc::clone(tape))
        };
        let extent = region.extent();
        let points = extent.iter().product::<usize>();
        if points <= self.leaf_points
            || (extent[0] < 2 * MIN_ROW && extent[1..].iter().all(|&e| e == 1))
        {
            self.eval_leaf(&tape, grid, region, base, out);
            stats.points += points as u64;
            stats.instructions += (points * tape.tape.len()) as u64;
            return;
        }
        for child in region.split() {
            self.eval_box(id, &tape, grid, child, base, out, scratch, stats);
        }
    }

    /// The tape `tape` (number `id`) pruned to the box `region`.
    fn prune(
        &self,
        id: usize,
        tape: &Arc<Pruned>,
        grid: &Grid,
        region: Region,
        scratch: &mut Scratch,
    ) -> (usize, Arc<Pruned>) {
        let bounds = std::array::from_fn(|a| {
            let c = &grid.coords[a];
            // `Interval::new` orders the ends, and widens a NaN end to everything.
            Interval::new(f64::from(c[region.lo[a]]), f64::from(c[region.hi[a] - 1]))
        });
        let key = &mut scratch.key;
        key.clear();
        tape.tape
            .choices_with(bounds, &mut scratch.slots, |i, c| push_choice(key, i, c));
        if scratch.key.is_empty() {
            return (id, Arc::clone(tape));
        }
        let known = {
            let cache = self.lock();
            let child = cache.children[id].get(scratch.key.as_slice()).copied();
            child.map(|c| (c, Arc::clone(&cache.tapes[c])))
        };
        if let Some(found) = known {
            return found;
        }
        dense(&scratch.key, tape.tape.len(), &mut scratch.choices);
        let pruned = tape.tape.simplify(&scratch.choices);
        let mut cache = self.lock();
        // A tape barely shorter is not worth its compilation and its room in the caches.
        if pruned.len() * 100 > tape.tape.len() * (100 - MIN_SAVING_PERCENT)
            || cache.tapes.len() >= MAX_TAPES
        {
            remember(&mut cache.children[id], &scratch.key, id);
            return (id, Arc::clone(tape));
        }
        let key = contents(&pruned);
        let child = match cache.by_contents.get(&key) {
            Some(&known) => known,
            None => {
                let n = cache.tapes.len();
                cache.by_contents.insert(key, n);
                cache.tapes.push(Arc::new(Pruned {
                    tape: pruned,
                    jit: OnceLock::new(),
                }));
                cache.children.push(FxHashMap::default());
                n
            }
        };
        let found = Arc::clone(&cache.tapes[child]);
        remember(&mut cache.children[id], &scratch.key, child);
        (child, found)
    }

    fn eval_leaf(&self, tape: &Pruned, grid: &Grid, region: Region, base: usize, out: &mut [f32]) {
        let jit = tape
            .jit
            .get_or_init(|| compile(&tape.tape, self.tiers).ok());
        let jit = match jit {
            Some(jit) => jit,
            None => match self.root.jit.get() {
                Some(Some(root)) => root,
                // The root is compiled in the constructor.
                _ => unreachable!("the shape's own tape is always compiled"),
            },
        };
        let Region { lo, hi } = region;
        let [nx, ny, _] = grid.dims;
        let start = ((lo[2] - base) * ny + lo[1]) * nx + lo[0];
        jit.eval_box(
            &grid.coords[0][lo[0]..hi[0]],
            &grid.coords[1][lo[1]..hi[1]],
            &grid.coords[2][lo[2]..hi[2]],
            &mut out[start..],
            [nx, nx * ny],
        );
    }
}

/// The quick tier of `tape`, and its box kernel as `tiers` says (see
/// [`PrunedEval::with_tiers`]).
fn compile(tape: &Tape, tiers: Tiers) -> Result<JitFunction, JitError> {
    let jit = JitFunction::with_tiers(tape, Tiers::QuickOnly)?;
    match tiers {
        Tiers::QuickOnly => {}
        Tiers::Blocking => {
            // On failure the quick tier does the boxes, with the same values.
            let _ = jit.compile_boxes();
        }
        _ => jit.prepare_boxes(),
    }
    Ok(jit)
}

/// A box of grid indices, `lo` included, `hi` excluded, never empty.
#[derive(Clone, Copy, Debug)]
struct Region {
    lo: [usize; 3],
    hi: [usize; 3],
}

impl Region {
    fn extent(&self) -> [usize; 3] {
        std::array::from_fn(|a| self.hi[a] - self.lo[a])
    }

    /// The box halved along every axis longer than one point (up to eight boxes), except
    /// that rows (along x) are not cut shorter than [`MIN_ROW`] points: the row kernel
    /// computes what does not depend on x once per row.
    fn split(self) -> impl Iterator<Item = Region> {
        let halves = std::array::from_fn::<_, 3, _>(|a| {
            let (lo, hi) = (self.lo[a], self.hi[a]);
            let shortest = if a == 0 { 2 * MIN_ROW } else { 2 };
            if hi - lo >= shortest {
                // Rows are cut at whole iterations of the kernel's loop over x.
                let half = (hi - lo) / 2;
                let mid = lo
                    + if a == 0 {
                        half.next_multiple_of(MIN_ROW)
                    } else {
                        half
                    };
                [Some((lo, mid)), Some((mid, hi))]
            } else {
                [Some((lo, hi)), None]
            }
        });
        (0..8).filter_map(move |n: usize| {
            let x = halves[0][n & 1]?;
            let y = halves[1][(n >> 1) & 1]?;
            let z = halves[2][(n >> 2) & 1]?;
            Some(Region {
                lo: [x.0, y.0, z.0],
                hi: [x.1, y.1, z.1],
            })
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ir::{Axis, BinaryOp, Graph, NodeId, UnaryOp};

    #[test]
    fn split_covers_the_box_once() {
        let r = Region {
            lo: [0, 3, 7],
            hi: [5, 4, 10],
        };
        let mut seen = vec![0; 5 * 3];
        for c in r.split() {
            for i in c.lo[0]..c.hi[0] {
                for k in c.lo[2]..c.hi[2] {
                    assert_eq!((c.lo[1], c.hi[1]), (3, 4));
                    seen[i * 3 + (k - 7)] += 1;
                }
            }
        }
        assert!(seen.iter().all(|&n| n == 1), "{seen:?}");
        // Rows are not cut below `MIN_ROW` points: only z is halved.
        assert_eq!(r.split().count(), 2);
        let long = Region {
            lo: [0, 0, 0],
            hi: [2 * MIN_ROW, 2, 1],
        };
        assert_eq!(long.split().count(), 4);
    }

    /// A box minus a sphere, unioned with a far-away sphere: pruning has work to do.
    fn scene() -> Tape {
        let mut g = Graph::new();
        let p = [Axis::X, Axis::Y, Axis::Z].map(|a| g.input(a));
        let sphere = |g: &mut Graph, c: [f64; 3], r: f64| {
            let mut s = g.constant(0.0);
            for a in 0..3 {
                let ca = g.constant(c[a]);
                let d = g.binary(BinaryOp::Sub, p[a], ca);
                let d2 = g.unary(UnaryOp::Square, d);
                s = g.binary(BinaryOp::Add, s, d2);
            }
            let len = g.unary(UnaryOp::Sqrt, s);
            let r = g.constant(r);
            g.binary(BinaryOp::Sub, len, r)
        };
        let mut cube = g.constant(f64::NEG_INFINITY);
        for axis in p {
            let a = g.unary(UnaryOp::Abs, axis);
            let half = g.constant(0.8);
            let d = g.binary(BinaryOp::Sub, a, half);
            cube = g.binary(BinaryOp::Max, cube, d);
        }
        let hole = sphere(&mut g, [0.0; 3], 1.0);
        let neg = g.unary(UnaryOp::Neg, hole);
        let carved = g.binary(BinaryOp::Max, cube, neg);
        let far = sphere(&mut g, [2.5, 0.0, 0.0], 0.5);
        let root = g.binary(BinaryOp::Min, carved, far);
        g.tape(root)
    }

    #[test]
    fn pruned_values_match_the_full_kernel() {
        let tape = scene();
        let full = JitFunction::with_tiers(&tape, Tiers::QuickOnly).unwrap();
        for dims in [[40, 30, 20], [17, 1, 9], [1, 1, 1], [64, 64, 1]] {
            let grid = Grid::new([-1.5, -1.5, -1.5], [3.2, 1.5, 1.5], dims);
            let mut eval = PrunedEval::with_tiers(&tape, Tiers::Blocking).unwrap();
            eval.set_leaf_points(64);
            let mut out = vec![f32::NAN; grid.len()];
            let stats = eval.eval(&grid, &mut out);
            assert_eq!(stats.points, grid.len() as u64);
            for (i, &v) in out.iter().enumerate() {
                let [x, y, z] = grid.point(i);
                let want = full.eval(x, y, z);
                assert!(
                    (v - want).abs() <= 1e-6 * want.abs().max(1.0),
                    "{dims:?} point {i} ({x}, {y}, {z}): pruned {v}, full {want}"
                );
            }
            if grid.len() > 1000 {
                assert!(
                    stats.instructions_per_point() < 0.8 * tape.len() as f64,
                    "{dims:?}: {} of {} instructions per point",
                    stats.instructions_per_point(),
                    tape.len()
                );
                assert!(eval.tapes() > 1);
            }
        }
    }

    /// `where(condition(x), A, B)` with A and B spheres far apart, so that taking the wrong
    /// branch is a difference of metres, not of rounding.
    fn switch(condition: impl Fn(&mut Graph, NodeId) -> NodeId) -> Tape {
        let mut g = Graph::new();
        let p = [Axis::X, Axis::Y, Axis::Z].map(|a| g.input(a));
        let mut sphere = |cx: f64| {
            let mut s = g.constant(0.0);
            for (a, &axis) in p.iter().enumerate() {
                let c = g.constant(if a == 0 { cx } else { 0.0 });
                let d = g.binary(BinaryOp::Sub, axis, c);
                let d2 = g.unary(UnaryOp::Square, d);
                s = g.binary(BinaryOp::Add, s, d2);
            }
            let len = g.unary(UnaryOp::Sqrt, s);
            let r = g.constant(0.5);
            g.binary(BinaryOp::Sub, len, r)
        };
        let (a, b) = (sphere(3.0), sphere(-3.0));
        let c = condition(&mut g, p[0]);
        let root = g.select(c, a, b);
        g.tape(root)
    }

    /// Every point of `grid` pruned as the full kernel computes it, to rounding.
    fn assert_pruned_matches(tape: &Tape, grid: &Grid, what: &str) {
        let full = JitFunction::with_tiers(tape, Tiers::QuickOnly).unwrap();
        let mut eval = PrunedEval::with_tiers(tape, Tiers::QuickOnly).unwrap();
        eval.set_leaf_points(64);
        let mut out = vec![f32::NAN; grid.len()];
        eval.eval(grid, &mut out);
        for (i, &v) in out.iter().enumerate() {
            let [x, y, z] = grid.point(i);
            let want = full.eval(x, y, z);
            assert!(
                (v - want).abs() <= 1e-6 * want.abs().max(1.0),
                "{what}, point {i} ({x}, {y}, {z}): pruned {v}, full {want}"
            );
        }
    }

    #[test]
    fn decisions_hold_for_the_values_the_kernels_compute() {
        // The last column of this grid is x = f32(0.7) = 0.69999999, below 0.7 exactly but
        // not below f32(0.7): the kernel's `x < 0.7` is false there.
        let below = switch(|g, x| {
            let c = g.constant(0.7);
            g.binary(BinaryOp::Lt, x, c)
        });
        let grid = Grid::new([0.0, -1.0, -1.0], [0.7, 1.0, 1.0], [50, 20, 20]);
        assert_pruned_matches(&below, &grid, "x < 0.7");
        // The same through arithmetic: 1000 x - 700 rounds to 0 at x = f32(0.7).
        let scaled = switch(|g, x| {
            let k = g.constant(1000.0);
            let kx = g.binary(BinaryOp::Mul, x, k);
            let c = g.constant(700.0);
            let d = g.binary(BinaryOp::Sub, kx, c);
            let zero = g.constant(0.0);
            g.binary(BinaryOp::Lt, d, zero)
        });
        assert_pruned_matches(&scaled, &grid, "1000 x - 700 < 0");
        // sqrt(x) is NaN for x < 0, and `NaN < 5` is false: interval arithmetic, which takes
        // sqrt of the interval's non-negative part only, must not settle it as true.
        let nan = switch(|g, x| {
            let r = g.unary(UnaryOp::Sqrt, x);
            let five = g.constant(5.0);
            g.binary(BinaryOp::Lt, r, five)
        });
        let across = Grid::new([-1.0, -1.0, -1.0], [1.0, 1.0, 1.0], [50, 20, 20]);
        assert_pruned_matches(&nan, &across, "sqrt(x) < 5");
        // Away from the boundaries the condition is settled and the far sphere dropped.
        let mut eval = PrunedEval::with_tiers(&below, Tiers::QuickOnly).unwrap();
        eval.set_leaf_points(64);
        let clear = Grid::new([0.0, -1.0, -1.0], [0.6, 1.0, 1.0], [50, 20, 20]);
        let stats = eval.eval(&clear, &mut vec![0.0; clear.len()]);
        assert!(
            stats.instructions_per_point() < 0.6 * below.len() as f64,
            "{} of {} instructions per point",
            stats.instructions_per_point(),
            below.len()
        );
    }

    #[test]
    fn thin_boxes_do_not_compile_a_tape_per_row() {
        let tape = scene();
        let mut eval = PrunedEval::with_tiers(&tape, Tiers::QuickOnly).unwrap();
        // Leaves of 64 points on this grid are single rows along x.
        eval.set_leaf_points(64);
        let grid = Grid::new([-1.5, -1.5, -1.5], [3.2, 1.5, 1.5], [40, 30, 20]);
        eval.eval(&grid, &mut vec![0.0; grid.len()]);
        assert!(eval.tapes() < 32, "{} tapes", eval.tapes());
    }

    #[test]
    fn a_second_evaluation_compiles_nothing_new_and_z_ranges_agree() {
        let tape = scene();
        let eval = PrunedEval::with_tiers(&tape, Tiers::QuickOnly).unwrap();
        let grid = Grid::new([-1.5; 3], [3.0, 1.5, 1.5], [30, 20, 20]);
        let mut whole = vec![0.0; grid.len()];
        eval.eval(&grid, &mut whole);
        let known = eval.tapes();
        let mut again = vec![0.0; grid.len()];
        eval.eval(&grid, &mut again);
        assert_eq!(eval.tapes(), known);
        assert_eq!(again, whole);
        let layer = 30 * 20;
        let mut parts = vec![0.0; grid.len()];
        let (a, b) = parts.split_at_mut(7 * layer);
        eval.eval_z_range(&grid, 0..7, a);
        eval.eval_z_range(&grid, 7..20, b);
        for (i, (p, w)) in parts.iter().zip(&whole).enumerate() {
            assert!((p - w).abs() <= 1e-6, "point {i}: {p} vs {w}");
        }
    }
}
