//! The fixed-rate flocking loop over any [`Backend`].
//!
//! [`fly_with`] takes the swarm from wherever the back end says it stands, forms each shape in
//! turn, holds it, returns above the start positions and lands — the same flight as
//! [`crate::mission::fly`], but through the [`Backend`] trait, on the back end's clock, with
//! what real drones need:
//!
//! - a fixed control rate, streaming a setpoint to every flying drone on every tick (a
//!   Crazyflie cuts its motors after 2 s without one);
//! - the [`Supervisor`] between controller and back end, and a last check that no setpoint is
//!   ever non-finite;
//! - a watchdog per drone: a drone whose pose stops updating for
//!   [`PilotOptions::pose_timeout_s`], or whose link keeps failing, is landed and dropped; the
//!   others re-distribute the current shape among themselves and hold it;
//! - a link that fails for longer than [`PilotOptions::link_timeout_s`] lands everyone the
//!   back end can still reach and ends the flight with [`PilotError::LinkLost`];
//! - a stop flag (Ctrl-C): every drone lands where it is, then the flight ends.
//!
//! ```
//! use flock_runtime::backend::pilot::{fly_with, PilotOptions};
//! use flock_runtime::backend::sim::SimBackend;
//! use flock_runtime::field::{Aabb, Sphere};
//! use flock_runtime::mission::{takeoff_grid, ShapeSpec};
//! use flock_runtime::sim::SimParams;
//! use std::sync::atomic::AtomicBool;
//!
//! let ball = Sphere { center: [0.0, 0.0, 2.0], radius_m: 0.8 };
//! let shape = ShapeSpec {
//!     name: "ball",
//!     field: &ball,
//!     bounds: Aabb::new([-0.8, -0.8, 1.2], [0.8, 0.8, 2.8]),
//! };
//! let mut swarm = SimBackend::new(SimParams::default(), takeoff_grid(8, 0.6));
//! let mut options = PilotOptions::default();
//! options.fly.hold_s = 1.0;
//! let report = fly_with(&mut swarm, &[shape], &options, &AtomicBool::new(false), &mut |_| {})
//!     .unwrap();
//! assert!(report.shapes[0].time_to_form_s.is_some());
//! assert!(report.lost.is_empty() && !report.stopped);
//! ```

use super::{Backend, BackendError, PoseSample, Setpoint};
use crate::assign::{AssignError, assign};
use crate::control::{ControlParams, Controller};
use crate::field::Point;
use crate::grid::{Grid, dist2};
use crate::mission::{
    FlyError, FlyOptions, ShapeSpec, arena_and_limits, check_options, plan_shape,
};
use crate::safety::{SafetyStats, Supervisor};
use serde::{Deserialize, Serialize};
use std::collections::HashSet;
use std::sync::atomic::{AtomicBool, AtomicU8, Ordering};

/// What the operator asked for, checked on every tick.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StopRequest {
    /// Fly on.
    None,
    /// Land every drone where it is, then end the flight.
    Land,
    /// Stop every motor now (drones fall), then end the flight.
    Emergency,
}

/// Where stop requests come from: an [`AtomicBool`] (set means land) or a [`StopSignal`].
pub trait StopSource: Sync {
    /// The current request.
    fn requested(&self) -> StopRequest;
}

impl StopSource for AtomicBool {
    fn requested(&self) -> StopRequest {
        if self.load(Ordering::Relaxed) {
            StopRequest::Land
        } else {
            StopRequest::None
        }
    }
}

/// A stop button that escalates: the first press asks for a landing, the second for an
/// emergency stop (what `flockc` wires to Ctrl-C).
///
/// ```
/// use flock_runtime::backend::pilot::{StopRequest, StopSignal, StopSource};
/// let stop = StopSignal::default();
/// assert_eq!(stop.requested(), StopRequest::None);
/// stop.press();
/// assert_eq!(stop.requested(), StopRequest::Land);
/// stop.press();
/// assert_eq!(stop.requested(), StopRequest::Emergency);
/// ```
#[derive(Debug, Default)]
pub struct StopSignal(AtomicU8);

impl StopSignal {
    /// Escalates the request by one step.
    pub fn press(&self) {
        let _ = self
            .0
            .fetch_update(Ordering::SeqCst, Ordering::SeqCst, |v| Some((v + 1).min(2)));
    }
}

impl StopSource for StopSignal {
    fn requested(&self) -> StopRequest {
        match self.0.load(Ordering::SeqCst) {
            0 => StopRequest::None,
            1 => StopRequest::Land,
            _ => StopRequest::Emergency,
        }
    }
}

/// A reported position this far outside the geofence is taken for a tracking glitch and
/// ignored.
pub const POSE_GLITCH_MARGIN_M: f64 = 10.0;

