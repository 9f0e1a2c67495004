//! The flight engine over the simulator back end, with every fault injected: stale poses, a drone
//! that never reports, NaN from the guidance, a flaky link, a dead link, Ctrl-C, and a back
//! end without a high-level commander.

use flock_runtime::backend::sim::{Faults, SimBackend};
use flock_runtime::backend::{Backend, BackendError, PoseSample, Setpoint};
use flock_runtime::control::{ControlParams, Controller};
use flock_runtime::engine::events::Event;
use flock_runtime::engine::mission::takeoff_grid;
use flock_runtime::engine::{
    self, EngineOptions, FlightError, FlightEvent, FlightReport, Guidance, LossReason, Phase,
    fly_with_guidance,
};
use flock_runtime::field::Sphere;
use flock_runtime::nalgebra::{Point3, Vector3};
use flock_runtime::vehicle::sim::SimParams;
use std::sync::atomic::{AtomicBool, Ordering};

mod common;

const N: usize = 8;

fn ball() -> Sphere {
    common::ball(2.0, 0.9)
}

use common::ball_shape as shape;

fn options() -> EngineOptions {
    common::quick_options(2.0, 60.0)
}

fn swarm(faults: Faults) -> SimBackend {
    SimBackend::new(SimParams::default(), takeoff_grid(N, 0.6))
        .with_faults(faults)
        .record_setpoints()
}

/// Every setpoint the back end got was finite and within the speed limit, and no drone cut
/// its motors for want of setpoints.
fn assert_safe(b: &SimBackend, report: &FlightReport) {
    let vmax = ControlParams::default().max_speed_mps;
    assert!(!b.setpoint_log().is_empty());
    for (t, i, s) in b.setpoint_log() {
        if let Setpoint::Velocity(v) = s {
            assert!(v.iter().all(|x| x.is_finite()), "t={t} drone {i}: {v:?}");
            let speed = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            assert!(speed <= vmax + 1e-9, "t={t} drone {i}: {speed} m/s");
        }
    }
    assert!(
        !b.motors_cut().iter().any(|c| *c),
        "motors cut: {:?} {report:?}",
        b.motors_cut()
    );
}

fn landed(b: &SimBackend) -> bool {
    b.sim().positions.iter().all(|p| p[2] < 0.06)
}

fn fly(
    b: &mut dyn Backend,
    stop: &AtomicBool,
    events: &mut Vec<Event>,
) -> Result<FlightReport, FlightError> {
    let ball = ball();
    let mut keep = |e: &FlightEvent<'_>| {
        if !matches!(e, FlightEvent::Tick(_)) {
            events.push(Event::from(e))
        }
    };
    engine::fly(b, &[shape(&ball)], &options(), stop, &mut [&mut keep])
}

fn phases(events: &[Event]) -> Vec<String> {
    events
        .iter()
        .filter_map(|e| match e {
            Event::Phase { phase, shape, .. } => Some(phase.label(shape.as_deref())),
            _ => None,
        })
        .collect()
}

#[test]
fn a_clean_flight_forms_the_shape_and_lands() {
    let mut b = swarm(Faults::default());
    let mut events = Vec::new();
    let r = fly(&mut b, &AtomicBool::new(false), &mut events).unwrap();
    let s = &r.shapes[0];
    assert!(s.time_to_form_s.is_some(), "{r:?}");
    assert!(s.final_max_abs_sdf_m < 0.1, "{r:?}");
    assert_eq!(s.safety_violations, 0, "{r:?}");
    assert!(s.min_distance_m >= 0.3, "{r:?}");
    assert!(r.lost.is_empty() && !r.stopped && r.link_errors == 0);
    assert!(landed(&b));
    assert_safe(&b, &r);
    assert_eq!(
        phases(&events),
        [
            "wait for poses",
            "takeoff",
            "takeoff",
            "form ball",
            "formed ball",
            "hold ball",
            "return",
            "land"
        ]
    );
}

#[test]
fn a_drone_whose_pose_goes_stale_is_landed_and_the_rest_reform() {
    // Drone 3 vanishes from motion capture mid-transition.
    let mut b = swarm(Faults {
        stale_pose: Some((3, 7.0)),
        ..Faults::default()
    });
    let mut events = Vec::new();
    let r = fly(&mut b, &AtomicBool::new(false), &mut events).unwrap();
    assert_eq!(r.lost.len(), 1, "{r:?}");
    assert_eq!(r.lost[0].drone, 3);
    assert_eq!(r.lost[0].reason, LossReason::StalePose);
    assert!(
        events
            .iter()
            .any(|e| matches!(e, Event::Reassigned { drones, .. } if *drones == N - 1))
    );
    let s = &r.shapes[0];
    assert_eq!(s.drones, N - 1);
    assert!(s.time_to_form_s.is_some(), "{r:?}");
    assert!(s.final_max_abs_sdf_m < 0.1, "{r:?}");
    // The lost drone got no velocity after it was dropped and came down under its
    // high-level commander.
    let t_lost = r.lost[0].t_s;
    assert!(
        b.setpoint_log()
            .iter()
            .filter(|(t, i, _)| *i == 3 && *t > t_lost)
            .all(|(_, _, s)| *s == Setpoint::Idle)
    );
    assert!(landed(&b), "{:?}", b.sim().positions);
    assert_safe(&b, &r);
}

