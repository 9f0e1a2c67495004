//! The safety supervisor between a controller and a back end.
//!
//! Whatever a controller produces, the supervisor passes on only finite commands within the
//! speed and acceleration limits that do not carry a drone out of the geofence: a non-finite
//! command becomes a hover (zero velocity) and is counted, too-fast or too-abrupt commands are
//! scaled down, and near a fence wall the outward component of the velocity is removed.

use crate::field::Aabb;
use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

/// The limits the supervisor enforces.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct SafetyLimits {
    /// The speed limit (default 1 m/s).
    pub max_speed_mps: f64,
    /// The limit on the change of the commanded velocity per second (default 3 m/s²).
    pub max_accel_mps2: f64,
    /// The geofence (default none).
    pub geofence: Option<Aabb>,
    /// Within this distance of a fence wall, or beyond it, outward velocity is removed
    /// (default 0.2 m).
    pub fence_margin_m: f64,
}

impl Default for SafetyLimits {
    fn default() -> Self {
        SafetyLimits {
            max_speed_mps: 1.0,
            max_accel_mps2: 3.0,
            geofence: None,
            fence_margin_m: 0.2,
        }
    }
}

/// What the supervisor changed, counted over its lifetime.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SafetyStats {
    /// Non-finite commands replaced by a hover.
    pub non_finite: u64,
    /// Commands scaled down to the speed limit.
    pub speed_clamped: u64,
    /// Commands limited in their change per step.
    pub accel_clamped: u64,
    /// Commands whose outward velocity at the fence was removed.
    pub fence_clamped: u64,
}

/// One replaced non-finite command, for the log.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct HoverEvent {
    /// The simulation time of the command.
    pub t_s: f64,
    /// The drone it was for.
    pub drone: usize,
}

/// The most [`HoverEvent`]s kept in [`Supervisor::events`]; later ones are only counted.
pub const MAX_LOGGED_EVENTS: usize = 1000;

/// Filters velocity commands; remembers the last command per drone for the acceleration limit.
#[derive(Clone, Debug)]
pub struct Supervisor {
    /// The limits enforced.
    pub limits: SafetyLimits,
    /// The counts of changes so far.
    pub stats: SafetyStats,
    /// The first [`MAX_LOGGED_EVENTS`] non-finite commands replaced.
    pub events: Vec<HoverEvent>,
    last: Vec<Vector3<f64>>,
}

impl Supervisor {
    /// A supervisor enforcing `limits`, assuming every drone starts at rest.
    pub fn new(limits: SafetyLimits) -> Self {
        Supervisor {
            limits,
            stats: SafetyStats::default(),
            events: Vec::new(),
            last: Vec::new(),
        }
    }

    /// Makes `commands` safe in place, for drones at `positions`, one step `dt_s` after the
    /// previous call, at time `t_s`.
    pub fn filter(
        &mut self,
        t_s: f64,
        positions: &[Point3<f64>],
        commands: &mut [Vector3<f64>],
        dt_s: f64,
    ) {
        self.last.resize(commands.len(), Vector3::zeros());
        let l = &self.limits;
        let vmax = if l.max_speed_mps.is_finite() {
            l.max_speed_mps.max(0.0)
        } else {
            0.0
        };
        let dv_max = if l.max_accel_mps2.is_finite() && dt_s.is_finite() && dt_s > 0.0 {
            l.max_accel_mps2.max(0.0) * dt_s
        } else {
            f64::INFINITY
        };
        for (i, c) in commands.iter_mut().enumerate() {
            if !c.iter().all(|x| x.is_finite()) {
                *c = Vector3::zeros();
                self.last[i] = *c;
                self.stats.non_finite += 1;
                if self.events.len() < MAX_LOGGED_EVENTS {
                    self.events.push(HoverEvent { t_s, drone: i });
                }
                continue;
            }
            let speed = c.norm();
            if speed > vmax {
                *c *= vmax / speed;
                self.stats.speed_clamped += 1;
            }
            if let (Some(fence), Some(p)) = (l.geofence, positions.get(i))
                && p.iter().all(|x| x.is_finite())
            {
                let mut clamped = false;
                for a in 0..3 {
                    if (p[a] > fence.max[a] - l.fence_margin_m && c[a] > 0.0)
                        || (p[a] < fence.min[a] + l.fence_margin_m && c[a] < 0.0)
                    {
                        c[a] = 0.0;
                        clamped = true;
                    }
                }
                if clamped {
                    self.stats.fence_clamped += 1;
                }
            }
            let prev = self.last[i];
            let dv = *c - prev;
            let dvn = dv.norm();
            if dvn > dv_max {
                *c = prev + dv * (dv_max / dvn);
                self.stats.accel_clamped += 1;
            }
            self.last[i] = *c;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64, y: f64, z: f64) -> Vector3<f64> {
        Vector3::new(x, y, z)
    }

    #[test]
    fn nan_becomes_hover_and_is_logged() {
        let mut s = Supervisor::new(SafetyLimits::default());
        let mut c = vec![
            v(f64::NAN, 0.0, 0.0),
            v(0.1, 0.0, f64::INFINITY),
            v(0.1, 0.0, 0.0),
        ];
        s.filter(0.5, &[Point3::origin(); 3], &mut c, 0.1);
        assert_eq!(c[0], Vector3::zeros());
        assert_eq!(c[1], Vector3::zeros());
        assert_eq!(c[2], v(0.1, 0.0, 0.0));
        assert_eq!(s.stats.non_finite, 2);
        assert_eq!(
            s.events,
            vec![
                HoverEvent { t_s: 0.5, drone: 0 },
                HoverEvent { t_s: 0.5, drone: 1 }
            ]
        );
    }

    #[test]
    fn speed_and_acceleration_are_clamped() {
        let limits = SafetyLimits {
            max_speed_mps: 1.0,
            max_accel_mps2: 2.0,
            ..Default::default()
        };
        let mut s = Supervisor::new(limits);
        let mut c = vec![v(30.0, 40.0, 0.0)];
        s.filter(0.0, &[Point3::origin()], &mut c, 0.1);
        // Speed to 1 m/s, then at most 0.2 m/s change from rest in 0.1 s.
        assert!((c[0].norm() - 0.2).abs() < 1e-12, "{c:?}");
        assert!((c[0][0] / c[0][1] - 0.75).abs() < 1e-12);
        for _ in 0..20 {
            c[0] = v(30.0, 40.0, 0.0);
            s.filter(0.0, &[Point3::origin()], &mut c, 0.1);
            assert!(c[0].norm() <= 1.0 + 1e-12);
        }
        assert!((c[0].norm() - 1.0).abs() < 1e-12);
        assert!(s.stats.speed_clamped > 0 && s.stats.accel_clamped > 0);
    }

    #[test]
    fn geofence_removes_outward_velocity() {
        let limits = SafetyLimits {
            geofence: Some(Aabb::new([-1.0, -1.0, 0.0], [1.0, 1.0, 2.0])),
            max_accel_mps2: f64::INFINITY,
            ..Default::default()
        };
        let mut s = Supervisor::new(limits);
        let mut c = vec![v(0.5, 0.5, 0.0), v(0.5, 0.5, 0.0)];
        let at = [Point3::new(0.9, 0.0, 1.0), Point3::new(0.0, 0.0, 1.0)];
        s.filter(0.0, &at, &mut c, 0.1);
        assert_eq!(c[0], v(0.0, 0.5, 0.0));
        assert_eq!(c[1], v(0.5, 0.5, 0.0));
        assert_eq!(s.stats.fence_clamped, 1);
    }
}
