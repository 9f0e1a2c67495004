//! The JIT against the reference interpreter (`Tape::eval`, `Tape::eval_grad`).
//!
//! Tolerances, checked here:
//! - arithmetic, `sqrt`, `abs`, `min`/`max`, rounding, comparisons, `select`: the `f32` kernels
//!   equal the IR's definitions evaluated in `f32` exactly (`proptest_exact_ops_match_f32`), and
//!   the interpreter in `f64` within a relative `1e-5` on the shapes (`1e-6` for one op);
//! - transcendentals: within the ulp bounds documented in `jit/math.rs`
//!   (`transcendental_error_bounds`);
//! - the batch kernels equal the scalar ones bit for bit (same instructions, four lanes);
//! - `eval_grad_f64` equals `Tape::eval_grad` to `1e-12` relative (it calls `libm` too);
//! - the box kernel equals the batch kernel bit for bit; pruned grid evaluation equals it up
//!   to rounding (`1e-5` of the largest intermediate value), where the full tape is finite.

#[path = "jit_shapes.rs"]
mod shapes;

use flock_compiler::grid::{Grid, PrunedEval};
use flock_compiler::ir::{Axis, BinaryOp, Graph, Tape, TapeOp, UnaryOp, eval_binary, eval_unary};
use flock_compiler::jit::{JitError, JitFunction, Tiers};
use proptest::prelude::*;

const UNARY: [UnaryOp; 17] = UnaryOp::ALL;

const BINARY: [BinaryOp; 15] = BinaryOp::ALL;

fn jit(tape: &Tape) -> JitFunction {
    match JitFunction::new(tape) {
        Ok(f) => f,
        Err(e) => panic!("compiling\n{tape}failed: {e}"),
    }
}

/// The quick tier on its own and the optimised tier, to check both.
fn both_tiers(tape: &Tape) -> [JitFunction; 2] {
    [Tiers::QuickOnly, Tiers::Blocking].map(|tiers| match JitFunction::with_tiers(tape, tiers) {
        Ok(f) => {
            assert_eq!(f.is_optimized(), tiers == Tiers::Blocking);
            f
        }
        Err(e) => panic!("compiling ({tiers:?})\n{tape}failed: {e}"),
    })
}

fn unary_tape(op: UnaryOp) -> Tape {
    Tape {
        ops: vec![TapeOp::Input(Axis::X), TapeOp::Unary(op, 0)],
    }
}

fn binary_tape(op: BinaryOp) -> Tape {
    Tape {
        ops: vec![
            TapeOp::Input(Axis::X),
            TapeOp::Input(Axis::Y),
            TapeOp::Binary(op, 0, 1),
        ],
    }
}

/// Deterministic pseudo-random numbers (xorshift), so failures reproduce.
struct Rng(u64);

impl Rng {
    fn next_f32(&mut self, lo: f32, hi: f32) -> f32 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        lo + (hi - lo) * ((self.0 >> 40) as f32 / (1u64 << 24) as f32)
    }
}

fn same(a: f32, b: f32) -> bool {
    a == b || (a.is_nan() && b.is_nan())
}

fn close(got: f64, want: f64, rel: f64, abs: f64) -> bool {
    if want.is_nan() || got.is_nan() {
        return want.is_nan() && got.is_nan();
    }
    if want.is_infinite() || got.is_infinite() {
        return got == want || (got - want).abs() <= rel * want.abs().max(got.abs());
    }
    (got - want).abs() <= abs.max(rel * want.abs())
}

/// Checks every kernel at `points` against the interpreter: values within `rel`/`abs`,
/// gradients within `grad_rel`/`grad_abs`; batch kernels bit-identical to the scalar ones.
fn check(tape: &Tape, points: &[[f32; 3]], rel: f64, abs: f64, grad_rel: f64, grad_abs: f64) {
    for f in both_tiers(tape) {
        check_one(&f, tape, points, [rel, abs, grad_rel, grad_abs]);
    }
}