/// Settings of a flight through a back end.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PilotOptions {
    /// The flight itself: controller, distribution, assignment, timeouts, hold and take-off
    /// height (`sim` is not used here).
    pub fly: FlyOptions,
    /// Control loop rate (default 20 Hz; Crazyswarm2 and the radio take 10–100 Hz).
    pub rate_hz: f64,
    /// A drone whose pose is older than this is landed and dropped (default 0.5 s).
    pub pose_timeout_s: f64,
    /// A link failing for longer than this ends the flight (default 1 s).
    pub link_timeout_s: f64,
    /// How long to wait for every drone's first pose (default 10 s).
    pub wait_for_poses_s: f64,
    /// Duration of a high-level take-off (default 3 s).
    pub takeoff_duration_s: f64,
    /// Duration of a high-level landing (default 3 s).
    pub land_duration_s: f64,
}

impl Default for PilotOptions {
    fn default() -> Self {
        PilotOptions {
            fly: FlyOptions::default(),
            rate_hz: 20.0,
            pose_timeout_s: 0.5,
            link_timeout_s: 1.0,
            wait_for_poses_s: 10.0,
            takeoff_duration_s: 3.0,
            land_duration_s: 3.0,
        }
    }
}

/// Why a drone was dropped from the flight.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LossReason {
    /// Its pose stopped updating.
    StalePose,
    /// Its link kept failing.
    LinkFailure,
}

/// A drone that dropped out.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LostDrone {
    /// Its index.
    pub drone: usize,
    /// Its name.
    pub name: String,
    /// When it was dropped, on the back end's clock.
    pub t_s: f64,
    /// Why.
    pub reason: LossReason,
}

/// What the pilot tells its caller as the flight goes.
#[derive(Clone, Debug, PartialEq)]
pub enum PilotEvent {
    /// A phase began: `wait for poses`, `takeoff`, `form <shape>`, `hold <shape>`, `return`,
    /// `land`.
    Phase {
        /// The phase.
        name: String,
        /// When.
        t_s: f64,
    },
    /// Periodic progress.
    Progress {
        /// The phase.
        phase: String,
        /// When.
        t_s: f64,
        /// The share of flying drones within 5 cm of their goals.
        at_goal_fraction: f64,
    },
    /// A drone was landed and dropped; the rest re-assign.
    DroneLost(LostDrone),
    /// The remaining drones were given new goals on the current shape.
    Reassigned {
        /// How many drones fly on.
        drones: usize,
        /// When.
        t_s: f64,
    },
    /// The back end reported an error; the loop goes on until the link timeout.
    LinkError {
        /// When.
        t_s: f64,
        /// The error.
        message: String,
    },
    /// The stop flag was seen; everyone lands.
    Stopping {
        /// When.
        t_s: f64,
    },
}

/// Figures for one shape, from the positions the back end reported.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LiveShapeReport {
    /// The shape's name.
    pub shape: String,
    /// Seconds from the start of the transition until formed (95 % of flying drones within
    /// 5 cm of their goals, all within 15 cm); `None` if not formed before the timeout.
    pub time_to_form_s: Option<f64>,
    /// The smallest observed distance between two flying drones.
    pub min_distance_m: f64,
    /// Approaches of two flying drones closer than the safety distance.
    pub safety_violations: u64,
    /// The largest |f| over the flying drones at the end of the hold.
    pub final_max_abs_sdf_m: f64,
    /// Drones flying at the end of the hold.
    pub drones: usize,
}

/// The outcome of [`fly_with`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PilotReport {
    /// The back end's name.
    pub backend: String,
    /// Drones at the start.
    pub drones: usize,
    /// Seconds on the back end's clock, first pose to touchdown.
    pub duration_s: f64,
    /// One entry per shape formed (fewer if the flight was stopped).
    pub shapes: Vec<LiveShapeReport>,
    /// Drones dropped during the flight.
    pub lost: Vec<LostDrone>,
    /// What the supervisor changed.
    pub safety: SafetyStats,
    /// Velocity setpoints sent.
    pub setpoints_sent: u64,
    /// Back-end errors seen.
    pub link_errors: u64,
    /// Whether the stop flag ended the flight early.
    pub stopped: bool,
}

