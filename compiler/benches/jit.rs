//! Throughput of the JIT kernels against the interpreter and native Rust, on the anchor's
//! workload: 1,000,000 points on a 100^3 grid in [-1.5, 1.5]^3, one thread.
//!
//! `cargo bench -p flock-compiler --bench jit`; divan prints the time per call and the
//! throughput in points ("item") per second.
//!
//! Measured on the 2-vCPU AVX2 Xeon (shared, so medians are noisy; fastest sample first,
//! median second), Mpts/s, 2026-12-13:
//!
//! | kernel                          | sphere        | CSG         |
//! |---------------------------------|---------------|-------------|
//! | batch, whole grid in one call   | 1,862 / 1,799 | 558 / 531   |
//! | batch, 4096-point chunks        | 1,843 / 1,783 | 557 / 535   |
//! | batch, one chunk kept in cache  | 4,346 / 4,297 | 567 / 554   |
//! | batch, quick tier               | 1,669 / 1,631 | 515 / 483   |
//! | scalar, one call per point      | 450 / 420     | 128 / 124   |
//! | grad batch (f32x4 duals)        | 1,009 / 997   | 184 / 177   |
//! | grad, one call per point        | 177 / 169     | 42 / 41     |
//! | grad f64, one call per point    | 294 / 282     | 50 / 50     |
//! | interpreter (`Tape::eval_into`) | 36 / 36       | 8.0 / 7.9   |
//! | native Rust, default target     | 693 / 657     | 128 / 124   |
//! | grid, box kernel, unpruned      | 3,811 / 3,779 | 745 / 722   |
//! | grid, pruned (`PrunedEval`)     | 3,560 / 3,529 | 1,335 / 1,316 |
//!
//! (The grid rows are from a later run whose batch kernel did 1,832 / 573.)
//! Compile, tape to callable: quick tier 0.030 ms (sphere), 0.059 ms (CSG); both tiers 0.22 /
//! 0.90 ms; gradient kernels 0.24 / 1.26 ms; box kernel 0.44 / 1.39 ms. fidget's raw JIT: 2,053 and 595 Mpts/s with
//! 8-lane AVX2; Cranelift's x86 back end has 128-bit vectors only, so these kernels run 4
//! lanes (four vectors in flight per iteration).

#[path = "../tests/jit_shapes.rs"]
mod shapes;

use std::hint::black_box;
use std::sync::LazyLock;

use divan::Bencher;
use divan::counter::ItemsCount;
use flock_compiler::grid::{Grid, PrunedEval};
use flock_compiler::ir::Tape;
use flock_compiler::jit::{JitFunction, Tiers};

fn main() {
    divan::main();
}

const N: usize = 100 * 100 * 100;
const CHUNK: usize = 4096;
const SHAPES: [&str; 2] = ["sphere", "csg"];

static GRID: LazyLock<[Vec<f32>; 3]> = LazyLock::new(|| shapes::grid(100));

fn tape(shape: &str) -> Tape {
    match shape {
        "sphere" => shapes::sphere(),
        _ => shapes::csg(),
    }
}

/// The optimised tier, in place (every kernel benchmark but `batch_quick` runs it).
fn jit(shape: &str) -> JitFunction {
    JitFunction::with_tiers(&tape(shape), Tiers::Blocking).expect("the benchmark shapes compile")
}

/// Tape -> callable: the quick tier (what `JitFunction::new` waits for).
#[divan::bench(args = SHAPES)]
fn compile_quick(bencher: Bencher, shape: &str) {
    let t = tape(shape);
    bencher.bench_local(|| {
        JitFunction::with_tiers(black_box(&t), Tiers::QuickOnly).expect("compiles")
    });
}

/// Tape -> both tiers' kernels (the optimised ones are otherwise compiled in the background).
#[divan::bench(args = SHAPES)]
fn compile_both_tiers(bencher: Bencher, shape: &str) {
    let t = tape(shape);
    bencher
        .bench_local(|| JitFunction::with_tiers(black_box(&t), Tiers::Blocking).expect("compiles"));
}

