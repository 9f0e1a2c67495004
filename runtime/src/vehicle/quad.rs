//! A quadrotor rigid-body model with Crazyflie 2.1 parameters and its onboard control cascade.
//!
//! Four motors with first-order lag produce thrusts `k_f ω²` and yaw torques `k_m ω²`; the body
//! is a rigid body with diagonal inertia, its attitude a unit quaternion. The onboard controller
//! is the cascade a Crazyflie runs for velocity commands: a PI velocity loop gives a desired
//! acceleration, that gives a thrust vector and so a desired attitude (yaw held at zero), a
//! geometric attitude controller (Lee, Leok and McClamroch 2010) gives torques, and a mixer
//! turns thrust and torques into motor thrusts within their limits.

use nalgebra::{Matrix3, Point3, Quaternion, UnitQuaternion, Vector3};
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
    /// Principal moments of inertia, the diagonal of the body-frame inertia matrix
    /// [`QuadParams::inertia`] (default 1.395e-5, 1.436e-5, 2.173e-5 kg m²).
    pub inertia_kgm2: Vector3<f64>,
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
            inertia_kgm2: Vector3::new(1.395e-5, 1.436e-5, 2.173e-5),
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

impl QuadParams {
    /// The body-frame inertia matrix: diagonal, the frame being the principal axes.
    pub fn inertia(&self) -> Matrix3<f64> {
        Matrix3::from_diagonal(&self.inertia_kgm2)
    }
}

/// The state of one quadrotor.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct QuadState {
    /// Position (world).
    pub position: Point3<f64>,
    /// Velocity (world).
    pub velocity: Vector3<f64>,
    /// Attitude, body to world; serialised as `[w, x, y, z]`.
    #[serde(with = "wxyz")]
    pub attitude: UnitQuaternion<f64>,
    /// Angular velocity (body).
    pub rate_radps: Vector3<f64>,
    /// Motor thrusts.
    pub motor_thrust_n: [f64; 4],
    /// Velocity-loop integrator.
    pub integral: Vector3<f64>,
    /// The last acceleration (world).
    pub acceleration: Vector3<f64>,
}

impl QuadState {
    /// A quadrotor at rest, level, at `position`, its motors at hover thrust.
    pub fn hovering(position: Point3<f64>, p: &QuadParams) -> Self {
        let t = p.mass_kg * GRAVITY_MPS2 / 4.0;
        QuadState {
            position,
            velocity: Vector3::zeros(),
            attitude: UnitQuaternion::identity(),
            rate_radps: Vector3::zeros(),
            motor_thrust_n: [t; 4],
            integral: Vector3::zeros(),
            acceleration: Vector3::zeros(),
        }
    }

    /// Advances `dt_s` tracking velocity command `v_cmd` (non-finite means hover).
    pub fn step(&mut self, p: &QuadParams, v_cmd: Vector3<f64>, dt_s: f64) {
        let cmd = if v_cmd.iter().all(|x| x.is_finite()) {
            v_cmd
        } else {
            Vector3::zeros()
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
                    Point3::origin()
                },
                p,
            );
        }
    }

    fn is_finite(&self) -> bool {
        self.position
            .iter()
            .chain(self.velocity.iter())
            .chain(self.attitude.coords.iter())
            .chain(self.rate_radps.iter())
            .all(|x| x.is_finite())
    }

    fn substep(&mut self, p: &QuadParams, cmd: Vector3<f64>, h: f64) {
        let m = p.mass_kg;
        let r = *self.attitude.to_rotation_matrix().matrix();
        // Velocity loop: desired acceleration, then thrust vector, tilt-limited.
        let e = cmd - self.velocity;
        self.integral = (self.integral + e * h).map(|x| x.clamp(-1.0, 1.0));
        let mut a_des = e * p.vel_kp_per_s + self.integral * p.vel_ki_per_s2;
        a_des.z += GRAVITY_MPS2;
        a_des.z = a_des.z.max(0.2 * GRAVITY_MPS2);
        let horiz = a_des.xy().norm();
        let max_h = a_des.z * p.max_tilt_deg.to_radians().tan();
        if horiz > max_h && horiz > 0.0 {
            a_des.x *= max_h / horiz;
            a_des.y *= max_h / horiz;
        }
        let f = a_des * m;
        let zb = r.column(2).into_owned();
        let thrust = f.dot(&zb).max(0.0);
        // Desired attitude: body z along f, yaw zero.
        let zd = f.try_normalize(1e-12).unwrap_or_else(Vector3::z);
        let yd = zd
            .cross(&Vector3::x())
            .try_normalize(1e-12)
            .unwrap_or_else(Vector3::z);
        let xd = yd.cross(&zd);
        let rd = Matrix3::from_columns(&[xd, yd, zd]);
        // e_R = ½ vee(R_dᵀ R − Rᵀ R_d).
        let rdt_r = rd.tr_mul(&r);
        let e_r = Vector3::new(
            0.5 * (rdt_r[(2, 1)] - rdt_r[(1, 2)]),
            0.5 * (rdt_r[(0, 2)] - rdt_r[(2, 0)]),
            0.5 * (rdt_r[(1, 0)] - rdt_r[(0, 1)]),
        );
        let j = p.inertia();
        let w = self.rate_radps;
        let (wn, z) = (p.att_omega_radps, p.att_damping);
        let jw = j * w;
        let gyro = w.cross(&jw);
        let tau = -(j * e_r) * (wn * wn) - jw * (2.0 * z * wn) + gyro;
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
                * (thrust + tau.x / a * sy[k] - tau.y / a * sx[k] + tau.z / c * spin[k]))
                .clamp(0.0, t_max);
        }
        let lag = (h / p.motor_tau_s.max(h)).min(1.0);
        for (m, t) in self.motor_thrust_n.iter_mut().zip(target) {
            *m += lag * (t - *m);
        }
        // Rigid-body dynamics from the actual motor thrusts.
        let t = self.motor_thrust_n;
        let total: f64 = t.iter().sum();
        let body_tau = Vector3::new(
            a * (0..4).map(|k| sy[k] * t[k]).sum::<f64>(),
            -a * (0..4).map(|k| sx[k] * t[k]).sum::<f64>(),
            c * (0..4).map(|k| spin[k] * t[k]).sum::<f64>(),
        );
        let mut acc = (zb * total - self.velocity * p.drag_nspm) / m;
        acc.z -= GRAVITY_MPS2;
        // J is diagonal (principal axes), so J⁻¹ x is a division by its diagonal.
        let dw = (body_tau - gyro).component_div(&p.inertia_kgm2);
        self.velocity += acc * h;
        self.position += self.velocity * h;
        self.rate_radps += dw * h;
        self.acceleration = acc;
        self.attitude = integrate(self.attitude, self.rate_radps, h);
    }
}

