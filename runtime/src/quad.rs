//! A quadrotor rigid-body model with Crazyflie 2.1 parameters and its onboard control cascade.
//!
//! Four motors with first-order lag produce thrusts `k_f ω²` and yaw torques `k_m ω²`; the body
//! is a rigid body with diagonal inertia, its attitude a unit quaternion. The onboard controller
//! is the cascade a Crazyflie runs for velocity commands: a PI velocity loop gives a desired
//! acceleration, that gives a thrust vector and so a desired attitude (yaw held at zero), a
//! geometric attitude controller (Lee, Leok and McClamroch 2010) gives torques, and a mixer
//! turns thrust and torques into motor thrusts within their limits.

use crate::field::Point;
use serde::{Deserialize, Serialize};

/// The standard gravity, m/s².
pub const GRAVITY_MPS2: f64 = 9.81;

/// Physical and controller parameters. Defaults are a Crazyflie 2.1 (Förster 2015 system
/// identification; Bitcraze data sheet).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct QuadParams {
    /// Take-off mass with battery (default 0.030 kg; 0.027 bare, 0.034 with guards and deck).
    pub mass_kg: f64,
    /// Motor distance from the centre (default 0.046 m).
    pub arm_m: f64,
    /// Principal moments of inertia (default 1.395e-5, 1.436e-5, 2.173e-5 kg m²).
    pub inertia_kgm2: Point,
    /// Thrust constant per motor, N per (rad/s)² (default 1.9e-8 ≈ 3.16e-10 N/rpm²).
    pub thrust_const: f64,
    /// Yaw torque constant per motor, N m per (rad/s)² (default 4.8e-10 ≈ 7.94e-12 N m/rpm²).
    pub torque_const: f64,
    /// Highest motor speed (default 2600 rad/s ≈ 25 000 rpm, 0.13 N per motor).
    pub max_motor_radps: f64,
    /// Motor time constant (default 0.03 s).
    pub motor_tau_s: f64,
    /// Linear drag coefficient (default 0.01 N per m/s).
    pub drag_nspm: f64,
    /// Velocity loop proportional gain (default 4 /s).
    pub vel_kp_per_s: f64,
    /// Velocity loop integral gain (default 2 /s²).
    pub vel_ki_per_s2: f64,
    /// The largest tilt the velocity loop may ask for (default 25°).
    pub max_tilt_deg: f64,
    /// Attitude natural frequency (default 25 rad/s).
    pub att_omega_radps: f64,
    /// Attitude damping ratio (default 0.9).
    pub att_damping: f64,
    /// Inner integration step (default 0.001 s, the firmware's 1 kHz attitude loop).
    pub inner_dt_s: f64,
}

impl Default for QuadParams {
    fn default() -> Self {
        QuadParams {
            mass_kg: 0.030,
            arm_m: 0.046,
            inertia_kgm2: [1.395e-5, 1.436e-5, 2.173e-5],
            thrust_const: 1.9e-8,
            torque_const: 4.8e-10,
            max_motor_radps: 2600.0,
            motor_tau_s: 0.03,
            drag_nspm: 0.01,
            vel_kp_per_s: 4.0,
            vel_ki_per_s2: 2.0,
            max_tilt_deg: 25.0,
            att_omega_radps: 25.0,
            att_damping: 0.9,
            inner_dt_s: 0.001,
        }
    }
}

/// The state of one quadrotor.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct QuadState {
    /// Position (world).
    pub position: Point,
    /// Velocity (world).
    pub velocity: Point,
    /// Attitude, unit quaternion `[w, x, y, z]`, body to world.
    pub attitude: [f64; 4],
    /// Angular velocity (body).
    pub rate_radps: Point,
    /// Motor thrusts.
    pub motor_thrust_n: [f64; 4],
    /// Velocity-loop integrator.
    pub integral: Point,
    /// The last acceleration (world).
    pub acceleration: Point,
}

impl QuadState {
    /// A quadrotor at rest, level, at `position`, its motors at hover thrust.
    pub fn hovering(position: Point, p: &QuadParams) -> Self {
        let t = p.mass_kg * GRAVITY_MPS2 / 4.0;
        QuadState {
            position,
            velocity: [0.0; 3],
            attitude: [1.0, 0.0, 0.0, 0.0],
            rate_radps: [0.0; 3],
            motor_thrust_n: [t; 4],
            integral: [0.0; 3],
            acceleration: [0.0; 3],
        }
    }

