//! `flockc fly SHAPE [SHAPE ...] -n N` and `flockc distribute FILE -n N`

use std::io::Write as _;

use anyhow::{Context as _, bail};
use clap::ValueEnum;
use flock_runtime::control::ControllerKind;
use flock_runtime::distribute::{self, DistributeError, DistributeOptions, Method};
use flock_runtime::mission::{self, FlyOptions, ShapeSpec};
use flock_runtime::picture::{self, GifOptions, PictureOptions};
use flock_runtime::sim::VehicleModel;
use flock_runtime::{Aabb, Field, Placed, Point};

use super::shape::{self, FieldShape};
use crate::Status;

/// The flocking controller.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Controller {
    /// Goal attraction with Vásárhelyi's braking curve, repulsion, alignment and walls (default).
    Flock,
    /// FlockGPT's artificial potential field, with separation in 3-D.
    Apf,
    /// Synchronised straight lines after a minimum-sum-of-squares assignment (CAPT).
    Capt,
}

/// The vehicle model of the simulator.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Model {
    /// A point mass with a first-order velocity response (fast; for large swarms).
    Point,
    /// The Crazyflie 2.1 rigid body with its on-board cascade.
    Quad,
}

/// The point distributor.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum DistMethod {
    /// Surface samples, sample elimination to exactly N, surface repulsion (default).
    Even,
    /// FlockGPT's pipeline, as the baseline.
    Paper,
}

/// Arguments of `flockc fly`.
#[derive(clap::Args)]
pub struct Args {
    /// Shapes to form in turn (paths or library names).
    #[arg(required = true, value_name = "SHAPE")]
    shapes: Vec<String>,
    /// Number of drones (default 64 in the simulator; a real back end's count comes from its
    /// configuration).
    #[arg(short)]
    n: Option<usize>,
    /// Where the drones start: `grid` (the take-off grid, default), `random` (scattered on the
    /// floor, seeded) or a CSV file of `x,y,z` per line (one line per drone).
    #[arg(long, value_name = "grid|random|FILE.csv", default_value = "grid")]
    from: String,
    /// The controller (default `flock`, or the one in `--params`).
    #[arg(long, value_enum)]
    controller: Option<Controller>,
    /// The vehicle model (default `point`, or the one in `--params`).
    #[arg(long, value_enum)]
    model: Option<Model>,
    /// Flight parameters: a preset, `crazyflie` (the default: 0.3 m safety distance,
    /// 0.8 m/s) or `show` (outdoor show drones: 2 m, 4 m/s; use with `--fit`), or a TOML
    /// file with the fields of `FlyOptions` (`[control]`, `[sim]`, `[distribute]`, ...;
    /// docs/params/ has both presets written out); anything left out keeps its default.
    /// Flags given here win.
    #[arg(long, value_name = "crazyflie|show|params.toml")]
    params: Option<String>,
    /// Random seed (distribution and simulator noise).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Move every shape by `X,Y,Z` metres.
    #[arg(long, value_name = "X,Y,Z", allow_hyphen_values = true)]
    offset: Option<String>,
    /// Lift a shape that dips below the floor, and scale up one too small for the drones.
    #[arg(long)]
    fit: bool,
    /// Write the trajectories as CSV: `t,id,x,y,z,vx,vy,vz` with a header line.
    #[arg(long, value_name = "traj.csv")]
    record: Option<String>,
    /// Write the flight report as JSON.
    #[arg(long, value_name = "report.json")]
    report: Option<String>,
    /// Write the flight as an animated GIF (a drone show: night sky, glowing drones, orbiting camera).
    #[arg(long, value_name = "out.gif")]
    gif: Option<String>,
    /// Write a picture of the final formation.
    #[arg(long, value_name = "out.png")]
    png: Option<String>,
    /// Bounds `x0,y0,z0,x1,y1,z1` for every shape instead of the computed ones.
    #[arg(long, value_name = "BOX", allow_hyphen_values = true)]
    bounds: Option<String>,
    // Last: its options go under their own help heading.
    #[command(flatten)]
    backend: super::live::BackendArgs,
}

fn parse_point(text: &str, flag: &str) -> anyhow::Result<Point> {
    let v: Vec<f64> = text
        .split(',')
        .map(|s| s.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| anyhow::anyhow!("`{flag} {text}`: expected `x,y,z`"))?;
    if v.len() != 3 || v.iter().any(|x| !x.is_finite()) {
        bail!("`{flag} {text}`: expected three finite numbers `x,y,z`");
    }
    Ok([v[0], v[1], v[2]])
}