fn check_one(f: &JitFunction, tape: &Tape, points: &[[f32; 3]], tolerances: [f64; 4]) {
    let [rel, abs, grad_rel, grad_abs] = tolerances;
    let n = points.len();
    let [xs, ys, zs] = [0, 1, 2].map(|k| points.iter().map(|p| p[k]).collect::<Vec<f32>>());
    let mut out = vec![0.0; n];
    f.eval_batch(&xs, &ys, &zs, &mut out);
    let (mut gv, mut gx, mut gy, mut gz) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    f.eval_grad_batch(&xs, &ys, &zs, &mut gv, [&mut gx, &mut gy, &mut gz]);
    for (i, p) in points.iter().enumerate() {
        let p64 = p.map(f64::from);
        let want = tape.eval(p64);
        let got = f.eval(p[0], p[1], p[2]);
        assert!(
            close(got.into(), want, rel, abs),
            "eval at {p:?}: jit {got}, interpreter {want}\n{tape}"
        );
        assert!(
            same(out[i], got),
            "eval_batch at {p:?} (#{i}): {} vs scalar {got}\n{tape}",
            out[i]
        );

        let (wv, wg) = tape.eval_grad(p64);
        let (v, g) = f.eval_grad(p[0], p[1], p[2]);
        assert!(
            same(v, got),
            "eval_grad value at {p:?}: {v} vs eval {got}\n{tape}"
        );
        for k in 0..3 {
            assert!(
                close(g[k].into(), wg[k], grad_rel, grad_abs),
                "eval_grad d{k} at {p:?}: jit {g:?}, interpreter {wg:?}\n{tape}"
            );
        }
        assert!(same(gv[i], v), "eval_grad_batch value at {p:?}");
        for (k, d) in [&gx, &gy, &gz].iter().enumerate() {
            assert!(
                same(d[i], g[k]),
                "eval_grad_batch d{k} at {p:?}: {} vs {}",
                d[i],
                g[k]
            );
        }

        let (v64, g64) = f.eval_grad_f64(p64);
        assert!(
            close(v64, wv, 1e-12, 1e-300),
            "eval_grad_f64 at {p:?}: {v64} vs {wv}\n{tape}"
        );
        for k in 0..3 {
            assert!(
                close(g64[k], wg[k], 1e-12, 1e-300),
                "eval_grad_f64 d{k} at {p:?}: {g64:?} vs {wg:?}\n{tape}"
            );
        }
    }
}

fn random_points(seed: u64, n: usize, lo: f32, hi: f32) -> Vec<[f32; 3]> {
    let mut rng = Rng(seed);
    (0..n)
        .map(|_| {
            [
                rng.next_f32(lo, hi),
                rng.next_f32(lo, hi),
                rng.next_f32(lo, hi),
            ]
        })
        .collect()
}

fn grid_points(n: usize) -> Vec<[f32; 3]> {
    let [xs, ys, zs] = shapes::grid(n);
    (0..xs.len()).map(|i| [xs[i], ys[i], zs[i]]).collect()
}

#[test]
fn shapes_match_the_interpreter() {
    // 1e-5 relative, 1e-6 absolute near the surface; gradients are unit vectors or close.
    let mut points = grid_points(11);
    points.extend(random_points(7, 1001, -2.0, 2.0));
    for (name, tape) in [
        ("sphere", shapes::sphere()),
        ("box", shapes::cube()),
        ("csg", shapes::csg()),
        ("smooth union", shapes::smooth_union()),
    ] {
        eprintln!("{name}: {} ops", tape.len());
        check(&tape, &points, 1e-5, 1e-6, 1e-4, 1e-5);
    }
}

/// Inputs for one-operand ops, within each op's domain plus a few points outside it.
fn unary_inputs(op: UnaryOp) -> Vec<f32> {
    let (lo, hi) = match op {
        UnaryOp::Asin | UnaryOp::Acos => (-1.0, 1.0),
        UnaryOp::Ln | UnaryOp::Sqrt => (1e-3, 100.0),
        UnaryOp::Exp => (-80.0, 80.0),
        UnaryOp::Sin | UnaryOp::Cos | UnaryOp::Tan => (-20.0, 20.0),
        _ => (-10.0, 10.0),
    };
    let mut rng = Rng(op as u64 + 1);
    let mut v: Vec<f32> = (0..500).map(|_| rng.next_f32(lo, hi)).collect();
    v.extend([0.0, -0.0, 0.5, -0.5, 1.5, 2.5, -2.5, 1.0, -1.0]);
    v
}

