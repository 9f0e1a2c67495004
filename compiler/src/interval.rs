//! Interval arithmetic on a [`Tape`], and the bounding box of a shape found with it.
//!
//! Evaluating a tape on a box of points gives an interval guaranteed to contain every distance
//! in the box (it may be wider). Boxes whose interval is above zero hold no solid, and neither do
//! boxes whose centre is further from the surface than twice their half-diagonal (a signed
//! distance changes by at most 1 per metre; the factor 2 leaves room for operators such as
//! `twist` that stretch it). A subdivision that keeps only the other boxes converges on the
//! solid: [`bounds`] returns an axis-aligned box that contains it, within one cell of tight.

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use crate::ir::{Axis, BinaryOp, Graph, Node, NodeId, Tape, TapeOp, UnaryOp};

/// A closed interval `[lo, hi]`; `lo > hi` never occurs. Unknown is `(-inf, inf)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interval {
    /// The lower end.
    pub lo: f64,
    /// The upper end.
    pub hi: f64,
}

const EVERYTHING: Interval = Interval {
    lo: f64::NEG_INFINITY,
    hi: f64::INFINITY,
};

impl Interval {
    /// `[lo, hi]`, widened to everything if either end is NaN.
    #[inline]
    pub fn new(lo: f64, hi: f64) -> Self {
        if lo.is_nan() || hi.is_nan() {
            EVERYTHING
        } else {
            Interval {
                lo: lo.min(hi),
                hi: lo.max(hi),
            }
        }
    }

    /// The single value `v`.
    pub fn point(v: f64) -> Self {
        Interval::new(v, v)
    }

    /// Whether `v` lies in the interval.
    pub fn contains(self, v: f64) -> bool {
        self.lo <= v && v <= self.hi
    }

    fn hull(self, o: Interval) -> Interval {
        Interval::new(self.lo.min(o.lo), self.hi.max(o.hi))
    }

    fn monotone(self, f: impl Fn(f64) -> f64) -> Interval {
        Interval::new(f(self.lo), f(self.hi))
    }
}

#[inline]
fn mul(a: Interval, b: Interval) -> Interval {
    let c = [a.lo * b.lo, a.lo * b.hi, a.hi * b.lo, a.hi * b.hi];
    if c.iter().any(|v| v.is_nan()) {
        return EVERYTHING;
    }
    Interval::new(
        c.iter().copied().fold(f64::INFINITY, f64::min),
        c.iter().copied().fold(f64::NEG_INFINITY, f64::max),
    )
}

fn sin_interval(a: Interval) -> Interval {
    if a.hi - a.lo >= TAU || (a.hi - a.lo).is_nan() {
        return Interval::new(-1.0, 1.0);
    }
    let (mut lo, mut hi) = (a.lo.sin().min(a.hi.sin()), a.lo.sin().max(a.hi.sin()));
    // Peaks at pi/2 + 2k pi, troughs at -pi/2 + 2k pi.
    let k = ((a.lo - FRAC_PI_2) / TAU).ceil();
    if FRAC_PI_2 + k * TAU <= a.hi {
        hi = 1.0;
    }
    let k = ((a.lo + FRAC_PI_2) / TAU).ceil();
    if -FRAC_PI_2 + k * TAU <= a.hi {
        lo = -1.0;
    }
    Interval::new(lo, hi)
}

#[inline]
fn unary(op: UnaryOp, a: Interval) -> Interval {
    match op {
        UnaryOp::Neg => Interval::new(-a.hi, -a.lo),
        UnaryOp::Abs => {
            if a.lo >= 0.0 {
                a
            } else if a.hi <= 0.0 {
                Interval::new(-a.hi, -a.lo)
            } else {
                Interval::new(0.0, a.hi.max(-a.lo))
            }
        }
        UnaryOp::Sqrt => {
            if a.hi < 0.0 {
                EVERYTHING
            } else {
                Interval::new(a.lo.max(0.0).sqrt(), a.hi.sqrt())
            }
        }
        UnaryOp::Square => {
            let m = unary(UnaryOp::Abs, a);
            Interval::new(m.lo * m.lo, m.hi * m.hi)
        }
        UnaryOp::Sin => sin_interval(a),
        UnaryOp::Cos => sin_interval(Interval::new(a.lo + FRAC_PI_2, a.hi + FRAC_PI_2)),
        UnaryOp::Tan => {
            let k = ((a.lo - FRAC_PI_2) / PI).ceil();
            if FRAC_PI_2 + k * PI <= a.hi || a.hi - a.lo >= PI || (a.hi - a.lo).is_nan() {
                EVERYTHING
            } else {
                a.monotone(f64::tan)
            }
        }
        UnaryOp::Asin => Interval::new(a.lo.max(-1.0), a.hi.min(1.0)).monotone(f64::asin),
        UnaryOp::Acos => {
            let c = Interval::new(a.lo.max(-1.0), a.hi.min(1.0));
            Interval::new(c.hi.acos(), c.lo.acos())
        }
        UnaryOp::Atan => a.monotone(f64::atan),
        UnaryOp::Exp => a.monotone(f64::exp),
        UnaryOp::Ln => {
            if a.hi <= 0.0 {
                EVERYTHING
            } else {
                Interval::new(a.lo.max(0.0).ln(), a.hi.ln())
            }
        }
        UnaryOp::Floor => a.monotone(f64::floor),
        UnaryOp::Ceil => a.monotone(f64::ceil),
        UnaryOp::Round => a.monotone(f64::round_ties_even),
        UnaryOp::Sign => a.monotone(|v| {
            if v > 0.0 {
                1.0
            } else if v < 0.0 {
                -1.0
            } else {
                0.0
            }
        }),
        UnaryOp::Not => {
            if !a.contains(0.0) {
                Interval::point(0.0)
            } else if a.lo == 0.0 && a.hi == 0.0 {
                Interval::point(1.0)
            } else {
                Interval::new(0.0, 1.0)
            }
        }
    }
}

fn truth(v: bool) -> Interval {
    Interval::point(if v { 1.0 } else { 0.0 })
}

