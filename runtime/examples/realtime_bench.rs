//! Is the control loop real-time at swarm scale? Runs controller → supervisor → simulator for
//! 10 simulated seconds at 50 Hz and prints the real-time factor (simulated seconds per
//! wall-clock second; above 1 is faster than real time), for 10,000 point-mass drones and
//! 1,000 Crazyflie quadrotors, on the threads rayon is given (`RAYON_NUM_THREADS=1` for one
//! core).
//!
//! Run with `RAYON_NUM_THREADS=1 cargo run --release -p flock-runtime --example realtime_bench`.

use flock_runtime::control::safety::{SafetyLimits, Supervisor};
use flock_runtime::control::separation::Separation;
use flock_runtime::control::{ControlParams, Controller};
use flock_runtime::engine::mission::takeoff_grid;
use flock_runtime::field::{Aabb, Sphere};
use flock_runtime::grid::min_pair_distance;
use flock_runtime::planning::distribute::{DistributeOptions, distribute};
use flock_runtime::vehicle::sim::{Sim, SimParams, VehicleModel};
use nalgebra::Point3;
use std::time::Instant;

fn main() {
    let cases: Vec<(VehicleModel, usize)> = match std::env::args().nth(1).as_deref() {
        Some("quick") => vec![
            (VehicleModel::PointMass, 1000),
            (VehicleModel::Quadrotor, 100),
        ],
        _ => vec![
            (VehicleModel::PointMass, 10_000),
            (VehicleModel::Quadrotor, 1_000),
        ],
    };
    println!(
        "threads: {}; 10 s simulated at 50 Hz per case",
        rayon::current_num_threads()
    );
    for (model, n) in cases {
        // Drones hover on the take-off grid at 1 m and fly to a sphere sized so that its
        // goals are 0.56 m apart: a formation transition in full swing.
        let r = (n as f64 * 0.866 * 0.5625f64.powi(2) / (4.0 * std::f64::consts::PI)).sqrt() * 1.1;
        let sphere = Sphere::new([0.0, 0.0, 1.5 + r], r);
        let bounds = Aabb::new([-r, -r, 1.5], [r, r, 1.5 + 2.0 * r]);
        let goals: Vec<Point3<f64>> =
            match distribute(&sphere, &bounds, n, &DistributeOptions::default()) {
                Ok(d) => d.points.into_iter().collect(),
                Err(e) => {
                    println!("{model:?} N={n}: cannot distribute: {e}");
                    continue;
                }
            };
        let start: Vec<Point3<f64>> = takeoff_grid(n, 0.6)
            .into_iter()
            .map(|p| Point3::new(p[0], p[1], 1.0))
            .collect();
        let params = SimParams {
            model,
            ..SimParams::default()
        };
        let dt = params.dt_s;
        let mut sim = Sim::new(params, start.clone());
        let mut controller = Controller::new(ControlParams::default());
        // Goals in drone order without an assignment (the benchmark is the loop, not the plan).
        controller.retarget(goals, &start, 0.0);
        // The supervisor as a flight runs it: with the Crazyflie's downwash ellipsoid.
        let mut supervisor = Supervisor::new(SafetyLimits {
            separation: Some(Separation::CRAZYFLIE),
            ..SafetyLimits::default()
        });
        let mut cmd = Vec::new();
        let steps = (10.0 / dt).round() as usize;
        let (mut t_control, mut t_sim) = (0.0, 0.0);
        let wall = Instant::now();
        for _ in 0..steps {
            let t = Instant::now();
            let obs = sim.observed_positions();
            controller.command(sim.t_s, &obs, &sim.velocities, &mut cmd);
            supervisor.filter(sim.t_s, &obs, &mut cmd, dt);
            t_control += t.elapsed().as_secs_f64();
            let t = Instant::now();
            sim.step(&cmd);
            t_sim += t.elapsed().as_secs_f64();
        }
        let wall_s = wall.elapsed().as_secs_f64();
        let (closest, _) = min_pair_distance(&sim.positions, 1.0);
        println!(
            "{model:?} N={n}: real-time factor {:.2} ({:.1} ms per 20 ms step: control {:.1}, simulator {:.1}); closest pair {closest:.2} m",
            steps as f64 * dt / wall_s,
            wall_s * 1e3 / steps as f64,
            t_control * 1e3 / steps as f64,
            t_sim * 1e3 / steps as f64,
        );
    }
}