/// Tape -> gradient kernels (compiled on first use).
#[divan::bench(args = SHAPES)]
fn compile_gradients(bencher: Bencher, shape: &str) {
    let t = tape(shape);
    bencher.bench_local(|| {
        let f = JitFunction::with_tiers(black_box(&t), Tiers::QuickOnly).expect("compiles");
        f.compile_gradients().expect("compiles");
        f
    });
}

/// The quick tier's batch kernel over the whole grid in one call.
#[divan::bench(args = SHAPES)]
fn batch_quick(bencher: Bencher, shape: &str) {
    let f = JitFunction::with_tiers(&tape(shape), Tiers::QuickOnly).expect("compiles");
    let [xs, ys, zs] = &*GRID;
    let mut out = vec![0.0f32; N];
    bencher
        .counter(ItemsCount::new(N))
        .bench_local(|| f.eval_batch(xs, ys, zs, &mut out));
}

/// The SIMD batch kernel over the whole grid in one call (streams 16 MB through memory).
#[divan::bench(args = SHAPES)]
fn batch(bencher: Bencher, shape: &str) {
    let f = jit(shape);
    let [xs, ys, zs] = &*GRID;
    let mut out = vec![0.0f32; N];
    bencher
        .counter(ItemsCount::new(N))
        .bench_local(|| f.eval_batch(xs, ys, zs, &mut out));
}

/// The batch kernel over the grid in 4096-point chunks.
#[divan::bench(args = SHAPES)]
fn batch_chunks(bencher: Bencher, shape: &str) {
    let f = jit(shape);
    let [xs, ys, zs] = &*GRID;
    let mut out = vec![0.0f32; N];
    bencher.counter(ItemsCount::new(N)).bench_local(|| {
        let inputs = xs.chunks(CHUNK).zip(ys.chunks(CHUNK)).zip(zs.chunks(CHUNK));
        for (((x, y), z), o) in inputs.zip(out.chunks_mut(CHUNK)) {
            f.eval_batch(x, y, z, o);
        }
    });
}

/// One 4096-point chunk evaluated repeatedly (inputs and outputs stay in L1/L2): the compute
/// limit of the kernel, without memory traffic.
#[divan::bench(args = SHAPES)]
fn batch_in_cache(bencher: Bencher, shape: &str) {
    let f = jit(shape);
    let [xs, ys, zs] = &*GRID;
    let (x, y, z) = (
        &xs[N / 2..N / 2 + CHUNK],
        &ys[N / 2..N / 2 + CHUNK],
        &zs[..CHUNK],
    );
    let mut out = vec![0.0f32; CHUNK];
    let reps = N / CHUNK;
    bencher
        .counter(ItemsCount::new(reps * CHUNK))
        .bench_local(|| {
            for _ in 0..reps {
                f.eval_batch(x, y, z, &mut out);
            }
        });
}

/// The scalar kernel, one call per point.
#[divan::bench(args = SHAPES)]
fn scalar(bencher: Bencher, shape: &str) {
    let f = jit(shape);
    let [xs, ys, zs] = &*GRID;
    let mut out = vec![0.0f32; N];
    bencher.counter(ItemsCount::new(N)).bench_local(|| {
        for i in 0..N {
            out[i] = f.eval(xs[i], ys[i], zs[i]);
        }
    });
}

/// The scalar gradient kernel, one call per point.
#[divan::bench(args = SHAPES)]
fn grad(bencher: Bencher, shape: &str) {
    let f = jit(shape);
    let [xs, ys, zs] = &*GRID;
    let mut out = vec![[0.0f32; 4]; N];
    bencher.counter(ItemsCount::new(N)).bench_local(|| {
        for i in 0..N {
            let (v, g) = f.eval_grad(xs[i], ys[i], zs[i]);
            out[i] = [v, g[0], g[1], g[2]];
        }
    });
}

/// The SIMD gradient kernel over the whole grid.
#[divan::bench(args = SHAPES)]
fn grad_batch(bencher: Bencher, shape: &str) {
    let f = jit(shape);
    let [xs, ys, zs] = &*GRID;
    let (mut v, mut dx, mut dy, mut dz) = (vec![0.0; N], vec![0.0; N], vec![0.0; N], vec![0.0; N]);
    bencher
        .counter(ItemsCount::new(N))
        .bench_local(|| f.eval_grad_batch(xs, ys, zs, &mut v, [&mut dx, &mut dy, &mut dz]));
}