#[inline]
fn binary(op: BinaryOp, a: Interval, b: Interval) -> Interval {
    let unknown_bool = Interval::new(0.0, 1.0);
    match op {
        BinaryOp::Add => Interval::new(a.lo + b.lo, a.hi + b.hi),
        BinaryOp::Sub => Interval::new(a.lo - b.hi, a.hi - b.lo),
        BinaryOp::Mul => mul(a, b),
        BinaryOp::Div => {
            if b.contains(0.0) {
                EVERYTHING
            } else {
                mul(a, Interval::new(1.0 / b.hi, 1.0 / b.lo))
            }
        }
        BinaryOp::Min => Interval::new(a.lo.min(b.lo), a.hi.min(b.hi)),
        BinaryOp::Max => Interval::new(a.lo.max(b.lo), a.hi.max(b.hi)),
        BinaryOp::Atan2 => Interval::new(-PI, PI),
        BinaryOp::Pow => {
            if a.lo > 0.0 {
                let ln = unary(UnaryOp::Ln, a);
                unary(UnaryOp::Exp, mul(ln, b))
            } else if b.lo == b.hi && b.lo.fract() == 0.0 && b.lo >= 0.0 {
                let n = b.lo as i32;
                let m = unary(UnaryOp::Abs, a);
                if n % 2 == 0 {
                    Interval::new(m.lo.powi(n), m.hi.powi(n))
                } else {
                    a.monotone(|v| v.powi(n))
                }
            } else {
                EVERYTHING
            }
        }
        BinaryOp::Mod => {
            if b.lo > 0.0 {
                Interval::new(0.0, b.hi)
            } else if b.hi < 0.0 {
                Interval::new(b.lo, 0.0)
            } else {
                EVERYTHING
            }
        }
        BinaryOp::Lt => {
            if a.hi < b.lo {
                truth(true)
            } else if a.lo >= b.hi {
                truth(false)
            } else {
                unknown_bool
            }
        }
        BinaryOp::Le => {
            if a.hi <= b.lo {
                truth(true)
            } else if a.lo > b.hi {
                truth(false)
            } else {
                unknown_bool
            }
        }
        BinaryOp::Eq | BinaryOp::Ne => {
            let disjoint = a.hi < b.lo || b.hi < a.lo;
            if disjoint {
                truth(op == BinaryOp::Ne)
            } else if a.lo == a.hi && b.lo == b.hi {
                truth((op == BinaryOp::Eq) == (a.lo == b.lo))
            } else {
                unknown_bool
            }
        }
        BinaryOp::And | BinaryOp::Or => {
            let sure = |i: Interval| {
                if !i.contains(0.0) {
                    Some(true)
                } else if i.lo == 0.0 && i.hi == 0.0 {
                    Some(false)
                } else {
                    None
                }
            };
            match (op, sure(a), sure(b)) {
                (BinaryOp::And, Some(false), _) | (BinaryOp::And, _, Some(false)) => truth(false),
                (BinaryOp::And, Some(true), Some(true)) => truth(true),
                (BinaryOp::Or, Some(true), _) | (BinaryOp::Or, _, Some(true)) => truth(true),
                (BinaryOp::Or, Some(false), Some(false)) => truth(false),
                _ => unknown_bool,
            }
        }
    }
}

impl Tape {
    /// An interval containing every value of the tape over the box `p` (one interval per axis)
    /// at time 0.
    pub fn eval_interval(&self, p: [Interval; 3], slots: &mut Vec<Interval>) -> Interval {
        self.eval_interval_t(p, Interval::point(0.0), slots)
    }

    /// An interval containing every value of the tape over the box `p` and every time in the
    /// window `t_s` (seconds).
    ///
    /// ```
    /// use flock_compiler::interval::Interval;
    /// use flock_compiler::ir::{Axis, BinaryOp, Graph, UnaryOp};
    ///
    /// // A point moving along x at 1 m/s: |x - t|
    /// let mut g = Graph::new();
    /// let (x, t) = (g.input(Axis::X), g.input(Axis::T));
    /// let d = g.binary(BinaryOp::Sub, x, t);
    /// let d = g.unary(UnaryOp::Abs, d);
    /// let tape = g.tape(d);
    /// let at_origin = [Interval::point(0.0); 3];
    /// let v = tape.eval_interval_t(at_origin, Interval::new(1.0, 2.0), &mut Vec::new());
    /// assert!(v.contains(1.0) && v.contains(2.0) && !v.contains(0.5));
    /// ```
    pub fn eval_interval_t(
        &self,
        p: [Interval; 3],
        t_s: Interval,
        slots: &mut Vec<Interval>,
    ) -> Interval {
        let p = [p[0], p[1], p[2], t_s];
        slots.clear();
        for op in &self.ops {
            let v = self.interval_of(*op, p, slots);
            slots.push(v);
        }
        slots.last().copied().unwrap_or(EVERYTHING)
    }

    /// The interval of one instruction, given the inputs' (x, y, z, t) and those of the
    /// instructions before it.
    #[inline]
    fn interval_of(&self, op: TapeOp, p: [Interval; 4], slots: &[Interval]) -> Interval {
        match op {
            TapeOp::Input(Axis::X) => p[0],
            TapeOp::Input(Axis::Y) => p[1],
            TapeOp::Input(Axis::Z) => p[2],
            TapeOp::Input(Axis::T) => p[3],
            TapeOp::Const(c) => Interval::point(c),
            TapeOp::Unary(op, a) => unary(op, slots[a as usize]),
            TapeOp::Binary(op, a, b) => binary(op, slots[a as usize], slots[b as usize]),
            TapeOp::Select(c, a, b) => {
                let c = slots[c as usize];
                if !c.contains(0.0) {
                    slots[a as usize]
                } else if c.lo == 0.0 && c.hi == 0.0 {
                    slots[b as usize]
                } else {
                    slots[a as usize].hull(slots[b as usize])
                }
            }
        }
    }
}

/// Scratch space for [`Tape::choices`], reused from box to box: each instruction's interval
/// over the box, a bound on how far its `f32` value (what the native kernels compute) can be
/// from its exact value, and its [facts](facts_of).
#[derive(Clone, Debug, Default)]
pub struct ChoiceScratch {
    intervals: Vec<Interval>,
    errors: Vec<f64>,
    facts: Vec<u8>,
}

