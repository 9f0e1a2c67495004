//! Velocity into position, for Crazyswarm2's `sim` back end, which follows `cmd_full_state`
//! but ignores `cmd_velocity_world`.

/// The longest step integrated at once; a longer gap (a stalled loop) counts as this long, so
/// the position setpoint never jumps.
pub const MAX_STEP_S: f64 = 0.1;

/// How far the position setpoint may run ahead of the drone's measured position. A drone that
/// lags (a wall, a slow controller) is not pulled ever harder towards a runaway setpoint.
pub const LEASH_M: f64 = 0.3;

/// Integrates one drone's velocity setpoints into a position setpoint.
///
/// The setpoint starts at the drone's measured position, moves by `velocity × dt` each call,
/// and stays within [`LEASH_M`] of the latest measured position.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FullStateIntegrator {
    state: Option<([f64; 3], f64)>,
}

impl FullStateIntegrator {
    /// An integrator that starts from the next measured position.
    pub fn new() -> Self {
        FullStateIntegrator::default()
    }

    /// Forgets the setpoint (the drone was idle or landed); the next step starts again from
    /// the measured position.
    pub fn reset(&mut self) {
        self.state = None;
    }

    /// The position setpoint at `now_s` for `velocity` (m/s, finite), given the latest
    /// measured position. `None` until a position has been measured.
    pub fn step(
        &mut self,
        now_s: f64,
        velocity: [f64; 3],
        measured: Option<[f64; 3]>,
    ) -> Option<[f64; 3]> {
        let measured = measured.filter(|p| p.iter().all(|c| c.is_finite()));
        let velocity = if velocity.iter().all(|c| c.is_finite()) {
            velocity
        } else {
            [0.0; 3]
        };
        let mut target = match (self.state, measured) {
            (Some((target, last_s)), _) => {
                let dt = (now_s - last_s).clamp(0.0, MAX_STEP_S);
                let dt = if dt.is_finite() { dt } else { 0.0 };
                [0, 1, 2].map(|a| target[a] + velocity[a] * dt)
            }
            (None, Some(p)) => p,
            (None, None) => return None,
        };
        if let Some(p) = measured {
            let lead = [0, 1, 2].map(|a| target[a] - p[a]);
            let dist = lead.iter().map(|d| d * d).sum::<f64>().sqrt();
            if dist > LEASH_M {
                target = [0, 1, 2].map(|a| p[a] + lead[a] * (LEASH_M / dist));
            }
        }
        self.state = Some((target, now_s));
        Some(target)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: [f64; 3], b: [f64; 3]) -> bool {
        (0..3).all(|k| (a[k] - b[k]).abs() < 1e-9)
    }

    #[test]
    fn integrates_velocity_from_the_measured_position() {
        let mut f = FullStateIntegrator::new();
        assert_eq!(f.step(0.0, [1.0, 0.0, 0.0], None), None);
        let p0 = [0.0, 0.0, 1.0];
        assert!(close(f.step(1.0, [1.0, 0.0, 0.0], Some(p0)).unwrap(), p0));
        // 10 steps of 0.02 s at 0.5 m/s in x and -0.25 in z: 0.1 m and -0.05 m.
        let mut t = 1.0;
        let mut out = p0;
        for _ in 0..10 {
            t += 0.02;
            out = f.step(t, [0.5, 0.0, -0.25], Some(p0)).unwrap();
        }
        assert!(close(out, [0.1, 0.0, 0.95]), "{out:?}");
    }

    #[test]
    fn long_gaps_and_bad_inputs_are_bounded() {
        let mut f = FullStateIntegrator::new();
        f.step(0.0, [0.0; 3], Some([0.0; 3]));
        // A 5 s stall integrates as MAX_STEP_S.
        let out = f.step(5.0, [1.0, 0.0, 0.0], None).unwrap();
        assert!(close(out, [MAX_STEP_S, 0.0, 0.0]), "{out:?}");
        // A NaN velocity holds the setpoint; a NaN position is ignored.
        let out = f
            .step(5.02, [f64::NAN, 0.0, 0.0], Some([f64::NAN; 3]))
            .unwrap();
        assert!(close(out, [MAX_STEP_S, 0.0, 0.0]), "{out:?}");
        // Time going backwards does not move it either.
        assert!(close(f.step(1.0, [1.0, 1.0, 1.0], None).unwrap(), out));
    }

    #[test]
    fn leash_keeps_the_setpoint_near_the_drone() {
        let mut f = FullStateIntegrator::new();
        let stuck = [0.0, 0.0, 1.0];
        let mut out = stuck;
        for i in 0..200 {
            out = f
                .step(i as f64 * 0.02, [1.0, 0.0, 0.0], Some(stuck))
                .unwrap();
        }
        assert!(close(out, [LEASH_M, 0.0, 1.0]), "{out:?}");
        f.reset();
        assert!(close(
            f.step(10.0, [1.0, 0.0, 0.0], Some(stuck)).unwrap(),
            stuck
        ));
    }
}
