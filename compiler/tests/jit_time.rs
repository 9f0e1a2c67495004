//! Time `t` as the fourth input: every kernel against the interpreter at several times, on
//! every operation with `t` as an operand and on moving shapes; static tapes compile as
//! before (no time argument).
//!
//! Tolerances are those of `jit_conformance.rs` (this file checks the time input, not the
//! operations again): the `f32` kernels within `1e-6` relative of the `f64` interpreter on one
//! operation (looser for the approximated transcendentals), the `f64` gradient kernel within
//! `1e-12`; the batch kernels bit for bit equal to the scalar ones.

#[path = "jit_shapes.rs"]
mod shapes;

use flock_compiler::interval::Interval;
use flock_compiler::ir::{Axis, BinaryOp, Graph, Tape, TapeOp, UnaryOp};
use flock_compiler::jit::{JitFunction, Tiers, clif_text};

/// The times every check runs at: the start, fractions, a negative time (before the shape
/// began: still defined) and a long flight.
const TIMES: [f32; 6] = [0.0, 0.25, 1.0, 2.75, -1.5, 37.0];

const UNARY: [UnaryOp; 17] = UnaryOp::ALL;

const BINARY: [BinaryOp; 15] = BinaryOp::ALL;

fn both_tiers(tape: &Tape) -> [JitFunction; 2] {
    [Tiers::QuickOnly, Tiers::Blocking].map(|tiers| match JitFunction::with_tiers(tape, tiers) {
        Ok(f) => f,
        Err(e) => panic!("compiling ({tiers:?})\n{tape}failed: {e}"),
    })
}

fn same(a: f32, b: f32) -> bool {
    a == b || (a.is_nan() && b.is_nan())
}

fn close(got: f64, want: f64, rel: f64, abs: f64) -> bool {
    if want.is_nan() || got.is_nan() {
        return want.is_nan() && got.is_nan();
    }
    if want.is_infinite() || got.is_infinite() {
        return got == want;
    }
    (got - want).abs() <= abs.max(rel * want.abs())
}

/// Points on a small lattice around the origin, with a few at the origin's neighbours.
fn points() -> Vec<[f32; 3]> {
    let mut pts = Vec::new();
    for i in 0..7 {
        for j in 0..5 {
            let (a, b) = (i as f32 * 0.45 - 1.3, j as f32 * 0.6 - 1.1);
            pts.push([a, b, 0.3 * a - 0.7 * b + 0.05]);
        }
    }
    pts.extend([[0.0, 0.0, 0.0], [1.0, -1.0, 0.5], [-0.5, 0.25, 2.0]]);
    pts
}

/// Every kernel of both tiers at every point and time: values and gradients against the
/// interpreter within `[rel, abs]` (values) and `[grad_rel, grad_abs]` (gradients); batches
/// equal to the scalar kernel bit for bit.
fn check(tape: &Tape, pts: &[[f32; 3]], tol: [f64; 4]) {
    let [rel, abs, grad_rel, grad_abs] = tol;
    assert!(tape.reads_time(), "the tape should read t:\n{tape}");
    let n = pts.len();
    let [xs, ys, zs] = [0, 1, 2].map(|k| pts.iter().map(|p| p[k]).collect::<Vec<f32>>());
    for f in both_tiers(tape) {
        assert!(f.reads_time());
        for t in TIMES {
            let t64 = f64::from(t);
            let mut out = vec![0.0; n];
            f.eval_batch_t(&xs, &ys, &zs, t, &mut out);
            let mut gv = vec![0.0; n];
            let (mut gx, mut gy, mut gz) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
            f.eval_grad_batch_t(&xs, &ys, &zs, t, &mut gv, [&mut gx, &mut gy, &mut gz]);
            for (i, p) in pts.iter().enumerate() {
                let p64 = p.map(f64::from);
                let want = tape.eval_t(p64, t64);
                let got = f.eval_t(p[0], p[1], p[2], t);
                assert!(
                    close(got.into(), want, rel, abs),
                    "eval_t at {p:?}, t = {t}: jit {got}, interpreter {want}\n{tape}"
                );
                assert!(same(out[i], got), "eval_batch_t at {p:?}, t = {t}");
                let (wv, wg) = tape.eval_grad_t(p64, t64);
                let (v, g) = f.eval_grad_t(p[0], p[1], p[2], t);
                assert!(same(v, got), "eval_grad_t value at {p:?}, t = {t}");
                for k in 0..3 {
                    assert!(
                        close(g[k].into(), wg[k], grad_rel, grad_abs),
                        "eval_grad_t d{k} at {p:?}, t = {t}: jit {g:?}, interpreter {wg:?}\n{tape}"
                    );
                }
                assert!(same(gv[i], v), "eval_grad_batch_t value at {p:?}");
                for (k, d) in [&gx, &gy, &gz].iter().enumerate() {
                    assert!(same(d[i], g[k]), "eval_grad_batch_t d{k} at {p:?}");
                }
                let (v64, g64) = f.eval_grad_f64_t(p64, t64);
                assert!(
                    close(v64, wv, 1e-12, 1e-300),
                    "eval_grad_f64_t at {p:?}, t = {t}: {v64} vs {wv}\n{tape}"
                );
                for k in 0..3 {
                    assert!(
                        close(g64[k], wg[k], 1e-12, 1e-300),
                        "eval_grad_f64_t d{k} at {p:?}, t = {t}: {g64:?} vs {wg:?}\n{tape}"
                    );
                }
            }
            // The untimed entry points are the timed ones at time 0.
            if t == 0.0 {
                for p in pts {
                    assert!(same(
                        f.eval(p[0], p[1], p[2]),
                        f.eval_t(p[0], p[1], p[2], 0.0)
                    ));
                }
            }
        }
    }
}

