//! A deterministic fixed-step simulator of a swarm.
//!
//! The point-mass model tracks each velocity command with a first-order response of time
//! constant `tau_s` under an acceleration limit, the way an onboard PID velocity loop behaves
//! seen from outside. Options add seeded position noise (what the controller observes), a
//! command latency of whole steps, wind gusts shared by the swarm, and a drone that fails at a
//! given time and falls to the floor, where it stays as an obstacle.

use crate::rng::Rng;
use crate::vehicle::quad::{QuadParams, QuadState};
use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

pub use crate::vehicle::quad::GRAVITY_MPS2;

/// A drone that stops responding mid-flight.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Failure {
    /// Which drone fails.
    pub drone: usize,
    /// When it fails, in seconds of simulated time.
    pub time_s: f64,
}

/// The vehicle model the simulator integrates.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum VehicleModel {
    /// First-order velocity response with an acceleration limit (the default; fast).
    #[default]
    PointMass,
    /// The Crazyflie 2.1 rigid body with its onboard cascade ([`crate::vehicle::quad`]); about 20 times
    /// slower, for checking that a plan survives real dynamics.
    Quadrotor,
}

/// Simulator settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SimParams {
    /// The fixed time step (default 0.02 s, 50 Hz).
    pub dt_s: f64,
    /// The velocity response time constant (default 0.25 s).
    pub tau_s: f64,
    /// The vehicle's acceleration limit (default 4 m/s²).
    pub max_accel_mps2: f64,
    /// The standard deviation of observed-position noise per axis (default 0 m).
    pub position_noise_m: f64,
    /// Whole steps between a command and its effect (default 0).
    pub latency_steps: usize,
    /// The standard deviation of the gust acceleration per axis, shared by all drones and
    /// correlated over about 2 s (default 0 m/s²).
    pub gust_mps2: f64,
    /// A drone that fails mid-flight (default none).
    pub failure: Option<Failure>,
    /// The seed for noise and gusts (default 0).
    pub seed: u64,
    /// The vehicle model (default point mass).
    pub model: VehicleModel,
    /// Quadrotor parameters, used by [`VehicleModel::Quadrotor`].
    pub quad: QuadParams,
}

impl Default for SimParams {
    fn default() -> Self {
        SimParams {
            dt_s: 0.02,
            tau_s: 0.25,
            max_accel_mps2: 4.0,
            position_noise_m: 0.0,
            latency_steps: 0,
            gust_mps2: 0.0,
            failure: None,
            seed: 0,
            model: VehicleModel::PointMass,
            quad: QuadParams::default(),
        }
    }
}

/// The point-mass swarm simulator.
#[derive(Clone, Debug)]
pub struct Sim {
    /// The settings.
    pub params: SimParams,
    /// The simulated time.
    pub t_s: f64,
    /// The true positions.
    pub positions: Vec<Point3<f64>>,
    /// The true velocities.
    pub velocities: Vec<Vector3<f64>>,
    /// Which drones have failed.
    pub failed: Vec<bool>,
    /// The last acceleration of each drone (for reporting).
    pub accelerations: Vec<Vector3<f64>>,
    rng: Rng,
    pending: VecDeque<Vec<Vector3<f64>>>,
    gust: Vector3<f64>,
    quads: Vec<QuadState>,
}

impl Sim {
    /// A simulator with drones at rest at `positions`.
    pub fn new(params: SimParams, positions: Vec<Point3<f64>>) -> Self {
        let n = positions.len();
        let rng = Rng::new(params.seed);
        let quads = match params.model {
            VehicleModel::Quadrotor => positions
                .iter()
                .map(|p| QuadState::hovering(*p, &params.quad))
                .collect(),
            VehicleModel::PointMass => Vec::new(),
        };
        Sim {
            quads,
            params,
            t_s: 0.0,
            positions,
            velocities: vec![Vector3::zeros(); n],
            failed: vec![false; n],
            accelerations: vec![Vector3::zeros(); n],
            rng,
            pending: VecDeque::new(),
            gust: Vector3::zeros(),
        }
    }