/// How a shape is placed for flight: offset, lifted above the floor, scaled to fit the swarm.
struct Placement {
    scale: f64,
    pivot: Point,
    offset_m: Point,
}

/// Checks a shape against the floor and the swarm before flight, and fixes it with `--fit`.
fn place(
    s: &FieldShape,
    offset: Point,
    n: usize,
    spacing_m: f64,
    fit: bool,
) -> anyhow::Result<Placement> {
    let mut p = Placement {
        scale: 1.0,
        pivot: [
            0.5 * (s.bounds.min[0] + s.bounds.max[0]),
            0.5 * (s.bounds.min[1] + s.bounds.max[1]),
            s.bounds.min[2],
        ],
        offset_m: offset,
    };
    // Feasibility: can the surface hold n drones at the safety distance?
    let placed = Placed {
        inner: &s.field,
        scale: 1.0,
        pivot: p.pivot,
        offset_m: offset,
    };
    let b = moved_bounds(&s.bounds, &placed);
    let area = flock_runtime::placement::surface_area_m2(&placed, &b)
        .map_err(|e| anyhow::anyhow!("{}: {e}", s.name))?;
    let needed = flock_runtime::placement::fit_for(area, n, spacing_m);
    if !needed.fits {
        let scale = needed.scale_to_fit;
        if fit {
            p.scale = scale;
            eprintln!(
                "note: `{}` scaled by {:.2} so that {n} drones fit {spacing_m} m apart (--fit)",
                s.name, p.scale
            );
        } else {
            bail!(
                "`{}` is too small for {n} drones {spacing_m} m apart (surface {area:.1} m²)\nhint: scale it by {scale:.2} or more (`--fit` does this), or fly fewer drones",
                s.name
            );
        }
    }
    let floor_clearance_m = flock_runtime::placement::FLOOR_CLEARANCE_M;
    let scaled = Placed {
        inner: &s.field,
        scale: p.scale,
        pivot: p.pivot,
        offset_m: offset,
    };
    let b = moved_bounds(&s.bounds, &scaled);
    // Where the bounds are loose, only the surface found refuses (issue #13).
    let lowest_z_m = scaled.place([s.bounds.min[0], s.bounds.min[1], s.lowest_sure_z_m()])[2];
    if lowest_z_m < floor_clearance_m {
        if fit {
            p.offset_m[2] += 0.5 - b.min[2];
            eprintln!(
                "note: `{}` lifted by {:.2} m to stand 0.5 m above the floor (--fit)",
                s.name,
                0.5 - b.min[2]
            );
        } else {
            bail!(
                "`{}` reaches {:.2} m, below the floor clearance of {floor_clearance_m} m\nhint: lift it with `--offset 0,0,{:.2}` or let `--fit` do it",
                s.name,
                lowest_z_m,
                0.5 - lowest_z_m
            );
        }
    }
    Ok(p)
}

fn moved_bounds(b: &Aabb, placed: &Placed<'_>) -> Aabb {
    Aabb::new(placed.place(b.min), placed.place(b.max))
}

