//! Controllers: desired velocities from positions, velocities and goals.
//!
//! - [`ControllerKind::Flock`] (default): Vásárhelyi et al. 2018 adapted to shape holding — a goal
//!   term whose speed is capped by the braking curve [`braking_speed`], linear repulsion inside
//!   a repulsion range plus a strong term inside the safety distance, velocity alignment
//!   ("friction") that only damps what cannot be braked away in the remaining gap, and the
//!   arena's walls as shill agents.
//! - [`ControllerKind::Apf`]: FlockGPT's artificial potential field, the baseline (with its
//!   separation made 3-D).
//! - [`ControllerKind::Capt`]: synchronised straight lines from the positions at retargeting to
//!   the goals with one shared time scaling, collision-free for an optimal assignment when
//!   starts and goals are far enough apart.
//!
//! Every neighbour search uses [`Grid`]; no loop is O(N²).

use crate::field::Aabb;
use crate::grid::Grid;
use nalgebra::{Point3, Vector3};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Which control law to run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ControllerKind {
    /// Braking-curve goal term, repulsion, friction and shill walls (the default).
    #[default]
    Flock,
    /// FlockGPT's potential field.
    Apf,
    /// Synchronised straight lines (CAPT).
    Capt,
}

/// Controller parameters. Defaults are for Crazyflie-scale drones indoors.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ControlParams {
    /// Which law to run (default `flock`).
    pub kind: ControllerKind,
    /// The distance two drones must keep, centre to centre (default 0.3 m).
    pub safety_distance_m: f64,
    /// The speed limit (default 0.8 m/s).
    pub max_speed_mps: f64,
    /// The acceleration limit (default 2 m/s²).
    pub max_accel_mps2: f64,
    /// Braking-curve gain of the goal term: speed per metre near the goal (default 1.2 /s).
    pub goal_gain_per_s: f64,
    /// Braking-curve deceleration of the goal term (default 1 m/s²).
    pub goal_decel_mps2: f64,
    /// Neighbours closer than this repel (default 0.45 m = 1.5 × safety distance).
    pub repulsion_range_m: f64,
    /// Repulsion gain, m/s per metre of intrusion into the repulsion range (default 3 /s).
    pub repulsion_gain_per_s: f64,
    /// Extra repulsion gain inside the safety distance (default 12 /s).
    pub strong_repulsion_gain_per_s: f64,
    /// Friction coefficient C_frict (default 0.3).
    pub friction_coeff: f64,
    /// Friction slack: velocity differences below this are never damped (default 0.1 m/s).
    pub friction_slack_mps: f64,
    /// Friction braking-curve gain (default 2 /s).
    pub friction_gain_per_s: f64,
    /// Friction braking-curve deceleration (default 1.5 m/s²).
    pub friction_decel_mps2: f64,
    /// Neighbours within this distance are aligned with (default 1 m).
    pub friction_range_m: f64,
    /// The arena; its walls push drones back in as shill agents (default none).
    pub arena: Option<Aabb>,
    /// Shill agents' speed into the arena (default 0.8 m/s).
    pub shill_speed_mps: f64,
    /// Shill braking-curve gain (default 2 /s).
    pub shill_gain_per_s: f64,
    /// Shill braking-curve deceleration (default 1.5 m/s²).
    pub shill_decel_mps2: f64,
    /// Distance from a wall inside which shills allow no approach speed (default 0.2 m).
    pub shill_offset_m: f64,
    /// APF goal gain c_g (default 1 /s).
    pub apf_goal_gain_per_s: f64,
    /// APF separation gain c_s (default 1.5 /s).
    pub apf_separation_gain_per_s: f64,
    /// APF separation radius r_safe (default 0.5 m).
    pub apf_range_m: f64,
    /// CAPT position-tracking gain toward the moving reference (default 2 /s).
    pub capt_tracking_gain_per_s: f64,
}

impl ControlParams {
    /// How far from an arena wall its shill still acts on a drone at rest: where the braking
    /// curve first allows [`shill_speed_mps`](ControlParams::shill_speed_mps).
    ///
    /// ```
    /// use flock_runtime::control::{braking_speed, ControlParams};
    /// let p = ControlParams::default();
    /// let d = p.shill_reach_m();
    /// let at = |d| braking_speed(d, p.shill_offset_m, p.shill_gain_per_s, p.shill_decel_mps2);
    /// assert!((at(d) - p.shill_speed_mps).abs() < 1e-9);
    /// ```
    pub fn shill_reach_m(&self) -> f64 {
        let (v, g, a) = (
            self.shill_speed_mps,
            self.shill_gain_per_s,
            self.shill_decel_mps2,
        );
        if !(v > 0.0 && g > 0.0 && a > 0.0) {
            return self.shill_offset_m.max(0.0);
        }
        let beyond = if v <= a / g {
            v / g
        } else {
            (v * v + a * a / (g * g)) / (2.0 * a)
        };
        self.shill_offset_m.max(0.0) + beyond
    }

