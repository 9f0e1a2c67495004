//! The built-in simulator as a [`Backend`], with a Crazyflie's high-level commander and
//! setpoint timeout, and injectable faults for testing the engine.
//!
//! Time is simulated: [`Backend::sleep_until`] steps the simulator. Like the Crazyflie
//! firmware, a flying drone that gets no setpoint for [`SETPOINT_TIMEOUT_S`] while its
//! high-level commander is idle cuts its motors and falls, so an engine that stops streaming
//! is caught in simulation. Poses carry the simulator's true velocities.

use super::{Backend, BackendError, PoseSample, Setpoint};
use crate::vehicle::sim::{Sim, SimParams};
use nalgebra::{Point3, Vector3};

/// How long a flying Crazyflie keeps its motors on without setpoints (firmware: 2 s).
pub const SETPOINT_TIMEOUT_S: f64 = 2.0;

/// Below this height a drone counts as on the ground.
const GROUND_M: f64 = 0.05;

/// Faults to inject, for tests and for rehearsing a flight.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Faults {
    /// From this time on, this drone's pose stops updating (its stamp freezes), as when motion
    /// capture loses it.
    pub stale_pose: Option<(usize, f64)>,
    /// `send` fails with a link error in this time window `[from, until)`.
    pub link_down: Option<(f64, f64)>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum HighLevel {
    /// No plan: preempted by streamed setpoints, or never used.
    Idle,
    /// Holding `target`, as the firmware's planner does after a take-off or landing.
    Holding { target: Point3<f64> },
    /// Flying to `target` at constant speed, done at `until_s`.
    Moving { target: Point3<f64>, until_s: f64 },
}

/// The simulator behind the [`Backend`] trait.
#[derive(Debug)]
pub struct SimBackend {
    sim: Sim,
    names: Vec<String>,
    faults: Faults,
    commands: Vec<Vector3<f64>>,
    streaming: Vec<bool>,
    last_setpoint_s: Vec<f64>,
    high_level: Vec<HighLevel>,
    frozen: Option<PoseSample>,
    cut: Vec<bool>,
    /// Every setpoint received, if recording is on: (time, drone, setpoint).
    log: Option<Vec<(f64, usize, Setpoint)>>,
    emergency: bool,
    high_level_commander: bool,
}

impl SimBackend {
    /// A simulated swarm at rest on the floor at `positions`.
    pub fn new(params: SimParams, positions: Vec<Point3<f64>>) -> Self {
        let n = positions.len();
        SimBackend {
            sim: Sim::new(params, positions.into_iter().collect()),
            names: (0..n).map(|i| format!("sim{i}")).collect(),
            faults: Faults::default(),
            commands: vec![Vector3::zeros(); n],
            streaming: vec![false; n],
            last_setpoint_s: vec![0.0; n],
            high_level: vec![HighLevel::Idle; n],
            frozen: None,
            cut: vec![false; n],
            log: None,
            emergency: false,
            high_level_commander: true,
        }
    }

    /// The same swarm without a high-level commander: the engine climbs and lands it with
    /// velocity setpoints, as a point-mass simulation of any vehicle.
    pub fn with_high_level_commander(mut self, has: bool) -> Self {
        self.high_level_commander = has;
        self
    }

    /// The same, with faults injected.
    pub fn with_faults(mut self, faults: Faults) -> Self {
        self.faults = faults;
        self
    }

    /// Keeps every setpoint received, for [`setpoint_log`](SimBackend::setpoint_log).
    pub fn record_setpoints(mut self) -> Self {
        self.log = Some(Vec::new());
        self
    }

    /// Every setpoint received so far as (time, drone, setpoint), if recording.
    pub fn setpoint_log(&self) -> &[(f64, usize, Setpoint)] {
        self.log.as_deref().unwrap_or(&[])
    }

    /// The simulator, for ground truth.
    pub fn sim(&self) -> &Sim {
        &self.sim
    }

    /// Which drones cut their motors (setpoint timeout or emergency stop).
    pub fn motors_cut(&self) -> &[bool] {
        &self.cut
    }