    /// Advances `dt_s` tracking velocity command `v_cmd` (non-finite means hover).
    pub fn step(&mut self, p: &QuadParams, v_cmd: Point, dt_s: f64) {
        let cmd = if v_cmd.iter().all(|x| x.is_finite()) {
            v_cmd
        } else {
            [0.0; 3]
        };
        let h = if p.inner_dt_s > 0.0 {
            p.inner_dt_s
        } else {
            0.001
        };
        let steps = (dt_s / h).round().max(1.0) as usize;
        let h = dt_s / steps as f64;
        for _ in 0..steps {
            self.substep(p, cmd, h);
        }
        if !self.is_finite() {
            // Numerical trouble must never leak NaN into the swarm: restart level at rest.
            *self = QuadState::hovering(
                if self.position.iter().all(|x| x.is_finite()) {
                    self.position
                } else {
                    [0.0; 3]
                },
                p,
            );
        }
    }

    fn is_finite(&self) -> bool {
        self.position
            .iter()
            .chain(&self.velocity)
            .chain(&self.attitude)
            .chain(&self.rate_radps)
            .all(|x| x.is_finite())
    }

    fn substep(&mut self, p: &QuadParams, cmd: Point, h: f64) {
        let m = p.mass_kg;
        let r = rotation(self.attitude);
        // Velocity loop: desired acceleration, then thrust vector, tilt-limited.
        let mut a_des = [0.0; 3];
        for k in 0..3 {
            let e = cmd[k] - self.velocity[k];
            self.integral[k] = (self.integral[k] + e * h).clamp(-1.0, 1.0);
            a_des[k] = p.vel_kp_per_s * e + p.vel_ki_per_s2 * self.integral[k];
        }
        a_des[2] += GRAVITY_MPS2;
        a_des[2] = a_des[2].max(0.2 * GRAVITY_MPS2);
        let horiz = (a_des[0] * a_des[0] + a_des[1] * a_des[1]).sqrt();
        let max_h = a_des[2] * p.max_tilt_deg.to_radians().tan();
        if horiz > max_h && horiz > 0.0 {
            a_des[0] *= max_h / horiz;
            a_des[1] *= max_h / horiz;
        }
        let f = [m * a_des[0], m * a_des[1], m * a_des[2]];
        let zb = [r[0][2], r[1][2], r[2][2]];
        let thrust = (f[0] * zb[0] + f[1] * zb[1] + f[2] * zb[2]).max(0.0);
        // Desired attitude: body z along f, yaw zero.
        let zd = normalize(f);
        let yd = normalize(cross(zd, [1.0, 0.0, 0.0]));
        let xd = cross(yd, zd);
        let rd = [
            [xd[0], yd[0], zd[0]],
            [xd[1], yd[1], zd[1]],
            [xd[2], yd[2], zd[2]],
        ];
        // e_R = ½ vee(R_dᵀ R − Rᵀ R_d).
        let rdt_r = matmul_t(rd, r);
        let e_r = [
            0.5 * (rdt_r[2][1] - rdt_r[1][2]),
            0.5 * (rdt_r[0][2] - rdt_r[2][0]),
            0.5 * (rdt_r[1][0] - rdt_r[0][1]),
        ];
        let j = p.inertia_kgm2;
        let w = self.rate_radps;
        let (wn, z) = (p.att_omega_radps, p.att_damping);
        let mut tau = [0.0; 3];
        let jw = [j[0] * w[0], j[1] * w[1], j[2] * w[2]];
        let gyro = cross(w, jw);
        for k in 0..3 {
            tau[k] = -j[k] * wn * wn * e_r[k] - 2.0 * z * wn * j[k] * w[k] + gyro[k];
        }
        // Mixer for an X frame: the four sign patterns are orthogonal, so the inverse is a sum.
        let a = p.arm_m / 2f64.sqrt();
        let c = p.torque_const / p.thrust_const;
        let sx = [1.0, -1.0, -1.0, 1.0];
        let sy = [-1.0, -1.0, 1.0, 1.0];
        let spin = [-1.0, 1.0, -1.0, 1.0];
        let t_max = p.thrust_const * p.max_motor_radps * p.max_motor_radps;
        let mut target = [0.0; 4];
        for k in 0..4 {
            target[k] = (0.25
                * (thrust + tau[0] / a * sy[k] - tau[1] / a * sx[k] + tau[2] / c * spin[k]))
                .clamp(0.0, t_max);
        }
        let lag = (h / p.motor_tau_s.max(h)).min(1.0);
        for (m, t) in self.motor_thrust_n.iter_mut().zip(target) {
            *m += lag * (t - *m);
        }
        // Rigid-body dynamics from the actual motor thrusts.
        let t = self.motor_thrust_n;
        let total: f64 = t.iter().sum();
        let body_tau = [
            a * (0..4).map(|k| sy[k] * t[k]).sum::<f64>(),
            -a * (0..4).map(|k| sx[k] * t[k]).sum::<f64>(),
            c * (0..4).map(|k| spin[k] * t[k]).sum::<f64>(),
        ];
        let mut acc = [0.0; 3];
        for k in 0..3 {
            acc[k] = (total * zb[k] - p.drag_nspm * self.velocity[k]) / m;
        }
        acc[2] -= GRAVITY_MPS2;
        let gyro = cross(w, jw);
        let mut dw = [0.0; 3];
        for k in 0..3 {
            dw[k] = (body_tau[k] - gyro[k]) / j[k];
        }
        for k in 0..3 {
            self.velocity[k] += acc[k] * h;
            self.position[k] += self.velocity[k] * h;
            self.rate_radps[k] += dw[k] * h;
        }
        self.acceleration = acc;
        self.attitude = integrate(self.attitude, self.rate_radps, h);
    }
}