impl ChoiceScratch {
    /// The interval of the tape's result over the box of the last [`Tape::choices`] pass.
    pub fn result(&self) -> Option<Interval> {
        self.intervals.last().copied()
    }

    /// The bound on how far the result's `f32` value (what the native kernels compute) can be
    /// from its exact value, over the box of the last [`Tape::choices`] pass; infinite where
    /// the kernels may give NaN.
    pub fn result_f32_error(&self) -> Option<f64> {
        self.errors.last().copied()
    }
}

/// A fact about an instruction: its `f32` value is never negative, whatever the rounding (a
/// square, an `abs`, a sum of such): its `sqrt` is never NaN.
const NON_NEGATIVE: u8 = 1 << 3;

/// The relative rounding error of one `f32` operation: half an ulp, 2^-24.
const F32_ROUNDING: f64 = 1.0 / 16_777_216.0;

/// The error of the kernels' inlined `sin`, `cos`, `atan` and `exp`, relative, with room to
/// spare over the 2-3 ulp that `jit/math.rs` states.
const APPROXIMATION: f64 = 8.0 * F32_ROUNDING;

/// `sin` and `cos` reduce their argument exactly below about 2^15 x pi/2; past that their
/// error is not tracked.
const MAX_REDUCED_ARGUMENT: f64 = 5.0e4;

/// A result that is one value over a box becomes that constant only if the kernel's value is
/// within this much of it, relative to the result's and the operands' magnitudes (or 1):
/// rounding passes, the error of a jump does not.
const CONSTANT_TOLERANCE: f64 = 1e-4;

/// The larger absolute value of an interval's ends.
fn magnitude(i: Interval) -> f64 {
    i.lo.abs().max(i.hi.abs())
}

/// `i` grown by `by` at both ends (everything if `by` is infinite).
fn widen(i: Interval, by: f64) -> Interval {
    if by == 0.0 {
        i
    } else {
        Interval::new(i.lo - by, i.hi + by)
    }
}

/// How far the interval is from zero (0 if it holds zero).
fn distance_to_zero(i: Interval) -> f64 {
    if i.contains(0.0) {
        0.0
    } else {
        i.lo.abs().min(i.hi.abs())
    }
}

/// The smaller of an error bound `tracked` and the width `range` of the values an operation
/// can take, if its operands' errors (`inputs`) are finite: an operand that may be NaN or
/// infinite makes the result unbounded whatever its range.
fn bounded(tracked: f64, inputs: f64, range: f64) -> f64 {
    if inputs.is_finite() {
        tracked.min(range)
    } else {
        f64::INFINITY
    }
}

/// `i` grown by two `f32` roundings of its magnitude: the kernel's own quotient.
fn widen_relative(i: Interval) -> Interval {
    widen(i, 2.0 * F32_ROUNDING * magnitude(i))
}

/// What holds of an instruction whatever the box, given its operands' facts: the coordinates
/// it depends on (bits 0, 1, 2 for x, y, z) and whether it is [`NON_NEGATIVE`].
fn facts_of(op: TapeOp, facts: &[u8]) -> u8 {
    const AXES: u8 = 0b111;
    let f = |i: u32| facts[i as usize];
    let sure = |i: u32| f(i) & NON_NEGATIVE != 0;
    let (axes, non_negative) = match op {
        // The time is one value over a box: nothing that depends on it alone varies there.
        TapeOp::Input(axis) => (axis.coordinate().map_or(0, |i| 1 << i), false),
        TapeOp::Const(c) => (0, c >= 0.0),
        TapeOp::Unary(u, x) => (
            f(x) & AXES,
            matches!(u, UnaryOp::Abs | UnaryOp::Square) || (u == UnaryOp::Sqrt && sure(x)),
        ),
        TapeOp::Binary(b, x, y) => (
            (f(x) | f(y)) & AXES,
            match b {
                BinaryOp::Add | BinaryOp::Mul | BinaryOp::Min => sure(x) && sure(y),
                BinaryOp::Max => sure(x) || sure(y),
                _ => false,
            },
        ),
        TapeOp::Select(c, x, y) => ((f(c) | f(x) | f(y)) & AXES, sure(x) && sure(y)),
    };
    axes | if non_negative { NON_NEGATIVE } else { 0 }
}

/// What interval evaluation over a box settled about one instruction of a tape: over the
/// whole box, the instruction's result is one of its operands, or a constant. See
/// [`Tape::choices`] and [`Tape::simplify`].
#[derive(Clone, Copy, PartialEq, Eq, Hash, Debug)]
pub enum Choice {
    /// Nothing settled: the instruction stays.
    Keep,
    /// The result is the first operand (`min`/`max` whose first operand always wins, `abs` of
    /// a non-negative value, `select` whose condition is never zero).
    First,
    /// The result is the second operand (`min`/`max`), or the third (`select` whose condition
    /// is always zero).
    Second,
    /// `abs` of a non-positive value: the negated operand.
    Negate,
    /// The result is this constant (its bit pattern), e.g. a product with a factor that is
    /// always zero.
    Const(u64),
    /// The result is the value of this earlier slot: `sqrt(x * x)` of a non-negative `x`.
    Slot(u32),
}