/// The simulator with one drone that never reports a pose, or whose pose jumps a billion
/// metres away after a time, or without a high-level commander.
struct Wrapped {
    inner: SimBackend,
    blind: Option<usize>,
    teleport: Option<(usize, f64)>,
    high_level: bool,
}

impl Backend for Wrapped {
    fn name(&self) -> &str {
        "wrapped"
    }
    fn drones(&self) -> &[String] {
        self.inner.drones()
    }
    fn now_s(&self) -> f64 {
        self.inner.now_s()
    }
    fn poses(&mut self) -> Result<Vec<Option<PoseSample>>, BackendError> {
        let mut p = self.inner.poses()?;
        if let Some(i) = self.blind {
            p[i] = None;
        }
        if let Some((i, from_s)) = self.teleport
            && self.inner.now_s() >= from_s
            && let Some(Some(s)) = p.get_mut(i)
        {
            s.position_m = Point3::new(1e9, -1e9, 1e9);
        }
        Ok(p)
    }
    fn send(&mut self, s: &[Setpoint]) -> Result<(), BackendError> {
        self.inner.send(s)
    }
    fn has_high_level_commander(&self) -> bool {
        self.high_level
    }
    fn takeoff(&mut self, d: &[usize], h: f64, t: f64) -> Result<(), BackendError> {
        self.inner.takeoff(d, h, t)
    }
    fn land(&mut self, d: &[usize], t: f64) -> Result<(), BackendError> {
        self.inner.land(d, t)
    }
    fn emergency_stop(&mut self) -> Result<(), BackendError> {
        self.inner.emergency_stop()
    }
    fn sleep_until(&mut self, t_s: f64) {
        self.inner.sleep_until(t_s)
    }
}

#[test]
fn a_drone_that_never_reports_keeps_the_swarm_on_the_ground() {
    let mut b = Wrapped {
        inner: swarm(Faults::default()),
        blind: Some(2),
        teleport: None,
        high_level: true,
    };
    let ball = ball();
    let mut o = options();
    o.wait_for_poses_s = 2.0;
    let err = engine::fly(
        &mut b,
        &[shape(&ball)],
        &o,
        &AtomicBool::new(false),
        &mut [],
    )
    .unwrap_err();
    match &err {
        FlightError::MissingPoses { missing, .. } => assert_eq!(missing, &["sim2"]),
        e => panic!("{e}"),
    }
    assert!(err.to_string().contains("sim2"), "{err}");
    assert!(b.inner.sim().positions.iter().all(|p| p[2] == 0.0));
}

#[test]
fn without_a_high_level_commander_the_engine_climbs_and_lands_by_velocity() {
    let mut b = Wrapped {
        inner: swarm(Faults::default()),
        blind: None,
        teleport: None,
        high_level: false,
    };
    let mut events = Vec::new();
    let r = fly(&mut b, &AtomicBool::new(false), &mut events).unwrap();
    assert!(r.shapes[0].time_to_form_s.is_some(), "{r:?}");
    assert_eq!(
        phases(&events),
        [
            "wait for poses",
            "takeoff",
            "form ball",
            "formed ball",
            "hold ball",
            "return",
            "land"
        ]
    );
    assert!(landed(&b.inner), "{:?}", b.inner.sim().positions);
    assert_safe(&b.inner, &r);
}

#[test]
fn a_pose_that_jumps_a_billion_metres_is_a_glitch_and_the_drone_is_landed() {
    let mut b = Wrapped {
        inner: swarm(Faults::default()),
        blind: None,
        teleport: Some((5, 8.0)),
        high_level: true,
    };
    let mut events = Vec::new();
    let r = fly(&mut b, &AtomicBool::new(false), &mut events).unwrap();
    assert_eq!(r.lost.len(), 1, "{r:?}");
    assert_eq!(
        (r.lost[0].drone, &r.lost[0].reason),
        (5, &LossReason::StalePose)
    );
    assert!(r.shapes[0].time_to_form_s.is_some(), "{r:?}");
    assert_eq!(r.shapes[0].drones, N - 1);
    assert!(landed(&b.inner), "{:?}", b.inner.sim().positions);
    assert_safe(&b.inner, &r);
}

/// The flocking controller, except that drone 1's command is NaN on every third tick.
struct Glitchy {
    inner: Controller,
    calls: u64,
}

