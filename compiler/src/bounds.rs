//! A shape's bounding box, sound and tight: never inside the solid, and within a stated
//! tolerance of it.
//!
//! Interval arithmetic alone gives loose boxes near a smooth union: its blend `b + (a - b) h`
//! counts `b`'s spread twice, so boxes near the surface are never proved empty. Here every box
//! carries its tape simplified for the box ([`Tape::choices`], [`Tape::simplify`]): once a
//! union's one side always wins, the blend becomes that side, and its interval is tight.
//!
//! [`shape_bounds`] first covers the search volume with coarse boxes that may hold solid, then
//! refines each of the six faces of the bounding box on its own, best first: the box reaching
//! furthest out is split, and its halves that hold no solid are dropped. A box holds no solid
//! if interval arithmetic proves it, or if the distance at its centre exceeds [`LIPSCHITZ`]
//! times its half-diagonal (for formulas whose intervals never tighten, such as exact capped
//! cones). That gives the outer bound: it contains the solid of every field that changes by at
//! most [`LIPSCHITZ`] per metre. Points projected onto the surface (Newton steps along the
//! gradient) give an inner bound: solid the shape is known to reach. A face is done when the
//! two are within the [tolerance](ShapeBounds::tolerance_m); where they cannot be brought
//! together (a budget spent) the outer bound stands and the face is reported loose
//! ([`ShapeBounds::is_tight`]).
//!
//! Measured on the library shapes (release build, one core of a loaded 2-core machine): 2 ms
//! (sphere) to about 1 s (castle, rocket, ufo), most 50-500 ms; the two-pass search it
//! replaces took 15 ms to 1.3 s on the same shapes, with errors of 0.02-0.65 m. Most of the
//! time goes to simplifying tapes per box and to boxes near faces whose intervals stay loose.
//!
//! ```
//! use flock_compiler::bounds::shape_bounds;
//! use flock_compiler::ir::{Axis, BinaryOp, Graph, UnaryOp};
//!
//! // A unit sphere.
//! let mut g = Graph::new();
//! let (x, y, z) = (g.input(Axis::X), g.input(Axis::Y), g.input(Axis::Z));
//! let (x2, y2, z2) = (g.unary(UnaryOp::Square, x), g.unary(UnaryOp::Square, y), g.unary(UnaryOp::Square, z));
//! let s = g.binary(BinaryOp::Add, x2, y2);
//! let s = g.binary(BinaryOp::Add, s, z2);
//! let r = g.unary(UnaryOp::Sqrt, s);
//! let one = g.constant(1.0);
//! let d = g.binary(BinaryOp::Sub, r, one);
//!
//! let b = shape_bounds(&g.tape(d), [-10.0; 3], [10.0; 3]);
//! let (min, max) = b.outer().unwrap();
//! assert!(b.is_tight());
//! assert!(max[0] >= 1.0 && max[0] - 1.0 <= b.tolerance_m());
//! assert!(min[2] <= -1.0 && -1.0 - min[2] <= b.tolerance_m());
//! ```

use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::sync::Arc;

use crate::interval::{Bounds, Choice, ChoiceScratch, Interval, MAX_BOUNDS_WORK};
use crate::ir::Tape;

/// The absolute part of the tolerance: bounds are within this or [`RELATIVE_TOLERANCE`] of the
/// shape's size of its surface, whichever is larger.
pub const ABSOLUTE_TOLERANCE_M: f64 = 0.02;

/// The relative part of the tolerance, of the shape's largest extent.
pub const RELATIVE_TOLERANCE: f64 = 0.01;

/// Coarse boxes cover the search volume down to this fraction of its largest side.
const COARSE_FRACTION: f64 = 1.0 / 32.0;

/// Most coarse boxes kept; past it, the coarse pass stops splitting.
const MAX_COARSE_BOXES: usize = 20_000;

/// Most boxes one face's refinement splits before it settles for the bound it has.
const MAX_SPLITS_PER_FACE: usize = 6_000;

/// The steepest a distance field is taken to change, per metre: exact distances change by 1,
/// operators such as `twist`, `bend` or a non-uniform `scale` stretch them. Boxes are dropped
/// by their centre's distance only beyond this times their half-diagonal.
pub const LIPSCHITZ: f64 = 2.0;

/// A box's tape is simplified only if the box settles at least this share of its instructions.
const MIN_SETTLED_PERCENT: usize = 5;

/// Newton steps taken to project a point onto the surface.
const PROJECTION_STEPS: usize = 8;

