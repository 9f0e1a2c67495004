//! `flockc fly --backend crazyswarm2|crazyflie|unity`: the flight through a real back end, or a
//! dry run of it on the simulator.

use anyhow::{Context as _, bail};
use clap::ValueEnum;
use flock_runtime::backend::Backend;
use flock_runtime::backend::dry_run::{Describe, DryRun};
use flock_runtime::backend::pilot::{
    PilotEvent, PilotOptions, PilotReport, StopRequest, StopSignal, StopSource, fly_with,
};
use flock_runtime::backend::sim::SimBackend;
use flock_runtime::mission::{FlyOptions, ShapeSpec, takeoff_grid};
use std::sync::{Arc, Mutex};

/// The stop button of the flight in progress, if any: Ctrl-C presses it (see
/// [`stop_active_flight`]) instead of killing flockc, which would leave drones without
/// setpoints.
static ACTIVE_FLIGHT: Mutex<Option<Arc<StopSignal>>> = Mutex::new(None);

/// Presses the stop button of the flight in progress (first press: land; second: stop the
/// motors). Returns false if no flight is in progress.
pub fn stop_active_flight() -> bool {
    let active = ACTIVE_FLIGHT.lock().unwrap_or_else(|e| e.into_inner());
    match active.as_ref() {
        Some(stop) => {
            stop.press();
            true
        }
        None => false,
    }
}

/// Makes `stop` the active flight's button until dropped.
struct ActiveFlight;

impl ActiveFlight {
    fn register(stop: &Arc<StopSignal>) -> ActiveFlight {
        *ACTIVE_FLIGHT.lock().unwrap_or_else(|e| e.into_inner()) = Some(Arc::clone(stop));
        ActiveFlight
    }
}

impl Drop for ActiveFlight {
    fn drop(&mut self) {
        *ACTIVE_FLIGHT.lock().unwrap_or_else(|e| e.into_inner()) = None;
    }
}

use super::shape;
use crate::Status;
use crate::output::Output;

/// Where a flight goes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum BackendKind {
    /// The built-in simulator (default): fast, with report, GIF and PNG.
    Sim,
    /// Crazyflies through Crazyswarm2 over ROS 2 (no ROS install needed).
    Crazyswarm2,
    /// Crazyflies over the Crazyradio, or CrazySim's firmware over UDP.
    Crazyflie,
    /// The seed paper's Unity scene over the ROS-TCP-Connector protocol.
    Unity,
}

/// How `flockc fly` reaches the swarm.
#[derive(clap::Args)]
#[command(next_help_heading = "Back end")]
pub struct BackendArgs {
    /// Where to fly.
    #[arg(long, value_enum, default_value_t = BackendKind::Sim)]
    backend: BackendKind,
    /// Run the flight on the simulator and print what the back end would send (topics and
    /// fields, or radio bytes) instead of sending it.
    #[arg(long)]
    dry_run: bool,
    /// Crazyswarm2's `crazyflies.yaml` (fileversion 3): the enabled robots are the drones.
    #[arg(long, value_name = "crazyflies.yaml")]
    config: Option<String>,
    /// A Crazyflie to fly, once per drone: `radio://0/80/2M/E7E7E7E7E7`, or
    /// `udp://127.0.0.1:19850` for CrazySim.
    #[arg(long = "uri", value_name = "URI")]
    uris: Vec<String>,
    /// The ROS 2 domain id (default: $ROS_DOMAIN_ID, else 0).
    #[arg(long)]
    domain: Option<u32>,
    /// Send `cmd_full_state` instead of `cmd_velocity_world` (Crazyswarm2's `sim` back end
    /// ignores velocity commands).
    #[arg(long)]
    full_state: bool,
    /// Where Crazyswarm2 drone positions come from: `poses` (motion capture's `/poses`, the
    /// default), `per-drone` (`/<name>/pose`) or `tf` (`/tf`; Crazyswarm2's `sim` back end).
    #[arg(long, value_name = "poses|per-drone|tf", default_value = "poses")]
    pose_source: String,
    /// How ROS 2 services map onto DDS: `enhanced` (Fast DDS, ROS 2's default), `cyclone`
    /// (rmw_cyclonedds) or `basic`.
    #[arg(
        long,
        value_name = "enhanced|cyclone|basic",
        default_value = "enhanced"
    )]
    services: String,
    /// Take off and land with velocity setpoints instead of the drones' high-level commander.
    #[arg(long)]
    no_high_level: bool,
    /// Where the Unity server listens (ROS-TCP-Endpoint's default port is 10000).
    #[arg(long, value_name = "ADDR", default_value = "0.0.0.0:10000")]
    bind: String,
    /// The serialization the Unity scene was built for: `ros2`, or `ros1` (the seed paper's
    /// scene, built for ROS Noetic).
    #[arg(long, value_name = "ros2|ros1", default_value = "ros2")]
    unity_protocol: String,
    /// Unity's coordinates: `ros` (the connector converted them to ROS, the default) or
    /// `unity` (x right, y up, z forward; Flock converts).
    #[arg(long, value_name = "ros|unity", default_value = "ros")]
    unity_frame: String,
    /// The control loop rate in Hz.
    #[arg(long, value_name = "HZ", default_value_t = 20.0)]
    rate: f64,
}