/// The tolerances of one operation (see `jit_conformance.rs`, `every_unary_op_matches`).
fn unary_tolerances(op: UnaryOp) -> [f64; 4] {
    match op {
        UnaryOp::Tan => [2e-5, 1e-6, 1e-3, 1e-5],
        UnaryOp::Asin | UnaryOp::Acos => [1e-6, 2e-7, 1e-3, 1e-5],
        _ => [1e-6, 2e-7, 2e-6, 1e-6],
    }
}

/// `op(t)`, and `op(t * x)` whose gradient depends on t: the time reaches the operation
/// directly and through arithmetic with a coordinate.
#[test]
fn every_unary_op_of_t_matches() {
    for op in UNARY {
        let direct = Tape {
            ops: vec![TapeOp::Input(Axis::T), TapeOp::Unary(op, 0)],
        };
        // The lattice's x is within [-1.3, 1.4], so t * x stays in every op's domain often
        // enough to compare numbers, and leaves it sometimes (NaN on both sides).
        let scaled = Tape {
            ops: vec![
                TapeOp::Input(Axis::X),
                TapeOp::Input(Axis::T),
                TapeOp::Binary(BinaryOp::Mul, 1, 0),
                TapeOp::Unary(op, 2),
            ],
        };
        let pts = points();
        check(&direct, &pts, unary_tolerances(op));
        let [rel, abs, _, _] = unary_tolerances(op);
        // d op(t x)/dx = t op'(t x): the derivative's error grows with t (37 s).
        check(&scaled, &pts, [rel * 4.0, abs * 4.0, 1e-3, 1e-4]);
    }
}

/// `op(x, t)` and `op(t, y)`: the time as either operand.
#[test]
fn every_binary_op_with_t_matches() {
    for op in BINARY {
        for t_first in [false, true] {
            let (a, b) = if t_first { (1, 0) } else { (0, 1) };
            let tape = Tape {
                ops: vec![
                    TapeOp::Input(if t_first { Axis::Y } else { Axis::X }),
                    TapeOp::Input(Axis::T),
                    TapeOp::Binary(op, a, b),
                ],
            };
            let tol = match op {
                BinaryOp::Pow => [1e-5, 1e-7, 1e-4, 1e-5],
                BinaryOp::Mod => [1e-5, 1e-6, 1e-4, 1e-5],
                _ => [1e-6, 2e-7, 1e-4, 1e-5],
            };
            check(&tape, &points(), tol);
        }
    }
}

/// `select(t < 1, x, y)`: the branch taken changes with time.
#[test]
fn select_on_time_matches() {
    let mut g = Graph::new();
    let [x, y, _] = shapes::xyz(&mut g);
    let t = g.input(Axis::T);
    let one = g.constant(1.0);
    let c = g.binary(BinaryOp::Lt, t, one);
    let s = g.select(c, x, y);
    check(&g.tape(s), &points(), [0.0, 0.0, 0.0, 0.0]);
}

