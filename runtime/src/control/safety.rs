//! The safety supervisor between a controller and a back end.
//!
//! Whatever a controller produces, the supervisor passes on only finite commands within the
//! speed and acceleration limits that do not carry a drone out of the geofence: a non-finite
//! command becomes a hover (zero velocity) and is counted, too-fast or too-abrupt commands are
//! scaled down, near a fence wall the outward component of the velocity is removed, and near
//! another drone's downwash ellipsoid ([`Separation`]) the velocity toward it is removed.

use crate::control::separation::Separation;
use crate::field::Aabb;
use crate::grid::Grid;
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
    /// The downwash ellipsoid drones must not close inside (default none: not enforced).
    pub separation: Option<Separation>,
    /// Within this many times the ellipsoid (scaled distance), a drone's velocity toward a
    /// neighbour is limited (default 1.5: 0.18 m beside, 0.45 m above a Crazyflie).
    pub separation_guard: f64,
    /// Inside the guard, a drone closes the gap to a neighbour's ellipsoid at most at this
    /// fraction of the gap per second, and backs out of it at the same rate (default 0.5 /s:
    /// the two drones of a pair close at 1 /s together, critically damped for a Crazyflie's
    /// velocity response of about 0.25 s).
    pub separation_rate_per_s: f64,
}

