//! Differential fuzzing of the JIT against the reference interpreter, on every program the
//! fuzzer makes that compiles:
//! - the `f64` value-and-gradient kernel equals `Tape::eval_grad` (to `1e-12` relative: the
//!   same formulas, `libm` for transcendentals);
//! - the `f32` value of both tiers (quick and optimised), scalar and batch, is within the
//!   `f32` error bound the interval pass computes for that point (`ChoiceScratch::
//!   result_f32_error`, the bound pruning relies on), where that bound is finite;
//! - the quick and optimised tiers, and scalar and batch kernels, agree bit for bit;
//! - the `f32` gradient kernel's value equals the `f32` value kernel's.
//!
//! Any disagreement is a finding: a JIT bug, an interpreter bug, or an unsound error bound.
#![no_main]

use flock_compiler::Limits;
use flock_compiler::interval::{ChoiceScratch, Interval};
use flock_compiler::jit::{JitFunction, Tiers};
use libfuzzer_sys::fuzz_target;

/// Points in and around the shapes programs make (metres).
const POINTS: [[f32; 3]; 8] = [
    [0.0, 0.0, 0.0],
    [0.3, -0.7, 1.2],
    [1.0, 1.0, 1.0],
    [-2.5, 0.25, -4.0],
    [0.5, 0.5, 2.5],
    [-0.1, 0.9, 0.05],
    [3.0, -3.0, 6.0],
    [100.0, -50.0, 3.0],
];

/// Tapes longer than this are skipped, so that each run stays fast.
const MAX_TAPE: usize = 4_000;

fn same(a: f32, b: f32) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

fn close64(got: f64, want: f64) -> bool {
    if got.is_nan() || want.is_nan() {
        return got.is_nan() && want.is_nan();
    }
    got == want || (got - want).abs() <= 1e-12 * got.abs().max(want.abs())
}

fuzz_target!(|data: &[u8]| {
    let Ok(src) = std::str::from_utf8(data) else {
        return;
    };
    let limits = Limits {
        max_steps: 200_000,
        max_graph_nodes: 50_000,
        max_loop_iterations: 10_000,
        ..Default::default()
    };
    let Ok(shape) = flock_stdlib::compile_with_limits(src, "fuzz.flock", &limits) else {
        return;
    };
    let tape = &shape.tape;
    if tape.len() > MAX_TAPE {
        return;
    }
    let (Ok(quick), Ok(full)) = (
        JitFunction::with_tiers(tape, Tiers::QuickOnly),
        JitFunction::with_tiers(tape, Tiers::Blocking),
    ) else {
        // Code generation limits are reported as errors, not a finding.
        return;
    };
    let [xs, ys, zs] = [0, 1, 2].map(|k| POINTS.iter().map(|p| p[k]).collect::<Vec<f32>>());
    let mut batch_quick = vec![0.0; POINTS.len()];
    let mut batch_full = vec![0.0; POINTS.len()];
    quick.eval_batch(&xs, &ys, &zs, &mut batch_quick);
    full.eval_batch(&xs, &ys, &zs, &mut batch_full);
    let mut scratch = ChoiceScratch::default();
    let mut choices = Vec::new();
    for (i, p) in POINTS.iter().enumerate() {
        let p64 = p.map(f64::from);
        let (want, want_grad) = tape.eval_grad(p64);
        let (v64, g64) = full.eval_grad_f64(p64);
        assert!(close64(v64, want), "f64 kernel at {p:?}: {v64} vs interpreter {want}\n{tape}");
        for k in 0..3 {
            assert!(
                close64(g64[k], want_grad[k]),
                "f64 gradient d{k} at {p:?}: {g64:?} vs interpreter {want_grad:?}\n{tape}"
            );
        }
        let got = full.eval(p[0], p[1], p[2]);
        assert!(same(got, quick.eval(p[0], p[1], p[2])), "tiers differ at {p:?}\n{tape}");
        assert!(same(got, batch_full[i]), "batch differs from scalar at {p:?}\n{tape}");
        assert!(same(got, batch_quick[i]), "quick batch differs at {p:?}\n{tape}");
        let (gv, _) = full.eval_grad(p[0], p[1], p[2]);
        assert!(same(gv, got), "f32 gradient kernel's value {gv} vs {got} at {p:?}\n{tape}");
        // The f32 error bound at this point, from the interval pass.
        let at = p64.map(|c| Interval { lo: c, hi: c });
        tape.choices(at, &mut scratch, &mut choices);
        let Some(bound) = scratch.result_f32_error() else {
            continue;
        };
        if bound.is_finite() && want.is_finite() {
            let err = (f64::from(got) - want).abs();
            // The interpreter's own f64 rounding is far inside this slack.
            let slack = 1e-9 * want.abs().max(1.0);
            assert!(
                err <= bound + slack,
                "f32 value {got} is {err:e} from the interpreter's {want} at {p:?}, beyond its error bound {bound:e}\n{tape}"
            );
        }
    }
});