/// Why a flight through a back end failed.
#[derive(Debug, thiserror::Error)]
pub enum PilotError {
    /// The options or the plan are wrong.
    #[error(transparent)]
    Plan(#[from] FlyError),
    /// The back end has no drones.
    #[error("the back end `{0}` has no drones")]
    NoDrones(String),
    /// Some drones never reported a pose.
    #[error(
        "no pose from {missing:?} within {waited_s:.1} s; is motion capture running and are the names right?"
    )]
    MissingPoses {
        /// The drones not seen.
        missing: Vec<String>,
        /// How long the pilot waited.
        waited_s: f64,
    },
    /// The link failed for longer than the link timeout; the pilot asked every drone to land.
    #[error(
        "link lost for {down_s:.1} s at t = {t_s:.1} s ({last}); landing was requested for every drone"
    )]
    LinkLost {
        /// When the pilot gave up.
        t_s: f64,
        /// How long the link had been failing.
        down_s: f64,
        /// The last error.
        last: BackendError,
    },
    /// Every drone was lost.
    #[error("every drone was lost")]
    AllLost,
    /// The operator asked for an emergency stop; every motor was told to stop.
    #[error("emergency stop at t = {t_s:.1} s{}", match error { Some(e) => format!(" (the back end reported: {e})"), None => String::new() })]
    EmergencyStop {
        /// When.
        t_s: f64,
        /// What the back end said, if the stop command itself failed.
        error: Option<BackendError>,
    },
}

/// What steers the drones: the flocking [`Controller`], or anything else that maps positions
/// and velocities to desired velocities (tests use this to inject faults).
pub trait Guidance {
    /// The controller parameters (safety distance, limits, arena).
    fn params(&self) -> &ControlParams;
    /// The same, to change (the pilot lowers the arena's floor for landing).
    fn params_mut(&mut self) -> &mut ControlParams;
    /// The current goals, one per flying drone.
    fn goals(&self) -> &[Point];
    /// New goals (already assigned) for drones now at `positions`.
    fn retarget(&mut self, goals: Vec<Point>, positions: &[Point], t_s: f64);
    /// Desired velocities for drones at `positions` moving at `velocities`.
    fn command(
        &mut self,
        t_s: f64,
        positions: &[Point],
        velocities: &[Point],
        out: &mut Vec<Point>,
    );
}

impl Guidance for Controller {
    fn params(&self) -> &ControlParams {
        &self.params
    }
    fn params_mut(&mut self) -> &mut ControlParams {
        &mut self.params
    }
    fn goals(&self) -> &[Point] {
        Controller::goals(self)
    }
    fn retarget(&mut self, goals: Vec<Point>, positions: &[Point], t_s: f64) {
        Controller::retarget(self, goals, positions, t_s)
    }
    fn command(
        &mut self,
        t_s: f64,
        positions: &[Point],
        velocities: &[Point],
        out: &mut Vec<Point>,
    ) {
        Controller::command(self, t_s, positions, velocities, out)
    }
}