impl Tape {
    /// Evaluates the tape over the box `p` with interval arithmetic and records in `choices`
    /// (one per instruction) which instructions the box settles: a `min` or `max` whose one
    /// operand's interval lies wholly on the winning side of the other's, `abs` of a value of
    /// one sign, `select` with a known condition, and finite results that are one value (unless
    /// only because a coordinate is one value over the box).
    ///
    /// The native kernels compute in `f32`, so beside each interval the pass keeps a bound on
    /// how far the `f32` value can be from the exact one (see [`ChoiceScratch`]). Decisions
    /// that jump (a `select`, a comparison, `floor`, `sign`...) are settled only when they
    /// hold for every value within that bound, so that a comparison of `x` with `0.7` at the
    /// grid point `f32(0.7)` is not settled by the exact `0.7`; nor where a value may be NaN
    /// (`sqrt` or `ln` of a partly negative interval, `0 * inf`).
    ///
    /// A dynamic tape is settled at time 0, where the grid evaluates it; to prune one at
    /// another instant, prune [`Tape::at_time`].
    ///
    /// [`Tape::simplify`] turns the choices into a shorter tape that gives, at every point of
    /// the box, the value of this one, except for differences within this tape's own `f32`
    /// error (a `min` or `max` whose losing side would win by a rounding error; a smooth union
    /// whose one side always wins, where `x - (x - y)` becomes `y`), the sign of a zero (`abs`
    /// of an interval `[0, hi]` is its operand), and NaN in a branch that is cut away.
    pub fn choices(
        &self,
        p: [Interval; 3],
        scratch: &mut ChoiceScratch,
        choices: &mut Vec<Choice>,
    ) {
        choices.clear();
        choices.resize(self.ops.len(), Choice::Keep);
        self.choices_with(p, scratch, |i, c| choices[i] = c);
    }

    /// [`Tape::choices`] in one pass, calling `settled(index, choice)` for each instruction
    /// that is not [`Choice::Keep`], in order.
    pub fn choices_with(
        &self,
        p: [Interval; 3],
        scratch: &mut ChoiceScratch,
        mut settled: impl FnMut(usize, Choice),
    ) {
        // A coordinate that is one value over the box makes whatever depends on it a
        // constant; settling those would bake the coordinate into the tape (a new tape per
        // row of a flat grid) and gain nothing the box kernel's hoisting does not.
        let point_axes = (0..3)
            .filter(|&a| p[a].lo == p[a].hi)
            .fold(0u8, |m, a| m | 1 << a);
        // A dynamic tape is pruned at time 0, the time its grid kernels run at.
        let p4 = [p[0], p[1], p[2], Interval::point(0.0)];
        let ChoiceScratch {
            intervals,
            errors,
            facts,
        } = scratch;
        intervals.clear();
        errors.clear();
        facts.clear();
        for (i, op) in self.ops.iter().enumerate() {
            let (v, e) = self.interval_and_error_of(*op, p4, intervals, errors, facts);
            intervals.push(v);
            errors.push(e);
            facts.push(facts_of(*op, facts));
            let c = self.settle(*op, intervals, errors, facts[i] & point_axes == 0);
            if c != Choice::Keep {
                settled(i, c);
            }
        }
    }

    /// The interval of one instruction over the box, and a bound on how far its `f32` value
    /// can be from its exact one, given those of the instructions before it. Operations that
    /// `f32` computes exactly from its operands and that jump (comparisons, `floor`,
    /// `select`...) are evaluated again on their operands' intervals widened by their error
    /// bounds: that result holds both values, and its width bounds the error.
    fn interval_and_error_of(
        &self,
        op: TapeOp,
        p: [Interval; 4],
        intervals: &[Interval],
        errors: &[f64],
        facts: &[u8],
    ) -> (Interval, f64) {
        let exact = self.interval_of(op, p, intervals);
        let e = |a: u32| errors[a as usize];
        let m = |a: u32| magnitude(intervals[a as usize]);
        let widened = |a: u32| widen(intervals[a as usize], e(a));
        let rounding = F32_ROUNDING * magnitude(exact);
        // Both the exact and the kernel's value lie in `w`, the result on widened operands.
        let jumps = |w: Interval| (exact, w.hi - w.lo);
        let (v, error) = match op {
            TapeOp::Input(_) => (exact, 0.0),
            TapeOp::Const(c) => (exact, (c - f64::from(c as f32)).abs()),
            TapeOp::Unary(UnaryOp::Neg | UnaryOp::Abs, a) => (exact, e(a)),
            TapeOp::Unary(UnaryOp::Square, a) => (exact, (2.0 * m(a) + e(a)) * e(a) + rounding),
            TapeOp::Unary(UnaryOp::Sqrt, a)
                if intervals[a as usize].lo - e(a) >= 0.0
                    || facts[a as usize] & NON_NEGATIVE != 0 =>
            {
                {
                    // |sqrt(u) - sqrt(v)| <= sqrt(|u - v|), and <= |u - v| / (2 sqrt(lo)) away
                    // from 0.
                    let lo = (intervals[a as usize].lo - e(a)).max(0.0);
                    (exact, e(a).sqrt().min(e(a) / (2.0 * lo.sqrt())) + rounding)
                }
            }
            TapeOp::Unary(UnaryOp::Sin | UnaryOp::Cos | UnaryOp::Atan, a) => {
                // Past the range reduction, only the range is known: [-1, 1] (atan: +-pi/2).
                let tracked = if m(a) < MAX_REDUCED_ARGUMENT {
                    e(a) + APPROXIMATION * m(a).max(1.0)
                } else {
                    f64::INFINITY
                };
                (exact, bounded(tracked, e(a), PI))
            }
            TapeOp::Unary(UnaryOp::Exp, a) => {
                (exact, magnitude(exact) * (e(a).exp_m1() + APPROXIMATION))
            }
            TapeOp::Unary(
                u
                @ (UnaryOp::Floor | UnaryOp::Ceil | UnaryOp::Round | UnaryOp::Sign | UnaryOp::Not),
                a,
            ) => jumps(unary(u, widened(a))),
            TapeOp::Binary(BinaryOp::Add | BinaryOp::Sub, a, b) => (exact, e(a) + e(b) + rounding),
            TapeOp::Binary(BinaryOp::Mul, a, b) => {
                (exact, e(a) * m(b) + e(b) * m(a) + e(a) * e(b) + rounding)
            }
            TapeOp::Binary(BinaryOp::Div, a, b) => {
                let b_iv = intervals[b as usize];
                let smallest = if b_iv.contains(0.0) {
                    0.0
                } else {
                    b_iv.lo.abs().min(b_iv.hi.abs()) - e(b)
                };
                if smallest > 0.0 {
                    (
                        exact,
                        (e(a) + magnitude(exact) * e(b)) / smallest + rounding,
                    )
                } else {
                    (exact, f64::INFINITY)
                }
            }
            TapeOp::Binary(BinaryOp::Min | BinaryOp::Max, a, b) => (exact, e(a).max(e(b))),
            TapeOp::Binary(
                o @ (BinaryOp::Lt
                | BinaryOp::Le
                | BinaryOp::Eq
                | BinaryOp::Ne
                | BinaryOp::And
                | BinaryOp::Or),
                a,
                b,
            ) => jumps(binary(o, widened(a), widened(b))),
            TapeOp::Select(c, a, b) => {
                let c = widened(c);
                if !c.contains(0.0) {
                    (exact, e(a))
                } else if c.lo == 0.0 && c.hi == 0.0 {
                    (exact, e(b))
                } else {
                    jumps(widened(a).hull(widened(b)))
                }
            }
            TapeOp::Unary(UnaryOp::Ln, a) if intervals[a as usize].lo - e(a) > 0.0 => (
                exact,
                e(a) / (intervals[a as usize].lo - e(a))
                    + APPROXIMATION * magnitude(exact).max(1.0),
            ),
            TapeOp::Unary(UnaryOp::Asin | UnaryOp::Acos, a) if m(a) + e(a) < 1.0 => (
                exact,
                e(a) / (1.0 - (m(a) + e(a)).powi(2)).sqrt()
                    + APPROXIMATION * magnitude(exact).max(1.0),
            ),
            // atan2(y, x) jumps by 2 pi across its cut (x <= 0, y = 0) and has no limit at the
            // origin; elsewhere it changes by at most 1 / r per unit of y or x.
            TapeOp::Binary(BinaryOp::Atan2, y, x) => {
                let (wy, wx) = (widened(y), widened(x));
                let r_min = distance_to_zero(wy).hypot(distance_to_zero(wx));
                let tracked = if (wx.lo <= 0.0 && wy.contains(0.0)) || r_min == 0.0 {
                    f64::INFINITY
                } else {
                    (e(y) + e(x)) / r_min + APPROXIMATION * PI
                };
                (
                    exact,
                    bounded(tracked, e(y) + e(x), 2.0 * PI * (1.0 + APPROXIMATION)),
                )
            }
            // a - b floor(a / b) jumps where a / b crosses a whole number; in a box where the
            // kernel's quotient cannot, the floor is one number k and the rest is arithmetic.
            TapeOp::Binary(BinaryOp::Mod, a, b) => {
                let (wa, wb) = (widened(a), widened(b));
                let quotient = if wb.contains(0.0) {
                    EVERYTHING
                } else {
                    widen_relative(mul(wa, Interval::new(1.0 / wb.hi, 1.0 / wb.lo)))
                };
                let k = quotient.lo.floor();
                let tracked = if quotient.lo.is_finite() && quotient.hi.floor() == k {
                    e(a) + k.abs() * e(b)
                        + 2.0 * F32_ROUNDING * (magnitude(wb) * k.abs() + magnitude(exact))
                } else {
                    f64::INFINITY
                };
                // Both results lie between 0 and b (the kernel's a rounding error past).
                let range = if wb.contains(0.0) {
                    f64::INFINITY
                } else {
                    2.0 * magnitude(wb)
                };
                (exact, bounded(tracked, e(a) + e(b), range))
            }
            // Out of their domain, past the range reduction, or not tracked (`tan`, `pow`): no
            // bound.
            _ => (exact, f64::INFINITY),
        };
        // A value past f32's range overflows; NaN anywhere means no bound.
        if magnitude(v) > f64::from(f32::MAX) || error.is_nan() {
            (v, f64::INFINITY)
        } else {
            (v, error)
        }
    }

