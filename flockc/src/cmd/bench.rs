//! `flockc bench FILE [--points N] [--threads T] [--format human|json]`

use std::time::Instant;

use anyhow::Context as _;
use flock_compiler::grid::{Grid, PrunedEval};
use flock_compiler::jit::{JitFunction, Tiers};
use serde::Serialize;

use crate::Status;
use crate::input;
use crate::report::Format;

/// Arguments of `flockc bench`.
#[derive(clap::Args)]
pub struct Args {
    /// The program (a path, `-`, or a library shape name).
    #[arg(value_name = "FILE")]
    file: String,
    /// Number of points, laid on a cubic grid over the shape's bounds (the grid is rounded up;
    /// at most 50,000,000: 16 bytes each).
    #[arg(long, default_value_t = 1_000_000, value_parser = parse_points)]
    points: usize,
    /// Threads for the batch kernel (1 = one core, as the published comparisons use).
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// The box the points fill, `x0,y0,z0,x1,y1,z1` (default: the shape's bounds).
    #[arg(long, value_name = "BOX", allow_hyphen_values = true)]
    bounds: Option<String>,
    /// `human` or `json` (keys `compile_ms`, `optimized_ms`, `grad_compile_ms`, `scalar_mpts`,
    /// `batch_mpts`, `quick_batch_mpts`, `grad_mpts`, `interp_mpts`, and for the grid
    /// evaluation with region pruning `grid_mpts`, `grid_cold_ms`, `grid_tapes`,
    /// `grid_instructions_per_point`, `grid_max_diff`, and without `grid_unpruned_mpts`).
    #[arg(long, value_enum, default_value_t = Format::Human)]
    format: Format,
}

#[derive(Serialize)]
struct Results {
    file: String,
    points: usize,
    threads: usize,
    tape_len: usize,
    compile_ms: f64,
    jit_ms: f64,
    optimized_ms: f64,
    grad_compile_ms: f64,
    scalar_mpts: f64,
    batch_mpts: f64,
    quick_batch_mpts: f64,
    grad_mpts: f64,
    interp_mpts: f64,
    /// The same grid evaluated by [`PrunedEval`], warm (its pruned tapes compiled).
    grid_mpts: f64,
    /// The first such evaluation, pruning and compiling included.
    grid_cold_ms: f64,
    /// The same grid through the box kernel with no pruning.
    grid_unpruned_mpts: f64,
    /// Distinct tapes the pruning produced (the shape's own included).
    grid_tapes: usize,
    /// Mean length of the tapes the grid points were evaluated with.
    grid_instructions_per_point: f64,
    /// Largest difference between the pruned and the unpruned batch values.
    grid_max_diff: f64,
    checksum: f64,
}

fn mpts(n: usize, seconds: f64) -> f64 {
    n as f64 / seconds.max(1e-12) / 1e6
}