    /// Parameters for outdoor show drones (about 1 kg, GPS-RTK): 2 m safety distance, 4 m/s,
    /// 3 m/s². Lengths are the Crazyflie defaults scaled by 20/3, gains per second kept,
    /// decelerations raised with the speed; within Skybrush's default safety limits (3 m
    /// proximity warning, 10 m/s horizontal, 4 m/s²) once goals are spread 3.75 m apart.
    pub fn show_scale() -> Self {
        let k = 2.0 / 0.3;
        let d = ControlParams::default();
        ControlParams {
            safety_distance_m: 2.0,
            max_speed_mps: 4.0,
            max_accel_mps2: 3.0,
            goal_decel_mps2: 2.0,
            repulsion_range_m: d.repulsion_range_m * k,
            friction_slack_mps: 0.5,
            friction_decel_mps2: 2.5,
            friction_range_m: d.friction_range_m * k,
            shill_speed_mps: 4.0,
            shill_decel_mps2: 2.5,
            shill_offset_m: d.shill_offset_m * k,
            apf_range_m: d.apf_range_m * k,
            ..d
        }
    }
}

impl Default for ControlParams {
    fn default() -> Self {
        ControlParams {
            kind: ControllerKind::Flock,
            safety_distance_m: 0.3,
            max_speed_mps: 0.8,
            max_accel_mps2: 2.0,
            goal_gain_per_s: 1.2,
            goal_decel_mps2: 1.0,
            repulsion_range_m: 0.45,
            repulsion_gain_per_s: 3.0,
            strong_repulsion_gain_per_s: 12.0,
            friction_coeff: 0.3,
            friction_slack_mps: 0.1,
            friction_gain_per_s: 2.0,
            friction_decel_mps2: 1.5,
            friction_range_m: 1.0,
            arena: None,
            shill_speed_mps: 0.8,
            shill_gain_per_s: 2.0,
            shill_decel_mps2: 1.5,
            shill_offset_m: 0.2,
            apf_goal_gain_per_s: 1.0,
            apf_separation_gain_per_s: 1.5,
            apf_range_m: 0.5,
            capt_tracking_gain_per_s: 2.0,
        }
    }
}

/// Vásárhelyi's braking curve `D(d)`: the largest speed from which a drone can still stop
/// within `distance_m - r0_m` with gain `gain_per_s` (linear, soft final approach) and
/// deceleration `decel_mps2`.
pub fn braking_speed(distance_m: f64, r0_m: f64, gain_per_s: f64, decel_mps2: f64) -> f64 {
    let d = distance_m - r0_m;
    if !(d > 0.0 && gain_per_s > 0.0 && decel_mps2 > 0.0) {
        return 0.0;
    }
    if gain_per_s * d < decel_mps2 / gain_per_s {
        gain_per_s * d
    } else {
        (2.0 * decel_mps2 * d - decel_mps2 * decel_mps2 / (gain_per_s * gain_per_s)).sqrt()
    }
}

/// Scales `v` down to at most `max` in length; non-finite vectors become zero.
pub fn clamp_norm(v: Vector3<f64>, max: f64) -> Vector3<f64> {
    let n = v.norm();
    if !n.is_finite() {
        return Vector3::zeros();
    }
    if n > max && n > 0.0 { v * (max / n) } else { v }
}