/// Flies the swarm through the shapes in the simulator.
pub fn run(args: Args) -> anyhow::Result<Status> {
    let mut loaded = Vec::new();
    for arg in &args.shapes {
        match shape::load(arg, args.bounds.as_deref(), true)? {
            Ok(s) => loaded.push(s),
            Err(status) => return Ok(status),
        }
    }
    let offset = args
        .offset
        .as_deref()
        .map(|o| parse_point(o, "--offset"))
        .transpose()?
        .unwrap_or([0.0; 3]);
    let mut options = match &args.params {
        Some(preset) if preset == "crazyflie" => FlyOptions::default(),
        Some(preset) if preset == "show" => FlyOptions::show_scale(),
        Some(path) => {
            let text = std::fs::read_to_string(path).with_context(|| format!("reading {path}"))?;
            toml::from_str::<FlyOptions>(&text).map_err(|e| anyhow::anyhow!("{path}: {e}\nhint: the file holds `FlyOptions` fields, e.g. `[control]\nsafety_distance_m = 0.4`"))?
        }
        None => FlyOptions::default(),
    };
    if let Some(c) = args.controller {
        options.control.kind = match c {
            Controller::Flock => ControllerKind::Flock,
            Controller::Apf => ControllerKind::Apf,
            Controller::Capt => ControllerKind::Capt,
        };
    }
    if let Some(m) = args.model {
        options.sim.model = match m {
            Model::Point => VehicleModel::PointMass,
            Model::Quad => VehicleModel::Quadrotor,
        };
    }
    options.sim.seed = args.seed;
    options.distribute.seed = args.seed;
    let from_file = match args.from.as_str() {
        "grid" | "random" => None,
        path => Some(super::render::read_points(path).with_context(|| format!("--from {path}"))?),
    };
    let n = match (args.n, &from_file) {
        (Some(n), _) => n,
        (None, Some(points)) => points.len(),
        (None, None) if args.backend.is_sim() => 64,
        (None, None) => 0,
    };
    options.start_positions_m = match args.from.as_str() {
        "grid" => None,
        "random" => Some(mission::random_start(
            n,
            options
                .takeoff_spacing_m
                .unwrap_or(2.0 * options.control.safety_distance_m),
            args.seed,
        )),
        _ => from_file,
    };
    options.record = args.record.is_some() || args.gif.is_some();
    let spacing = options.goal_spacing_m();
    let placements: Vec<Placement> = loaded
        .iter()
        .map(|s| place(s, offset, n.max(1), spacing, args.fit))
        .collect::<anyhow::Result<_>>()?;
    let placed: Vec<Placed<'_>> = loaded
        .iter()
        .zip(&placements)
        .map(|(s, p)| Placed {
            inner: &s.field,
            scale: p.scale,
            pivot: p.pivot,
            offset_m: p.offset_m,
        })
        .collect();
    let specs: Vec<ShapeSpec<'_>> = loaded
        .iter()
        .zip(&placed)
        .map(|(s, f)| ShapeSpec {
            name: &s.name,
            field: f as &dyn Field,
            bounds: moved_bounds(&s.bounds, f),
        })
        .collect();

    if !args.backend.is_sim() {
        return super::live::fly(&args.backend, &specs, n, &options, args.report.as_deref());
    }
    let bar = shape::progress_bar(1000, "flying");
    let mut progress = |p: &mission::Progress| {
        bar.set_message(format!(
            "{} t={:.1}s {:.0}% at goal",
            p.phase,
            p.t_s,
            100.0 * p.at_goal_fraction
        ));
        bar.set_position((p.at_goal_fraction * 1000.0) as u64);
    };
    let flight = mission::fly(&specs, n, &options, &mut progress)
        .context("the flight could not be planned")?;
    bar.finish_and_clear();

    let r = &flight.report;
    outln!(
        "{} drones, {:.1} s simulated in {:.2} s ({:.0}x real time)",
        r.drones,
        r.sim_time_s,
        r.wall_time_s,
        r.realtime_factor
    )?;
    outln!(
        "{:<16} {:>10} {:>10} {:>9} {:>10} {:>9} {:>9} {:>10}",
        "shape",
        "formed_s",
        "min_dist_m",
        "unsafe",
        "collisions",
        "vmax_mps",
        "amax_mps2",
        "max|sdf|_m"
    )?;
    let mut any_unsafe = false;
    for s in &r.shapes {
        any_unsafe |= s.collisions > 0;
        let formed = s
            .time_to_form_s
            .map_or("never".to_string(), |t| format!("{t:.1}"));
        outln!(
            "{:<16} {:>10} {:>10.3} {:>9} {:>10} {:>9.2} {:>9.2} {:>10.4}",
            s.shape,
            formed,
            s.min_distance_m,
            s.safety_violations,
            s.collisions,
            s.max_speed_mps,
            s.max_accel_mps2,
            s.final_max_abs_sdf_m
        )?;
    }
    if let Some(path) = &args.report {
        std::fs::write(path, serde_json::to_string_pretty(r)?)
            .with_context(|| format!("writing {path}"))?;
        eprintln!("wrote {path}");
    }
    if let (Some(path), Some(rec)) = (&args.record, &flight.recording) {
        let mut f = std::io::BufWriter::new(
            std::fs::File::create(path).with_context(|| format!("creating {path}"))?,
        );
        rec.write_csv(&mut f)?;
        f.flush()?;
        eprintln!("wrote {path}");
    }
    if let (Some(path), Some(rec)) = (&args.gif, &flight.recording) {
        let tmp = format!("{path}.flock-tmp");
        let mut f = std::io::BufWriter::new(
            std::fs::File::create(&tmp).with_context(|| format!("creating {tmp}"))?,
        );
        picture::write_gif(rec, &GifOptions::default(), &mut f).context("drawing the GIF")?;
        f.flush()?;
        drop(f);
        std::fs::rename(&tmp, path).with_context(|| format!("writing {path}"))?;
        eprintln!("wrote {path}");
    }
    if let (Some(path), Some(last)) = (&args.png, flight.goals.last()) {
        let spec = specs.last().map(|s| (s.field, &s.bounds));
        let tmp = format!("{path}.flock-tmp");
        let mut f = std::io::BufWriter::new(
            std::fs::File::create(&tmp).with_context(|| format!("creating {tmp}"))?,
        );
        let opts = PictureOptions {
            width: 800,
            height: 600,
            ..PictureOptions::default()
        };
        picture::write_png(last, spec, &opts, &mut f).context("drawing the PNG")?;
        f.flush()?;
        drop(f);
        std::fs::rename(&tmp, path).with_context(|| format!("writing {path}"))?;
        eprintln!("wrote {path}");
    }
    Ok(if any_unsafe {
        Status::Errors
    } else {
        Status::Ok
    })
}