/// `q` advanced by body rate `w` over `h` (first order, q̇ = ½ q ⊗ (0, w), renormalised).
fn integrate(q: UnitQuaternion<f64>, w: Vector3<f64>, h: f64) -> UnitQuaternion<f64> {
    let dq = q.into_inner() * Quaternion::from_imag(w) * 0.5;
    let n = q.into_inner() + dq * h;
    let len = n.norm();
    if len > 0.0 && len.is_finite() {
        UnitQuaternion::new_unchecked(n / len)
    } else {
        UnitQuaternion::identity()
    }
}

/// The attitude's serialised form, `[w, x, y, z]` (nalgebra's own is `[x, y, z, w]`).
mod wxyz {
    use nalgebra::{Quaternion, UnitQuaternion};
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    pub fn serialize<S: Serializer>(q: &UnitQuaternion<f64>, s: S) -> Result<S::Ok, S::Error> {
        [q.w, q.i, q.j, q.k].serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<UnitQuaternion<f64>, D::Error> {
        let [w, x, y, z] = <[f64; 4]>::deserialize(d)?;
        // Taken as written, as the `[f64; 4]` it replaces was.
        Ok(UnitQuaternion::new_unchecked(Quaternion::new(w, x, y, z)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hovers_in_place() {
        let p = QuadParams::default();
        let mut q = QuadState::hovering(Point3::new(0.0, 0.0, 1.0), &p);
        for _ in 0..100 {
            q.step(&p, Vector3::zeros(), 0.02);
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
        let mut q = QuadState::hovering(Point3::new(0.0, 0.0, 1.0), &p);
        for _ in 0..150 {
            q.step(&p, Vector3::new(0.5, -0.3, 0.2), 0.02);
        }
        let v = q.velocity;
        assert!(
            (v[0] - 0.5).abs() < 0.02 && (v[1] + 0.3).abs() < 0.02,
            "{v:?}"
        );
        assert!((v[2] - 0.2).abs() < 0.02, "{v:?}");
        // It banked to accelerate and is level again; yaw stayed put.
        let r = q.attitude.to_rotation_matrix();
        assert!(r[(2, 2)] > 0.99 && r[(0, 0)] > 0.99, "{r:?}");
    }

    #[test]
    fn nan_command_hovers() {
        let p = QuadParams::default();
        let mut q = QuadState::hovering(Point3::new(0.0, 0.0, 1.0), &p);
        q.step(&p, Vector3::new(f64::NAN, 0.0, 0.0), 0.02);
        assert!(q.is_finite());
        assert!(q.velocity.iter().all(|v| v.abs() < 1e-6));
    }

    #[test]
    fn state_serialises_as_arrays_with_attitude_wxyz() {
        let p = QuadParams::default();
        let q = QuadState::hovering(Point3::new(1.0, 2.0, 3.0), &p);
        let json = serde_json::to_value(q).unwrap();
        assert_eq!(json["position"], serde_json::json!([1.0, 2.0, 3.0]));
        assert_eq!(json["attitude"], serde_json::json!([1.0, 0.0, 0.0, 0.0]));
        let back: QuadState = serde_json::from_value(json).unwrap();
        assert_eq!(back, q);
        let params = serde_json::to_value(&p).unwrap();
        assert_eq!(
            params["inertia_kgm2"],
            serde_json::json!([1.395e-5, 1.436e-5, 2.173e-5])
        );
    }
}