impl Guidance for Glitchy {
    fn params(&self) -> &ControlParams {
        &self.inner.params
    }
    fn params_mut(&mut self) -> &mut ControlParams {
        &mut self.inner.params
    }
    fn goals(&self) -> &[Point3<f64>] {
        self.inner.goals()
    }
    fn retarget(&mut self, goals: Vec<Point3<f64>>, positions: &[Point3<f64>], t_s: f64) {
        self.inner.retarget(goals, positions, t_s)
    }
    fn command(
        &mut self,
        t_s: f64,
        p: &[Point3<f64>],
        v: &[Vector3<f64>],
        out: &mut Vec<Vector3<f64>>,
    ) {
        self.inner.command(t_s, p, v, out);
        self.calls += 1;
        if self.calls.is_multiple_of(3) {
            out[1] = Vector3::new(f64::NAN, 0.0, f64::INFINITY);
        }
    }
}

#[test]
fn nan_from_the_guidance_never_reaches_a_drone() {
    let mut b = swarm(Faults::default());
    let ball = ball();
    let mut make = |c: ControlParams| -> Box<dyn Guidance> {
        Box::new(Glitchy {
            inner: Controller::new(c),
            calls: 0,
        })
    };
    let r = fly_with_guidance(
        &mut b,
        &[shape(&ball)],
        &options(),
        &mut make,
        &AtomicBool::new(false),
        &mut [],
    )
    .unwrap();
    assert!(r.safety.non_finite > 10, "{r:?}");
    assert!(r.shapes[0].time_to_form_s.is_some(), "{r:?}");
    assert!(landed(&b));
    assert_safe(&b, &r);
}

#[test]
fn a_short_link_outage_is_ridden_out() {
    let mut b = swarm(Faults {
        link_down: Some((8.0, 8.4)),
        ..Faults::default()
    });
    let mut events = Vec::new();
    let r = fly(&mut b, &AtomicBool::new(false), &mut events).unwrap();
    assert!(r.link_errors >= 5, "{r:?}");
    assert!(events.iter().any(|e| matches!(e, Event::LinkError { .. })));
    assert!(r.shapes[0].time_to_form_s.is_some(), "{r:?}");
    assert!(r.lost.is_empty());
    assert!(landed(&b));
    assert_safe(&b, &r);
}

#[test]
fn a_dead_link_lands_everyone_and_fails() {
    let mut b = swarm(Faults {
        link_down: Some((8.0, f64::INFINITY)),
        ..Faults::default()
    });
    let mut events = Vec::new();
    let err = fly(&mut b, &AtomicBool::new(false), &mut events).unwrap_err();
    match &err {
        FlightError::LinkLost { down_s, .. } => assert!(*down_s > 1.0 && *down_s < 1.5, "{err}"),
        e => panic!("{e}"),
    }
    // The engine asked for a landing; the simulated drones' high-level commanders obey it.
    b.sleep_until(b.now_s() + 5.0);
    assert!(landed(&b), "{:?}", b.sim().positions);
    assert!(!b.motors_cut().iter().any(|c| *c));
}

#[test]
fn the_stop_flag_lands_everyone_where_they_are() {
    let mut b = swarm(Faults::default());
    let stop = AtomicBool::new(false);
    let ball = ball();
    let mut stopped_at = None;
    let mut press = |e: &FlightEvent<'_>| match e {
        FlightEvent::Tick(t) if t.phase == Phase::Forming => stop.store(true, Ordering::Relaxed),
        FlightEvent::Stopping { t_s } => stopped_at = Some(*t_s),
        _ => {}
    };
    let r = engine::fly(
        &mut b,
        &[shape(&ball)],
        &options(),
        &stop,
        &mut [&mut press],
    )
    .unwrap();
    assert!(r.stopped && r.shapes.is_empty(), "{r:?}");
    // Landing in place takes the high-level landing time and a margin, nothing more.
    let t = stopped_at.unwrap();
    assert!(r.duration_s < t + 3.0 + 1.0, "{r:?}");
    assert!(landed(&b));
    assert_safe(&b, &r);
}

#[test]
fn a_second_press_is_an_emergency_stop() {
    use flock_runtime::engine::StopSignal;
    let mut b = swarm(Faults::default());
    let stop = StopSignal::default();
    let ball = ball();
    let mut presses = 0;
    let mut press = |e: &FlightEvent<'_>| match e {
        FlightEvent::Tick(t) if t.phase == Phase::Forming && presses == 0 => {
            presses += 1;
            stop.press();
        }
        // Pressed again while landing.
        FlightEvent::Phase {
            phase: Phase::Landing,
            ..
        } => stop.press(),
        _ => {}
    };
    let err = engine::fly(
        &mut b,
        &[shape(&ball)],
        &options(),
        &stop,
        &mut [&mut press],
    )
    .unwrap_err();
    assert!(
        matches!(err, FlightError::EmergencyStop { error: None, .. }),
        "{err}"
    );
    assert!(b.emergency_stopped());
    assert!(b.motors_cut().iter().all(|c| *c));
}