#[test]
fn every_unary_op_matches() {
    for op in UNARY {
        let tape = unary_tape(op);
        let points: Vec<[f32; 3]> = unary_inputs(op)
            .into_iter()
            .map(|x| [x, 0.0, 0.0])
            .collect();
        // Exact ops: 1e-6 relative (f32 rounding of the input and the result); approximated
        // ones: 1e-6 relative plus 2e-7 absolute (their zeros); gradients likewise, looser
        // where the derivative is itself a quotient (tan, asin, acos near +-1).
        let (rel, abs) = match op {
            UnaryOp::Tan => (2e-5, 1e-6),
            _ => (1e-6, 2e-7),
        };
        let (grad_rel, grad_abs) = match op {
            UnaryOp::Tan | UnaryOp::Asin | UnaryOp::Acos => (1e-3, 1e-5),
            _ => (2e-6, 1e-6),
        };
        check(&tape, &points, rel, abs, grad_rel, grad_abs);
    }
}

#[test]
fn every_binary_op_matches() {
    for op in BINARY {
        let tape = binary_tape(op);
        let mut points = random_points(op as u64 + 100, 500, -5.0, 5.0);
        if op == BinaryOp::Pow {
            // Positive bases with any exponent; negative bases with integer exponents.
            points = random_points(9, 300, 0.01, 4.0);
            points.extend((0..200).map(|i| [-(i as f32 % 7.0) - 0.5, (i % 9) as f32 - 4.0, 0.0]));
        }
        points.extend([
            [0.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [2.0, -3.0, 0.0],
            [-0.0, 0.0, 0.0],
        ]);
        points.extend([[3.0, 0.0, 0.0], [-7.5, 2.0, 0.0], [7.5, -2.0, 0.0]]);
        let (rel, abs) = match op {
            BinaryOp::Pow => (1e-5, 1e-7),
            BinaryOp::Mod => (1e-5, 1e-6),
            _ => (1e-6, 2e-7),
        };
        check(&tape, &points, rel, abs, 1e-4, 1e-5);
    }
}

#[test]
fn select_matches() {
    let mut g = Graph::new();
    let [x, y, z] = shapes::xyz(&mut g);
    let c = g.binary(BinaryOp::Lt, x, y);
    let s = g.select(c, y, z);
    let s2 = g.select(x, s, x); // condition is a plain value: non-zero selects
    let tape = g.tape(s2);
    let mut points = random_points(3, 500, -2.0, 2.0);
    points.extend([[0.0, 1.0, 2.0], [f32::NAN, 1.0, 2.0], [1.0, 0.0, 3.0]]);
    check(&tape, &points, 0.0, 0.0, 0.0, 0.0);
}

#[test]
fn min_max_propagate_nan() {
    for op in [BinaryOp::Min, BinaryOp::Max] {
        let f = jit(&binary_tape(op));
        for (a, b) in [
            (f32::NAN, 1.0),
            (1.0, f32::NAN),
            (f32::NAN, f32::NAN),
            (f32::NAN, -1e30),
        ] {
            assert!(f.eval(a, b, 0.0).is_nan(), "{op:?}({a}, {b})");
            let mut out = [0.0; 5];
            f.eval_batch(&[a; 5], &[b; 5], &[0.0; 5], &mut out);
            assert!(
                out.iter().all(|v| v.is_nan()),
                "{op:?} batch ({a}, {b}): {out:?}"
            );
            assert!(f.eval_grad_f64([a.into(), b.into(), 0.0]).0.is_nan());
        }
        assert_eq!(
            f.eval(1.0, 2.0, 0.0),
            if op == BinaryOp::Min { 1.0 } else { 2.0 }
        );
    }
}

#[test]
fn min_max_with_a_constant_propagate_nan() {
    // The constant-operand form is one instruction (constant first); both operand orders.
    for op in [BinaryOp::Min, BinaryOp::Max] {
        for const_first in [false, true] {
            let (a, b) = if const_first { (1, 0) } else { (0, 1) };
            let tape = Tape {
                ops: vec![
                    TapeOp::Input(Axis::X),
                    TapeOp::Const(0.5),
                    TapeOp::Binary(op, a, b),
                ],
            };
            let f = jit(&tape);
            assert!(
                f.eval(f32::NAN, 0.0, 0.0).is_nan(),
                "{op:?} const_first={const_first}"
            );
            let mut out = [0.0; 17];
            f.eval_batch(&[f32::NAN; 17], &[0.0; 17], &[0.0; 17], &mut out);
            assert!(out.iter().all(|v| v.is_nan()));
            let want = if op == BinaryOp::Min { -1.0 } else { 0.5 };
            assert_eq!(f.eval(-1.0, 0.0, 0.0), want);
        }
    }
}

#[test]
fn special_values_follow_libm() {
    let specials = [
        0.0,
        -0.0,
        1.0,
        -1.0,
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::NAN,
        1e-40,
        -1e-40,
    ];
    for op in UNARY {
        let f = jit(&unary_tape(op));
        for x in specials {
            let want = eval_unary(op, x.into()) as f32;
            let got = f.eval(x, 0.0, 0.0);
            let ok = same(got, want) || (got - want).abs() <= 2e-7 * want.abs().max(1.0);
            assert!(ok, "{op:?}({x:e}): jit {got:e}, libm {want:e}");
        }
    }
    for op in BINARY {
        let f = jit(&binary_tape(op));
        for a in specials {
            for b in specials {
                if op == BinaryOp::Mod && b.abs() < f32::MIN_POSITIVE && b != 0.0 {
                    // `a / b` overflows f32 (documented): the f32 kernel gives +-inf or NaN.
                    continue;
                }
                let want = eval_binary(op, a.into(), b.into()) as f32;
                let got = f.eval(a, b, 0.0);
                let ok = same(got, want) || (got - want).abs() <= 2e-7 * want.abs().max(1.0);
                assert!(ok, "{op:?}({a:e}, {b:e}): jit {got:e}, libm {want:e}");
            }
        }
    }
}

/// The distance in units in the last place of `want` (as an `f32`).
fn ulps(got: f32, want: f64) -> f64 {
    let w = want as f32;
    if got == w {
        return 0.0;
    }
    let exponent = ((w.abs().to_bits() >> 23) as i32 - 127).max(-126);
    let ulp = 2f64.powi(exponent - 23);
    (f64::from(got) - want).abs() / ulp
}

/// Sweeps each approximated function over a range against `libm` in `f64` and checks the
/// bounds stated in `jit/math.rs`: at most `max_ulps`, or `max_abs` absolute where the result
/// is near zero. Prints the measured maxima (`cargo test -- --nocapture`).
#[test]
fn transcendental_error_bounds() {
    type Case = (&'static str, Tape, (f32, f32), (f32, f32), f64, f64);
    let cases: Vec<Case> = vec![
        (
            "sin",
            unary_tape(UnaryOp::Sin),
            (-1000.0, 1000.0),
            (0.0, 0.0),
            3.0,
            1e-7,
        ),
        (
            "cos",
            unary_tape(UnaryOp::Cos),
            (-1000.0, 1000.0),
            (0.0, 0.0),
            3.0,
            1e-7,
        ),
        (
            "tan",
            unary_tape(UnaryOp::Tan),
            (-1.5, 1.5),
            (0.0, 0.0),
            4.0,
            0.0,
        ),
        (
            "asin",
            unary_tape(UnaryOp::Asin),
            (-1.0, 1.0),
            (0.0, 0.0),
            3.0,
            0.0,
        ),
        (
            "acos",
            unary_tape(UnaryOp::Acos),
            (-1.0, 1.0),
            (0.0, 0.0),
            3.0,
            0.0,
        ),
        (
            "atan",
            unary_tape(UnaryOp::Atan),
            (-100.0, 100.0),
            (0.0, 0.0),
            3.0,
            0.0,
        ),
        (
            "exp",
            unary_tape(UnaryOp::Exp),
            (-87.0, 88.0),
            (0.0, 0.0),
            3.0,
            0.0,
        ),
        (
            "ln",
            unary_tape(UnaryOp::Ln),
            (1e-30, 1000.0),
            (0.0, 0.0),
            3.0,
            1e-7,
        ),
        (
            "atan2",
            binary_tape(BinaryOp::Atan2),
            (-10.0, 10.0),
            (-10.0, 10.0),
            4.0,
            0.0,
        ),
        (
            "pow",
            binary_tape(BinaryOp::Pow),
            (0.01, 10.0),
            (-4.0, 4.0),
            f64::NAN,
            0.0,
        ),
    ];
    for (name, tape, (lo, hi), (blo, bhi), max_ulps, max_abs) in cases {
        let f = jit(&tape);
        let mut rng = Rng(42);
        let (mut worst_ulps, mut worst_at, mut worst_abs) = (0.0f64, (0.0, 0.0), 0.0f64);
        let n = 200_000;
        for i in 0..n {
            // Half the points uniform, half log-uniform in magnitude (small arguments matter).
            let mut a = rng.next_f32(lo, hi);
            if i % 2 == 1 && lo >= 0.0 {
                a = (lo.max(1e-30).ln() + (hi.ln() - lo.max(1e-30).ln()) * rng.next_f32(0.0, 1.0))
                    .exp();
            }
            let b = rng.next_f32(blo, bhi);
            let want = tape.eval([a.into(), b.into(), 0.0]);
            let got = f.eval(a, b, 0.0);
            let e = ulps(got, want);
            // pow's error grows with the exponent of its result: the stated bound is
            // `2 + 2 |b ln a|` ulp.
            let max_ulps = if name == "pow" {
                2.0 + 2.0 * (f64::from(b) * f64::from(a).ln()).abs()
            } else {
                max_ulps
            };
            let abs_ok = (f64::from(got) - want).abs() <= max_abs;
            assert!(
                e <= max_ulps || abs_ok,
                "{name}({a:e}, {b:e}): jit {got:e}, libm {want:e}: {e} ulp"
            );
            if name != "pow" && e > worst_ulps && want.is_finite() {
                worst_ulps = e;
                worst_at = (a, b);
            }
            if want.is_finite() {
                worst_abs = worst_abs.max((f64::from(got) - want).abs());
            }
        }
        eprintln!(
            "{name}: max {worst_ulps:.2} ulp at {worst_at:?} (bound {max_ulps} ulp or {max_abs:e}), \
             max absolute error {worst_abs:e}"
        );
    }
}

#[test]
fn invalid_tape_is_an_error() {
    let bad = Tape {
        ops: vec![TapeOp::Input(Axis::X), TapeOp::Binary(BinaryOp::Add, 0, 5)],
    };
    assert_eq!(
        JitFunction::new(&bad).err(),
        Some(JitError::InvalidTape {
            index: 1,
            operand: 5
        })
    );
    let f = jit(&Tape::default());
    assert!(f.eval(0.0, 0.0, 0.0).is_nan());
}

#[test]
fn jit_function_is_send_and_sync() {
    fn assert_send_sync<T: Send + Sync>() {}
    assert_send_sync::<JitFunction>();
    let f = jit(&shapes::sphere());
    std::thread::scope(|s| {
        for t in 0..2 {
            let f = &f;
            s.spawn(move || assert_eq!(f.eval(t as f32 + 2.0, 0.0, 0.0), t as f32 + 1.0));
        }
    });
}

#[test]
fn batch_handles_every_tail_length() {
    let tape = shapes::csg();
    for f in both_tiers(&tape) {
        tail_lengths(&f);
    }
}

fn tail_lengths(f: &JitFunction) {
    for n in 0..40 {
        let pts = random_points(n as u64 + 1, n, -1.5, 1.5);
        let [xs, ys, zs] = [0, 1, 2].map(|k| pts.iter().map(|p| p[k]).collect::<Vec<f32>>());
        let mut out = vec![f32::NAN; n];
        f.eval_batch(&xs, &ys, &zs, &mut out);
        for i in 0..n {
            assert_eq!(out[i], f.eval(xs[i], ys[i], zs[i]), "n = {n}, i = {i}");
        }
    }
}

/// The IR's definitions evaluated in `f32` (what the JIT's exact ops must equal bit for bit),
/// except for the sign of `min`/`max` of two zeros, which the IR leaves to operand order.
fn eval_f32(tape: &Tape, p: [f32; 3]) -> f32 {
    let mut s: Vec<f32> = Vec::new();
    for op in &tape.ops {
        let v = match *op {
            TapeOp::Input(a) => p[a as usize],
            TapeOp::Const(c) => c as f32,
            TapeOp::Unary(op, a) => {
                let a = s[a as usize];
                match op {
                    UnaryOp::Sqrt => a.sqrt(),
                    UnaryOp::Square => a * a,
                    UnaryOp::Floor => a.floor(),
                    UnaryOp::Ceil => a.ceil(),
                    UnaryOp::Round => a.round_ties_even(),
                    op => eval_unary(op, a.into()) as f32,
                }
            }
            TapeOp::Binary(op, ia, ib) => {
                let (mut a, mut b) = (s[ia as usize], s[ib as usize]);
                // With a constant operand of min/max the JIT puts the constant first (see
                // `binary_in`), which decides the sign of a zero result.
                if matches!(op, BinaryOp::Min | BinaryOp::Max)
                    && matches!(tape.ops[ib as usize], TapeOp::Const(_))
                    && !matches!(tape.ops[ia as usize], TapeOp::Const(_))
                {
                    (a, b) = (b, a);
                }
                match op {
                    BinaryOp::Add => a + b,
                    BinaryOp::Sub => a - b,
                    BinaryOp::Mul => a * b,
                    BinaryOp::Div => a / b,
                    // Zeros of both signs compare equal, so which one comes out is the
                    // instruction's choice: `a < b ? a : b` and `b < a ? a : b`.
                    BinaryOp::Min if !a.is_nan() && !b.is_nan() => {
                        if a < b {
                            a
                        } else {
                            b
                        }
                    }
                    BinaryOp::Max if !a.is_nan() && !b.is_nan() => {
                        if b < a {
                            a
                        } else {
                            b
                        }
                    }
                    BinaryOp::Mod => {
                        if b == 0.0 {
                            f32::NAN
                        } else {
                            a - b * (a / b).floor()
                        }
                    }
                    op => eval_binary(op, a.into(), b.into()) as f32,
                }
            }
            TapeOp::Select(c, a, b) => {
                if s[c as usize] != 0.0 {
                    s[a as usize]
                } else {
                    s[b as usize]
                }
            }
        };
        s.push(v);
    }
    s.last().copied().unwrap_or(f32::NAN)
}

const EXACT_UNARY: [UnaryOp; 9] = [
    UnaryOp::Neg,
    UnaryOp::Abs,
    UnaryOp::Sqrt,
    UnaryOp::Square,
    UnaryOp::Floor,
    UnaryOp::Ceil,
    UnaryOp::Round,
    UnaryOp::Sign,
    UnaryOp::Not,
];
const EXACT_BINARY: [BinaryOp; 13] = [
    BinaryOp::Add,
    BinaryOp::Sub,
    BinaryOp::Mul,
    BinaryOp::Div,
    BinaryOp::Min,
    BinaryOp::Max,
    BinaryOp::Mod,
    BinaryOp::Lt,
    BinaryOp::Le,
    BinaryOp::Eq,
    BinaryOp::Ne,
    BinaryOp::And,
    BinaryOp::Or,
];

/// A random tape over x, y, z and a few constants, using only the exactly rounded operations.
fn exact_tape() -> impl Strategy<Value = Tape> {
    let consts = prop::collection::vec(
        prop_oneof![Just(0.0), Just(1.0), Just(-0.5), -4.0..4.0f64],
        1..3,
    );
    let ops = prop::collection::vec(
        (
            0..4usize,
            0..13usize,
            any::<u32>(),
            any::<u32>(),
            any::<u32>(),
        ),
        1..24,
    );
    (consts, ops).prop_map(|(consts, ops)| {
        let mut t = vec![
            TapeOp::Input(Axis::X),
            TapeOp::Input(Axis::Y),
            TapeOp::Input(Axis::Z),
        ];
        t.extend(consts.into_iter().map(TapeOp::Const));
        for (kind, which, a, b, c) in ops {
            let n = t.len() as u32;
            let (a, b, c) = (a % n, b % n, c % n);
            t.push(match kind {
                0 => TapeOp::Unary(EXACT_UNARY[which % EXACT_UNARY.len()], a),
                1 | 2 => TapeOp::Binary(EXACT_BINARY[which], a, b),
                _ => TapeOp::Select(a, b, c),
            });
        }
        Tape { ops: t }
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn proptest_exact_ops_match_f32(
        tape in exact_tape(),
        pts in prop::collection::vec(prop::array::uniform3(-3.0f32..3.0), 1..12),
    ) {
        let [quick, f] = both_tiers(&tape);
        let [xs, ys, zs] = [0, 1, 2].map(|k| pts.iter().map(|p| p[k]).collect::<Vec<f32>>());
        let mut out = vec![0.0; pts.len()];
        f.eval_batch(&xs, &ys, &zs, &mut out);
        let mut quick_out = vec![0.0; pts.len()];
        quick.eval_batch(&xs, &ys, &zs, &mut quick_out);
        for (i, p) in pts.iter().enumerate() {
            prop_assert!(same(quick_out[i], out[i]), "tiers at {:?}: quick {}, optimised {}\n{}", p, quick_out[i], out[i], tape);
            let want = eval_f32(&tape, *p);
            let got = f.eval(p[0], p[1], p[2]);
            prop_assert!(same(got, want), "at {:?}: jit {}, f32 reference {}\n{}", p, got, want, tape);
            prop_assert!(same(out[i], got), "batch at {:?}: {} vs {}", p, out[i], got);
            let (v, _) = f.eval_grad(p[0], p[1], p[2]);
            prop_assert!(same(v, got));
            // The f64 kernel runs the same formulas as the interpreter.
            let p64 = p.map(f64::from);
            let (wv, wg) = tape.eval_grad(p64);
            let (v64, g64) = f.eval_grad_f64(p64);
            prop_assert!(v64 == wv || (v64.is_nan() && wv.is_nan()), "f64 at {:?}: {} vs {}\n{}", p, v64, wv, tape);
            for k in 0..3 {
                prop_assert!(g64[k] == wg[k] || (g64[k].is_nan() && wg[k].is_nan()),
                    "f64 d{} at {:?}: {:?} vs {:?}\n{}", k, p, g64, wg, tape);
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// The box kernel (and the batch kernel's fallback for boxes) gives the batch kernel's
    /// values bit for bit, writes every point of the box where the strides say, and nothing
    /// else.
    #[test]
    fn proptest_boxes_match_the_batch_kernel(
        tape in exact_tape(),
        xs in prop::collection::vec(-3.0f32..3.0, 1..40),
        ys in prop::collection::vec(-3.0f32..3.0, 1..4),
        zs in prop::collection::vec(-3.0f32..3.0, 1..3),
        gaps in (0usize..3, 0usize..5),
    ) {
        let stride_y = xs.len() + gaps.0;
        let stride_z = ys.len() * stride_y + gaps.1;
        let len = (zs.len() - 1) * stride_z + (ys.len() - 1) * stride_y + xs.len();
        let [quick, f] = both_tiers(&tape);
        // The quick tier's batch kernel does boxes until the box kernel is compiled.
        f.compile_boxes().unwrap();
        for f in [quick, f] {
            let mut out = vec![f32::from_bits(0x7fc0_1234); len];
            f.eval_box(&xs, &ys, &zs, &mut out, [stride_y, stride_z]);
            let mut written = vec![false; len];
            for (k, &z) in zs.iter().enumerate() {
                for (j, &y) in ys.iter().enumerate() {
                    let start = k * stride_z + j * stride_y;
                    let mut want = vec![0.0; xs.len()];
                    f.eval_batch(&xs, &vec![y; xs.len()], &vec![z; xs.len()], &mut want);
                    for (i, w) in want.iter().enumerate() {
                        let got = out[start + i];
                        prop_assert!(same(got, *w), "point ({}, {}, {}): box {}, batch {}\n{}",
                            xs[i], y, z, got, w, tape);
                        written[start + i] = true;
                    }
                }
            }
            for (i, w) in written.iter().enumerate() {
                prop_assert!(*w || out[i].to_bits() == 0x7fc0_1234, "index {} written outside the box", i);
            }
        }
    }
}

/// A random union / intersection / difference / `where` of spheres and slabs: programs whose `min`s
/// and `max`s interval arithmetic settles in most of space.
fn csg_tape() -> impl Strategy<Value = Tape> {
    let solid = (0..2usize, prop::array::uniform3(-2.0f64..2.0), 0.2f64..1.5);
    let combine = (0..5usize, solid.clone());
    (solid, prop::collection::vec(combine, 1..6)).prop_map(|(first, rest)| {
        let mut g = Graph::new();
        let p = [Axis::X, Axis::Y, Axis::Z].map(|a| g.input(a));
        let make = |g: &mut Graph, (kind, c, r): (usize, [f64; 3], f64)| {
            let d = [0, 1, 2].map(|a| {
                let ca = g.constant(c[a]);
                g.binary(BinaryOp::Sub, p[a], ca)
            });
            let r = g.constant(r);
            if kind == 0 {
                let sq = d.map(|v| g.unary(UnaryOp::Square, v));
                let s = g.binary(BinaryOp::Add, sq[0], sq[1]);
                let s = g.binary(BinaryOp::Add, s, sq[2]);
                let len = g.unary(UnaryOp::Sqrt, s);
                g.binary(BinaryOp::Sub, len, r)
            } else {
                let a = g.unary(UnaryOp::Abs, d[0]);
                g.binary(BinaryOp::Sub, a, r)
            }
        };
        let mut f = make(&mut g, first);
        for (op, s) in rest {
            let cut = s.1[0];
            let d = make(&mut g, s);
            f = match op {
                0 | 1 => g.binary(BinaryOp::Min, f, d),
                2 => g.binary(BinaryOp::Max, f, d),
                // `where(x < cut, f, d)`: a decision that jumps.
                3 => {
                    let cut = g.constant(cut);
                    let below = g.binary(BinaryOp::Lt, p[0], cut);
                    g.select(below, f, d)
                }
                _ => {
                    let n = g.unary(UnaryOp::Neg, d);
                    g.binary(BinaryOp::Max, f, n)
                }
            };
        }
        g.tape(f)
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    /// Random programs on a small grid with tiny leaf boxes (so that many boxes are pruned):
    /// every point within rounding of the full kernel, wherever the full tape is finite.
    #[test]
    fn proptest_pruned_grids_match_the_full_kernel(
        tape in prop_oneof![exact_tape(), csg_tape(), csg_tape()],
        lo in prop::array::uniform3(-3.0f64..1.0),
        size in prop::array::uniform3(0.1f64..3.0),
        dims in (1usize..80, 1usize..12, 1usize..12),
    ) {
        let hi = [lo[0] + size[0], lo[1] + size[1], lo[2] + size[2]];
        let grid = Grid::new(lo, hi, [dims.0, dims.1, dims.2]);
        let full = JitFunction::with_tiers(&tape, Tiers::QuickOnly).unwrap();
        let mut pruned = PrunedEval::with_tiers(&tape, Tiers::QuickOnly).unwrap();
        pruned.set_leaf_points(16);
        let mut out = vec![0.0; grid.len()];
        let stats = pruned.eval(&grid, &mut out);
        prop_assert_eq!(stats.points, grid.len() as u64);
        let mut slots = Vec::new();
        for (i, &got) in out.iter().enumerate() {
            let [x, y, z] = grid.point(i);
            let want = full.eval(x, y, z);
            tape.eval_into([x, y, z].map(f64::from), &mut slots);
            if !want.is_finite() || slots.iter().any(|v| !v.is_finite()) {
                continue;
            }
            let scale = slots.iter().fold(1.0f64, |m, v| m.max(v.abs()));
            prop_assert!(f64::from((got - want).abs()) <= 1e-5 * scale,
                "({}, {}, {}): pruned {}, full {}\n{}", x, y, z, got, want, tape);
        }
    }
}

/// Structural zeros take no part in the arithmetic (see `Tape::eval_grad`): `d(x y)/dz` is 0
/// even where `y` is infinite (dense duals would give `0 * inf = NaN`), in the interpreter
/// and in every gradient kernel alike.
#[test]
fn structural_zeros_stay_zero() {
    let tape = Tape {
        ops: vec![
            TapeOp::Input(Axis::X),
            TapeOp::Input(Axis::Y),
            TapeOp::Binary(BinaryOp::Mul, 0, 1),
        ],
    };
    let (v, g) = tape.eval_grad([2.0, f64::INFINITY, 0.0]);
    assert_eq!((v, g), (f64::INFINITY, [f64::INFINITY, 2.0, 0.0]));
    for f in both_tiers(&tape) {
        assert_eq!(
            f.eval_grad(2.0, f32::INFINITY, 0.0),
            (f32::INFINITY, [f32::INFINITY, 2.0, 0.0])
        );
        assert_eq!(f.eval_grad_f64([2.0, f64::INFINITY, 0.0]), (v, g));
    }
}
