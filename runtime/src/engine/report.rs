//! The flight report: one type for every back end, built by a subscriber of the event stream.
//!
//! [`ReportBuilder`] is an [`Observer`] like any other: it measures each [`Tick`] (closest
//! pair, approaches inside the safety and collision distances, speeds and accelerations) and
//! closes a [`ShapeReport`] at every [`FlightEvent::ShapeDone`]. The engine always attaches
//! one and publishes its result in [`FlightEvent::End`].

use super::events::{FlightEvent, Observer, Tick};
use crate::control::safety::SafetyStats;
use crate::control::separation::Separation;
use crate::grid::{Grid, min_pair_distance};
use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};
use std::collections::HashSet;

/// Figures for one shape of a flight.
///
/// Take-off counts toward the first shape and the return and landing toward the last, so
/// that every tick of the flight is in some shape's figures.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShapeReport {
    /// The shape's name.
    pub shape: String,
    /// Seconds from the start of the transition until formed (95 % of the flying drones within
    /// 5 cm of their goals and all within 15 cm); `None` (JSON null) if it never formed before
    /// the timeout.
    pub time_to_form_s: Option<f64>,
    /// The smallest distance between two flying drones.
    pub min_distance_m: f64,
    /// The safety distance the violations are counted against.
    pub safety_distance_m: f64,
    /// Times a pair of flying drones came closer than the safety distance (each approach
    /// counts once).
    pub safety_violations: u64,
    /// Times a pair came closer than the collision distance (each approach counts once).
    pub collisions: u64,
    /// The downwash ellipsoid the scaled distances are measured with.
    pub separation: Separation,
    /// The smallest scaled distance between two flying drones, `sqrt((dx² + dy²) / h² +
    /// dz² / v²)` for the ellipsoid's radii `h` and `v`: below 1, two drones were inside each
    /// other's downwash ellipsoid.
    pub min_scaled_distance: f64,
    /// Times a pair came inside each other's ellipsoid (scaled distance below 1; each
    /// approach counts once).
    pub downwash_violations: u64,
    /// The highest speed of any flying drone.
    pub max_speed_mps: f64,
    /// The highest acceleration of any flying drone (from the velocities of consecutive ticks).
    pub max_accel_mps2: f64,
    /// The largest |f| over the flying drones at the end of the hold.
    pub final_max_abs_sdf_m: f64,
    /// Drones flying at the end of the hold.
    pub drones: usize,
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

/// The report of a whole flight, whatever flew it; serialises to JSON with exactly these keys
/// (what `flockc fly --report` writes).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FlightReport {
    /// The back end's name (`sim`, `dry-run`, `crazyswarm2`, ...).
    pub backend: String,
    /// Drones at the start.
    pub drones: usize,
    /// Seconds on the back end's clock, first pose to touchdown (simulated seconds for a
    /// simulator).
    pub duration_s: f64,
    /// The same as `duration_s`; the name the simulator's report has always used.
    pub sim_time_s: f64,
    /// Wall-clock seconds the flight took.
    pub wall_time_s: f64,
    /// Back-end seconds per wall-clock second (about 1 on real drones).
    pub realtime_factor: f64,
    /// One entry per shape formed, in flight order (fewer if the flight was stopped).
    pub shapes: Vec<ShapeReport>,
    /// Drones dropped during the flight.
    pub lost: Vec<LostDrone>,
    /// What the supervisor changed.
    pub safety: SafetyStats,
    /// Velocity setpoints sent.
    pub setpoints_sent: u64,
    /// Back-end errors seen.
    pub link_errors: u64,
    /// Whether the stop button ended the flight early.
    pub stopped: bool,
}

impl FlightReport {
    /// The report as pretty-printed JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
    }

    /// Whether every shape formed, nothing collided and no drone was lost or stop requested.
    pub fn succeeded(&self) -> bool {
        !self.stopped
            && self.lost.is_empty()
            && self
                .shapes
                .iter()
                .all(|s| s.time_to_form_s.is_some() && s.collisions == 0)
    }
}

/// What the engine knows only at the end, for [`ReportBuilder::finish`].
#[derive(Clone, Debug, Default)]
pub(crate) struct Closing {
    pub(crate) backend: String,
    pub(crate) drones: usize,
    pub(crate) duration_s: f64,
    pub(crate) wall_time_s: f64,
    pub(crate) lost: Vec<LostDrone>,
    pub(crate) safety: SafetyStats,
    pub(crate) setpoints_sent: u64,
    pub(crate) link_errors: u64,
    pub(crate) stopped: bool,
}