    /// What the intervals and error bounds (up to and including `op`'s own, the last) settle
    /// about `op`; a constant result only if `may_be_constant` and its error is bounded.
    #[inline]
    fn settle(
        &self,
        op: TapeOp,
        intervals: &[Interval],
        errors: &[f64],
        may_be_constant: bool,
    ) -> Choice {
        let s = |a: u32| intervals[a as usize];
        let settled = match op {
            TapeOp::Input(_) | TapeOp::Const(_) => return Choice::Keep,
            TapeOp::Binary(BinaryOp::Min, a, b) => {
                if s(a).hi <= s(b).lo {
                    Choice::First
                } else if s(b).hi <= s(a).lo {
                    Choice::Second
                } else {
                    Choice::Keep
                }
            }
            TapeOp::Binary(BinaryOp::Max, a, b) => {
                if s(a).lo >= s(b).hi {
                    Choice::First
                } else if s(b).lo >= s(a).hi {
                    Choice::Second
                } else {
                    Choice::Keep
                }
            }
            // `-x` where x may be +0 would be -0 where `abs` gives +0 (and `1 / abs(x)` -inf
            // instead of +inf), so a negation needs a negative interval.
            TapeOp::Unary(UnaryOp::Abs, a) => {
                if s(a).lo >= 0.0 {
                    Choice::First
                } else if s(a).hi < 0.0 {
                    Choice::Negate
                } else {
                    Choice::Keep
                }
            }
            TapeOp::Select(c, _, _) => {
                let c = widen(s(c), errors[c as usize]);
                if !c.contains(0.0) {
                    Choice::First
                } else if c.lo == 0.0 && c.hi == 0.0 {
                    Choice::Second
                } else {
                    Choice::Keep
                }
            }
            TapeOp::Unary(UnaryOp::Sqrt, a) => match self.ops[a as usize] {
                // sqrt(x * x) is x exactly for x >= 0, unless x * x overflows or is
                // subnormal (then the two differ by less than 1e-19).
                TapeOp::Unary(UnaryOp::Square, x) if s(x).lo >= 0.0 && s(x).hi < 1e18 => {
                    Choice::Slot(x)
                }
                _ => Choice::Keep,
            },
            _ => Choice::Keep,
        };
        let last = intervals.len() - 1;
        let (v, error) = (intervals[last], errors[last]);
        // The constant is as far from the kernel's value as the kernel's value is from the
        // exact one: only rounding, relative to the values that go in, is let through; an
        // error of a jump (a comparison the kernel may decide the other way) or an unbounded
        // one (NaN) is not.
        let inputs = match op {
            TapeOp::Unary(_, a) => magnitude(s(a)),
            TapeOp::Binary(_, a, b) => magnitude(s(a)).max(magnitude(s(b))),
            TapeOp::Select(c, a, b) => magnitude(s(c)).max(magnitude(s(a)).max(magnitude(s(b)))),
            TapeOp::Input(_) | TapeOp::Const(_) => 0.0,
        };
        let rounding_only = error <= CONSTANT_TOLERANCE * inputs.max(v.lo.abs()).max(1.0);
        if settled == Choice::Keep
            && may_be_constant
            && v.lo == v.hi
            && v.lo.is_finite()
            && rounding_only
        {
            Choice::Const(v.lo.to_bits())
        } else {
            settled
        }
    }