/// What [`shape_bounds`] found: the outer box and the inner one, per face.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShapeBounds {
    /// The sound outer bound (or why there is none).
    pub bounds: Bounds,
    /// The box spanned by solid points found (lowest corner); `+inf` where none was found.
    pub inner_min: [f64; 3],
    /// The highest corner of the inner box; `-inf` where none was found.
    pub inner_max: [f64; 3],
}

impl ShapeBounds {
    /// The outer box if the shape is bounded.
    pub fn outer(&self) -> Option<([f64; 3], [f64; 3])> {
        match self.bounds {
            Bounds::Finite { min, max } => Some((min, max)),
            _ => None,
        }
    }

    /// The shape's size, as far as known: the largest extent of the inner box (0 if empty).
    pub fn size_m(&self) -> f64 {
        (0..3)
            .map(|a| self.inner_max[a] - self.inner_min[a])
            .filter(|v| v.is_finite())
            .fold(0.0, f64::max)
    }

    /// How far a bound may be from the surface: `max(2 cm, 1 % of the size)`.
    pub fn tolerance_m(&self) -> f64 {
        tolerance_for(self.size_m())
    }

    /// For each face (`[min faces, max faces]`, x y z), how far the outer bound is from the
    /// solid found: an upper bound on its error. Infinite where no solid was found.
    pub fn slack_m(&self) -> [[f64; 3]; 2] {
        let (min, max) = match self.bounds {
            Bounds::Finite { min, max } | Bounds::Unbounded { min, max } => (min, max),
            Bounds::Empty | Bounds::TooCostly { .. } => return [[f64::INFINITY; 3]; 2],
        };
        [
            std::array::from_fn(|a| self.inner_min[a] - min[a]),
            std::array::from_fn(|a| max[a] - self.inner_max[a]),
        ]
    }

    /// Whether every face of a finite bound is within [`tolerance_m`](Self::tolerance_m)
    /// of the solid. A loose bound is still sound (it holds the solid), only wider.
    pub fn is_tight(&self) -> bool {
        let tolerance = self.tolerance_m();
        matches!(self.bounds, Bounds::Finite { .. })
            && self.slack_m().iter().flatten().all(|s| *s <= tolerance)
    }
}

/// `max(2 cm, 1 % of size_m)`.
fn tolerance_for(size_m: f64) -> f64 {
    ABSOLUTE_TOLERANCE_M.max(RELATIVE_TOLERANCE * size_m)
}

/// A box that may hold solid, with its tape simplified for it.
#[derive(Clone)]
struct Cell {
    lo: [f64; 3],
    hi: [f64; 3],
    tape: Arc<Tape>,
    /// The whole box is solid.
    full: bool,
}

impl Cell {
    fn extent(&self, axis: usize) -> f64 {
        self.hi[axis] - self.lo[axis]
    }
}

/// Reused buffers for classifying boxes.
#[derive(Default)]
struct Scratch {
    choice: ChoiceScratch,
    choices: Vec<Choice>,
    intervals: Vec<Interval>,
    points: Vec<f64>,
}

/// The search's state: the shape, and the solid found so far.
struct Search<'a> {
    root: &'a Tape,
    scratch: Scratch,
    inner_min: [f64; 3],
    inner_max: [f64; 3],
    /// Tape instructions evaluated so far, against [`MAX_BOUNDS_WORK`].
    work: u64,
}

