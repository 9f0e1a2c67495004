//! How fast a dynamic shape's surface moves: what drones that follow it must keep up with.
//!
//! The surface is the zero set of `f(p, t)`. A point that stays on it moves, along the normal,
//! at `|∂f/∂t| / |∇f|` (differentiate `f(p(t), t) = 0`: `∇f · p' + ∂f/∂t = 0`); tangential
//! motion is free, so this is the least speed a follower needs. [`surface_speed`] estimates
//! its largest value over a time window at sample points: each point is first moved onto the
//! surface at each instant (Newton steps along the gradient), then the speed is taken there
//! with the interpreter's exact forward-mode derivatives ([`Tape::eval_dt`],
//! [`Tape::eval_grad_t`]).
//!
//! ```
//! use flock_compiler::ir::{Axis, BinaryOp, Graph, UnaryOp};
//! use flock_compiler::motion::surface_speed;
//!
//! // A unit sphere whose centre moves along x at 0.5 m/s: |p - (t / 2, 0, 0)| - 1
//! let mut g = Graph::new();
//! let (x, y, z, t) = (g.input(Axis::X), g.input(Axis::Y), g.input(Axis::Z), g.input(Axis::T));
//! let half = g.constant(0.5);
//! let cx = g.binary(BinaryOp::Mul, t, half);
//! let dx = g.binary(BinaryOp::Sub, x, cx);
//! let sq = [dx, y, z].map(|c| g.unary(UnaryOp::Square, c));
//! let s = g.binary(BinaryOp::Add, sq[0], sq[1]);
//! let s = g.binary(BinaryOp::Add, s, sq[2]);
//! let r = g.unary(UnaryOp::Sqrt, s);
//! let one = g.constant(1.0);
//! let d = g.binary(BinaryOp::Sub, r, one);
//! let tape = g.tape(d);
//!
//! let points = [[3.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]];
//! let speed = surface_speed(&tape, &points, [0.0, 4.0], 5);
//! // The front and back of the sphere move at the centre's speed, its sides not at all.
//! assert!((speed.max_mps - 0.5).abs() < 1e-9);
//! assert_eq!(speed.samples, 15);
//! ```

use crate::ir::Tape;

/// The result of [`surface_speed`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfaceSpeed {
    /// The largest normal speed of the surface found, in m/s (0 for a static shape).
    pub max_mps: f64,
    /// The mean over the samples, in m/s.
    pub mean_mps: f64,
    /// Where and when the largest speed was found.
    pub worst: Option<SpeedSample>,
    /// How many (point, instant) pairs reached the surface and were measured.
    pub samples: usize,
}

/// The surface's speed at one point and instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SpeedSample {
    /// The point on the surface, metres.
    pub point: [f64; 3],
    /// The instant, seconds.
    pub t_s: f64,
    /// `|∂f/∂t| / |∇f|` there, m/s.
    pub speed_mps: f64,
}

/// Newton steps that move a sample point onto the surface (each one lands on the surface of
/// an exact distance field; three leave an approximate one within its own error).
const PROJECTION_STEPS: usize = 3;

/// How far from the surface a projected point may still be and count, in metres: a point that
/// does not get this close (far from a non-exact field, or at a kink) is not on the surface.
pub const ON_SURFACE_M: f64 = 1e-3;

/// Gradients shorter than this are not trusted to give a direction (a centre, a ridge).
const MIN_GRADIENT: f64 = 1e-6;

/// The surface's normal speed `|∂f/∂t| / |∇f|` over the window `[t0, t1]` (seconds),
/// sampled at `instants` evenly spaced instants (both ends included; one instant: `t0`) at
/// each of `points` moved onto the surface. Points that do not reach it within
/// [`ON_SURFACE_M`] are skipped. Costs `points × instants × 5` interpreter passes.
pub fn surface_speed(
    tape: &Tape,
    points: &[[f64; 3]],
    [t0, t1]: [f64; 2],
    instants: usize,
) -> SurfaceSpeed {
    let mut result = SurfaceSpeed {
        max_mps: 0.0,
        mean_mps: 0.0,
        worst: None,
        samples: 0,
    };
    let mut sum = 0.0;
    for k in 0..instants {
        let t_s = if instants > 1 {
            t0 + (t1 - t0) * k as f64 / (instants - 1) as f64
        } else {
            t0
        };
        for &p in points {
            let Some(sample) = speed_at(tape, p, t_s) else {
                continue;
            };
            result.samples += 1;
            sum += sample.speed_mps;
            if result.worst.is_none() || sample.speed_mps > result.max_mps {
                result.max_mps = sample.speed_mps;
                result.worst = Some(sample);
            }
        }
    }
    if result.samples > 0 {
        result.mean_mps = sum / result.samples as f64;
    }
    result
}

/// The speed at the surface point nearest `p` (by Newton steps) at `t_s`, if `p` reaches it.
fn speed_at(tape: &Tape, mut p: [f64; 3], t_s: f64) -> Option<SpeedSample> {
    for _ in 0..PROJECTION_STEPS {
        let (v, g) = tape.eval_grad_t(p, t_s);
        let g2 = g.iter().map(|c| c * c).sum::<f64>();
        // NaN fails both tests.
        let usable = v.is_finite() && g2 > MIN_GRADIENT * MIN_GRADIENT;
        if !usable {
            return None;
        }
        p = [0, 1, 2].map(|i| p[i] - v * g[i] / g2);
    }
    let (v, g) = tape.eval_grad_t(p, t_s);
    let norm = g.iter().map(|c| c * c).sum::<f64>().sqrt();
    let on_surface = v.abs() <= ON_SURFACE_M && norm > MIN_GRADIENT;
    if !on_surface {
        return None;
    }
    let (_, dfdt) = tape.eval_dt(p, t_s);
    let speed_mps = dfdt.abs() / norm;
    speed_mps.is_finite().then_some(SpeedSample {
        point: p,
        t_s,
        speed_mps,
    })
}