    /// The tape with the `choices` of [`Tape::choices`] applied, folded and with dead
    /// instructions removed. Never longer than `self`.
    ///
    /// ```
    /// use flock_compiler::interval::{ChoiceScratch, Interval};
    /// use flock_compiler::ir::{Axis, BinaryOp, Graph, UnaryOp};
    ///
    /// // Two spheres of radius 1, at x = -2 and x = 2.
    /// let mut g = Graph::new();
    /// let (x, y, z) = (g.input(Axis::X), g.input(Axis::Y), g.input(Axis::Z));
    /// let sphere = |g: &mut Graph, cx: f64| {
    ///     let c = g.constant(cx);
    ///     let dx = g.binary(BinaryOp::Sub, x, c);
    ///     let (dx2, y2, z2) = (g.unary(UnaryOp::Square, dx), g.unary(UnaryOp::Square, y), g.unary(UnaryOp::Square, z));
    ///     let s = g.binary(BinaryOp::Add, dx2, y2);
    ///     let s = g.binary(BinaryOp::Add, s, z2);
    ///     let r = g.unary(UnaryOp::Sqrt, s);
    ///     let one = g.constant(1.0);
    ///     g.binary(BinaryOp::Sub, r, one)
    /// };
    /// let (left, right) = (sphere(&mut g, -2.0), sphere(&mut g, 2.0));
    /// let both = g.binary(BinaryOp::Min, left, right);
    /// let tape = g.tape(both);
    ///
    /// // In the box around the left sphere only the left sphere counts.
    /// let region = [Interval::new(-3.0, -1.0), Interval::new(-1.0, 1.0), Interval::new(-1.0, 1.0)];
    /// let (mut scratch, mut choices) = (ChoiceScratch::default(), Vec::new());
    /// tape.choices(region, &mut scratch, &mut choices);
    /// let pruned = tape.simplify(&choices);
    /// assert!(pruned.len() < tape.len());
    /// assert_eq!(pruned.eval([-2.5, 0.0, 0.0]), tape.eval([-2.5, 0.0, 0.0]));
    /// ```
    pub fn simplify(&self, choices: &[Choice]) -> Tape {
        let mut g = Graph::new();
        let mut node_of: Vec<NodeId> = Vec::with_capacity(self.ops.len());
        for (i, op) in self.ops.iter().enumerate() {
            let n = |a: u32| node_of[a as usize];
            let choice = choices.get(i).copied().unwrap_or(Choice::Keep);
            let id = match (choice, *op) {
                (Choice::Const(bits), _) => g.constant(f64::from_bits(bits)),
                (Choice::Slot(x), _) => n(x),
                // `x + (y - x)` and `x - (x - y)` are `y` up to rounding, `x - (y + x)` is
                // `-y`: a smooth union, intersection or difference whose one side always wins
                // (blend factor 1) leaves these behind, and the other side need not be
                // computed.
                (_, TapeOp::Binary(op @ (BinaryOp::Add | BinaryOp::Sub), a, b)) => {
                    let (na, nb) = (n(a), n(b));
                    match (op, g.node(na), g.node(nb)) {
                        (BinaryOp::Add, _, Node::Binary(BinaryOp::Sub, y, x)) if x == na => y,
                        (BinaryOp::Add, Node::Binary(BinaryOp::Sub, y, x), _) if x == nb => y,
                        (BinaryOp::Sub, _, Node::Binary(BinaryOp::Sub, x, y)) if x == na => y,
                        (BinaryOp::Sub, _, Node::Binary(BinaryOp::Add, u, v)) if u == na => {
                            g.unary(UnaryOp::Neg, v)
                        }
                        (BinaryOp::Sub, _, Node::Binary(BinaryOp::Add, u, v)) if v == na => {
                            g.unary(UnaryOp::Neg, u)
                        }
                        _ => g.binary(op, na, nb),
                    }
                }
                (Choice::First, TapeOp::Unary(_, a) | TapeOp::Binary(_, a, _)) => n(a),
                (Choice::First, TapeOp::Select(_, a, _)) => n(a),
                (Choice::Second, TapeOp::Binary(_, _, b) | TapeOp::Select(_, _, b)) => n(b),
                (Choice::Negate, TapeOp::Unary(_, a)) => g.unary(UnaryOp::Neg, n(a)),
                (_, TapeOp::Input(axis)) => g.input(axis),
                (_, TapeOp::Const(c)) => g.constant(c),
                (_, TapeOp::Unary(op, a)) => g.unary(op, n(a)),
                (_, TapeOp::Binary(op, a, b)) => g.binary(op, n(a), n(b)),
                (_, TapeOp::Select(c, a, b)) => g.select(n(c), n(a), n(b)),
            };
            node_of.push(id);
        }
        match node_of.last() {
            Some(&root) => g.tape(root),
            None => self.clone(),
        }
    }
}