/// A trapezoidal time scaling β(t) from 0 to 1 for a path of length `length_m` under speed and
/// acceleration limits; returns `(β, dβ/dt)`.
fn trapezoid(t: f64, length_m: f64, v: f64, a: f64) -> (f64, f64) {
    if length_m <= 1e-9 {
        return (1.0, 0.0);
    }
    let t_acc = v / a;
    let d_acc = 0.5 * a * t_acc * t_acc;
    let (t_acc, v_peak, t_cruise) = if 2.0 * d_acc >= length_m {
        let ta = (length_m / a).sqrt();
        (ta, a * ta, 0.0)
    } else {
        (t_acc, v, (length_m - 2.0 * d_acc) / v)
    };
    let total = 2.0 * t_acc + t_cruise;
    let (s, ds) = if t <= 0.0 {
        (0.0, 0.0)
    } else if t < t_acc {
        (0.5 * a * t * t, a * t)
    } else if t < t_acc + t_cruise {
        (0.5 * a * t_acc * t_acc + v_peak * (t - t_acc), v_peak)
    } else if t < total {
        let r = total - t;
        (length_m - 0.5 * a * r * r, a * r)
    } else {
        (length_m, 0.0)
    };
    (s / length_m, ds / length_m)
}

/// A controller with its goals and (for CAPT) its plan.
#[derive(Clone, Debug)]
pub struct Controller {
    /// The parameters.
    pub params: ControlParams,
    goals: Vec<Point3<f64>>,
    starts: Vec<Point3<f64>>,
    start_time_s: f64,
    longest_m: f64,
}

impl Controller {
    /// A controller with `params` and no goals yet (it holds position until given some).
    pub fn new(params: ControlParams) -> Self {
        Controller {
            params,
            goals: Vec::new(),
            starts: Vec::new(),
            start_time_s: 0.0,
            longest_m: 0.0,
        }
    }

    /// The current goals, one per drone.
    pub fn goals(&self) -> &[Point3<f64>] {
        &self.goals
    }

    /// Sets new goals (one per drone, already assigned), starting a new CAPT plan from
    /// `positions` at time `t_s`.
    pub fn retarget(&mut self, goals: Vec<Point3<f64>>, positions: &[Point3<f64>], t_s: f64) {
        self.starts = positions.to_vec();
        self.longest_m = self
            .starts
            .iter()
            .zip(&goals)
            .map(|(s, g)| (g - s).norm())
            .filter(|d| d.is_finite())
            .fold(0.0, f64::max);
        self.goals = goals;
        self.start_time_s = t_s;
    }

    /// The time the current CAPT plan takes, in seconds.
    pub fn capt_duration_s(&self) -> f64 {
        let p = &self.params;
        let v = p.max_speed_mps.max(1e-6);
        let a = p.max_accel_mps2.max(1e-6);
        let t_acc = v / a;
        if a * t_acc * t_acc >= self.longest_m {
            2.0 * (self.longest_m / a).sqrt()
        } else {
            2.0 * t_acc + (self.longest_m - a * t_acc * t_acc) / v
        }
    }

    /// Writes the desired velocity of every drone into `out` at time `t_s`.
    ///
    /// `positions` and `velocities` have one entry per drone; a drone without a goal gets zero.
    /// Outputs are finite and within the speed limit.
    pub fn command(
        &self,
        t_s: f64,
        positions: &[Point3<f64>],
        velocities: &[Vector3<f64>],
        out: &mut Vec<Vector3<f64>>,
    ) {
        let n = positions.len();
        out.clear();
        out.resize(n, Vector3::zeros());
        let p = &self.params;
        let range = match p.kind {
            ControllerKind::Flock => p.repulsion_range_m.max(p.friction_range_m),
            ControllerKind::Apf => p.apf_range_m,
            ControllerKind::Capt => 0.0,
        };
        let grid = (range > 0.0).then(|| Grid::new(positions, range));
        let beta = match p.kind {
            ControllerKind::Capt => {
                let v = p.max_speed_mps.max(1e-6);
                let a = p.max_accel_mps2.max(1e-6);
                trapezoid(t_s - self.start_time_s, self.longest_m, v, a)
            }
            _ => (1.0, 0.0),
        };
        out.par_iter_mut()
            .enumerate()
            .with_min_len(64)
            .for_each(|(i, o)| {
                let Some(goal) = self.goals.get(i).copied() else {
                    return;
                };
                let v = match p.kind {
                    ControllerKind::Flock => {
                        self.flock(i, goal, positions, velocities, grid.as_ref(), range)
                    }
                    ControllerKind::Apf => self.apf(i, goal, positions, grid.as_ref(), range),
                    ControllerKind::Capt => {
                        let s = self.starts.get(i).copied().unwrap_or(goal);
                        let path = goal - s;
                        let reference = s + path * beta.0;
                        path * beta.1 + (reference - positions[i]) * p.capt_tracking_gain_per_s
                    }
                };
                *o = clamp_norm(v, p.max_speed_mps);
            });
    }

