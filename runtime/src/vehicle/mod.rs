//! Vehicle models: how a simulated drone answers a velocity command.
//!
//! - [`sim`]: the deterministic fixed-step swarm simulator, with a point-mass model and options
//!   for noise, latency, wind and failures;
//! - [`quad`]: a quadrotor rigid-body model with Crazyflie 2.1 parameters and its onboard
//!   control cascade, which the simulator steps when asked for it.

pub mod quad;
pub mod sim;
