//! Flock's swarm runtime: point distribution, assignment, flocking control, simulation, pictures and back ends.
#![deny(missing_docs)]

pub mod field;

pub use field::{Aabb, Field, Point};