    fn flock(
        &self,
        i: usize,
        goal: Point3<f64>,
        pos: &[Point3<f64>],
        vel: &[Vector3<f64>],
        grid: Option<&Grid>,
        range: f64,
    ) -> Vector3<f64> {
        let p = &self.params;
        let xi = pos[i];
        let vi = vel.get(i).copied().unwrap_or_else(Vector3::zeros);
        let mut v = Vector3::zeros();
        // Goal: braking-curve speed toward the goal.
        let e = goal - xi;
        let d = e.norm();
        if d > 1e-9 {
            let s =
                braking_speed(d, 0.0, p.goal_gain_per_s, p.goal_decel_mps2).min(p.max_speed_mps);
            v += e * (s / d);
        }
        let mut rep = Vector3::zeros();
        let mut fr = Vector3::zeros();
        if let Some(grid) = grid {
            grid.for_each_within(pos, xi, range, |j, d2| {
                if j == i {
                    return;
                }
                let r = d2.sqrt();
                let dir = if r > 1e-9 {
                    (xi - pos[j]) / r
                } else {
                    // Coincident drones: separate along a fixed axis chosen by index order.
                    if i < j { -Vector3::z() } else { Vector3::z() }
                };
                if r < p.repulsion_range_m {
                    let mut s = p.repulsion_gain_per_s * (p.repulsion_range_m - r);
                    if r < p.safety_distance_m {
                        s += p.strong_repulsion_gain_per_s * (p.safety_distance_m - r);
                    }
                    rep += dir * s;
                }
                if r < p.friction_range_m {
                    let vj = vel.get(j).copied().unwrap_or_else(Vector3::zeros);
                    let dv = vj - vi;
                    let vij = dv.norm();
                    let allowed = p.friction_slack_mps.max(braking_speed(
                        r,
                        p.safety_distance_m,
                        p.friction_gain_per_s,
                        p.friction_decel_mps2,
                    ));
                    if vij > allowed {
                        fr += dv * (p.friction_coeff * (vij - allowed) / vij);
                    }
                }
            });
        }
        // Repulsion has priority: the goal term yields as much of its speed as repulsion
        // demands, so a drone pushed by a neighbour is not held in place by its goal.
        let rn = rep.norm();
        if rn > 0.0 {
            let keep = (1.0 - rn / p.max_speed_mps.max(1e-9)).max(0.0);
            v *= keep;
        }
        v += rep;
        v += fr;
        if let Some(arena) = p.arena {
            v += self.shill(xi, vi, &arena);
        }
        v
    }

    fn shill(&self, x: Point3<f64>, vi: Vector3<f64>, arena: &Aabb) -> Vector3<f64> {
        let p = &self.params;
        let mut out = Vector3::zeros();
        for axis in 0..3 {
            for (wall, inward) in [(arena.min[axis], 1.0), (arena.max[axis], -1.0)] {
                let dist = (x[axis] - wall) * inward;
                let mut vs = Vector3::zeros();
                vs[axis] = inward * p.shill_speed_mps;
                let dv = vs - vi;
                let vis = dv.norm();
                let allowed = braking_speed(
                    dist,
                    p.shill_offset_m,
                    p.shill_gain_per_s,
                    p.shill_decel_mps2,
                );
                if vis > allowed && vis > 0.0 {
                    out += dv * ((vis - allowed) / vis);
                }
            }
        }
        out
    }