/// A smooth union of two spheres whose blend radius breathes with time:
/// `k = 0.3 + 0.2 sin(2 t)`.
fn breathing_union() -> Tape {
    let mut g = Graph::new();
    let p = shapes::xyz(&mut g);
    let t = g.input(Axis::T);
    let two = g.constant(2.0);
    let t2 = g.binary(BinaryOp::Mul, t, two);
    let s = g.unary(UnaryOp::Sin, t2);
    let amp = g.constant(0.2);
    let s = g.binary(BinaryOp::Mul, s, amp);
    let base = g.constant(0.3);
    let k = g.binary(BinaryOp::Add, s, base);
    let shift = g.constant(0.6);
    let xl = g.binary(BinaryOp::Add, p[0], shift);
    let xr = g.binary(BinaryOp::Sub, p[0], shift);
    let r = g.constant(0.8);
    let la = shapes::length(&mut g, &[xl, p[1], p[2]]);
    let a = g.binary(BinaryOp::Sub, la, r);
    let lb = shapes::length(&mut g, &[xr, p[1], p[2]]);
    let b = g.binary(BinaryOp::Sub, lb, r);
    let zero = g.constant(0.0);
    let d = g.binary(BinaryOp::Sub, a, b);
    let d = g.unary(UnaryOp::Abs, d);
    let h = g.binary(BinaryOp::Sub, k, d);
    let h = g.binary(BinaryOp::Max, h, zero);
    let h = g.binary(BinaryOp::Div, h, k);
    let h2 = g.unary(UnaryOp::Square, h);
    let four = g.constant(4.0);
    let k4 = g.binary(BinaryOp::Div, k, four);
    let corr = g.binary(BinaryOp::Mul, h2, k4);
    let m = g.binary(BinaryOp::Min, a, b);
    let root = g.binary(BinaryOp::Sub, m, corr);
    g.tape(root)
}

#[test]
fn moving_shapes_match_the_interpreter() {
    for tape in [shapes::orbit(), breathing_union()] {
        check(&tape, &points(), [1e-5, 1e-6, 1e-4, 1e-5]);
    }
    // The orbit really moves: its centre is inside at its own time only.
    let f = both_tiers(&shapes::orbit())
        .into_iter()
        .next_back()
        .expect("two tiers");
    assert!(f.eval_t(1.0, 0.0, 0.0, 0.0) < 0.0);
    let quarter = std::f32::consts::FRAC_PI_2;
    assert!(f.eval_t(1.0, 0.0, 0.0, quarter) > 0.0);
    assert!(f.eval_t(0.0, 1.0, 0.0, quarter) < 0.0);
}

/// A static tape's kernels take no time argument: its code is what it was before time was an
/// input. A dynamic tape's take one, last.
#[test]
fn static_kernels_have_no_time_argument() {
    let clif = clif_text(&shapes::csg());
    assert!(
        clif.contains("function %flock_sdf(f32, f32, f32) -> f32"),
        "{clif}"
    );
    assert!(!clif.contains("flock_sdf_t"), "{clif}");
    let clif = clif_text(&shapes::orbit());
    assert!(
        clif.contains("function %flock_sdf(f32, f32, f32) -> f32"),
        "{clif}"
    );
    assert!(
        clif.contains("function %flock_sdf_t(f32, f32, f32, f32) -> f32"),
        "{clif}"
    );
    let f = JitFunction::new(&shapes::csg()).expect("compiles");
    assert!(!f.reads_time());
    // A static shape ignores the time.
    for t in TIMES {
        assert_eq!(f.eval_t(0.3, 0.2, 0.1, t), f.eval(0.3, 0.2, 0.1));
    }
}

/// `Tape::at_time` folds the time into a static tape with the same values.
#[test]
fn a_tape_at_one_time_is_static_and_agrees() {
    for tape in [shapes::orbit(), breathing_union()] {
        for t in TIMES {
            let frozen = tape.at_time(f64::from(t));
            assert!(!frozen.reads_time(), "{frozen}");
            assert!(frozen.len() < tape.len());
            for p in points() {
                let p = p.map(f64::from);
                let (want, got) = (tape.eval_t(p, f64::from(t)), frozen.eval(p));
                assert!(
                    close(got, want, 1e-14, 1e-15),
                    "at {p:?}, t = {t}: {got} vs {want}"
                );
            }
        }
    }
    let csg = shapes::csg();
    assert_eq!(csg.at_time(3.0), csg);
}

/// Interval bounds over a time window contain every value sampled in it.
#[test]
fn bounds_over_a_time_window_contain_sampled_values() {
    for tape in [shapes::orbit(), breathing_union()] {
        for (t0, t1) in [(0.0, 0.5), (0.0, 6.5), (-1.0, 2.0), (10.0, 10.0)] {
            let window = Interval::new(t0, t1);
            let region = [
                Interval::new(-0.5, 1.2),
                Interval::new(0.1, 0.4),
                Interval::new(-0.3, 0.3),
            ];
            let bound = tape.eval_interval_t(region, window, &mut Vec::new());
            for i in 0..=6 {
                for j in 0..=4 {
                    let p = [
                        -0.5 + 1.7 * f64::from(i) / 6.0,
                        0.1 + 0.3 * f64::from(j) / 4.0,
                        0.3 - 0.6 * f64::from(i * j) / 24.0,
                    ];
                    for k in 0..=20 {
                        let t = t0 + (t1 - t0) * f64::from(k) / 20.0;
                        let v = tape.eval_t(p, t);
                        assert!(bound.contains(v), "{v} at {p:?}, t = {t} outside {bound:?}");
                    }
                }
            }
            // Over the window the bound is wider than at its start alone, unless the window is
            // one instant.
            let at_start = tape.eval_interval_t(region, Interval::point(t0), &mut Vec::new());
            assert!(bound.lo <= at_start.lo && bound.hi >= at_start.hi);
            if t1 - t0 > 1.0 {
                assert!(bound.hi - bound.lo > at_start.hi - at_start.lo);
            }
        }
    }
}