/// The `f64` value-and-gradient kernel, one call per point.
#[divan::bench(args = SHAPES, sample_count = 20)]
fn grad_f64(bencher: Bencher, shape: &str) {
    let f = jit(shape);
    let [xs, ys, zs] = &*GRID;
    let mut acc = 0.0;
    bencher.counter(ItemsCount::new(N)).bench_local(|| {
        for i in 0..N {
            acc += f
                .eval_grad_f64([xs[i].into(), ys[i].into(), zs[i].into()])
                .0;
        }
        black_box(acc)
    });
}

/// The reference interpreter (`Tape::eval_into`, slots reused).
#[divan::bench(args = SHAPES, sample_count = 5)]
fn interpreter(bencher: Bencher, shape: &str) {
    let t = tape(shape);
    let [xs, ys, zs] = &*GRID;
    let mut out = vec![0.0f64; N];
    let mut slots = Vec::new();
    bencher.counter(ItemsCount::new(N)).bench_local(|| {
        for i in 0..N {
            out[i] = t.eval_into([xs[i].into(), ys[i].into(), zs[i].into()], &mut slots);
        }
    });
}

/// The same grid through [`PrunedEval`] (tape pruned per box, box kernel), warm: its pruned
/// tapes compiled by a first evaluation.
#[divan::bench(args = SHAPES)]
fn grid_pruned(bencher: Bencher, shape: &str) {
    grid_eval(bencher, shape, true);
}

/// The same grid through the box kernel with no pruning: what the grid's structure alone
/// gives.
#[divan::bench(args = SHAPES)]
fn grid_unpruned(bencher: Bencher, shape: &str) {
    grid_eval(bencher, shape, false);
}

fn grid_eval(bencher: Bencher, shape: &str, prune: bool) {
    let grid = Grid::new([-1.5; 3], [1.5; 3], [100; 3]);
    let mut eval = PrunedEval::with_tiers(&tape(shape), Tiers::Blocking).expect("compiles");
    eval.set_pruning(prune);
    let mut out = vec![0.0f32; grid.len()];
    eval.eval(&grid, &mut out);
    bencher
        .counter(ItemsCount::new(grid.len()))
        .bench_local(|| eval.eval(&grid, &mut out));
}

/// Tape -> box kernel (compiled in the background for grid evaluation).
#[divan::bench(args = SHAPES)]
fn compile_boxes(bencher: Bencher, shape: &str) {
    let t = tape(shape);
    bencher.bench_local(|| {
        let f = JitFunction::with_tiers(black_box(&t), Tiers::QuickOnly).expect("compiles");
        f.compile_boxes().expect("compiles");
        f
    });
}

fn sphere_native(x: f32, y: f32, z: f32) -> f32 {
    (x * x + y * y + z * z).sqrt() - 1.0
}

fn csg_native(x: f32, y: f32, z: f32) -> f32 {
    let q = [x.abs() - 0.5, y.abs() - 0.5, z.abs() - 0.5];
    let outside = (q[0].max(0.0).powi(2) + q[1].max(0.0).powi(2) + q[2].max(0.0).powi(2)).sqrt();
    let cube = outside + q[0].max(q[1]).max(q[2]).min(0.0);
    let a = cube.max((x * x + y * y + z * z).sqrt() - 1.3);
    let cx = (y * y + z * z).sqrt() - 0.5;
    let cy = (x * x + z * z).sqrt() - 0.5;
    let cz = (x * x + y * y).sqrt() - 0.5;
    a.max(-cx.min(cy).min(cz))
}

/// The same math as a native Rust function over the slices (the compiler auto-vectorises it
/// for the default target): the practical limit.
#[divan::bench(args = SHAPES)]
fn native(bencher: Bencher, shape: &str) {
    let f: fn(f32, f32, f32) -> f32 = if shape == "sphere" {
        sphere_native
    } else {
        csg_native
    };
    let [xs, ys, zs] = &*GRID;
    let mut out = vec![0.0f32; N];
    bencher.counter(ItemsCount::new(N)).bench_local(|| {
        for (((o, &x), &y), &z) in out.iter_mut().zip(xs).zip(ys).zip(zs) {
            *o = f(x, y, z);
        }
    });
}