impl Default for SafetyLimits {
    fn default() -> Self {
        SafetyLimits {
            max_speed_mps: 1.0,
            max_accel_mps2: 3.0,
            geofence: None,
            fence_margin_m: 0.2,
            separation: None,
            separation_guard: 1.5,
            separation_rate_per_s: 0.5,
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
    /// Commands whose velocity toward a neighbour's downwash ellipsoid was removed.
    #[serde(default)]
    pub separation_clamped: u64,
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
    neighbours: NeighbourList,
    changed: Vec<bool>,
}

impl Supervisor {
    /// A supervisor enforcing `limits`, assuming every drone starts at rest.
    pub fn new(limits: SafetyLimits) -> Self {
        Supervisor {
            limits,
            stats: SafetyStats::default(),
            events: Vec::new(),
            last: Vec::new(),
            neighbours: NeighbourList::default(),
            changed: Vec::new(),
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
        if let Some(sep) = l.separation.filter(Separation::is_valid) {
            self.keep_separation(&sep, positions, commands);
        }
    }

    /// Limits each command's velocity toward any neighbour within the guard zone of the
    /// downwash ellipsoid to what the gap allows, then removes the fence's outward velocity
    /// again.
    ///
    /// The direction is the ellipsoid's outward normal, opposite for the two drones of a pair,
    /// so when neither closes faster than the gap allows their gap cannot close faster than
    /// twice that (to first order). This runs last and overrides the acceleration limit: a drone
    /// about to fly into another's downwash slows at once.
    ///
    /// Neighbours come from a Verlet list: the pairs within the guard plus a skin, rebuilt with
    /// the hash grid only once some drone has moved half the skin since the last build. At
    /// 10,000 drones a grid query per drone per tick cost a tenth of the control step; the
    /// list is rebuilt every few ticks and a tick only walks its pairs (docs/performance.md).
    fn keep_separation(
        &mut self,
        sep: &Separation,
        positions: &[Point3<f64>],
        commands: &mut [Vector3<f64>],
    ) {
        let guard = if self.limits.separation_guard.is_finite() {
            self.limits.separation_guard.max(1.0)
        } else {
            1.5
        };
        let rate = if self.limits.separation_rate_per_s.is_finite() {
            self.limits.separation_rate_per_s.max(0.0)
        } else {
            0.0
        };
        let n = commands.len().min(positions.len());
        let positions = &positions[..n];
        let reach_m = guard * sep.reach_m();
        let skin_m = 0.5 * reach_m;
        self.neighbours
            .refresh(positions, reach_m + skin_m, 0.5 * skin_m);
        let radii2 = Vector3::new(
            sep.horizontal_m.powi(2),
            sep.horizontal_m.powi(2),
            sep.vertical_m.powi(2),
        );
        self.changed.clear();
        self.changed.resize(n, false);
        for &(i, j) in &self.neighbours.pairs {
            let (i, j) = (i as usize, j as usize);
            let d = positions[i] - positions[j];
            let s = sep.scaled_norm(d);
            if !(s < guard && s > 0.0) {
                continue;
            }
            // Outward normal of the ellipsoid through drone i, centred on drone j.
            let g = d.component_div(&radii2);
            let gn = g.norm();
            if !gn.is_finite() || gn <= 0.0 {
                continue;
            }
            let nrm = g / gn;
            // The gap to the ellipsoid along `d`, in metres (negative inside), closed by each
            // drone at most at `rate` per second: together they approach the surface
            // exponentially and never reach it, and inside they back out.
            let allowed = rate * (s - 1.0) * d.norm() / s;
            for (k, sign) in [(i, 1.0), (j, -1.0)] {
                let c = &mut commands[k];
                let closing = -sign * c.dot(&nrm);
                if closing > allowed {
                    *c += sign * (closing - allowed) * nrm;
                    self.changed[k] = true;
                }
            }
        }
        let fence = self.limits.geofence;
        let margin = self.limits.fence_margin_m;
        let mut clamped = 0;
        for (k, _) in self.changed.iter().enumerate().filter(|(_, c)| **c) {
            let (p, c) = (positions[k], &mut commands[k]);
            if let Some(fence) = fence {
                for a in 0..3 {
                    if (p[a] > fence.max[a] - margin && c[a] > 0.0)
                        || (p[a] < fence.min[a] + margin && c[a] < 0.0)
                    {
                        c[a] = 0.0;
                    }
                }
            }
            self.last[k] = *c;
            clamped += 1;
        }
        self.stats.separation_clamped += clamped;
    }
}

/// Pairs of drones within a radius plus a skin, kept until some drone has moved too far.
#[derive(Clone, Debug, Default)]
struct NeighbourList {
    /// The positions at the last build.
    anchor: Vec<Point3<f64>>,
    /// The radius the list was built with.
    radius_m: f64,
    /// Pairs `(i, j)`, `i < j`, within `radius_m` at the last build.
    pairs: Vec<(u32, u32)>,
}

impl NeighbourList {
    /// Rebuilds the list for `radius_m` unless it was built for it and no drone has moved more
    /// than `slack_m` since (then every pair now within `radius_m - 2 slack_m` is listed).
    fn refresh(&mut self, positions: &[Point3<f64>], radius_m: f64, slack_m: f64) {
        let slack2 = slack_m * slack_m;
        let fresh = self.radius_m == radius_m
            && self.anchor.len() == positions.len()
            && self.anchor.iter().zip(positions).all(|(a, p)| {
                let d2 = (a[0] - p[0]).powi(2) + (a[1] - p[1]).powi(2) + (a[2] - p[2]).powi(2);
                d2 <= slack2
            });
        if fresh {
            return;
        }
        self.anchor.clear();
        self.anchor.extend_from_slice(positions);
        self.radius_m = radius_m;
        self.pairs.clear();
        let grid = Grid::new(positions, radius_m);
        for (i, p) in positions.iter().enumerate() {
            grid.for_each_within(positions, *p, radius_m, |j, _| {
                if j > i {
                    self.pairs.push((i as u32, j as u32));
                }
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64, y: f64, z: f64) -> Vector3<f64> {
        Vector3::new(x, y, z)
    }

    fn ps(points: &[[f64; 3]]) -> Vec<Point3<f64>> {
        points.iter().map(|&p| p.into()).collect()
    }

    fn vs(vectors: &[[f64; 3]]) -> Vec<Vector3<f64>> {
        vectors.iter().map(|&c| c.into()).collect()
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
    fn velocity_into_a_neighbours_downwash_is_removed_and_sideways_kept() {
        let limits = SafetyLimits {
            separation: Some(Separation::CRAZYFLIE),
            max_accel_mps2: f64::INFINITY,
            ..Default::default()
        };
        let mut s = Supervisor::new(limits);
        // Drone 0 is 0.35 m above drone 1 (scaled 1.17, inside the 1.5 guard) and descends
        // while drifting sideways; drone 1 climbs. Drone 2, 0.35 m beside drone 1, is far
        // outside the guard horizontally and keeps its command.
        let pos = ps(&[[0.0, 0.0, 1.35], [0.0, 0.0, 1.0], [0.35, 0.0, 1.0]]);
        let mut c = vs(&[[0.3, 0.0, -0.5], [0.0, 0.0, 0.4], [-0.2, 0.0, 0.0]]);
        s.filter(0.0, &pos, &mut c, 0.02);
        // 0.05 m from the ellipsoid: each may close at 0.5 /s × 0.05 m = 0.025 m/s.
        assert!((c[0][2] + 0.025).abs() < 1e-12, "{:?}", c[0]);
        assert!((c[0][0] - 0.3).abs() < 1e-12, "{:?}", c[0]);
        assert!((c[1][2] - 0.025).abs() < 1e-12, "{:?}", c[1]);
        assert_eq!(c[2], v(-0.2, 0.0, 0.0));
        assert_eq!(s.stats.separation_clamped, 2);
        // Moving apart is never touched.
        let mut c = vs(&[[0.0, 0.0, 0.5], [0.0, 0.0, -0.5], [0.0; 3]]);
        s.filter(0.02, &pos, &mut c, 0.02);
        assert_eq!(c[0], v(0.0, 0.0, 0.5));
        assert_eq!(c[1], v(0.0, 0.0, -0.5));
        assert_eq!(s.stats.separation_clamped, 2);
        // Inside the ellipsoid (0.2 m above), hovering drones are made to back out.
        let inside = ps(&[[0.0, 0.0, 1.2], [0.0, 0.0, 1.0]]);
        let mut c = vs(&[[0.0; 3], [0.0; 3]]);
        s.filter(0.04, &inside, &mut c, 0.02);
        assert!((c[0][2] - 0.05).abs() < 1e-12, "{c:?}");
        assert!((c[1][2] + 0.05).abs() < 1e-12, "{c:?}");
    }

    #[test]
    fn a_neighbour_that_arrives_after_the_list_was_built_is_seen() {
        let mut s = Supervisor::new(SafetyLimits {
            separation: Some(Separation::CRAZYFLIE),
            max_accel_mps2: f64::INFINITY,
            ..Default::default()
        });
        let mut c = vs(&[[0.0, 0.0, -0.5], [0.0; 3]]);
        s.filter(0.0, &ps(&[[3.0, 0.0, 1.3], [0.0, 0.0, 1.0]]), &mut c, 0.02);
        assert_eq!(c[0], v(0.0, 0.0, -0.5));
        // Drone 0 is now 0.3 m above drone 1 and descending: the list is stale and rebuilt.
        let mut c = vs(&[[0.0, 0.0, -0.5], [0.0; 3]]);
        s.filter(0.02, &ps(&[[0.0, 0.0, 1.3], [0.0, 0.0, 1.0]]), &mut c, 0.02);
        assert!(c[0][2].abs() < 1e-12, "{c:?}");
        assert_eq!(s.stats.separation_clamped, 1);
    }

    #[test]
    fn without_a_separation_the_supervisor_ignores_neighbours() {
        let mut s = Supervisor::new(SafetyLimits {
            max_accel_mps2: f64::INFINITY,
            ..Default::default()
        });
        let mut c = vs(&[[0.0, 0.0, -0.5], [0.0, 0.0, 0.4]]);
        s.filter(0.0, &ps(&[[0.0, 0.0, 1.2], [0.0, 0.0, 1.0]]), &mut c, 0.02);
        assert_eq!(c, vs(&[[0.0, 0.0, -0.5], [0.0, 0.0, 0.4]]));
        assert_eq!(s.stats.separation_clamped, 0);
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
