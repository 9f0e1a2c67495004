//! Reproduces the runtime's measured numbers: distribution quality and time, assignment cost
//! and time, one control step, and whole flights.
//!
//! Run with `cargo run --release -p flock-runtime --example swarm_bench [N ...]`.

use flock_runtime::control::{ControlParams, Controller, ControllerKind};
use flock_runtime::engine::mission::{FlyOptions, ShapeSpec, fly, takeoff_grid};
use flock_runtime::field::{Aabb, Field, FnField, Sphere};
use flock_runtime::planning::assign::{AssignMethod, assign};
use flock_runtime::planning::distribute::{DistributeOptions, Method, distribute, metrics};
use nalgebra::{Point3, Vector3};
use std::time::Instant;

fn cube(c: [f64; 3], h: f64) -> impl Field {
    FnField(move |p: Point3<f64>| {
        let q = [
            (p[0] - c[0]).abs() - h,
            (p[1] - c[1]).abs() - h,
            (p[2] - c[2]).abs() - h,
        ];
        let out = q.iter().map(|v| v.max(0.0).powi(2)).sum::<f64>().sqrt();
        out + q[0].max(q[1]).max(q[2]).min(0.0)
    })
}

fn main() {
    let sizes: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let sizes = if sizes.is_empty() {
        vec![64, 256, 1000]
    } else {
        sizes
    };
    let sphere = Sphere::new([0.0, 0.0, 2.0], 1.0);
    let sphere_b = Aabb::new([-1.0, -1.0, 1.0], [1.0, 1.0, 3.0]);
    let boxf = cube([0.0, 0.0, 2.0], 0.75);
    let box_b = Aabb::new([-0.75, -0.75, 1.25], [0.75, 0.75, 2.75]);
    println!("## distribute (nn_min/d_hex, nn_mean/d_hex, covering/d_hex, max|sdf|)");
    for &n in &sizes {
        for (name, f, b) in [
            ("sphere", &sphere as &dyn Field, sphere_b),
            ("box", &boxf, box_b),
        ] {
            for method in [Method::Even, Method::Paper] {
                if method == Method::Paper && n > 256 {
                    continue;
                }
                let o = DistributeOptions {
                    method,
                    ..Default::default()
                };
                let t = Instant::now();
                let Ok(d) = distribute(f, &b, n, &o) else {
                    continue;
                };
                let ms = t.elapsed().as_secs_f64() * 1e3;
                let Ok(m) = metrics(f, &b, &d.points) else {
                    continue;
                };
                println!(
                    "{name:6} {method:?} N={n}: {ms:.1} ms  {:.3} {:.3} {:.3} {:.1e}",
                    m.nn_min_over_d_hex,
                    m.nn_mean_over_d_hex,
                    m.covering_radius_m / m.d_hex_m,
                    m.max_abs_sdf_m
                );
            }
        }
    }
    println!("## assign: take-off grid to sphere goals (cost m², time)");
    for &n in &sizes {
        let r = (n as f64 * 0.866 * 0.5625f64.powi(2) / (4.0 * std::f64::consts::PI)).sqrt() * 1.1;
        let s = Sphere::new([0.0, 0.0, 1.5 + r], r);
        let b = Aabb::new([-r, -r, 1.5], [r, r, 1.5 + 2.0 * r]);
        let Ok(d) = distribute(&s, &b, n, &DistributeOptions::default()) else {
            continue;
        };
        let starts: Vec<Point3<f64>> = takeoff_grid(n, 0.6)
            .into_iter()
            .map(|p| Point3::new(p.x, p.y, 1.0))
            .collect();
        for m in [
            AssignMethod::Greedy,
            AssignMethod::Optimal,
            AssignMethod::Auction,
        ] {
            if m != AssignMethod::Auction && n > 1500 {
                continue;
            }
            let t = Instant::now();
            let Ok(a) = assign(&starts, &d.points, m) else {
                continue;
            };
            let ms = t.elapsed().as_secs_f64() * 1e3;
            println!("{m:?} N={n}: {ms:.1} ms cost {:.1}", a.cost_m2);
        }
    }
    println!("## one control step");
    for &n in &sizes {
        let pos: Vec<Point3<f64>> = takeoff_grid(n, 0.6)
            .into_iter()
            .map(|p| Point3::new(p[0], p[1], 1.0))
            .collect();
        let goals: Vec<Point3<f64>> = pos
            .iter()
            .map(|p| Point3::new(p.x + 3.0, p.y, 2.0))
            .collect();
        let vel = vec![Vector3::new(0.1, 0.0, 0.0); n];
        for kind in [
            ControllerKind::Flock,
            ControllerKind::Apf,
            ControllerKind::Capt,
        ] {
            let mut c = Controller::new(ControlParams {
                kind,
                ..Default::default()
            });
            c.retarget(goals.clone(), &pos, 0.0);
            let mut out = Vec::new();
            let t = Instant::now();
            for _ in 0..20 {
                c.command(0.5, &pos, &vel, &mut out);
            }
            println!(
                "{kind:?} N={n}: {:.3} ms",
                t.elapsed().as_secs_f64() * 1e3 / 20.0
            );
        }
    }
    println!("## fly a sphere (JSON report)");
    for &n in &sizes {
        let r = (n as f64 * 0.866 * 0.5625f64.powi(2) / (4.0 * std::f64::consts::PI)).sqrt() * 1.15;
        let center = [0.0, 0.0, 1.5 + r];
        let s = Sphere::new(center, r);
        let b = Aabb::new([-r, -r, center[2] - r], [r, r, center[2] + r]);
        let shape = ShapeSpec {
            name: "sphere",
            field: &s,
            bounds: b,
        };
        match fly(&[shape], n, &FlyOptions::default(), &mut []) {
            Ok(f) => println!(
                "N={n} r={r:.2}: {}",
                serde_json::to_string(&f.report).unwrap_or_default()
            ),
            Err(e) => println!("N={n}: error: {e}"),
        }
    }
}