/// Flies the back end's drones through `shapes` with the flocking controller; see the
/// [module docs](self).
pub fn fly_with(
    backend: &mut dyn Backend,
    shapes: &[ShapeSpec<'_>],
    options: &PilotOptions,
    stop: &dyn StopSource,
    events: &mut dyn FnMut(&PilotEvent),
) -> Result<PilotReport, PilotError> {
    let mut make =
        |control: ControlParams| -> Box<dyn Guidance> { Box::new(Controller::new(control)) };
    fly_with_guidance(backend, shapes, options, &mut make, stop, events)
}

/// [`fly_with`] with another [`Guidance`], built by `make` from the controller parameters the
/// flight needs (with its arena filled in).
pub fn fly_with_guidance(
    backend: &mut dyn Backend,
    shapes: &[ShapeSpec<'_>],
    options: &PilotOptions,
    make: &mut dyn FnMut(ControlParams) -> Box<dyn Guidance>,
    stop: &dyn StopSource,
    events: &mut dyn FnMut(&PilotEvent),
) -> Result<PilotReport, PilotError> {
    check_options(&options.fly)?;
    check_pilot_options(options)?;
    let n = backend.drones().len();
    if n == 0 {
        return Err(PilotError::NoDrones(backend.name().to_string()));
    }
    let mut pilot = Pilot::new(backend, options, events);
    let start = pilot.wait_for_poses()?;
    // Plan every shape before anything flies, so a bad one fails on the ground.
    let targets = shapes
        .iter()
        .map(|s| plan_shape(s, n, &options.fly))
        .collect::<Result<Vec<_>, _>>()?;
    let altitude = options.fly.takeoff_altitude_m;
    let (control, limits) = arena_and_limits(&options.fly.control, &start, shapes, altitude);
    pilot.supervisor = Some(Supervisor::new(limits));
    pilot.guidance = Some(make(control));
    let result = pilot.flight(shapes, &targets, &start, stop);
    let report = pilot.report();
    match result {
        Ok(()) => Ok(report),
        Err(e) => Err(e),
    }
}

fn check_pilot_options(o: &PilotOptions) -> Result<(), FlyError> {
    let bad = |name, expected| Err(FlyError::BadOption { name, expected });
    let in_range = |x: f64, lo: f64, hi: f64| x.is_finite() && x >= lo && x <= hi;
    if !in_range(o.rate_hz, 1.0, 500.0) {
        return bad("rate_hz", "between 1 and 500 Hz");
    }
    if !in_range(o.pose_timeout_s, 0.05, 60.0) {
        return bad("pose_timeout_s", "between 0.05 and 60 seconds");
    }
    if !in_range(o.link_timeout_s, 0.05, 60.0) {
        return bad("link_timeout_s", "between 0.05 and 60 seconds");
    }
    if !in_range(o.wait_for_poses_s, 0.0, 600.0) {
        return bad("wait_for_poses_s", "between 0 and 600 seconds");
    }
    if !in_range(o.takeoff_duration_s, 0.1, 60.0) || !in_range(o.land_duration_s, 0.1, 60.0) {
        return bad("takeoff/land duration", "between 0.1 and 60 seconds");
    }
    Ok(())
}

/// What a phase's goals are, so they can be rebuilt when a drone drops out.
#[derive(Clone, Copy)]
enum Goals<'s> {
    /// Each drone keeps its own goal (take-off, return, landing): drop the lost one's.
    PerDrone,
    /// Goals spread on a shape: re-distribute for the drones left.
    Shape(&'s ShapeSpec<'s>),
}

struct Pilot<'b, 'e> {
    backend: &'b mut dyn Backend,
    options: PilotOptions,
    events: &'e mut dyn FnMut(&PilotEvent),
    guidance: Option<Box<dyn Guidance>>,
    supervisor: Option<Supervisor>,
    names: Vec<String>,
    /// Indices of the drones still flying (or on the ground, waiting to), in order.
    active: Vec<usize>,
    /// Latest position and estimated velocity per drone (full index).
    position: Vec<Point>,
    velocity: Vec<Point>,
    stamp_s: Vec<f64>,
    /// Per-drone time of the first of a run of link errors.
    drone_errors_since: Vec<Option<f64>>,
    link_down_since: Option<f64>,
    /// Drones that stream setpoints (full index); the others are sent `Idle`.
    streaming: Vec<bool>,
    lost: Vec<LostDrone>,
    shapes: Vec<LiveShapeReport>,
    close_pairs: HashSet<(usize, usize)>,
    setpoints_sent: u64,
    link_errors: u64,
    ticks: u64,
    t0_s: f64,
    next_tick_s: f64,
    stopped: bool,
    compact_cmd: Vec<Point>,
}

/// Per-phase observed figures.
struct Watch {
    min_distance_m: f64,
    safety_violations: u64,
}

impl<'b, 'e> Pilot<'b, 'e> {
    fn new(
        backend: &'b mut dyn Backend,
        options: &PilotOptions,
        events: &'e mut dyn FnMut(&PilotEvent),
    ) -> Self {
        let names = backend.drones().to_vec();
        let n = names.len();
        let t0 = backend.now_s();
        Pilot {
            backend,
            options: options.clone(),
            events,
            guidance: None,
            supervisor: None,
            names,
            active: (0..n).collect(),
            position: vec![[0.0; 3]; n],
            velocity: vec![[0.0; 3]; n],
            stamp_s: vec![f64::NEG_INFINITY; n],
            drone_errors_since: vec![None; n],
            link_down_since: None,
            streaming: vec![false; n],
            lost: Vec::new(),
            shapes: Vec::new(),
            close_pairs: HashSet::new(),
            setpoints_sent: 0,
            link_errors: 0,
            ticks: 0,
            t0_s: t0,
            next_tick_s: t0,
            stopped: false,
            compact_cmd: Vec::new(),
        }
    }

    fn dt_s(&self) -> f64 {
        1.0 / self.options.rate_hz
    }

    fn event(&mut self, e: PilotEvent) {
        (self.events)(&e);
    }

    fn report(&self) -> PilotReport {
        PilotReport {
            backend: self.backend.name().to_string(),
            drones: self.names.len(),
            duration_s: self.backend.now_s() - self.t0_s,
            shapes: self.shapes.clone(),
            lost: self.lost.clone(),
            safety: self
                .supervisor
                .as_ref()
                .map(|s| s.stats)
                .unwrap_or_default(),
            setpoints_sent: self.setpoints_sent,
            link_errors: self.link_errors,
            stopped: self.stopped,
        }
    }

    /// Takes in new poses; updates velocity estimates.
    fn absorb(&mut self, poses: &[Option<PoseSample>]) {
        for (i, p) in poses.iter().enumerate().take(self.position.len()) {
            let Some(p) = p else { continue };
            if !p.position_m.iter().all(|x| x.is_finite()) || !p.stamp_s.is_finite() {
                continue;
            }
            // A pose far outside the geofence is a tracking glitch, not a position: it is
            // ignored, so if it persists the watchdog lands the drone.
            if let Some(fence) = self.supervisor.as_ref().and_then(|s| s.limits.geofence) {
                let wide = fence.expanded(POSE_GLITCH_MARGIN_M);
                if (0..3).any(|a| p.position_m[a] < wide.min[a] || p.position_m[a] > wide.max[a]) {
                    continue;
                }
            }
            let dt = p.stamp_s - self.stamp_s[i];
            if dt <= 1e-4 {
                continue;
            }
            if self.stamp_s[i].is_finite() && dt < 1.0 {
                // A first-order filter of the finite difference (the back ends give positions).
                let alpha = 0.5;
                for a in 0..3 {
                    let v = (p.position_m[a] - self.position[i][a]) / dt;
                    self.velocity[i][a] = alpha * v + (1.0 - alpha) * self.velocity[i][a];
                }
            }
            self.position[i] = p.position_m;
            self.stamp_s[i] = p.stamp_s;
        }
    }

    fn wait_for_poses(&mut self) -> Result<Vec<Point>, PilotError> {
        let t_start = self.backend.now_s();
        self.event(PilotEvent::Phase {
            name: "wait for poses".into(),
            t_s: t_start,
        });
        loop {
            match self.backend.poses() {
                Ok(p) => self.absorb(&p),
                Err(e) => self.event(PilotEvent::LinkError {
                    t_s: self.backend.now_s(),
                    message: e.to_string(),
                }),
            }
            let missing: Vec<String> = (0..self.names.len())
                .filter(|&i| !self.stamp_s[i].is_finite())
                .map(|i| self.names[i].clone())
                .collect();
            let now = self.backend.now_s();
            if missing.is_empty() {
                self.t0_s = now;
                self.next_tick_s = now;
                return Ok(self.position.clone());
            }
            if now - t_start >= self.options.wait_for_poses_s {
                return Err(PilotError::MissingPoses {
                    missing,
                    waited_s: now - t_start,
                });
            }
            let _ = self.backend.send(&vec![Setpoint::Idle; self.names.len()]);
            self.backend.sleep_until(now + self.dt_s());
        }
    }

    fn flight(
        &mut self,
        shapes: &[ShapeSpec<'_>],
        targets: &[Vec<Point>],
        start: &[Point],
        stop: &dyn StopSource,
    ) -> Result<(), PilotError> {
        let altitude = self.options.fly.takeoff_altitude_m;
        let timeout = self.options.fly.form_timeout_s;
        let above_start: Vec<Point> = start.iter().map(|p| [p[0], p[1], altitude]).collect();
        // Take off.
        let mut watch = Watch::new();
        if self.backend.has_high_level_commander() {
            self.phase("takeoff");
            let all: Vec<usize> = self.active.clone();
            let d = self.options.takeoff_duration_s;
            if let Err(e) = self.backend.takeoff(&all, altitude, d) {
                self.link_error(e)?;
            }
            let until = self.backend.now_s() + d + 0.5;
            while self.backend.now_s() < until {
                if self.tick(None, &mut watch, stop)? {
                    return self.stop_flight(stop);
                }
            }
        }
        // Only flying drones stream (a drone dropped during the take-off stays idle), so
        // `streaming[i]` implies that `i` is active.
        for &i in &self.active {
            self.streaming[i] = true;
        }
        let lifted: Vec<Point> = self.active.iter().map(|&i| above_start[i]).collect();
        self.set_goals(lifted);
        if self
            .run("takeoff", Goals::PerDrone, timeout, true, &mut watch, stop)?
            .1
        {
            return self.stop_flight(stop);
        }
        for (k, shape) in shapes.iter().enumerate() {
            let mut watch = Watch::new();
            let goals = self.assign_shape(shape, &targets[k])?;
            self.set_goals(goals);
            let name = format!("form {}", shape.name);
            let (formed, stopped) =
                self.run(&name, Goals::Shape(shape), timeout, true, &mut watch, stop)?;
            if stopped {
                return self.stop_flight(stop);
            }
            let hold = format!("hold {}", shape.name);
            let hold_s = self.options.fly.hold_s;
            if self
                .run(&hold, Goals::Shape(shape), hold_s, false, &mut watch, stop)?
                .1
            {
                return self.stop_flight(stop);
            }
            let final_max_abs_sdf_m = self
                .active
                .iter()
                .map(|&i| shape.field.distance(self.position[i]).abs())
                .fold(0.0, f64::max);
            self.shapes.push(LiveShapeReport {
                shape: shape.name.to_string(),
                time_to_form_s: formed,
                min_distance_m: watch.min_distance_m,
                safety_violations: watch.safety_violations,
                final_max_abs_sdf_m,
                drones: self.active.len(),
            });
        }
        // Return above the start positions (any drone to any free slot), then land.
        let slots: Vec<Point> = self.active.iter().map(|&i| above_start[i]).collect();
        let goals = self.assign_to(&slots)?;
        self.set_goals(goals);
        let mut watch = Watch::new();
        if self
            .run("return", Goals::PerDrone, timeout, true, &mut watch, stop)?
            .1
        {
            return self.stop_flight(stop);
        }
        self.land_all(&mut watch, stop)
    }

    fn phase(&mut self, name: &str) {
        let t_s = self.backend.now_s();
        self.event(PilotEvent::Phase {
            name: name.to_string(),
            t_s,
        });
    }

    fn guidance(&mut self) -> &mut dyn Guidance {
        self.guidance
            .get_or_insert_with(|| Box::new(Controller::new(ControlParams::default())))
            .as_mut()
    }

    fn compact_positions(&self) -> Vec<Point> {
        self.active.iter().map(|&i| self.position[i]).collect()
    }

    fn set_goals(&mut self, goals: Vec<Point>) {
        let pos = self.compact_positions();
        let t = self.backend.now_s();
        self.guidance().retarget(goals, &pos, t);
    }

    fn assign_to(&mut self, targets: &[Point]) -> Result<Vec<Point>, PilotError> {
        let pos = self.compact_positions();
        let a = assign(&pos, targets, self.options.fly.assign)
            .map_err(|e: AssignError| PilotError::Plan(e.into()))?;
        Ok(a.goal_of.iter().map(|&j| targets[j]).collect())
    }

    /// Goals on `shape` for the flying drones: its plan, or a new one if drones were lost
    /// since it was made.
    fn assign_shape(
        &mut self,
        shape: &ShapeSpec<'_>,
        targets: &[Point],
    ) -> Result<Vec<Point>, PilotError> {
        if targets.len() == self.active.len() {
            self.assign_to(targets)
        } else {
            let fresh = plan_shape(shape, self.active.len(), &self.options.fly)?;
            self.assign_to(&fresh)
        }
    }

    /// Re-plans the current phase for the drones left after a loss.
    fn reassign(&mut self, goals: Goals<'_>, lost: &[usize]) -> Result<(), PilotError> {
        if self.active.is_empty() {
            return Err(PilotError::AllLost);
        }
        match goals {
            Goals::PerDrone => {
                // The guidance's goals are in the old compact order; drop the lost drones'.
                let old_active: Vec<usize> = {
                    let mut all: Vec<usize> = self.active.iter().chain(lost).copied().collect();
                    all.sort_unstable();
                    all
                };
                let old_goals = self.guidance().goals().to_vec();
                let kept: Vec<Point> = old_active
                    .iter()
                    .zip(old_goals)
                    .filter(|(i, _)| !lost.contains(i))
                    .map(|(_, g)| g)
                    .collect();
                self.set_goals(kept);
            }
            Goals::Shape(shape) => {
                let targets = plan_shape(shape, self.active.len(), &self.options.fly)?;
                let goals = self.assign_to(&targets)?;
                self.set_goals(goals);
            }
        }
        let t_s = self.backend.now_s();
        let drones = self.active.len();
        self.event(PilotEvent::Reassigned { drones, t_s });
        Ok(())
    }

    /// Runs ticks until formed (if asked) or `duration_s`; returns (time to form, stopped).
    fn run(
        &mut self,
        phase: &str,
        goals: Goals<'_>,
        duration_s: f64,
        until_formed: bool,
        watch: &mut Watch,
        stop: &dyn StopSource,
    ) -> Result<(Option<f64>, bool), PilotError> {
        self.phase(phase);
        let start = self.backend.now_s();
        let end = start + duration_s;
        loop {
            let now = self.backend.now_s();
            let (frac, formed) = self.at_goal();
            if until_formed && formed {
                return Ok((Some(now - start), false));
            }
            if now >= end {
                return Ok((None, false));
            }
            if self.tick(Some(goals), watch, stop)? {
                return Ok((None, true));
            }
            if self.ticks.is_multiple_of(10) {
                let t_s = self.backend.now_s();
                self.event(PilotEvent::Progress {
                    phase: phase.to_string(),
                    t_s,
                    at_goal_fraction: frac,
                });
            }
        }
    }

    fn at_goal(&mut self) -> (f64, bool) {
        let pos = self.compact_positions();
        let goals = self.guidance().goals();
        if goals.len() != pos.len() || pos.is_empty() {
            return (0.0, false);
        }
        let (mut near, mut all_close) = (0usize, true);
        for (p, g) in pos.iter().zip(goals) {
            let d2 = dist2(*p, *g);
            if d2 <= 0.05 * 0.05 {
                near += 1;
            }
            if d2.is_nan() || d2 > 0.15 * 0.15 {
                all_close = false;
            }
        }
        let frac = near as f64 / pos.len() as f64;
        (frac, all_close && frac >= 0.95)
    }

    fn link_error(&mut self, e: BackendError) -> Result<(), PilotError> {
        self.link_errors += 1;
        let t_s = self.backend.now_s();
        self.event(PilotEvent::LinkError {
            t_s,
            message: e.to_string(),
        });
        let since = *self.link_down_since.get_or_insert(t_s);
        if t_s - since > self.options.link_timeout_s {
            let all = self.active.clone();
            let _ = self.backend.land(&all, self.options.land_duration_s);
            return Err(PilotError::LinkLost {
                t_s,
                down_s: t_s - since,
                last: e,
            });
        }
        Ok(())
    }

    /// One control tick: poses, watchdog, guidance, supervisor, send, wait. Returns whether
    /// the stop flag was seen.
    fn tick(
        &mut self,
        goals: Option<Goals<'_>>,
        watch: &mut Watch,
        stop: &dyn StopSource,
    ) -> Result<bool, PilotError> {
        match stop.requested() {
            StopRequest::None => {}
            StopRequest::Land => return Ok(true),
            StopRequest::Emergency => {
                let t_s = self.backend.now_s();
                let result = self.backend.emergency_stop();
                return Err(PilotError::EmergencyStop {
                    t_s,
                    error: result.err(),
                });
            }
        }
        let t = self.backend.now_s();
        let mut link_ok = true;
        match self.backend.poses() {
            Ok(p) => self.absorb(&p),
            Err(e) => {
                link_ok = false;
                self.link_error(e)?;
            }
        }
        // Watchdog: stale poses.
        let mut lost_now = Vec::new();
        for &i in &self.active {
            if t - self.stamp_s[i] > self.options.pose_timeout_s {
                lost_now.push((i, LossReason::StalePose));
            }
            if let Some(since) = self.drone_errors_since[i]
                && t - since > self.options.link_timeout_s
            {
                lost_now.push((i, LossReason::LinkFailure));
            }
        }
        lost_now.dedup_by_key(|(i, _)| *i);
        if !lost_now.is_empty() {
            self.drop_drones(&lost_now, t);
            // Under the high-level commander (no goals) nothing needs re-planning: the next
            // phase plans for the drones left.
            if let Some(g) = goals {
                let ids: Vec<usize> = lost_now.iter().map(|(i, _)| *i).collect();
                self.reassign(g, &ids)?;
            }
        }
        if self.active.is_empty() {
            return Err(PilotError::AllLost);
        }
        // Guidance and supervisor.
        let setpoints = self.setpoints(t);
        match self.backend.send(&setpoints) {
            Ok(()) => {
                self.setpoints_sent += setpoints
                    .iter()
                    .filter(|s| matches!(s, Setpoint::Velocity(_)))
                    .count() as u64;
                self.drone_errors_since.iter_mut().for_each(|e| *e = None);
            }
            Err(BackendError::Drone {
                index,
                name,
                reason,
            }) => {
                link_ok = false;
                self.link_errors += 1;
                if let Some(slot) = self.drone_errors_since.get_mut(index) {
                    slot.get_or_insert(t);
                }
                self.event(PilotEvent::LinkError {
                    t_s: t,
                    message: format!("drone `{name}`: {reason}"),
                });
            }
            Err(e) => {
                link_ok = false;
                self.link_error(e)?;
            }
        }
        if link_ok {
            self.link_down_since = None;
        }
        self.observe(watch);
        self.ticks += 1;
        self.next_tick_s = (self.next_tick_s + self.dt_s()).max(t);
        let next = self.next_tick_s;
        self.backend.sleep_until(next);
        Ok(false)
    }

    fn drop_drones(&mut self, lost: &[(usize, LossReason)], t_s: f64) {
        let ids: Vec<usize> = lost.iter().map(|(i, _)| *i).collect();
        if let Err(e) = self.backend.land(&ids, self.options.land_duration_s) {
            self.link_errors += 1;
            self.event(PilotEvent::LinkError {
                t_s,
                message: e.to_string(),
            });
        }
        for (i, reason) in lost {
            if !self.active.contains(i) {
                continue;
            }
            self.active.retain(|a| a != i);
            self.streaming[*i] = false;
            let l = LostDrone {
                drone: *i,
                name: self.names[*i].clone(),
                t_s,
                reason: reason.clone(),
            };
            self.lost.push(l.clone());
            self.event(PilotEvent::DroneLost(l));
        }
    }

    fn setpoints(&mut self, t: f64) -> Vec<Setpoint> {
        let n = self.names.len();
        let pos = self.compact_positions();
        let vel: Vec<Point> = self.active.iter().map(|&i| self.velocity[i]).collect();
        let mut out = std::mem::take(&mut self.compact_cmd);
        let streaming_any = self.active.iter().any(|&i| self.streaming[i]);
        if streaming_any {
            self.guidance().command(t, &pos, &vel, &mut out);
        } else {
            out.clear();
        }
        let mut full = vec![[0.0; 3]; n];
        for (k, &i) in self.active.iter().enumerate() {
            full[i] = out.get(k).copied().unwrap_or([0.0; 3]);
        }
        self.compact_cmd = out;
        let dt = self.dt_s();
        if let Some(s) = self.supervisor.as_mut() {
            s.filter(t, &self.position, &mut full, dt);
        }
        (0..n)
            .map(|i| {
                if self.streaming[i] {
                    let v = full[i];
                    // The supervisor already guarantees this; a setpoint is never non-finite.
                    Setpoint::Velocity(if v.iter().all(|x| x.is_finite()) {
                        v
                    } else {
                        [0.0; 3]
                    })
                } else {
                    Setpoint::Idle
                }
            })
            .collect()
    }

    fn observe(&mut self, watch: &mut Watch) {
        let pos = self.compact_positions();
        if pos.len() < 2 {
            return;
        }
        let safety = self.guidance().params().safety_distance_m;
        let reach = safety.max(0.5);
        let grid = Grid::new(&pos, reach);
        let mut close = HashSet::new();
        let mut min_d2 = f64::INFINITY;
        for (k, p) in pos.iter().enumerate() {
            grid.for_each_within(&pos, *p, reach, |j, d2| {
                if j > k {
                    min_d2 = min_d2.min(d2);
                    if d2 < safety * safety {
                        close.insert((self.active[k], self.active[j]));
                    }
                }
            });
        }
        if min_d2.is_infinite() {
            min_d2 = crate::grid::min_pair_distance(&pos, reach).0.powi(2);
        }
        watch.min_distance_m = watch.min_distance_m.min(min_d2.sqrt());
        watch.safety_violations += close.difference(&self.close_pairs).count() as u64;
        self.close_pairs = close;
    }

    /// Lands every flying drone: with the high-level commander where the back end has one,
    /// else by descending with velocity setpoints; then stops streaming.
    fn land_all(&mut self, watch: &mut Watch, stop: &dyn StopSource) -> Result<(), PilotError> {
        // A landing request is being carried out; only an emergency stop interrupts it.
        let emergency_only = EmergencyOnly(stop);
        let never = &emergency_only;
        if self.backend.has_high_level_commander() {
            self.phase("land");
            let all = self.active.clone();
            let d = self.options.land_duration_s;
            self.streaming.iter_mut().for_each(|s| *s = false);
            if let Err(e) = self.backend.land(&all, d) {
                self.link_error(e)?;
            }
            let until = self.backend.now_s() + d + 0.5;
            while self.backend.now_s() < until {
                self.tick(None, watch, never)?;
            }
        } else {
            let down: Vec<Point> = self
                .active
                .iter()
                .map(|&i| [self.position[i][0], self.position[i][1], 0.0])
                .collect();
            // The floor is the target, so the arena's floor wall must not push back.
            let params = self.guidance().params_mut();
            let reach = params.shill_reach_m();
            if let Some(a) = params.arena.as_mut() {
                a.min[2] = a.min[2].min(-(reach + 0.5));
            }
            self.set_goals(down);
            let timeout = self.options.fly.form_timeout_s;
            self.run_landing(timeout, watch, never)?;
            self.streaming.iter_mut().for_each(|s| *s = false);
            let n = self.names.len();
            if let Err(e) = self.backend.send(&vec![Setpoint::Idle; n]) {
                self.link_error(e)?;
            }
        }
        Ok(())
    }

    fn run_landing(
        &mut self,
        timeout_s: f64,
        watch: &mut Watch,
        stop: &dyn StopSource,
    ) -> Result<(), PilotError> {
        self.phase("land");
        let end = self.backend.now_s() + timeout_s;
        while self.backend.now_s() < end {
            let landed = self.active.iter().all(|&i| self.position[i][2] < 0.05);
            if landed {
                break;
            }
            self.tick(Some(Goals::PerDrone), watch, stop)?;
        }
        Ok(())
    }

    fn stop_flight(&mut self, stop: &dyn StopSource) -> Result<(), PilotError> {
        self.stopped = true;
        let t_s = self.backend.now_s();
        self.event(PilotEvent::Stopping { t_s });
        let mut watch = Watch::new();
        self.land_all(&mut watch, stop)
    }
}

/// Passes on only emergency stops (while a landing is under way).
struct EmergencyOnly<'a>(&'a dyn StopSource);

impl StopSource for EmergencyOnly<'_> {
    fn requested(&self) -> StopRequest {
        match self.0.requested() {
            StopRequest::Emergency => StopRequest::Emergency,
            _ => StopRequest::None,
        }
    }
}

impl Watch {
    fn new() -> Self {
        Watch {
            min_distance_m: f64::INFINITY,
            safety_violations: 0,
        }
    }
}