impl Search<'_> {
    /// Whether the search has used up its budget (the result is then thrown away).
    fn exhausted(&self) -> bool {
        self.work > MAX_BOUNDS_WORK
    }

    /// The box `lo..hi` with `parent`'s tape simplified for it, or `None` if interval
    /// arithmetic proves it holds no solid.
    fn classify(&mut self, lo: [f64; 3], hi: [f64; 3], parent: &Arc<Tape>) -> Option<Cell> {
        let region: [Interval; 3] = std::array::from_fn(|a| Interval::new(lo[a], hi[a]));
        // The choices pass, an interval pass and a point: about three passes of the tape.
        self.work += 3 * parent.len().max(1) as u64;
        let s = &mut self.scratch;
        parent.choices(region, &mut s.choice, &mut s.choices);
        // Simplifying costs about as much as a few interval passes: only worth it when the box
        // settles a fair share of the tape.
        let settled = s.choices.iter().filter(|c| **c != Choice::Keep).count();
        let (tape, iv) = if settled * 100 >= parent.len() * MIN_SETTLED_PERCENT && settled > 0 {
            let tape = Arc::new(parent.simplify(&s.choices));
            let iv = tape.eval_interval(region, &mut s.intervals);
            (tape, iv)
        } else {
            let iv = s.choice.result().unwrap_or(Interval::new(f64::NAN, 0.0));
            (Arc::clone(parent), iv)
        };
        if iv.lo > 0.0 {
            return None;
        }
        let full = iv.hi <= 0.0;
        // Intervals stay loose for some formulas whatever the box (exact capped cones and
        // revolved profiles multiply by a sign); there the distance at the centre decides: a
        // field that changes by at most `LIPSCHITZ` per metre has no solid in a box whose
        // centre is further than that times the half-diagonal from the surface.
        if !full {
            let centre = std::array::from_fn(|a| 0.5 * (lo[a] + hi[a]));
            let half_diagonal = 0.5 * (0..3).map(|a| (hi[a] - lo[a]).powi(2)).sum::<f64>().sqrt();
            let d = tape.eval_into(centre, &mut s.points);
            if d.is_finite() && d > LIPSCHITZ * half_diagonal {
                return None;
            }
        }
        if full {
            self.note_solid(lo);
            self.note_solid(hi);
        }
        Some(Cell { lo, hi, tape, full })
    }

    fn note_solid(&mut self, p: [f64; 3]) {
        for ((lo, hi), v) in self.inner_min.iter_mut().zip(&mut self.inner_max).zip(p) {
            *lo = lo.min(v);
            *hi = hi.max(v);
        }
    }

    /// Looks for solid near `start`: the point itself, then the point projected onto the
    /// surface along the gradient. Solid found widens the inner box.
    fn probe(&mut self, start: [f64; 3]) {
        // A point, then up to `PROJECTION_STEPS` gradients and points.
        self.work += (1 + 3 * PROJECTION_STEPS as u64) * self.root.len().max(1) as u64;
        let d = self.root.eval_into(start, &mut self.scratch.points);
        if d <= 0.0 {
            self.note_solid(start);
        }
        let mut p = start;
        let mut d = d;
        for _ in 0..PROJECTION_STEPS {
            if !d.is_finite() {
                return;
            }
            let (_, g) = self.root.eval_grad(p);
            let gg = g[0] * g[0] + g[1] * g[1] + g[2] * g[2];
            if !(gg.is_finite() && gg > 1e-12) {
                return;
            }
            // Aim a hair inside, so that the point found is solid rather than on the surface.
            let step = (d + 1e-7) / gg;
            p = std::array::from_fn(|a| p[a] - step * g[a]);
            d = self.root.eval_into(p, &mut self.scratch.points);
            if d <= 0.0 {
                self.note_solid(p);
                return;
            }
        }
    }

    /// Splits the box in two across `axis`, keeping the halves that may hold solid.
    fn split(&mut self, cell: &Cell, axis: usize, out: &mut Vec<Cell>) {
        let mid = 0.5 * (cell.lo[axis] + cell.hi[axis]);
        let (mut hi_a, mut lo_b) = (cell.hi, cell.lo);
        hi_a[axis] = mid;
        lo_b[axis] = mid;
        if let Some(c) = self.classify(cell.lo, hi_a, &cell.tape) {
            out.push(c);
        }
        if let Some(c) = self.classify(lo_b, cell.hi, &cell.tape) {
            out.push(c);
        }
    }

    /// The inner bound of one face in "outward" terms (larger is further out).
    fn inner_key(&self, axis: usize, upper: bool) -> f64 {
        if upper {
            self.inner_max[axis]
        } else {
            -self.inner_min[axis]
        }
    }

    /// The outer bound of one face (a coordinate), refined from `seeds` until it is within the
    /// tolerance of the solid found (the inner bound is never beyond the true surface, so the
    /// outer one is then within the tolerance of it), or cannot be refined further.
    fn face(&mut self, seeds: &[Cell], axis: usize, upper: bool) -> Option<f64> {
        let key = |c: &Cell| if upper { c.hi[axis] } else { -c.lo[axis] };
        let mut cells: Vec<Cell> = seeds.to_vec();
        let mut heap: BinaryHeap<Keyed> = cells
            .iter()
            .enumerate()
            .map(|(i, c)| Keyed(key(c), i))
            .collect();
        let mut children = Vec::with_capacity(2);
        let mut splits = 0;
        while let Some(Keyed(outer, i)) = heap.pop() {
            if self.exhausted() {
                return Some(if upper { outer } else { -outer });
            }
            let goal = tolerance_for(self.size_m());
            let done = |s: &Self| outer - s.inner_key(axis, upper) <= goal;
            if done(self) {
                return Some(if upper { outer } else { -outer });
            }
            let cell = cells[i].clone();
            if !cell.full {
                let mut probe = std::array::from_fn(|a| 0.5 * (cell.lo[a] + cell.hi[a]));
                probe[axis] = if upper { cell.hi[axis] } else { cell.lo[axis] };
                self.probe(probe);
            }
            // A full box is solid out to its face: the bound is exact.
            if cell.full || done(self) {
                return Some(if upper { outer } else { -outer });
            }
            let largest = (0..3).map(|a| cell.extent(a)).fold(0.0, f64::max);
            if splits >= MAX_SPLITS_PER_FACE || largest < 0.125 * goal {
                // Intervals do not settle this box: the bound stays loose here.
                return Some(if upper { outer } else { -outer });
            }
            // Thin boxes across the face settle it fastest; the others are split too, so that
            // intervals over them tighten.
            let split_axis = (0..3)
                .max_by(|&a, &b| {
                    let w = |x: usize| cell.extent(x) * if x == axis { 2.0 } else { 1.0 };
                    w(a).total_cmp(&w(b))
                })
                .unwrap_or(axis);
            children.clear();
            self.split(&cell, split_axis, &mut children);
            splits += 1;
            for c in children.drain(..) {
                heap.push(Keyed(key(&c), cells.len()));
                cells.push(c);
            }
        }
        None
    }

    fn size_m(&self) -> f64 {
        (0..3)
            .map(|a| self.inner_max[a] - self.inner_min[a])
            .filter(|v| v.is_finite())
            .fold(0.0, f64::max)
    }
}