fn cross(a: Point, b: Point) -> Point {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn normalize(a: Point) -> Point {
    let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    if n > 1e-12 {
        [a[0] / n, a[1] / n, a[2] / n]
    } else {
        [0.0, 0.0, 1.0]
    }
}

/// Rᵀ_a · R_b for 3×3 matrices.
fn matmul_t(a: [[f64; 3]; 3], b: [[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut out = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            out[i][j] = (0..3).map(|k| a[k][i] * b[k][j]).sum();
        }
    }
    out
}

/// The rotation matrix of unit quaternion `q = [w, x, y, z]`.
fn rotation(q: [f64; 4]) -> [[f64; 3]; 3] {
    let [w, x, y, z] = q;
    [
        [
            1.0 - 2.0 * (y * y + z * z),
            2.0 * (x * y - w * z),
            2.0 * (x * z + w * y),
        ],
        [
            2.0 * (x * y + w * z),
            1.0 - 2.0 * (x * x + z * z),
            2.0 * (y * z - w * x),
        ],
        [
            2.0 * (x * z - w * y),
            2.0 * (y * z + w * x),
            1.0 - 2.0 * (x * x + y * y),
        ],
    ]
}

/// `q` advanced by body rate `w` over `h` (first order, renormalised).
fn integrate(q: [f64; 4], w: Point, h: f64) -> [f64; 4] {
    let [qw, qx, qy, qz] = q;
    let d = [
        -0.5 * (qx * w[0] + qy * w[1] + qz * w[2]),
        0.5 * (qw * w[0] + qy * w[2] - qz * w[1]),
        0.5 * (qw * w[1] - qx * w[2] + qz * w[0]),
        0.5 * (qw * w[2] + qx * w[1] - qy * w[0]),
    ];
    let mut n = [qw + h * d[0], qx + h * d[1], qy + h * d[2], qz + h * d[3]];
    let len = n.iter().map(|x| x * x).sum::<f64>().sqrt();
    if len > 0.0 && len.is_finite() {
        for x in &mut n {
            *x /= len;
        }
        n
    } else {
        [1.0, 0.0, 0.0, 0.0]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hovers_in_place() {
        let p = QuadParams::default();
        let mut q = QuadState::hovering([0.0, 0.0, 1.0], &p);
        for _ in 0..100 {
            q.step(&p, [0.0; 3], 0.02);
        }
        let d = q.position;
        assert!(
            d[0].abs() < 1e-6 && d[1].abs() < 1e-6 && (d[2] - 1.0).abs() < 1e-3,
            "{d:?}"
        );
    }

    #[test]
    fn tracks_velocity_commands() {
        let p = QuadParams::default();
        let mut q = QuadState::hovering([0.0, 0.0, 1.0], &p);
        for _ in 0..150 {
            q.step(&p, [0.5, -0.3, 0.2], 0.02);
        }
        let v = q.velocity;
        assert!(
            (v[0] - 0.5).abs() < 0.02 && (v[1] + 0.3).abs() < 0.02,
            "{v:?}"
        );
        assert!((v[2] - 0.2).abs() < 0.02, "{v:?}");
        // It banked to accelerate and is level again; yaw stayed put.
        let r = rotation(q.attitude);
        assert!(r[2][2] > 0.99 && r[0][0] > 0.99, "{r:?}");
    }

    #[test]
    fn nan_command_hovers() {
        let p = QuadParams::default();
        let mut q = QuadState::hovering([0.0, 0.0, 1.0], &p);
        q.step(&p, [f64::NAN, 0.0, 0.0], 0.02);
        assert!(q.is_finite());
        assert!(q.velocity.iter().all(|v| v.abs() < 1e-6));
    }
}
