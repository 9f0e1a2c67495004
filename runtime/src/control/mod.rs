//! Control and safety: what each drone is told to do on every tick.
//!
//! - the flocking controllers ([`Controller`], [`ControllerKind`]) turn positions, velocities and
//!   goals into desired velocities;
//! - the [`safety`] supervisor passes on only finite, in-limit commands that stay inside the
//!   geofence and out of other drones' downwash;
//! - [`separation`] is the downwash ellipsoid that both keep.

mod flocking;
pub mod safety;
pub mod separation;

pub use flocking::{ControlParams, Controller, ControllerKind, braking_speed, clamp_norm};