/// Running figures since the last closed shape.
#[derive(Clone, Debug)]
struct Running {
    min_distance_m: f64,
    safety_violations: u64,
    collisions: u64,
    min_scaled_distance: f64,
    downwash_violations: u64,
    max_speed_mps: f64,
    max_accel_mps2: f64,
}

impl Running {
    fn new() -> Self {
        Running {
            min_distance_m: f64::INFINITY,
            safety_violations: 0,
            collisions: 0,
            min_scaled_distance: f64::INFINITY,
            downwash_violations: 0,
            max_speed_mps: 0.0,
            max_accel_mps2: 0.0,
        }
    }

    /// Folds these figures into an already closed shape's (the landing into the last shape).
    fn fold_into(&self, s: &mut ShapeReport) {
        s.min_distance_m = s.min_distance_m.min(self.min_distance_m);
        s.safety_violations += self.safety_violations;
        s.collisions += self.collisions;
        s.min_scaled_distance = s.min_scaled_distance.min(self.min_scaled_distance);
        s.downwash_violations += self.downwash_violations;
        s.max_speed_mps = s.max_speed_mps.max(self.max_speed_mps);
        s.max_accel_mps2 = s.max_accel_mps2.max(self.max_accel_mps2);
    }
}

/// Builds the [`FlightReport`] from the event stream; see the [module docs](self).
#[derive(Clone, Debug)]
pub struct ReportBuilder {
    safety_distance_m: f64,
    collision_distance_m: f64,
    separation: Separation,
    running: Running,
    shapes: Vec<ShapeReport>,
    close_pairs: HashSet<(usize, usize)>,
    colliding_pairs: HashSet<(usize, usize)>,
    downwash_pairs: HashSet<(usize, usize)>,
    /// The previous tick's time and velocities (full index), for accelerations.
    last_velocities: Option<(f64, Vec<Vector3<f64>>)>,
    /// Scratch: the flying drones' positions.
    compact: Vec<Point3<f64>>,
}

impl ReportBuilder {
    /// A builder counting approaches closer than `safety_distance_m` and
    /// `collision_distance_m`, and inside the Crazyflie's downwash ellipsoid (see
    /// [`ReportBuilder::with_separation`]).
    pub fn new(safety_distance_m: f64, collision_distance_m: f64) -> Self {
        ReportBuilder {
            safety_distance_m,
            collision_distance_m,
            separation: Separation::CRAZYFLIE,
            running: Running::new(),
            shapes: Vec::new(),
            close_pairs: HashSet::new(),
            colliding_pairs: HashSet::new(),
            downwash_pairs: HashSet::new(),
            last_velocities: None,
            compact: Vec::new(),
        }
    }

    /// The same builder measuring scaled distances with `separation` (an invalid one is
    /// ignored).
    pub fn with_separation(mut self, separation: Separation) -> Self {
        if separation.is_valid() {
            self.separation = separation;
        }
        self
    }

    /// The shapes closed so far.
    pub fn shapes(&self) -> &[ShapeReport] {
        &self.shapes
    }