/// Arguments of `flockc distribute`.
#[derive(clap::Args)]
pub struct DistributeArgs {
    /// The program (a path, `-`, or a library shape name).
    #[arg(value_name = "FILE")]
    file: String,
    /// Number of points (drones).
    #[arg(short, default_value_t = 64)]
    n: usize,
    /// The method: `even` (default) or `paper` (FlockGPT's, as a baseline).
    #[arg(long, value_enum, default_value_t = DistMethod::Even)]
    method: DistMethod,
    /// Random seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Refuse if the surface cannot hold the points this far apart (metres).
    #[arg(long)]
    min_spacing: Option<f64>,
    /// Write the points: `.csv` (`x,y,z` per line) or `.json`.
    #[arg(short, long, value_name = "points.csv")]
    output: Option<String>,
    /// Bounds `x0,y0,z0,x1,y1,z1` instead of the computed ones.
    #[arg(long, value_name = "BOX", allow_hyphen_values = true)]
    bounds: Option<String>,
}

/// Spreads points over the surface and prints the metrics.
pub fn run_distribute(args: DistributeArgs) -> anyhow::Result<Status> {
    let s = match shape::load(&args.file, args.bounds.as_deref(), true)? {
        Ok(s) => s,
        Err(status) => return Ok(status),
    };
    let options = DistributeOptions {
        method: match args.method {
            DistMethod::Even => Method::Even,
            DistMethod::Paper => Method::Paper,
        },
        seed: args.seed,
        min_spacing_m: args.min_spacing,
        ..DistributeOptions::default()
    };
    let start = std::time::Instant::now();
    let d = match distribute::distribute(&s.field, &s.bounds, args.n, &options) {
        Ok(d) => d,
        Err(e @ DistributeError::TooSmall { .. }) => bail!(
            "{}: {e}\nhint: scale the shape up, or use fewer points",
            s.name
        ),
        Err(e) => return Err(e).context(format!("distributing {} points on {}", args.n, s.name)),
    };
    let ms = start.elapsed().as_secs_f64() * 1e3;
    let m = distribute::metrics(&s.field, &s.bounds, &d.points)
        .context("measuring the distribution")?;
    outln!(
        "{}: {} points in {ms:.1} ms ({:?})",
        s.name,
        d.points.len(),
        args.method
    )?;
    outln!("  max|sdf|       {:.2e} m", m.max_abs_sdf_m)?;
    outln!(
        "  nn_min/d_hex   {:.3}   (nn_min {:.3} m, d_hex {:.3} m)",
        m.nn_min_over_d_hex,
        m.nn_min_m,
        m.d_hex_m
    )?;
    outln!("  nn_mean/d_hex  {:.3}", m.nn_mean_over_d_hex)?;
    outln!("  covering       {:.3} m", m.covering_radius_m)?;
    outln!("  area           {:.2} m²", m.area_m2)?;
    if let Some(path) = &args.output {
        let text = if path.ends_with(".json") {
            serde_json::to_string_pretty(&d.points)?
        } else {
            d.points
                .iter()
                .map(|p| format!("{},{},{}\n", p[0], p[1], p[2]))
                .collect()
        };
        std::fs::write(path, text).with_context(|| format!("writing {path}"))?;
        eprintln!("wrote {path}");
    }
    Ok(Status::Ok)
}