impl BackendArgs {
    /// Whether the flight runs on the built-in simulator (the classic `flockc fly`).
    pub fn is_sim(&self) -> bool {
        self.backend == BackendKind::Sim
    }
}

/// A back end opened from the flags: real, or a dry run on the simulator.
fn open<'a>(
    args: &BackendArgs,
    n: usize,
    options: &FlyOptions,
    out: &'a mut dyn std::io::Write,
) -> anyhow::Result<Box<dyn Backend + 'a>> {
    if args.dry_run {
        let names = names(args, n)?;
        let start = match &options.start_positions_m {
            Some(p) if p.len() == names.len() => p.clone(),
            _ => takeoff_grid(
                names.len(),
                options
                    .takeoff_spacing_m
                    .unwrap_or(2.0 * options.control.safety_distance_m),
            ),
        };
        let sim = SimBackend::new(options.sim.clone(), start);
        let describe = describe(args)?;
        // Crazyflies have an on-board high-level commander; Unity's drones do not.
        let high_level = args.backend != BackendKind::Unity && !args.no_high_level;
        return Ok(Box::new(
            DryRun::new(sim, names, describe, out).with_high_level_commander(high_level),
        ));
    }
    match args.backend {
        BackendKind::Sim => bail!("the simulator runs without the pilot"),
        BackendKind::Crazyswarm2 => open_crazyswarm2(args),
        BackendKind::Crazyflie => open_crazyflie(args),
        BackendKind::Unity => open_unity(args, n),
    }
}

/// The drones' names as the real back end would have them.
fn names(args: &BackendArgs, n: usize) -> anyhow::Result<Vec<String>> {
    match args.backend {
        BackendKind::Crazyswarm2 => crazyswarm2_names(args),
        BackendKind::Crazyflie => {
            if args.uris.is_empty() {
                bail!(
                    "no Crazyflie to fly\nhint: give one `--uri radio://0/80/2M/E7E7E7E7E7` per drone"
                );
            }
            Ok(args.uris.clone())
        }
        BackendKind::Unity | BackendKind::Sim => {
            if n == 0 {
                bail!("how many drones does the Unity scene have?\nhint: pass `-n N`");
            }
            Ok((1..=n).map(|i| format!("cf{i}")).collect())
        }
    }
}

#[cfg(feature = "crazyswarm2")]
fn crazyswarm2_names(args: &BackendArgs) -> anyhow::Result<Vec<String>> {
    let path = args.config.as_deref().context(
        "Crazyswarm2 needs its crazyflies.yaml\nhint: pass `--config path/to/crazyflies.yaml`",
    )?;
    Ok(flock_runtime::backend::crazyswarm2::read_crazyflies_yaml(
        std::path::Path::new(path),
    )?)
}

#[cfg(not(feature = "crazyswarm2"))]
fn crazyswarm2_names(_: &BackendArgs) -> anyhow::Result<Vec<String>> {
    not_built("crazyswarm2")
}

#[cfg(not(all(feature = "crazyswarm2", feature = "crazyflie", feature = "unity")))]
fn not_built<T>(feature: &str) -> anyhow::Result<T> {
    bail!(
        "this flockc was built without the `{feature}` back end\nhint: rebuild with `cargo install --path flockc --features {feature}`"
    )
}