/// Measures compile time and the throughput of each kernel, in one run.
pub fn run(args: Args) -> anyhow::Result<Status> {
    let loaded = input::load(&args.file)?;
    // Set up the standard library and Cranelift's ISA once first, as a long-running session
    // (the REPL) has them: the figure is the cost of one program.
    if let Ok(warm) = flock_stdlib::compile("f = sphere(1)", "warm-up") {
        let _ = JitFunction::with_tiers(&warm.tape, Tiers::Blocking);
    }
    let start = Instant::now();
    let shape = match flock_stdlib::compile(&loaded.source, &loaded.name) {
        Ok(s) => s,
        Err(d) => {
            crate::report::print_human(
                &d,
                &flock_compiler::SourceFile::new(loaded.name.clone(), loaded.source.clone()),
            );
            return Ok(Status::Errors);
        }
    };
    let front_ms = start.elapsed().as_secs_f64() * 1e3;
    let jit_start = Instant::now();
    let jit = JitFunction::new(&shape.tape).context("compiling to native code")?;
    let jit_ms = jit_start.elapsed().as_secs_f64() * 1e3;
    // The optimised tier compiles in the background; the kernels are timed once it is in.
    jit.wait_optimized()
        .context("compiling the optimised kernels")?;
    let optimized_ms = jit_start.elapsed().as_secs_f64() * 1e3;
    // The gradient kernels are compiled on first use; time them on their own.
    let grad_start = Instant::now();
    jit.compile_gradients()
        .context("compiling the gradient kernels")?;
    let grad_compile_ms = grad_start.elapsed().as_secs_f64() * 1e3;

    // A grid over [-1.5, 1.5]^3 scaled to the shape's bounds when they are known.
    let given = args
        .bounds
        .as_deref()
        .map(super::shape::parse_bounds)
        .transpose()?;
    let (lo, hi) = match given {
        Some(b) => (b.min.into(), b.max.into()),
        None => match flock_compiler::interval::shape_bounds(
            &shape.tape,
            [-50.0, -50.0, -50.0],
            [50.0, 50.0, 50.0],
        ) {
            flock_compiler::interval::Bounds::Finite { min, max } => (min, max),
            _ => ([-1.5; 3], [1.5; 3]),
        },
    };
    let side = (args.points as f64).cbrt().ceil().max(2.0) as usize;
    let grid = Grid::new(lo, hi, [side; 3]);
    let n = grid.len();
    let [xs, ys, zs] = grid.columns();
    let mut out = vec![0f32; n];

    // Each kernel runs once to warm caches and pages, then the median of five timed runs counts.
    fn median_time(mut run: impl FnMut()) -> f64 {
        run();
        let mut times: Vec<f64> = (0..5)
            .map(|_| {
                let t = Instant::now();
                run();
                t.elapsed().as_secs_f64()
            })
            .collect();
        times.sort_by(f64::total_cmp);
        times[2]
    }
    let mut acc = 0f32;
    let scalar_s = median_time(|| {
        for i in 0..n {
            acc += jit.eval(xs[i], ys[i], zs[i]);
        }
    });
    let threads = args.threads.max(1);
    let batch_s = median_time(|| {
        if threads == 1 {
            jit.eval_batch(&xs, &ys, &zs, &mut out);
        } else {
            let chunk = n.div_ceil(threads);
            std::thread::scope(|s| {
                for (((o, x), y), z) in out
                    .chunks_mut(chunk)
                    .zip(xs.chunks(chunk))
                    .zip(ys.chunks(chunk))
                    .zip(zs.chunks(chunk))
                {
                    let jit = &jit;
                    s.spawn(move || jit.eval_batch(x, y, z, o));
                }
            });
        }
    });
    let checksum: f64 = out.iter().map(|&v| f64::from(v)).sum();

    // The grid again, with the tape pruned region by region: once cold, then warm.
    let pruned = PrunedEval::new(&shape.tape).context("compiling for grid evaluation")?;
    let mut grid_out = vec![0f32; n];
    let cold = Instant::now();
    let mut grid_stats = pruned.eval(&grid, &mut grid_out);
    let grid_cold_ms = cold.elapsed().as_secs_f64() * 1e3;
    pruned.wait_optimized();
    let layers = side.div_ceil(threads);
    let grid_s = median_time(|| {
        if threads == 1 {
            grid_stats = pruned.eval(&grid, &mut grid_out);
        } else {
            std::thread::scope(|s| {
                for (t, part) in grid_out.chunks_mut(layers * side * side).enumerate() {
                    let (pruned, grid) = (&pruned, &grid);
                    let z = t * layers..(t * layers + layers).min(side);
                    s.spawn(move || pruned.eval_z_range(grid, z, part));
                }
            });
        }
    });
    // The box kernel alone, without pruning: what the grid's structure gives by itself.
    let mut unpruned = PrunedEval::new(&shape.tape).context("compiling for grid evaluation")?;
    unpruned.set_pruning(false);
    let mut unpruned_out = vec![0f32; n];
    unpruned.eval(&grid, &mut unpruned_out);
    unpruned.wait_optimized();
    let grid_unpruned_s = median_time(|| {
        unpruned.eval(&grid, &mut unpruned_out);
    });
    if unpruned_out
        .iter()
        .zip(&out)
        .any(|(a, b)| a != b && !(a.is_nan() && b.is_nan()))
    {
        anyhow::bail!("internal error: the box kernel and the batch kernel disagree");
    }
    let grid_max_diff = grid_out
        .iter()
        .zip(&out)
        .map(|(a, b)| f64::from((a - b).abs()))
        .fold(0.0, f64::max);
    // Pruning changes values by rounding only (see `Tape::choices`).
    if grid_out
        .iter()
        .zip(&out)
        .any(|(a, b)| (a - b).abs() > 1e-5 * b.abs().max(1.0))
    {
        anyhow::bail!("internal error: the pruned grid and the batch kernel disagree");
    }
    // The quick tier on its own, for comparison (the same results).
    let quick = JitFunction::with_tiers(&shape.tape, Tiers::QuickOnly)
        .context("compiling the quick kernel")?;
    let mut quick_out = vec![0f32; n];
    let quick_s = median_time(|| quick.eval_batch(&xs, &ys, &zs, &mut quick_out));
    if quick_out
        .iter()
        .zip(&out)
        .any(|(a, b)| a != b && !(a.is_nan() && b.is_nan()))
    {
        anyhow::bail!("internal error: the quick and optimised kernels disagree");
    }
    let (mut gv, mut gx, mut gy, mut gz) =
        (vec![0f32; n], vec![0f32; n], vec![0f32; n], vec![0f32; n]);
    let grad_s =
        median_time(|| jit.eval_grad_batch(&xs, &ys, &zs, &mut gv, [&mut gx, &mut gy, &mut gz]));
    // The interpreter is slow: time a sample of the points.
    let stride = 20;
    let mut slots = Vec::new();
    let mut iacc = 0.0;
    let interp_s = median_time(|| {
        for i in (0..n).step_by(stride) {
            iacc += shape.tape.eval_into(
                [f64::from(xs[i]), f64::from(ys[i]), f64::from(zs[i])],
                &mut slots,
            );
        }
    });
    let interp_n = n.div_ceil(stride);
    std::hint::black_box((acc, iacc, gv[0]));

    let r = Results {
        file: loaded.name,
        points: n,
        threads,
        tape_len: shape.tape.len(),
        compile_ms: front_ms + jit_ms,
        jit_ms,
        optimized_ms: front_ms + optimized_ms,
        grad_compile_ms,
        scalar_mpts: mpts(n, scalar_s),
        batch_mpts: mpts(n, batch_s),
        quick_batch_mpts: mpts(n, quick_s),
        grad_mpts: mpts(n, grad_s),
        interp_mpts: mpts(interp_n, interp_s),
        grid_mpts: mpts(n, grid_s),
        grid_cold_ms,
        grid_unpruned_mpts: mpts(n, grid_unpruned_s),
        grid_tapes: pruned.tapes(),
        grid_instructions_per_point: grid_stats.instructions_per_point(),
        grid_max_diff,
        checksum,
    };
    match args.format {
        Format::Json => outln!("{}", serde_json::to_string_pretty(&r)?)?,
        Format::Human => {
            outln!(
                "{}: {} instructions, {} points, {} thread(s)",
                r.file,
                r.tape_len,
                r.points,
                r.threads
            )?;
            let rows = [
                (
                    "compile",
                    format!("{:.3}", r.compile_ms),
                    "ms",
                    format!(
                        "parse + evaluate + optimise + JIT of the quick kernel; JIT alone {:.3} ms",
                        r.jit_ms
                    ),
                ),
                (
                    "optimised",
                    format!("{:.3}", r.optimized_ms),
                    "ms",
                    "until the optimised kernels, compiled in the background, are in".into(),
                ),
                (
                    "+ gradients",
                    format!("{:.3}", r.grad_compile_ms),
                    "ms",
                    "JIT of the gradient kernels, on first use".into(),
                ),
                (
                    "scalar",
                    format!("{:.1}", r.scalar_mpts),
                    "Mpts/s",
                    String::new(),
                ),
                (
                    "batch (SIMD)",
                    format!("{:.1}", r.batch_mpts),
                    "Mpts/s",
                    String::new(),
                ),
                (
                    "quick batch",
                    format!("{:.1}", r.quick_batch_mpts),
                    "Mpts/s",
                    "the first tier".into(),
                ),
                (
                    "gradient",
                    format!("{:.1}", r.grad_mpts),
                    "Mpts/s",
                    "SIMD batch of value and gradient".into(),
                ),
                (
                    "interpreter",
                    format!("{:.1}", r.interp_mpts),
                    "Mpts/s",
                    String::new(),
                ),
                (
                    "grid, pruned",
                    format!("{:.1}", r.grid_mpts),
                    "Mpts/s",
                    format!(
                        "{} tape{}, {:.1} instructions per point, first run {:.1} ms, values within {:.1e} of the batch kernel",
                        r.grid_tapes,
                        if r.grid_tapes == 1 { "" } else { "s" },
                        r.grid_instructions_per_point,
                        r.grid_cold_ms,
                        r.grid_max_diff
                    ),
                ),
                (
                    "grid, unpruned",
                    format!("{:.1}", r.grid_unpruned_mpts),
                    "Mpts/s",
                    "the box kernel on the whole tape".into(),
                ),
            ];
            for (label, figure, unit, note) in rows {
                if note.is_empty() {
                    outln!("  {label:<15}{figure:>10} {unit}")?;
                } else {
                    outln!("  {label:<15}{figure:>10} {unit:<6}  ({note})")?;
                }
            }
        }
    }
    Ok(Status::Ok)
}

/// The most points `flockc bench` lays out (800 MB of coordinates and results).
const MAX_POINTS: usize = 50_000_000;

fn parse_points(text: &str) -> Result<usize, String> {
    let n: usize = text
        .parse()
        .map_err(|_| format!("`{text}` is not a whole number of points"))?;
    if !(1..=MAX_POINTS).contains(&n) {
        return Err(format!("{n} points: the benchmark takes 1 to {MAX_POINTS}"));
    }
    Ok(n)
}
