//! `flockc info FILE [-n N] [--format json]`: a shape's size, floor, area, volume and the drone
//! counts it suits, the same numbers `fly` decides on.

use flock_runtime::engine::mission::FlyOptions;
use flock_runtime::planning::placement;
use serde::Serialize;

use super::shape;
use crate::Status;
use crate::report::Format;

/// Arguments of `flockc info`.
#[derive(clap::Args)]
pub struct Args {
    /// The program (a path, `-` for standard input, or a library shape name).
    #[arg(value_name = "FILE")]
    file: String,
    /// Number of drones: also say whether they fit, and the scale that would make them.
    #[arg(short)]
    n: Option<usize>,
    /// `human` (one fact per line) or `json`.
    #[arg(long, value_enum, default_value_t = Format::Human)]
    format: Format,
    /// The flight volume (default: the simulator's, 200 x 200 x 100 m).
    #[command(flatten)]
    volume: super::fly::VolumeFlags,
    /// For a shape that moves (its program reads `t`): the time in seconds since it began;
    /// the facts are those of the shape at that instant.
    #[arg(long = "time", value_name = "T", default_value_t = 0.0, allow_hyphen_values = true, value_parser = super::parse_time_s)]
    time_s: f64,
}

/// What `info` reports. Lengths in metres, areas in m², volumes in m³.
#[derive(Clone, Debug, Serialize)]
pub struct Info {
    /// The lowest corner of the bounds.
    pub bounds_min: [f64; 3],
    /// The highest corner of the bounds.
    pub bounds_max: [f64; 3],
    /// Whether every face of the bounds is within `max(2 cm, 1 %)` of the surface.
    pub bounds_tight: bool,
    /// The bounds' extent along x, y, z.
    pub size_m: [f64; 3],
    /// The lowest point the floor check decides on.
    pub lowest_z_m: f64,
    /// The surface area the feasibility check decides on.
    pub surface_area_m2: f64,
    /// The solid's volume.
    pub volume_m3: f64,
    /// The spacing drones keep at their goals (the default flight parameters).
    pub spacing_m: f64,
    /// The fewest drones that still draw the surface (neighbours within twice the spacing).
    pub drones_min: usize,
    /// The most drones that fit at the spacing.
    pub drones_max: usize,
    /// The flight volume the facts below are for (`--volume`, `--ceiling`).
    pub volume_min: [f64; 3],
    /// See `volume_min`.
    pub volume_max: [f64; 3],
    /// Whether the shape, lifted to clear the floor if it must be, lies inside the part of the
    /// volume a shape may fill (0.3 m inside the walls and ceiling, above the floor clearance).
    pub fits_volume: bool,
    /// The largest scale at which it fits that part of the volume (`fly --fit` scales down to
    /// it, and cannot scale up past it for the drones).
    pub max_scale: f64,
    /// Whether the shape moves: its program reads the time `t`.
    pub dynamic: bool,
    /// A shape that moves: the instant the facts are for (`--time`), seconds.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub time_s: Option<f64>,
    /// The period the program declares (`period = ...`), seconds.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub period_s: Option<f64>,
    /// The duration the program declares (`duration = ...`), seconds.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub duration_s: Option<f64>,
    /// With `-n`: whether N drones fit as the shape is.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fits: Option<bool>,
    /// With `-n`: the scale `fly --fit` would apply (1 if they fit).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scale_to_fit: Option<f64>,
    /// With `-n`: how far `fly --fit` would lift the shape (`null` if it clears the floor).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lift_m: Option<Option<f64>>,
}

/// The facts about a loaded shape in the flight volume `volume`, for `n` drones if given; a
/// shape that moves is described at `time_s` (the instant it was loaded at).
pub fn info(
    s: &shape::FieldShape,
    n: Option<usize>,
    volume: &flock_runtime::Aabb,
    time_s: f64,
) -> anyhow::Result<Info> {
    let motion = s.loaded.shape.motion;
    let spacing_m = FlyOptions::default().goal_spacing_m();
    let area = placement::surface_area_m2(&s.field, &s.bounds)
        .map_err(|e| anyhow::anyhow!("{}: {e}", s.name))?;
    let (drones_min, drones_max) = placement::drone_range(area, spacing_m);
    let lowest_z_m = s.lowest_sure_z_m();
    let fit = n.map(|n| placement::fit_for(area, n, spacing_m));
    let room = flock_runtime::planning::plan::room_for(&s.bounds, lowest_z_m, volume);
    Ok(Info {
        bounds_min: s.bounds.min.into(),
        bounds_max: s.bounds.max.into(),
        bounds_tight: s.found.as_ref().is_none_or(|f| f.is_tight()),
        size_m: s.bounds.size().into(),
        lowest_z_m,
        surface_area_m2: area,
        volume_m3: placement::solid_volume_m3(&s.field, &s.bounds, 96),
        spacing_m,
        drones_min,
        drones_max,
        volume_min: volume.min.into(),
        volume_max: volume.max.into(),
        fits_volume: room.fits,
        max_scale: room.max_scale,
        dynamic: motion.dynamic,
        time_s: motion.dynamic.then_some(time_s),
        period_s: motion.period_s,
        duration_s: motion.duration_s,
        fits: fit.map(|f| f.fits),
        scale_to_fit: fit.map(|f| f.scale_to_fit),
        lift_m: n.map(|_| placement::lift_m(lowest_z_m)),
    })
}

/// Prints the facts about one shape.
pub fn run(args: Args) -> anyhow::Result<Status> {
    let s = match shape::load_at(&args.file, None, true, args.time_s)? {
        Ok(s) => s,
        Err(status) => return Ok(status),
    };
    let volume = args.volume.or_simulator()?;
    let i = info(&s, args.n, &volume, args.time_s)?;
    match args.format {
        Format::Json => outln!("{}", serde_json::to_string_pretty(&i)?)?,
        Format::Human => {
            let v = |p: [f64; 3]| format!("{:.3}, {:.3}, {:.3}", p[0], p[1], p[2]);
            outln!("bounds_min: {}", v(i.bounds_min))?;
            outln!("bounds_max: {}", v(i.bounds_max))?;
            outln!("bounds_tight: {}", i.bounds_tight)?;
            outln!("size_m: {}", v(i.size_m))?;
            outln!("lowest_z_m: {:.3}", i.lowest_z_m)?;
            outln!("surface_area_m2: {:.2}", i.surface_area_m2)?;
            outln!("volume_m3: {:.2}", i.volume_m3)?;
            outln!("spacing_m: {:.4}", i.spacing_m)?;
            outln!("drones_min: {}", i.drones_min)?;
            outln!("drones_max: {}", i.drones_max)?;
            outln!("volume: {} to {}", v(i.volume_min), v(i.volume_max))?;
            outln!("fits_volume: {}", i.fits_volume)?;
            outln!("max_scale: {:.3}", i.max_scale)?;
            outln!("dynamic: {}", i.dynamic)?;
            for (name, value) in [
                ("time_s", i.time_s),
                ("period_s", i.period_s),
                ("duration_s", i.duration_s),
            ] {
                if let Some(v) = value {
                    outln!("{name}: {v}")?;
                }
            }
            if let (Some(fits), Some(scale)) = (i.fits, i.scale_to_fit) {
                outln!("fits: {fits}")?;
                outln!("scale_to_fit: {scale:.3}")?;
            }
            if let Some(lift) = i.lift_m {
                match lift {
                    Some(l) => outln!("lift_m: {l:.3}")?,
                    None => outln!("lift_m: none")?,
                }
            }
        }
    }
    Ok(Status::Ok)
}
