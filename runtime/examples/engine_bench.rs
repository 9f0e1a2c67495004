//! Does publishing slow the flight engine? Flies 1,000 simulated drones to a sphere and back
//! through [`engine::fly`] three times: with no subscriber but the report, with the
//! synchronous subscribers `flockc fly --record` attaches (a recorder and a progress
//! counter), and with those plus a channel subscriber whose reader takes 10 ms per event (far
//! slower than the loop). Prints wall time per tick and what the slow reader missed.
//!
//! Run with `cargo run --release -p flock-runtime --example engine_bench [N]`.

use flock_runtime::backend::sim::SimBackend;
use flock_runtime::engine::events::{Recorder, channel};
use flock_runtime::engine::mission::{FlyOptions, ShapeSpec, takeoff_grid};
use flock_runtime::engine::{self, EngineOptions, FlightEvent, FlightReport, Observer};
use flock_runtime::field::{Aabb, Sphere};
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(1000);
    // Goals 0.56 m apart on the sphere, as in the other benchmarks.
    let r = (n as f64 * 0.866 * 0.5625f64.powi(2) / (4.0 * std::f64::consts::PI)).sqrt() * 1.15;
    let center = [0.0, 0.0, 1.5 + r];
    let sphere = Sphere::new(center, r);
    let shape = ShapeSpec {
        name: "sphere",
        field: &sphere,
        bounds: Aabb::new([-r, -r, center[2] - r], [r, r, center[2] + r]),
    };
    let fly_options = FlyOptions {
        hold_s: 1.0,
        ..FlyOptions::default()
    };
    let options = EngineOptions::for_simulator(fly_options.clone());
    let flight = |observers: &mut [&mut dyn Observer]| -> Option<(FlightReport, f64, u64)> {
        let mut ticks = 0u64;
        let mut count = |e: &FlightEvent<'_>| {
            if let FlightEvent::Tick(_) = e {
                ticks += 1;
            }
        };
        let mut all: Vec<&mut dyn Observer> = vec![&mut count];
        all.extend(observers.iter_mut().map(|o| &mut **o as &mut dyn Observer));
        let spacing = 2.0 * fly_options.control.safety_distance_m;
        let mut swarm = SimBackend::new(fly_options.sim.clone(), takeoff_grid(n, spacing))
            .with_high_level_commander(false);
        let wall = Instant::now();
        let report = engine::fly(
            &mut swarm,
            &[shape],
            &options,
            &AtomicBool::new(false),
            &mut all,
        );
        let wall_s = wall.elapsed().as_secs_f64();
        drop(all);
        match report {
            Ok(r) => Some((r, wall_s, ticks)),
            Err(e) => {
                println!("N={n}: the flight failed: {e}");
                None
            }
        }
    };
    let print = |name: &str, run: Option<(FlightReport, f64, u64)>| {
        if let Some((r, wall_s, ticks)) = run {
            println!(
                "{name:<28} N={n}: {ticks} ticks, {:.1} s simulated in {wall_s:.2} s: {:.2} ms per tick",
                r.duration_s,
                wall_s * 1e3 / ticks.max(1) as f64
            );
        }
    };
    print("report only", flight(&mut []));
    let mut recorder = Recorder::new(5);
    let mut frames_seen = 0u64;
    let mut progress = |e: &FlightEvent<'_>| {
        if let FlightEvent::Tick(t) = e {
            frames_seen += u64::from(t.at_goal_fraction >= 0.0);
        }
    };
    print(
        "report + recorder + progress",
        flight(&mut [&mut recorder, &mut progress]),
    );
    let mut recorder = Recorder::new(5);
    let (mut publisher, subscription) = channel(64);
    let reader = std::thread::spawn(move || {
        let mut got = 0u64;
        while subscription.recv().is_some() {
            got += 1;
            std::thread::sleep(Duration::from_millis(10));
        }
        (got, subscription.dropped())
    });
    let run = flight(&mut [&mut recorder, &mut publisher]);
    drop(publisher);
    print("... + 10 ms/event reader", run);
    if let Ok((got, dropped)) = reader.join() {
        println!("slow reader: {got} events received, {dropped} ticks and clamp counts dropped");
    }
}
