//! Downwash: the separation two drones must keep, as an ellipsoid.
//!
//! Below a flying quadrotor the air is pushed down, so a drone needs more clearance above or
//! below another than beside it. Crazyswarm's planners model this as an axis-aligned ellipsoid
//! around each Crazyflie, about 0.12 m in radius horizontally and 0.3 m vertically; Flock uses
//! the same model as the *hard* separation: another drone's centre must stay outside the
//! ellipsoid around a drone's centre. The *scaled distance* of two drones,
//! `sqrt((dx² + dy²) / h² + dz² / v²)`, is below 1 exactly when they are inside each other's
//! ellipsoid; it is what the supervisor keeps from shrinking, what the report states as the
//! worst separation, and what the planner checks goals against before take-off.
//!
//! ```
//! use flock_runtime::control::separation::Separation;
//! let cf = Separation::CRAZYFLIE;
//! // 0.2 m beside another drone is clear, 0.2 m above it is not.
//! assert!(cf.scaled_distance([0.0; 3], [0.2, 0.0, 0.0]) > 1.0);
//! assert!(cf.scaled_distance([0.0; 3], [0.0, 0.0, 0.2]) < 1.0);
//! ```

use crate::field::Field;
use crate::grid::{Coords, Grid, min_pair_distance};
use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

/// The separation ellipsoid's radii, centre to centre, z up.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Separation {
    /// The radius in the horizontal plane (Crazyflie: 0.12 m).
    pub horizontal_m: f64,
    /// The radius along z, the downwash's reach (Crazyflie: 0.3 m).
    pub vertical_m: f64,
}

impl Default for Separation {
    fn default() -> Self {
        Separation::CRAZYFLIE
    }
}

/// The closest pair of a set of points under a [`Separation`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScaledPair {
    /// The lower index of the pair.
    pub first: usize,
    /// The higher index.
    pub second: usize,
    /// Their scaled distance (below 1: inside the ellipsoid).
    pub scaled: f64,
    /// Their horizontal distance.
    pub horizontal_m: f64,
    /// Their vertical distance (absolute).
    pub vertical_m: f64,
}

impl Separation {
    /// A Crazyflie 2.x indoors: 0.12 m horizontally, 0.3 m vertically (Crazyswarm's collision
    /// ellipsoid).
    pub const CRAZYFLIE: Separation = Separation {
        horizontal_m: 0.12,
        vertical_m: 0.3,
    };

    /// An outdoor show drone (about 0.3-0.5 m across): 0.5 m horizontally — the show preset's
    /// collision distance — and 1.5 m vertically, the Crazyflie's ratio of 2.5 rounded up,
    /// since a heavier drone's downwash reaches further.
    pub const SHOW_DRONE: Separation = Separation {
        horizontal_m: 0.5,
        vertical_m: 1.5,
    };

    /// Whether both radii are finite and positive.
    pub fn is_valid(&self) -> bool {
        let ok = |x: f64| x.is_finite() && x > 0.0;
        ok(self.horizontal_m) && ok(self.vertical_m)
    }

    /// The larger radius: two points at least this far apart are outside each other's
    /// ellipsoid whatever their direction.
    pub fn reach_m(&self) -> f64 {
        self.horizontal_m.max(self.vertical_m)
    }

    /// The scaled distance of the offset `d` (`a - b`); below 1 inside the ellipsoid.
    pub fn scaled_norm(&self, d: Vector3<f64>) -> f64 {
        let (h, v) = (self.horizontal_m, self.vertical_m);
        ((d[0] * d[0] + d[1] * d[1]) / (h * h) + d[2] * d[2] / (v * v)).sqrt()
    }

    /// The scaled distance of `a` and `b`; below 1 when they are inside each other's
    /// ellipsoid.
    pub fn scaled_distance<P: Coords>(&self, a: P, b: P) -> f64 {
        self.scaled_norm(Point3::from(a.xyz()) - Point3::from(b.xyz()))
    }

    /// `p` in the scaled frame, where the ellipsoid is the unit sphere.
    pub fn to_scaled(&self, p: Point3<f64>) -> Point3<f64> {
        p.coords.component_div(&self.radii()).into()
    }

    /// The ellipsoid's radii along x, y and z.
    fn radii(&self) -> Vector3<f64> {
        Vector3::new(self.horizontal_m, self.horizontal_m, self.vertical_m)
    }

    /// The pair of `points` with the smallest scaled distance (`None` below two finite points
    /// or for an invalid separation). Exact: the points are mapped to the scaled frame and
    /// searched with the hash grid.
    pub fn closest_pair<P: Coords>(&self, points: &[P]) -> Option<ScaledPair> {
        if !self.is_valid() {
            return None;
        }
        let scaled: Vec<Point3<f64>> = points
            .iter()
            .map(|p| self.to_scaled(p.xyz().into()))
            .collect();
        let (d, pair) = min_pair_distance(&scaled, 1.0);
        let (i, j) = pair?;
        let (a, b) = (points[i].xyz(), points[j].xyz());
        Some(ScaledPair {
            first: i,
            second: j,
            scaled: d,
            horizontal_m: ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt(),
            vertical_m: (a[2] - b[2]).abs(),
        })
    }
}