    /// Whether an emergency stop was commanded.
    pub fn emergency_stopped(&self) -> bool {
        self.emergency
    }

    fn step(&mut self) {
        let t = self.sim.t_s;
        let mut cmd = self.commands.clone();
        for (i, c) in cmd.iter_mut().enumerate() {
            if self.cut[i] {
                *c = Vector3::zeros();
                continue;
            }
            let p = self.sim.positions[i];
            if self.streaming[i] {
                continue;
            }
            match self.high_level[i] {
                HighLevel::Moving { target, until_s } => {
                    let left = (until_s - t).max(self.sim.params.dt_s);
                    *c = (target - p) / left;
                    if t >= until_s {
                        self.high_level[i] = HighLevel::Holding { target };
                    }
                }
                HighLevel::Holding { target } => {
                    *c = (target - p) * 2.0;
                }
                HighLevel::Idle => {
                    *c = Vector3::zeros();
                    if p[2] > GROUND_M && t - self.last_setpoint_s[i] > SETPOINT_TIMEOUT_S {
                        self.cut[i] = true;
                    }
                }
            }
        }
        for (i, cut) in self.cut.iter().enumerate() {
            if *cut && self.sim.positions[i][2] > 0.0 {
                self.sim.failed[i] = true;
            }
        }
        self.sim.step(&cmd);
    }
}

impl Backend for SimBackend {
    fn name(&self) -> &str {
        "sim"
    }

    fn drones(&self) -> &[String] {
        &self.names
    }

    fn now_s(&self) -> f64 {
        self.sim.t_s
    }

    fn poses(&mut self) -> Result<Vec<Option<PoseSample>>, BackendError> {
        let t = self.sim.t_s;
        let observed = self.sim.observed_positions();
        let mut out: Vec<Option<PoseSample>> = observed
            .into_iter()
            .zip(&self.sim.velocities)
            .zip(&self.sim.failed)
            .map(|((position_m, v), failed)| {
                // A failed drone is no longer tracked: its pose goes stale and the engine's
                // watchdog drops it.
                (!failed).then_some(PoseSample {
                    position_m,
                    stamp_s: t,
                    velocity_mps: Some(*v),
                })
            })
            .collect();
        if let Some((drone, from_s)) = self.faults.stale_pose
            && t >= from_s
            && let Some(slot) = out.get_mut(drone)
        {
            let frozen = *self
                .frozen
                .get_or_insert(slot.unwrap_or(PoseSample::at(Point3::origin(), t)));
            *slot = Some(frozen);
        }
        Ok(out)
    }

    fn send(&mut self, setpoints: &[Setpoint]) -> Result<(), BackendError> {
        let t = self.sim.t_s;
        if let Some((from, until)) = self.faults.link_down
            && (from..until).contains(&t)
        {
            return Err(BackendError::Link("simulated link outage".into()));
        }
        // The engine sends exactly one setpoint per drone; extra ones are ignored.
        let setpoints = &setpoints[..setpoints.len().min(self.names.len())];
        for (i, s) in setpoints.iter().enumerate() {
            if let Some(log) = self.log.as_mut() {
                log.push((t, i, *s));
            }
            match *s {
                Setpoint::Velocity(v) => {
                    // The firmware would take a NaN as is; the simulator treats it as a crash.
                    if !v.iter().all(|x| x.is_finite()) {
                        self.cut[i] = true;
                    }
                    self.commands[i] = v;
                    self.streaming[i] = true;
                    self.last_setpoint_s[i] = t;
                    self.high_level[i] = HighLevel::Idle;
                }
                Setpoint::Idle => {
                    self.streaming[i] = false;
                    self.commands[i] = Vector3::zeros();
                }
            }
        }
        Ok(())
    }

    fn has_high_level_commander(&self) -> bool {
        self.high_level_commander
    }

    fn takeoff(
        &mut self,
        drones: &[usize],
        height_m: f64,
        duration_s: f64,
    ) -> Result<(), BackendError> {
        let until_s = self.sim.t_s + duration_s.max(0.1);
        for &i in drones {
            if let Some(p) = self.sim.positions.get(i).copied() {
                self.high_level[i] = HighLevel::Moving {
                    target: Point3::new(p.x, p.y, height_m),
                    until_s,
                };
                self.streaming[i] = false;
            }
        }
        Ok(())
    }

