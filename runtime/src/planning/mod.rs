//! Planning: where the drones go before they fly.
//!
//! - [`distribute`] spreads N goal points evenly over a shape's surface;
//! - [`assign`] decides which drone flies to which goal;
//! - [`placement`] holds the rules that decide whether a shape can be flown as it is (surface
//!   large enough for N drones, clear of the floor);
//! - [`plan`] builds a whole flight plan — the shapes placed in the flight volume, the drones,
//!   the options — the same way for every front end.
//!
//! ```
//! use flock_runtime::field::{Aabb, Sphere};
//! use flock_runtime::planning::assign::{AssignMethod, assign};
//! use flock_runtime::planning::distribute::{DistributeOptions, distribute};
//! use flock_runtime::nalgebra::Point3;
//!
//! let ball = Sphere::new([0.0, 0.0, 2.0], 1.0 );
//! let bounds = Aabb::new([-1.0, -1.0, 1.0], [1.0, 1.0, 3.0]);
//! let goals = distribute(&ball, &bounds, 8, &DistributeOptions::default()).unwrap().points;
//! let drones: Vec<Point3<f64>> = (0..8).map(|i| Point3::new(i as f64 * 0.5, 0.0, 0.0)).collect();
//! let plan = assign(&drones, &goals, AssignMethod::Optimal).unwrap();
//! assert_eq!(plan.goal_of.len(), 8);
//! ```

pub mod assign;
pub mod distribute;
pub mod placement;
pub mod plan;