/// The surface speed of the orbit: a sphere of radius 0.5 whose centre circles at radius 1,
/// 1 rad/s, so 1 m/s. Its front and back move at 1 m/s along the normal, its sides along
/// their tangent: the largest normal speed is the centre's speed.
#[test]
fn surface_speed_of_an_orbit_is_the_centre_speed() {
    let tape = shapes::orbit();
    let mut pts = Vec::new();
    for i in 0..24 {
        let a = f64::from(i) * std::f64::consts::TAU / 24.0;
        for r in [0.3, 1.0, 1.7] {
            pts.push([r * a.cos(), r * a.sin(), 0.1 * f64::from(i % 3) - 0.1]);
        }
    }
    let speed = flock_compiler::motion::surface_speed(&tape, &pts, [0.0, 6.0], 13);
    assert!(speed.samples > 100, "{speed:?}");
    assert!((speed.max_mps - 1.0).abs() < 2e-3, "{speed:?}");
    assert!(
        speed.mean_mps > 0.2 && speed.mean_mps < speed.max_mps,
        "{speed:?}"
    );
    let worst = speed.worst.expect("a sample");
    assert!(tape.eval_t(worst.point, worst.t_s).abs() < 1e-3);
    // Twice as fast in time, twice the speed: the orbit at t' = 2 t.
    let mut g = Graph::new();
    let [x, y, z] = shapes::xyz(&mut g);
    let t = g.input(Axis::T);
    let two = g.constant(2.0);
    let t2 = g.binary(BinaryOp::Mul, t, two);
    let (c, s) = (g.unary(UnaryOp::Cos, t2), g.unary(UnaryOp::Sin, t2));
    let (dx, dy) = (g.binary(BinaryOp::Sub, x, c), g.binary(BinaryOp::Sub, y, s));
    let len = shapes::length(&mut g, &[dx, dy, z]);
    let r = g.constant(0.5);
    let d = g.binary(BinaryOp::Sub, len, r);
    let fast = flock_compiler::motion::surface_speed(&g.tape(d), &pts, [0.0, 6.0], 13);
    assert!((fast.max_mps - 2.0).abs() < 4e-3, "{fast:?}");
    // A static shape does not move.
    let still = flock_compiler::motion::surface_speed(&shapes::sphere(), &pts, [0.0, 6.0], 3);
    assert!(still.samples > 0 && still.max_mps == 0.0, "{still:?}");
}

/// The bounds over a time window hold the shape at every sampled instant: the orbit's over a
/// whole turn are the ring it sweeps, over one instant those of the shape frozen there.
#[test]
fn bounds_over_a_window_hold_the_moving_shape() {
    use flock_compiler::interval::{Bounds, bounds, bounds_over_time};
    let tape = shapes::orbit();
    let (lo, hi) = ([-5.0; 3], [5.0; 3]);
    let finite = |b: Bounds| match b {
        Bounds::Finite { min, max } => (min, max),
        other => panic!("{other:?}"),
    };
    let (min, max) = finite(bounds_over_time(
        &tape,
        Interval::new(0.0, std::f64::consts::TAU),
        lo,
        hi,
        0.01,
    ));
    for k in 0..3 {
        let want = if k == 2 { 0.5 } else { 1.5 };
        assert!(
            (max[k] - want).abs() < 0.03 && (min[k] + want).abs() < 0.03,
            "{min:?} {max:?}"
        );
    }
    // Every instant's bounds lie inside the window's.
    for t in [0.0, 1.0, 2.5, 4.0, 6.0] {
        let (a, b) = finite(bounds(&tape.at_time(t), lo, hi, 0.01));
        assert!(
            (0..3).all(|k| a[k] >= min[k] - 1e-9 && b[k] <= max[k] + 1e-9),
            "t = {t}"
        );
    }
    // A window of one instant is that instant.
    let (a, b) = finite(bounds_over_time(&tape, Interval::point(1.0), lo, hi, 0.01));
    let (c, d) = finite(bounds(&tape.at_time(1.0), lo, hi, 0.01));
    assert!((0..3).all(|k| (a[k] - c[k]).abs() < 0.02 && (b[k] - d[k]).abs() < 0.02));
    // A quarter turn sweeps only the first quadrant's side of the ring.
    let (a, _) = finite(bounds_over_time(
        &tape,
        Interval::new(0.0, 1.5),
        lo,
        hi,
        0.01,
    ));
    assert!(a[0] > -0.5 && a[1] > -0.6, "{a:?}");
}