    fn land(&mut self, drones: &[usize], duration_s: f64) -> Result<(), BackendError> {
        let until_s = self.sim.t_s + duration_s.max(0.1);
        for &i in drones {
            if let Some(p) = self.sim.positions.get(i).copied() {
                self.high_level[i] = HighLevel::Moving {
                    target: Point3::new(p.x, p.y, 0.0),
                    until_s,
                };
                self.streaming[i] = false;
            }
        }
        Ok(())
    }

    fn emergency_stop(&mut self) -> Result<(), BackendError> {
        self.emergency = true;
        self.cut.iter_mut().for_each(|c| *c = true);
        Ok(())
    }

    fn sleep_until(&mut self, t_s: f64) {
        let dt = self.sim.params.dt_s;
        // Bounded so a bad time cannot spin forever: at most an hour of simulated time.
        let steps = ((t_s - self.sim.t_s) / dt - 0.5)
            .ceil()
            .clamp(0.0, 3600.0 / dt) as u64;
        for _ in 0..steps {
            self.step();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn backend() -> SimBackend {
        SimBackend::new(
            SimParams::default(),
            vec![Point3::origin(), Point3::new(1.0, 0.0, 0.0)],
        )
    }

    #[test]
    fn high_level_takeoff_and_land() {
        let mut b = backend();
        b.takeoff(&[0, 1], 1.0, 2.0).unwrap();
        b.sleep_until(3.0);
        let z: Vec<f64> = b.sim().positions.iter().map(|p| p[2]).collect();
        assert!(z.iter().all(|z| (z - 1.0).abs() < 0.05), "{z:?}");
        // Streaming keeps them up well past the timeout.
        for k in 0..200 {
            b.send(&[Setpoint::Velocity(Vector3::zeros()); 2]).unwrap();
            b.sleep_until(3.0 + k as f64 * 0.05);
        }
        assert!(!b.motors_cut().iter().any(|c| *c));
        b.land(&[0, 1], 2.0).unwrap();
        b.sleep_until(b.now_s() + 3.0);
        assert!(b.sim().positions.iter().all(|p| p[2] < 0.05));
        assert!(!b.motors_cut().iter().any(|c| *c));
    }

    #[test]
    fn a_drone_left_without_setpoints_falls() {
        let mut b = backend();
        b.takeoff(&[0, 1], 1.0, 1.0).unwrap();
        b.sleep_until(1.5);
        // Streaming preempts the high-level commander; stopping without handing back (no
        // `land`) leaves drone 1 with nothing to follow.
        b.send(&[Setpoint::Velocity(Vector3::zeros()); 2]).unwrap();
        for k in 0..100 {
            b.send(&[Setpoint::Velocity(Vector3::zeros()), Setpoint::Idle])
                .unwrap();
            b.sleep_until(1.5 + k as f64 * 0.05);
        }
        assert_eq!(b.motors_cut(), &[false, true]);
        assert!(b.sim().positions[1][2] < 0.01);
        assert!(b.sim().positions[0][2] > 0.9);
    }

    #[test]
    fn faults_freeze_poses_and_break_the_link() {
        let mut b = backend().with_faults(Faults {
            stale_pose: Some((1, 0.5)),
            link_down: Some((1.0, 1.2)),
        });
        b.sleep_until(0.6);
        let first = b.poses().unwrap();
        b.sleep_until(0.9);
        let later = b.poses().unwrap();
        assert_eq!(first[1], later[1]);
        assert!(later[0].unwrap().stamp_s > first[0].unwrap().stamp_s);
        b.sleep_until(1.1);
        assert!(matches!(
            b.send(&[Setpoint::Idle; 2]),
            Err(BackendError::Link(_))
        ));
        b.sleep_until(1.3);
        assert!(b.send(&[Setpoint::Idle; 2]).is_ok());
    }
}