    fn measure(&mut self, tick: &Tick<'_>) {
        let (safety, collision) = (self.safety_distance_m, self.collision_distance_m);
        self.compact.clear();
        self.compact
            .extend(tick.drones.iter().map(|&i| tick.positions_m[i]));
        let pos = &self.compact;
        // One fixed-radius pass finds close pairs and the tick's minimum distance; only if no
        // pair is within the radius is a nearest-neighbour pass needed for the minimum.
        let sep = self.separation;
        // The reach covers the ellipsoid, so every pair inside it is found in the same pass.
        let reach = safety.max(collision).max(1.0).max(sep.reach_m());
        if pos.len() > 1 {
            let grid = Grid::new(pos, reach);
            let mut close = HashSet::new();
            let mut colliding = HashSet::new();
            let mut downwash = HashSet::new();
            let mut min_d2 = f64::INFINITY;
            let mut min_scaled = f64::INFINITY;
            for (k, p) in pos.iter().enumerate() {
                grid.for_each_within(pos, *p, reach, |j, d2| {
                    if j > k {
                        min_d2 = min_d2.min(d2);
                        let key = (tick.drones[k], tick.drones[j]);
                        if d2 < safety * safety {
                            close.insert(key);
                        }
                        if d2 < collision * collision {
                            colliding.insert(key);
                        }
                        let scaled = sep.scaled_distance(*p, pos[j]);
                        min_scaled = min_scaled.min(scaled);
                        if scaled < 1.0 {
                            downwash.insert(key);
                        }
                    }
                });
            }
            if min_d2.is_infinite() {
                min_d2 = min_pair_distance(pos, reach).0.powi(2);
            }
            // A pair farther apart than the reach has a scaled distance above
            // reach / larger radius; only above that is a search of the scaled frame needed.
            if min_scaled > reach / sep.reach_m() {
                min_scaled = sep.closest_pair(pos).map_or(f64::INFINITY, |c| c.scaled);
            }
            let r = &mut self.running;
            r.min_distance_m = r.min_distance_m.min(min_d2.sqrt());
            r.min_scaled_distance = r.min_scaled_distance.min(min_scaled);
            r.safety_violations += close.difference(&self.close_pairs).count() as u64;
            r.collisions += colliding.difference(&self.colliding_pairs).count() as u64;
            r.downwash_violations += downwash.difference(&self.downwash_pairs).count() as u64;
            self.close_pairs = close;
            self.colliding_pairs = colliding;
            self.downwash_pairs = downwash;
        }
        let dt = self
            .last_velocities
            .as_ref()
            .map(|(t, _)| tick.t_s - t)
            .filter(|dt| *dt > 1e-9);
        for &i in tick.drones {
            let v = tick.velocities_mps[i];
            let speed = v.norm();
            if speed.is_finite() {
                self.running.max_speed_mps = self.running.max_speed_mps.max(speed);
            }
            if let (Some(dt), Some((_, last))) = (dt, self.last_velocities.as_ref())
                && let Some(prev) = last.get(i)
            {
                let a = (v - prev).norm() / dt;
                if a.is_finite() {
                    self.running.max_accel_mps2 = self.running.max_accel_mps2.max(a);
                }
            }
        }
        match self.last_velocities.as_mut() {
            Some((t, v)) => {
                *t = tick.t_s;
                v.clear();
                v.extend_from_slice(tick.velocities_mps);
            }
            None => self.last_velocities = Some((tick.t_s, tick.velocities_mps.to_vec())),
        }
    }

    /// The report, with what only the engine knows at the end.
    pub(crate) fn finish(&self, closing: Closing) -> FlightReport {
        let mut shapes = self.shapes.clone();
        if let Some(last) = shapes.last_mut() {
            self.running.fold_into(last);
        }
        let Closing {
            backend,
            drones,
            duration_s,
            wall_time_s,
            lost,
            safety,
            setpoints_sent,
            link_errors,
            stopped,
        } = closing;
        FlightReport {
            backend,
            drones,
            duration_s,
            sim_time_s: duration_s,
            wall_time_s,
            realtime_factor: if wall_time_s > 0.0 {
                duration_s / wall_time_s
            } else {
                f64::INFINITY
            },
            shapes,
            lost,
            safety,
            setpoints_sent,
            link_errors,
            stopped,
        }
    }
}

impl Observer for ReportBuilder {
    fn on_event(&mut self, event: &FlightEvent<'_>) {
        match event {
            FlightEvent::Tick(tick) => self.measure(tick),
            FlightEvent::ShapeDone {
                shape,
                time_to_form_s,
                final_max_abs_sdf_m,
                drones,
                ..
            } => {
                let r = std::mem::replace(&mut self.running, Running::new());
                self.shapes.push(ShapeReport {
                    shape: shape.to_string(),
                    time_to_form_s: *time_to_form_s,
                    min_distance_m: r.min_distance_m,
                    safety_distance_m: self.safety_distance_m,
                    safety_violations: r.safety_violations,
                    collisions: r.collisions,
                    separation: self.separation,
                    min_scaled_distance: r.min_scaled_distance,
                    downwash_violations: r.downwash_violations,
                    max_speed_mps: r.max_speed_mps,
                    max_accel_mps2: r.max_accel_mps2,
                    final_max_abs_sdf_m: *final_max_abs_sdf_m,
                    drones: drones.len(),
                });
            }
            _ => {}
        }
    }
}
