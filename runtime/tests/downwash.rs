//! Downwash (#18 part 5): with the Crazyflie preset, no two drones of a recorded simulator
//! flight come inside each other's separation ellipsoid, and the report says how close they
//! came in scaled distance.

use flock_runtime::control::ControllerKind;
use flock_runtime::control::separation::Separation;
use flock_runtime::engine::events::Recording;
use flock_runtime::engine::mission::{FlyOptions, ShapeSpec, fly};
use flock_runtime::field::{Aabb, FnField, Sphere};
use flock_runtime::nalgebra::Point3;
use flock_runtime::planning::assign::AssignMethod;

/// The smallest scaled distance between two drones in any frame of `recording`.
fn worst_scaled(recording: &Recording, separation: &Separation) -> f64 {
    recording
        .frames
        .iter()
        .filter_map(|frame| {
            let pos: Vec<_> = frame.iter().map(|s| s.position).collect();
            separation.closest_pair(&pos).map(|p| p.scaled)
        })
        .fold(f64::INFINITY, f64::min)
}

/// A ball, then a ring around its middle, 64 drones assigned greedily (FlockGPT's way),
/// recorded at every tick: the drones of
/// the ball's top and bottom converge on the ring's plane and cross each other's paths there.
fn ball_then_ring(
    kind: ControllerKind,
    apf_separation_gain_per_s: f64,
    separation: Separation,
) -> flock_runtime::engine::mission::Flight {
    let c = [0.0, 0.0, 2.9];
    let ball = Sphere::new(c, 1.4);
    let ring = FnField(move |p: Point3<f64>| {
        let q = ((p[0] - c[0]).hypot(p[1] - c[1]) - 1.4).hypot(p[2] - c[2]);
        q - 0.63
    });
    let shapes = [
        ShapeSpec {
            name: "ball",
            field: &ball,
            bounds: Aabb::new([-1.4, -1.4, 1.5], [1.4, 1.4, 4.3]),
        },
        ShapeSpec {
            name: "ring",
            field: &ring,
            bounds: Aabb::new([-2.03, -2.03, 2.27], [2.03, 2.03, 3.53]),
        },
    ];
    let mut options = FlyOptions {
        record: true,
        record_every_steps: 1,
        hold_s: 0.5,
        form_timeout_s: 30.0,
        assign: AssignMethod::Greedy,
        separation,
        ..FlyOptions::default()
    };
    options.control.kind = kind;
    options.control.apf_separation_gain_per_s = apf_separation_gain_per_s;
    fly(&shapes, 64, &options, &mut []).expect("the flight is planned and flown")
}

#[test]
fn no_two_drones_of_a_recorded_flight_come_inside_the_crazyflie_ellipsoid() {
    let sep = FlyOptions::default().separation;
    assert_eq!(sep, Separation::CRAZYFLIE);
    // The flocking law, and FlockGPT's potential field (its separation gain as in the paper).
    for (kind, gain) in [(ControllerKind::Flock, 1.5), (ControllerKind::Apf, 1.5)] {
        let flight = ball_then_ring(kind, gain, sep);
        let recording = flight.recording.as_ref().expect("recorded");
        assert!(recording.frames.len() > 100, "{kind:?}: too few frames");
        let worst = worst_scaled(recording, &sep);
        assert!(
            worst >= 1.0,
            "{kind:?}: two drones came to scaled distance {worst:.3} (< 1)"
        );
        // The report measures the same thing on every tick (the recording is every tick too).
        let report_worst = flight
            .report
            .shapes
            .iter()
            .map(|s| s.min_scaled_distance)
            .fold(f64::INFINITY, f64::min);
        assert!(
            (report_worst - worst).abs() < 1e-3,
            "{kind:?}: report {report_worst} vs recording {worst}"
        );
        for s in &flight.report.shapes {
            assert_eq!(s.downwash_violations, 0, "{kind:?}: {s:?}");
            assert_eq!(s.separation, Separation::CRAZYFLIE);
        }
    }
}