/// The result of [`bounds`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Bounds {
    /// The solid lies within this box (`min`, `max`).
    Finite {
        /// Smallest corner.
        min: [f64; 3],
        /// Largest corner.
        max: [f64; 3],
    },
    /// The solid reaches the edge of the search box: the shape is unbounded (a bare plane,
    /// cylinder or slab), or larger than the flight volume.
    Unbounded {
        /// The part of the search box the solid may occupy.
        min: [f64; 3],
        /// Largest corner of that part.
        max: [f64; 3],
    },
    /// No point of the search box is inside the shape.
    Empty,
    /// The search was abandoned: it would evaluate more than `work_limit` tape instructions
    /// (a tape of hundreds of thousands of instructions, from a long `sum` inside a shape
    /// function, say). Nothing is known of the bounds.
    TooCostly {
        /// The budget, in tape instructions evaluated ([`MAX_BOUNDS_WORK`]).
        work_limit: u64,
        /// The tape's length.
        tape_len: usize,
    },
}

/// The most tape instructions one [`bounds`] search evaluates before it gives up with
/// [`Bounds::TooCostly`]: seconds of work. The library shapes need at most 18 % of it (the
/// spring, 179 million over both passes of [`shape_bounds`]), the FlockGPT corpus at most 8 %.
pub const MAX_BOUNDS_WORK: u64 = 1_000_000_000;

/// The smallest axis-aligned box (up to `cell_m`) that contains every point of the search box
/// where the distance is at most zero, by interval subdivision.
///
/// ```
/// use flock_compiler::interval::{bounds, Bounds};
/// use flock_compiler::ir::{Axis, BinaryOp, Graph, UnaryOp};
///
/// let mut g = Graph::new();
/// let (x, y, z) = (g.input(Axis::X), g.input(Axis::Y), g.input(Axis::Z));
/// let (x2, y2, z2) = (g.unary(UnaryOp::Square, x), g.unary(UnaryOp::Square, y), g.unary(UnaryOp::Square, z));
/// let s = g.binary(BinaryOp::Add, x2, y2);
/// let s = g.binary(BinaryOp::Add, s, z2);
/// let r = g.unary(UnaryOp::Sqrt, s);
/// let one = g.constant(1.0);
/// let d = g.binary(BinaryOp::Sub, r, one);
/// let Bounds::Finite { min, max } = bounds(&g.tape(d), [-10.0; 3], [10.0; 3], 0.01) else { panic!() };
/// assert!((max[0] - 1.0).abs() < 0.02 && (min[2] + 1.0).abs() < 0.02);
/// ```
pub fn bounds(tape: &Tape, search_min: [f64; 3], search_max: [f64; 3], cell_m: f64) -> Bounds {
    bounds_in(tape, None, search_min, search_max, cell_m)
}

/// [`bounds`] over a time window: the smallest box (up to `cell_m`) that contains every point
/// of the search box where the distance is at most zero at some time in `window_s` (seconds),
/// so a box that holds a moving shape throughout the window.
///
/// ```
/// use flock_compiler::interval::{Bounds, Interval, bounds_over_time};
/// use flock_compiler::ir::{Axis, BinaryOp, Graph, UnaryOp};
///
/// // A slab of half-width 0.5 around x = t: |x - t| - 0.5
/// let mut g = Graph::new();
/// let (x, y, z, t) = (g.input(Axis::X), g.input(Axis::Y), g.input(Axis::Z), g.input(Axis::T));
/// let dx = g.binary(BinaryOp::Sub, x, t);
/// let ax = g.unary(UnaryOp::Abs, dx);
/// let half = g.constant(0.5);
/// let slab = g.binary(BinaryOp::Sub, ax, half);
/// // Cut to a cube of half-size 1 in y and z: max(slab, |y| - 1, |z| - 1)
/// let (ay, az) = (g.unary(UnaryOp::Abs, y), g.unary(UnaryOp::Abs, z));
/// let one = g.constant(1.0);
/// let (cy, cz) = (g.binary(BinaryOp::Sub, ay, one), g.binary(BinaryOp::Sub, az, one));
/// let d = g.binary(BinaryOp::Max, slab, cy);
/// let d = g.binary(BinaryOp::Max, d, cz);
/// let tape = g.tape(d);
/// let window = Interval::new(0.0, 3.0);
/// let Bounds::Finite { min, max } = bounds_over_time(&tape, window, [-10.0; 3], [10.0; 3], 0.01)
/// else {
///     panic!()
/// };
/// // It sweeps from x = -0.5 to 3.5 (a few cells looser: intervals over a window are wider).
/// assert!(min[0] <= -0.5 && min[0] > -0.6 && max[0] >= 3.5 && max[0] < 3.6, "{min:?} {max:?}");
/// ```
pub fn bounds_over_time(
    tape: &Tape,
    window_s: Interval,
    search_min: [f64; 3],
    search_max: [f64; 3],
    cell_m: f64,
) -> Bounds {
    bounds_in(tape, Some(window_s), search_min, search_max, cell_m)
}