fn describe(args: &BackendArgs) -> anyhow::Result<Describe<'static>> {
    match args.backend {
        #[cfg(feature = "crazyswarm2")]
        BackendKind::Crazyswarm2 => {
            use flock_runtime::backend::crazyswarm2::{CommandMode, dry_run_line};
            let mode = if args.full_state {
                CommandMode::FullState
            } else {
                CommandMode::Velocity
            };
            Ok(Box::new(move |name: &str, v| dry_run_line(name, mode, v)))
        }
        #[cfg(feature = "crazyflie")]
        BackendKind::Crazyflie => Ok(Box::new(|uri: &str, v| {
            flock_runtime::backend::crazyflie::dry_run_line(uri, v)
        })),
        #[cfg(feature = "unity")]
        BackendKind::Unity => Ok(Box::new(|name: &str, v| {
            flock_runtime::backend::unity::dry_run_line(name, v)
        })),
        _ => Ok(Box::new(|name: &str, v: [f64; 3]| {
            format!(
                "{name} <- velocity ({:.3}, {:.3}, {:.3}) m/s",
                v[0], v[1], v[2]
            )
        })),
    }
}

#[cfg(feature = "crazyswarm2")]
fn open_crazyswarm2(args: &BackendArgs) -> anyhow::Result<Box<dyn Backend>> {
    use flock_runtime::backend::crazyswarm2::{CommandMode, Crazyswarm2Backend, Crazyswarm2Config};
    let path = args.config.as_deref().context(
        "Crazyswarm2 needs its crazyflies.yaml\nhint: pass `--config path/to/crazyflies.yaml`",
    )?;
    let mut config = Crazyswarm2Config::new(path);
    if let Some(d) = args.domain {
        config.domain_id = Some(d);
    }
    if args.full_state {
        config.command_mode = CommandMode::FullState;
    }
    config.pose_source = args.pose_source.parse().map_err(anyhow::Error::msg)?;
    config.service_mapping = args.services.parse().map_err(anyhow::Error::msg)?;
    config.use_high_level = !args.no_high_level;
    eprintln!(
        "connecting to Crazyswarm2 on ROS 2 domain {} ...",
        config.resolved_domain_id()?
    );
    Ok(Box::new(Crazyswarm2Backend::connect(&config)?))
}

#[cfg(not(feature = "crazyswarm2"))]
fn open_crazyswarm2(_: &BackendArgs) -> anyhow::Result<Box<dyn Backend>> {
    not_built("crazyswarm2")
}

#[cfg(feature = "crazyflie")]
fn open_crazyflie(args: &BackendArgs) -> anyhow::Result<Box<dyn Backend>> {
    use flock_runtime::backend::crazyflie::{CrazyflieBackend, CrazyflieConfig};
    let uris = names(args, 0)?;
    let config = CrazyflieConfig::new(uris);
    Ok(Box::new(CrazyflieBackend::connect(&config)?))
}

#[cfg(not(feature = "crazyflie"))]
fn open_crazyflie(_: &BackendArgs) -> anyhow::Result<Box<dyn Backend>> {
    not_built("crazyflie")
}

#[cfg(feature = "unity")]
fn open_unity(args: &BackendArgs, n: usize) -> anyhow::Result<Box<dyn Backend>> {
    use flock_runtime::backend::unity::{UnityBackend, UnityConfig};
    if n == 0 {
        bail!("how many drones does the Unity scene have?\nhint: pass `-n N`");
    }
    let mut config = UnityConfig::with_count(n);
    config.bind = args.bind.parse().map_err(|_| {
        anyhow::anyhow!(
            "`--bind {}`: expected an address like `0.0.0.0:10000`",
            args.bind
        )
    })?;
    config.protocol = args.unity_protocol.parse().map_err(anyhow::Error::msg)?;
    config.frame = args.unity_frame.parse().map_err(anyhow::Error::msg)?;
    eprintln!(
        "waiting up to {:.0} s for Unity ({}) on {} ...",
        config.wait_timeout_s,
        config.protocol.name(),
        config.bind
    );
    Ok(Box::new(UnityBackend::listen(&config)?))
}

#[cfg(not(feature = "unity"))]
fn open_unity(_: &BackendArgs, _: usize) -> anyhow::Result<Box<dyn Backend>> {
    not_built("unity")
}