    fn apf(
        &self,
        i: usize,
        goal: Point3<f64>,
        pos: &[Point3<f64>],
        grid: Option<&Grid>,
        range: f64,
    ) -> Vector3<f64> {
        let p = &self.params;
        let xi = pos[i];
        let e = goal - xi;
        let mut v = clamp_norm(e * p.apf_goal_gain_per_s, p.max_speed_mps);
        if let Some(grid) = grid {
            grid.for_each_within(pos, xi, range, |j, _| {
                if j != i {
                    v += (pos[j] - xi) * -p.apf_separation_gain_per_s;
                }
            });
        }
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(x: f64, y: f64, z: f64) -> Point3<f64> {
        Point3::new(x, y, z)
    }

    fn v(x: f64, y: f64, z: f64) -> Vector3<f64> {
        Vector3::new(x, y, z)
    }

    #[test]
    fn braking_curve_matches_vasarhelyi() {
        // Linear below a/p² = 1 m for p = 1, a = 1, then sqrt(2ad - a²/p²).
        assert_eq!(braking_speed(0.5, 0.0, 1.0, 1.0), 0.5);
        assert!((braking_speed(3.0, 0.0, 1.0, 1.0) - 5f64.sqrt()).abs() < 1e-12);
        assert_eq!(braking_speed(0.2, 0.3, 1.0, 1.0), 0.0);
        assert_eq!(braking_speed(f64::NAN, 0.0, 1.0, 1.0), 0.0);
        // Continuous at the joint.
        let a = braking_speed(1.0 - 1e-9, 0.0, 1.0, 1.0);
        let b = braking_speed(1.0 + 1e-9, 0.0, 1.0, 1.0);
        assert!((a - b).abs() < 1e-6);
    }

    #[test]
    fn flock_goes_to_goal_and_repels() {
        let mut c = Controller::new(ControlParams::default());
        let pos = vec![p(0.0, 0.0, 1.0), p(0.2, 0.0, 1.0)];
        c.retarget(vec![p(5.0, 0.0, 1.0), p(0.2, 0.0, 1.0)], &pos, 0.0);
        let mut out = Vec::new();
        c.command(0.0, &pos, &[Vector3::zeros(); 2], &mut out);
        // Drone 1 is at its goal but too close to drone 0: pushed in +x. Drone 0 is pushed back.
        assert!(out[1][0] > 0.3, "{out:?}");
        assert!(out[0][0] < 0.0, "{out:?}");
        for v in &out {
            assert!(v.norm() <= c.params.max_speed_mps + 1e-12);
        }
    }

    #[test]
    fn walls_push_back_in() {
        let params = ControlParams {
            arena: Some(Aabb::new([-1.0, -1.0, 0.0], [1.0, 1.0, 2.0])),
            ..Default::default()
        };
        let mut c = Controller::new(params);
        let pos = vec![p(0.95, 0.0, 1.0)];
        c.retarget(vec![p(0.95, 0.0, 1.0)], &pos, 0.0);
        let mut out = Vec::new();
        c.command(0.0, &pos, &[v(0.5, 0.0, 0.0)], &mut out);
        assert!(out[0][0] < 0.0, "{out:?}");
    }

    #[test]
    fn capt_follows_synchronised_lines() {
        let params = ControlParams {
            kind: ControllerKind::Capt,
            ..Default::default()
        };
        let mut c = Controller::new(params);
        let pos = vec![p(0.0, 0.0, 1.0), p(0.0, 1.0, 1.0)];
        c.retarget(vec![p(4.0, 0.0, 1.0), p(2.0, 1.0, 1.0)], &pos, 0.0);
        // On their references at t = 1 s, the longer path moves twice as fast: synchronised.
        let (b, _) = trapezoid(1.0, 4.0, 0.8, 2.0);
        let now = vec![p(4.0 * b, 0.0, 1.0), p(2.0 * b, 1.0, 1.0)];
        let mut out = Vec::new();
        c.command(1.0, &now, &[Vector3::zeros(); 2], &mut out);
        assert!((out[0][0] - 2.0 * out[1][0]).abs() < 1e-9, "{out:?}");
        assert!(out[0][1].abs() < 1e-12 && out[1][1].abs() < 1e-12);
        assert!(c.capt_duration_s() > 4.0 / 0.8);
    }

    #[test]
    fn apf_is_flockgpt_law() {
        let params = ControlParams {
            kind: ControllerKind::Apf,
            ..Default::default()
        };
        let mut c = Controller::new(params);
        let pos = vec![p(0.0, 0.0, 1.0)];
        c.retarget(vec![p(0.3, 0.0, 1.0)], &pos, 0.0);
        let mut out = Vec::new();
        c.command(0.0, &pos, &[Vector3::zeros()], &mut out);
        assert!((out[0][0] - 0.3).abs() < 1e-12);
    }

    #[test]
    fn nan_inputs_give_finite_commands() {
        let mut c = Controller::new(ControlParams::default());
        let pos = vec![p(f64::NAN, 0.0, 1.0), p(0.0, 0.0, 1.0)];
        c.retarget(
            vec![p(1.0, 0.0, 1.0), p(f64::INFINITY, 0.0, 0.0)],
            &pos,
            0.0,
        );
        let mut out = Vec::new();
        c.command(0.0, &pos, &[Vector3::zeros(); 2], &mut out);
        assert!(out.iter().flatten().all(|x| x.is_finite()), "{out:?}");
    }
}