/// Moves `points`, which lie on the surface of `field`, apart until no two are inside each
/// other's ellipsoid (by a margin of 5 %), keeping them on the surface: each round pushes every
/// pair that is too close apart along the ellipsoid's normal, then projects the points back
/// onto the surface with one Newton step. Returns the closest pair left after at most `rounds`
/// rounds (its `scaled` is 1 or more if the spreading succeeded).
pub fn spread_on_surface(
    field: &dyn Field,
    points: &mut [Point3<f64>],
    separation: &Separation,
    rounds: usize,
) -> Option<ScaledPair> {
    const TARGET: f64 = 1.05;
    if !separation.is_valid() {
        return None;
    }
    for _ in 0..rounds {
        let worst = separation.closest_pair(points)?;
        if worst.scaled >= TARGET {
            return Some(worst);
        }
        let scaled: Vec<Point3<f64>> = points.iter().map(|p| separation.to_scaled(*p)).collect();
        let grid = Grid::new(&scaled, TARGET);
        let mut push = vec![Vector3::zeros(); points.len()];
        let radii = separation.radii();
        for (i, q) in scaled.iter().enumerate() {
            grid.for_each_within(&scaled, *q, TARGET, |j, d2| {
                if j <= i {
                    return;
                }
                let d = d2.sqrt();
                // Coincident points separate vertically, by index order.
                let dir = if d > 1e-9 {
                    (q - scaled[j]) / d
                } else {
                    Vector3::z()
                };
                // Half the shortfall each, in metres (the scaled frame stretched back).
                let m = (0.5 * (TARGET - d) * dir).component_mul(&radii);
                push[i] += m;
                push[j] -= m;
            });
        }
        for (p, m) in points.iter_mut().zip(&push) {
            if *m == Vector3::zeros() {
                continue;
            }
            let moved = *p + m;
            let (f, g) = field.distance_and_gradient(moved);
            let g2 = g.norm_squared();
            let back = if f.is_finite() && g2.is_finite() && g2 > 1e-12 {
                moved - f * g / g2
            } else {
                moved
            };
            if back.iter().all(|x| x.is_finite()) {
                *p = back;
            }
        }
    }
    separation.closest_pair(points)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::field::Sphere;

    #[test]
    fn the_scaled_distance_is_one_on_the_ellipsoid() {
        let s = Separation::CRAZYFLIE;
        assert!((s.scaled_distance([0.0; 3], [0.12, 0.0, 0.0]) - 1.0).abs() < 1e-12);
        assert!((s.scaled_distance([0.0; 3], [0.0, 0.0, -0.3]) - 1.0).abs() < 1e-12);
        let d = Vector3::new(0.06, 0.0, 0.15);
        assert!((s.scaled_norm(d) - 0.5f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn the_closest_pair_is_the_scaled_one_not_the_euclidean_one() {
        let s = Separation::CRAZYFLIE;
        // 0.2 m beside (scaled 1.67) versus 0.25 m above (scaled 0.83).
        let pts = [
            [0.0, 0.0, 1.0],
            [0.2, 0.0, 1.0],
            [5.0, 0.0, 1.0],
            [5.0, 0.0, 1.25],
        ];
        let pair = s.closest_pair(&pts).unwrap();
        assert_eq!((pair.first, pair.second), (2, 3));
        assert!((pair.scaled - 0.25 / 0.3).abs() < 1e-12);
        assert!((pair.vertical_m - 0.25).abs() < 1e-12);
        assert!(pair.horizontal_m.abs() < 1e-12);
        assert_eq!(s.closest_pair(&pts[..1]), None);
    }

    #[test]
    fn spreading_moves_stacked_points_apart_on_the_surface() {
        let sphere = Sphere::new([0.0, 0.0, 2.0], 1.0);
        // Two points on the sphere's side, 0.1 m apart vertically: inside the ellipsoid.
        let a = Point3::new(1.0, 0.0, 2.0);
        let z = 2.1f64;
        let b = Point3::new((1.0 - (z - 2.0).powi(2)).sqrt(), 0.0, z);
        let mut pts = vec![a, b, Point3::new(-1.0, 0.0, 2.0)];
        let before = Separation::CRAZYFLIE.closest_pair(&pts).unwrap();
        assert!(before.scaled < 1.0);
        let after = spread_on_surface(&sphere, &mut pts, &Separation::CRAZYFLIE, 50).unwrap();
        assert!(after.scaled >= 1.0, "{after:?}");
        for p in &pts {
            assert!(sphere.distance(*p).abs() < 1e-3, "{p:?} left the surface");
        }
    }
}
