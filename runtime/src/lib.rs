//! Flock's swarm runtime: point distribution, assignment, flocking control, simulation, pictures and back ends.
//!
//! A shape arrives as a [`Field`] (a signed distance function) with its [`Aabb`]. The runtime
//! spreads N goal points evenly over its surface ([`distribute`]), assigns drones to them
//! ([`assign`]), and the flight [`engine`] flies them there with a collision-avoiding
//! controller ([`control`]) through a safety supervisor ([`safety`]) on any [`backend`] — the
//! simulator ([`sim`]) or real drones — publishing events that report the flight
//! ([`engine::FlightReport`]) or draw it (`picture`, with the cargo feature `pictures`). [`mission::fly`] is a simulator flight
//! in one call.
//!
//! Coordinates are metres, z up, with the origin at the floor's centre; shapes stand above the
//! floor. Every random choice is seeded, so a run is reproducible.
//!
//! ```
//! use flock_runtime::distribute::{distribute, metrics, DistributeOptions};
//! use flock_runtime::field::{Aabb, Sphere};
//! use flock_runtime::mission::{fly, FlyOptions, ShapeSpec};
//!
//! let ball = Sphere { center: [0.0, 0.0, 2.5], radius_m: 1.0 };
//! let bounds = Aabb::new([-1.0, -1.0, 1.5], [1.0, 1.0, 3.5]);
//!
//! // 32 evenly spread points on the sphere.
//! let d = distribute(&ball, &bounds, 32, &DistributeOptions::default()).unwrap();
//! let m = metrics(&ball, &bounds, &d.points).unwrap();
//! assert!(m.nn_min_over_d_hex > 0.75 && m.max_abs_sdf_m < 1e-4);
//!
//! // Fly 32 simulated Crazyflies there and back.
//! let shape = ShapeSpec { name: "ball", field: &ball, bounds };
//! let flight = fly(&[shape], 32, &FlyOptions::default(), &mut []).unwrap();
//! assert_eq!(flight.report.shapes[0].collisions, 0);
//! assert!(flight.report.shapes[0].time_to_form_s.is_some());
//! ```
#![deny(missing_docs)]

pub mod assign;
pub mod backend;
pub mod control;
pub mod distribute;
pub mod engine;
pub mod field;
pub mod grid;
pub mod mesh;
pub mod mission;
#[cfg(feature = "pictures")]
pub mod picture;
pub mod placement;
pub mod plan;
pub mod quad;
pub mod rng;
pub mod safety;
pub mod separation;
pub mod sim;

pub use field::{Aabb, Field, Placed, Point};
/// The geometry types of the runtime's API (`Point3`, `Vector3`, `UnitQuaternion`), re-exported
/// so that callers use the same nalgebra.
pub use nalgebra;