/// Flies `shapes` through the back end the flags name; Ctrl-C lands everyone, a second
/// Ctrl-C stops the motors.
pub fn fly(
    args: &BackendArgs,
    shapes: &[ShapeSpec<'_>],
    n: usize,
    options: &FlyOptions,
    report_path: Option<&str>,
) -> anyhow::Result<Status> {
    let pilot = PilotOptions {
        fly: options.clone(),
        rate_hz: args.rate,
        ..PilotOptions::default()
    };
    let mut stdout = std::io::stdout();
    let mut backend = open(args, n, options, &mut stdout)?;
    let stop = Arc::new(StopSignal::default());
    let _active = ActiveFlight::register(&stop);
    // Ctrl-C presses `stop` now (`crate::interrupt`).
    eprintln!(
        "flying {} drones through `{}`{} — Ctrl-C lands them all, a second Ctrl-C stops the motors",
        backend.drones().len(),
        backend.name(),
        if args.dry_run {
            " (dry run: nothing is sent)"
        } else {
            ""
        }
    );
    let bar = shape::progress_bar(1000, "flying");
    let mut on_event = |e: &PilotEvent| match e {
        PilotEvent::Progress {
            phase,
            t_s,
            at_goal_fraction,
        } => {
            bar.set_message(format!(
                "{phase} t={t_s:.1}s {:.0}% at goal",
                100.0 * at_goal_fraction
            ));
            bar.set_position((at_goal_fraction * 1000.0) as u64);
        }
        PilotEvent::Phase { name, t_s } => bar.set_message(format!("{name} t={t_s:.1}s")),
        PilotEvent::DroneLost(l) => bar.println(format!(
            "warning: t={:.1}s drone `{}` lost ({:?}): landing it; the others re-form",
            l.t_s, l.name, l.reason
        )),
        PilotEvent::Reassigned { drones, t_s } => {
            bar.println(format!("t={t_s:.1}s re-assigned {drones} drones"))
        }
        PilotEvent::LinkError { t_s, message } => {
            bar.println(format!("warning: t={t_s:.1}s {message}"))
        }
        PilotEvent::Stopping { t_s } => {
            bar.println(format!("t={t_s:.1}s stop requested: landing every drone"))
        }
    };
    let result = fly_with(&mut *backend, shapes, &pilot, &*stop, &mut on_event);
    bar.finish_and_clear();
    let report = result.context("the flight failed")?;
    print_report(&report)?;
    if let Some(path) = report_path {
        Output::write_all_and_commit(path, serde_json::to_string_pretty(&report)?.as_bytes())?;
        eprintln!("wrote {path}");
    }
    if stop.requested() != StopRequest::None {
        return Ok(Status::Errors);
    }
    Ok(
        if report.lost.is_empty() && report.shapes.iter().all(|s| s.time_to_form_s.is_some()) {
            Status::Ok
        } else {
            Status::Errors
        },
    )
}

fn print_report(r: &PilotReport) -> std::io::Result<()> {
    outln!(
        "{} drones through `{}`: {:.1} s, {} setpoints sent, {} link errors{}",
        r.drones,
        r.backend,
        r.duration_s,
        r.setpoints_sent,
        r.link_errors,
        if r.stopped { ", stopped early" } else { "" }
    )?;
    outln!(
        "{:<16} {:>8} {:>10} {:>8} {:>10} {:>7}",
        "shape",
        "formed_s",
        "min_dist_m",
        "unsafe",
        "max|sdf|_m",
        "drones"
    )?;
    for s in &r.shapes {
        let formed = s
            .time_to_form_s
            .map_or("never".to_string(), |t| format!("{t:.1}"));
        outln!(
            "{:<16} {:>8} {:>10.3} {:>8} {:>10.4} {:>7}",
            s.shape,
            formed,
            s.min_distance_m,
            s.safety_violations,
            s.final_max_abs_sdf_m,
            s.drones
        )?;
    }
    for l in &r.lost {
        outln!("lost: `{}` at t={:.1}s ({:?})", l.name, l.t_s, l.reason)?;
    }
    let s = &r.safety;
    if s.non_finite + s.speed_clamped + s.accel_clamped + s.fence_clamped > 0 {
        outln!(
            "supervisor: {} non-finite commands replaced by hover, {} speed / {} acceleration / {} fence clamps",
            s.non_finite,
            s.speed_clamped,
            s.accel_clamped,
            s.fence_clamped
        )?;
    }
    Ok(())
}