    /// Advances one step with `commands` (one desired velocity per drone; missing or
    /// non-finite commands mean hover).
    pub fn step(&mut self, commands: &[Vector3<f64>]) {
        let p = &self.params;
        let dt = if p.dt_s.is_finite() && p.dt_s > 0.0 {
            p.dt_s
        } else {
            0.02
        };
        self.pending.push_back(commands.to_vec());
        let cmds = if self.pending.len() > p.latency_steps {
            self.pending.pop_front().unwrap_or_default()
        } else {
            Vec::new()
        };
        if p.gust_mps2 > 0.0 {
            // Ornstein–Uhlenbeck gust with a 2 s correlation time and stationary std gust_mps2.
            let theta = dt / 2.0;
            let sigma = p.gust_mps2 * (2.0 * theta).sqrt();
            for a in 0..3 {
                self.gust[a] += -theta * self.gust[a] + sigma * self.rng.normal();
            }
        }
        if let Some(f) = p.failure
            && self.t_s >= f.time_s
            && let Some(flag) = self.failed.get_mut(f.drone)
        {
            *flag = true;
        }
        let tau = p.tau_s.max(dt);
        let amax = p.max_accel_mps2.max(0.0);
        for i in 0..self.positions.len() {
            let v = self.velocities[i];
            let c = cmds.get(i).copied().unwrap_or_else(Vector3::zeros);
            let c = if c.iter().all(|x| x.is_finite()) {
                c
            } else {
                Vector3::zeros()
            };
            if let Some(q) = self.quads.get_mut(i)
                && !self.failed[i]
            {
                q.step(&p.quad, c, dt);
                q.velocity += self.gust * dt;
                self.positions[i] = q.position;
                self.velocities[i] = q.velocity;
                self.accelerations[i] = q.acceleration;
                continue;
            }
            let mut acc = if self.failed[i] {
                Vector3::new(0.0, 0.0, -GRAVITY_MPS2)
            } else {
                let mut a = (c - v) / tau;
                let n = a.norm();
                if n > amax {
                    a *= amax / n;
                }
                a + self.gust
            };
            let pos = &mut self.positions[i];
            let vel = &mut self.velocities[i];
            *vel += acc * dt;
            *pos += *vel * dt;
            if self.failed[i] && pos.z <= 0.0 {
                pos.z = 0.0;
                *vel = Vector3::zeros();
                acc = Vector3::zeros();
            }
            self.accelerations[i] = acc;
        }
        self.t_s += dt;
    }
}

impl Sim {
    /// The drones' positions as a controller sees them: the true ones plus the configured
    /// noise.
    pub fn observed_positions(&mut self) -> Vec<Point3<f64>> {
        let s = self.params.position_noise_m;
        if s > 0.0 {
            let mut out = self.positions.clone();
            for p in &mut out {
                for x in p.iter_mut() {
                    *x += s * self.rng.normal();
                }
            }
            out
        } else {
            self.positions.clone()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn first_order_response_reaches_command() {
        let mut s = Sim::new(SimParams::default(), vec![Point3::new(0.0, 0.0, 1.0)]);
        for _ in 0..100 {
            s.step(&[Vector3::new(0.5, 0.0, 0.0)]);
        }
        // 2 s = 8 τ: within 0.1 % of the command.
        assert!(
            (s.velocities[0][0] - 0.5).abs() < 5e-4,
            "{:?}",
            s.velocities
        );
        assert!((s.t_s - 2.0).abs() < 1e-9);
    }

    #[test]
    fn acceleration_is_limited() {
        let mut s = Sim::new(SimParams::default(), vec![Point3::origin()]);
        s.step(&[Vector3::new(100.0, 0.0, 0.0)]);
        assert!((s.velocities[0][0] - 4.0 * 0.02).abs() < 1e-12);
    }

    #[test]
    fn latency_delays_commands() {
        let params = SimParams {
            latency_steps: 3,
            ..Default::default()
        };
        let mut s = Sim::new(params, vec![Point3::origin()]);
        for _ in 0..3 {
            s.step(&[Vector3::new(1.0, 0.0, 0.0)]);
            assert_eq!(s.velocities[0], Vector3::zeros());
        }
        s.step(&[Vector3::new(1.0, 0.0, 0.0)]);
        assert!(s.velocities[0][0] > 0.0);
    }

    #[test]
    fn failed_drone_falls_and_stays_on_floor() {
        let params = SimParams {
            failure: Some(Failure {
                drone: 1,
                time_s: 0.1,
            }),
            ..Default::default()
        };
        let mut s = Sim::new(
            params,
            vec![Point3::new(0.0, 0.0, 1.0), Point3::new(1.0, 0.0, 1.0)],
        );
        for _ in 0..200 {
            s.step(&[Vector3::zeros(), Vector3::zeros()]);
        }
        assert_eq!(s.positions[1][2], 0.0);
        assert_eq!(s.positions[0], Point3::new(0.0, 0.0, 1.0));
        assert!(s.failed[1]);
    }

    #[test]
    fn quadrotor_model_tracks_commands() {
        let params = SimParams {
            model: VehicleModel::Quadrotor,
            ..Default::default()
        };
        let mut s = Sim::new(
            params,
            vec![Point3::new(0.0, 0.0, 1.0), Point3::new(1.0, 0.0, 1.0)],
        );
        for _ in 0..100 {
            s.step(&[
                Vector3::new(0.4, 0.0, 0.0),
                Vector3::new(f64::NAN, 0.0, 0.0),
            ]);
        }
        assert!(
            (s.velocities[0][0] - 0.4).abs() < 0.02,
            "{:?}",
            s.velocities
        );
        assert!((s.positions[1][0] - 1.0).abs() < 1e-6, "{:?}", s.positions);
    }

    #[test]
    fn noise_and_gusts_are_seeded() {
        let params = SimParams {
            position_noise_m: 0.01,
            gust_mps2: 0.5,
            seed: 4,
            ..Default::default()
        };
        let run = || {
            let mut s = Sim::new(params.clone(), vec![Point3::new(0.0, 0.0, 1.0)]);
            for _ in 0..50 {
                let _ = s.observed_positions();
                s.step(&[Vector3::zeros()]);
            }
            s.positions[0]
        };
        assert_eq!(run(), run());
        assert_ne!(run(), Point3::new(0.0, 0.0, 1.0));
    }
}