/// A heap entry: a face coordinate (outward positive) and the index of its box.
struct Keyed(f64, usize);

impl PartialEq for Keyed {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}
impl Eq for Keyed {}
impl PartialOrd for Keyed {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Keyed {
    fn cmp(&self, other: &Self) -> Ordering {
        self.0.total_cmp(&other.0).then(other.1.cmp(&self.1))
    }
}

/// The bounds of the solid (where the tape is at most zero) within the search volume: a box
/// that contains it, within [`ShapeBounds::tolerance_m`] of it on every face that
/// [`ShapeBounds::is_tight`] says is tight. `Unbounded` if the solid may reach the edge of the
/// search volume.
pub fn shape_bounds(tape: &Tape, search_min: [f64; 3], search_max: [f64; 3]) -> ShapeBounds {
    let root = Arc::new(tape.clone());
    let mut search = Search {
        root: tape,
        scratch: Scratch::default(),
        inner_min: [f64::INFINITY; 3],
        inner_max: [f64::NEG_INFINITY; 3],
        work: 0,
    };
    let too_costly = |search: &Search<'_>| ShapeBounds {
        bounds: Bounds::TooCostly {
            work_limit: MAX_BOUNDS_WORK,
            tape_len: tape.len(),
        },
        inner_min: search.inner_min,
        inner_max: search.inner_max,
    };
    let side = (0..3)
        .map(|a| search_max[a] - search_min[a])
        .fold(0.0, f64::max);
    let coarse_m = side * COARSE_FRACTION;
    let mut cells = Vec::new();
    if let Some(c) = search.classify(search_min, search_max, &root) {
        cells.push(c);
    }
    // Coarse octree: every box that may hold solid, down to `coarse_m`.
    loop {
        let mut next = Vec::with_capacity(cells.len() * 2);
        let mut split_any = false;
        for cell in &cells {
            let largest = (0..3).fold(0, |m, a| {
                if cell.extent(a) > cell.extent(m) {
                    a
                } else {
                    m
                }
            });
            if cell.full || cell.extent(largest) <= coarse_m || cells.len() > MAX_COARSE_BOXES {
                next.push(cell.clone());
                continue;
            }
            split_any = true;
            search.split(cell, largest, &mut next);
            if search.exhausted() {
                return too_costly(&search);
            }
        }
        cells = next;
        if !split_any || cells.is_empty() {
            break;
        }
    }
    for cell in &cells {
        if !cell.full {
            let centre = std::array::from_fn(|a| 0.5 * (cell.lo[a] + cell.hi[a]));
            search.probe(centre);
        }
        if search.exhausted() {
            return too_costly(&search);
        }
    }
    let mut min = [0.0; 3];
    let mut max = [0.0; 3];
    for axis in 0..3 {
        for upper in [false, true] {
            let face = search.face(&cells, axis, upper);
            if search.exhausted() {
                return too_costly(&search);
            }
            let Some(v) = face else {
                return ShapeBounds {
                    bounds: Bounds::Empty,
                    inner_min: search.inner_min,
                    inner_max: search.inner_max,
                };
            };
            if upper {
                max[axis] = v;
            } else {
                min[axis] = v;
            }
        }
    }
    let touches = (0..3).any(|a| min[a] <= search_min[a] || max[a] >= search_max[a]);
    ShapeBounds {
        bounds: if touches {
            Bounds::Unbounded { min, max }
        } else {
            Bounds::Finite { min, max }
        },
        inner_min: search.inner_min,
        inner_max: search.inner_max,
    }
}