/// [`bounds`] at time 0 (`window_s` `None`: the static search, evaluating the centre of a box
/// at one point) or over a window.
fn bounds_in(
    tape: &Tape,
    window_s: Option<Interval>,
    search_min: [f64; 3],
    search_max: [f64; 3],
    cell_m: f64,
) -> Bounds {
    const LIPSCHITZ: f64 = 2.0;
    let mut slots = Vec::with_capacity(tape.len());
    let mut point_slots = Vec::with_capacity(tape.len());
    let mut boxes = vec![(search_min, search_max)];
    let size = (0..3)
        .map(|i| search_max[i] - search_min[i])
        .fold(0.0, f64::max);
    let cell_m = cell_m.max(size * 1e-6);
    // Keep boxes that may hold solid; split the largest boxes until they are small. The number
    // of boxes is capped so that a pathological shape cannot run away.
    const MAX_BOXES: usize = 200_000;
    // Each box costs an interval and a point evaluation of the tape.
    let work_per_box = 2 * tape.len().max(1) as u64;
    let mut work = 0u64;
    loop {
        let mut next = Vec::with_capacity(boxes.len() * 8);
        let mut split_any = false;
        for (lo, hi) in boxes {
            work += work_per_box;
            if work > MAX_BOUNDS_WORK {
                return Bounds::TooCostly {
                    work_limit: MAX_BOUNDS_WORK,
                    tape_len: tape.len(),
                };
            }
            let region = [
                Interval::new(lo[0], hi[0]),
                Interval::new(lo[1], hi[1]),
                Interval::new(lo[2], hi[2]),
            ];
            let iv = match window_s {
                None => tape.eval_interval(region, &mut slots),
                Some(w) => tape.eval_interval_t(region, w, &mut slots),
            };
            if iv.lo > 0.0 {
                continue;
            }
            // Intervals are loose for formulas that multiply by a sign (exact capped cones and
            // cylinders); a signed distance also bounds how far the surface can be from a
            // sample. Distances of operators such as `twist` or non-uniform `scale` may change
            // faster than 1 per metre, so the test allows a Lipschitz constant of 2.
            let center = [
                0.5 * (lo[0] + hi[0]),
                0.5 * (lo[1] + hi[1]),
                0.5 * (lo[2] + hi[2]),
            ];
            let half_diagonal = 0.5
                * ((hi[0] - lo[0]).powi(2) + (hi[1] - lo[1]).powi(2) + (hi[2] - lo[2]).powi(2))
                    .sqrt();
            // Over a window, the least distance at the centre over the whole window.
            let d = match window_s {
                None => tape.eval_into(center, &mut point_slots),
                Some(w) => {
                    tape.eval_interval_t(center.map(Interval::point), w, &mut slots)
                        .lo
                }
            };
            if d.is_finite() && d > LIPSCHITZ * half_diagonal {
                continue;
            }
            let extent = (0..3).map(|i| hi[i] - lo[i]).fold(0.0, f64::max);
            // A box entirely inside needs no splitting either: it is solid throughout.
            if extent <= cell_m || iv.hi <= 0.0 || next.len() > MAX_BOXES {
                next.push((lo, hi));
                continue;
            }
            split_any = true;
            let mid = [
                0.5 * (lo[0] + hi[0]),
                0.5 * (lo[1] + hi[1]),
                0.5 * (lo[2] + hi[2]),
            ];
            for corner in 0..8 {
                let mut a = lo;
                let mut b = mid;
                for axis in 0..3 {
                    if corner & (1 << axis) != 0 {
                        a[axis] = mid[axis];
                        b[axis] = hi[axis];
                    }
                }
                next.push((a, b));
            }
        }
        boxes = next;
        if !split_any || boxes.is_empty() {
            break;
        }
    }
    if boxes.is_empty() {
        return Bounds::Empty;
    }
    let mut min = [f64::INFINITY; 3];
    let mut max = [f64::NEG_INFINITY; 3];
    for (lo, hi) in &boxes {
        for i in 0..3 {
            min[i] = min[i].min(lo[i]);
            max[i] = max[i].max(hi[i]);
        }
    }
    let touches =
        (0..3).any(|i| min[i] <= search_min[i] + 1e-12 || max[i] >= search_max[i] - 1e-12);
    if touches {
        Bounds::Unbounded { min, max }
    } else {
        Bounds::Finite { min, max }
    }
}

/// The bounds of a shape within a search volume: the outer box of
/// [`crate::bounds::shape_bounds`], which also says how tight it is.
pub fn shape_bounds(tape: &Tape, search_min: [f64; 3], search_max: [f64; 3]) -> Bounds {
    crate::bounds::shape_bounds(tape, search_min, search_max).bounds
}

/// A point of the box `min..max` where the tape's value is not finite (NaN or infinite), found
/// on a regular grid of `side`³ points, if there is one. The grid is made coarser where a long
/// tape would take more than a tenth of [`MAX_BOUNDS_WORK`].
pub fn find_non_finite(
    tape: &Tape,
    min: [f64; 3],
    max: [f64; 3],
    side: usize,
) -> Option<([f64; 3], f64)> {
    let affordable = MAX_BOUNDS_WORK / 10 / tape.len().max(1) as u64;
    let mut side = side.max(2);
    while side > 2 && (side as u64).pow(3) > affordable {
        side -= 1;
    }
    let mut slots = Vec::with_capacity(tape.len());
    for i in 0..side {
        for j in 0..side {
            for k in 0..side {
                let t =
                    |v: usize, a: usize| min[a] + (max[a] - min[a]) * v as f64 / (side - 1) as f64;
                let p = [t(i, 0), t(j, 1), t(k, 2)];
                let d = tape.eval_into(p, &mut slots);
                if !d.is_finite() {
                    return Some((p, d));
                }
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn intervals_contain_samples() {
        for op in [
            UnaryOp::Sin,
            UnaryOp::Cos,
            UnaryOp::Tan,
            UnaryOp::Atan,
            UnaryOp::Exp,
            UnaryOp::Square,
            UnaryOp::Abs,
            UnaryOp::Round,
        ] {
            for (lo, hi) in [(-1.0, 0.5), (0.2, 3.7), (-7.0, -2.0), (1.4, 1.8)] {
                let iv = unary(op, Interval::new(lo, hi));
                for i in 0..=100 {
                    let x = lo + (hi - lo) * i as f64 / 100.0;
                    let v = crate::ir::eval_unary(op, x);
                    assert!(
                        v.is_nan() || (iv.lo - 1e-12 <= v && v <= iv.hi + 1e-12),
                        "{op:?} on [{lo}, {hi}] = {iv:?} misses {v} at {x}"
                    );
                }
            }
        }
    }

    #[test]
    fn unbounded_and_empty_shapes() {
        let mut g = Graph::new();
        let (x, y) = (g.input(Axis::X), g.input(Axis::Y));
        let (x2, y2) = (g.unary(UnaryOp::Square, x), g.unary(UnaryOp::Square, y));
        let s = g.binary(BinaryOp::Add, x2, y2);
        let r = g.unary(UnaryOp::Sqrt, s);
        let half = g.constant(0.5);
        let cylinder = g.binary(BinaryOp::Sub, r, half);
        assert!(matches!(
            bounds(&g.tape(cylinder), [-5.0; 3], [5.0; 3], 0.05),
            Bounds::Unbounded { .. }
        ));
        let one = g.constant(1.0);
        let nothing = g.binary(BinaryOp::Add, r, one);
        assert_eq!(
            bounds(&g.tape(nothing), [-5.0; 3], [5.0; 3], 0.05),
            Bounds::Empty
        );
    }
}
