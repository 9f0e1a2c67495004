//! Times meshing and rendering of fogleman/sdf's README example and a sphere.
//!
//! `cargo run --release -p flock-runtime --example mesh_bench [out_dir]` prints the times and,
//! with `out_dir`, writes the mesh and the pictures there. Set `FLOCK_BENCH_RENDER_ONLY=1` to
//! skip meshing.

use nalgebra::Point3;
use std::path::Path;
use std::time::Instant;

use flock_runtime::field::{Aabb, Field, FnField, Sphere};
use flock_runtime::visual::mesh::{MeshResolution, mesh};
use flock_runtime::visual::picture::{
    Axis, RenderOptions, View, render, render_ascii, slice_ascii, slice_image, write_png,
};

fn length(p: Point3<f64>) -> f64 {
    (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt()
}

/// sphere(1) & box(1.5) - (cylinder(0.5) along x, y and z).
fn readme(p: Point3<f64>) -> f64 {
    let sphere = length(p) - 1.0;
    let q = p.map(|v| v.abs() - 0.75);
    let out = length(q.map(|v| v.max(0.0)));
    let cube = out + q[0].max(q[1]).max(q[2]).min(0.0);
    let cx = (p[1] * p[1] + p[2] * p[2]).sqrt() - 0.5;
    let cy = (p[0] * p[0] + p[2] * p[2]).sqrt() - 0.5;
    let cz = (p[0] * p[0] + p[1] * p[1]).sqrt() - 0.5;
    sphere.max(cube).max(-cx.min(cy).min(cz))
}

/// Counts evaluations, to see where the time goes.
struct Counting<'a>(&'a dyn Field, std::sync::atomic::AtomicU64);

impl Field for Counting<'_> {
    fn distance(&self, p: Point3<f64>) -> f64 {
        self.1.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        self.0.distance(p)
    }
    fn distance_batch(&self, points: &[Point3<f64>], out: &mut [f64]) {
        self.1
            .fetch_add(points.len() as u64, std::sync::atomic::Ordering::Relaxed);
        self.0.distance_batch(points, out)
    }
}

/// This process's CPU time in seconds (Linux; 0 elsewhere), to time work on a busy machine.
fn cpu_seconds() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return 0.0;
    };
    // Fields after the command name: state is field 3, utime 14, stime 15.
    let rest = stat.rsplit_once(')').map_or("", |r| r.1);
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0);
    (ticks(11) + ticks(12)) / 100.0
}

fn best_of<T>(runs: usize, mut f: impl FnMut() -> T) -> (f64, T) {
    let mut best = f64::INFINITY;
    let mut last = None;
    for _ in 0..runs {
        let t = Instant::now();
        let v = f();
        best = best.min(t.elapsed().as_secs_f64());
        last = Some(v);
    }
    (best, last.expect("at least one run"))
}

fn main() {
    let out_dir = std::env::args().nth(1);
    let out_dir = out_dir.as_deref().map(Path::new);
    let field = FnField(readme);
    let sphere = Sphere::new([0.0; 3], 1.0);
    if std::env::var_os("FLOCK_BENCH_RENDER_ONLY").is_none() {
        bench_mesh(&field, &sphere, out_dir);
    }
    bench_render(&field, &sphere, out_dir);
}

fn bench_mesh(field: &dyn Field, sphere: &Sphere, out_dir: Option<&Path>) {
    let threads = rayon::current_num_threads();
    let bounds = Aabb::new([-1.06; 3], [1.06; 3]);
    let cpu0 = cpu_seconds();
    let (secs, m) = best_of(10, || {
        mesh(field, bounds, MeshResolution::Samples(1 << 22), None)
    });
    let cpu = (cpu_seconds() - cpu0) / 10.0;
    match m {
        Ok(m) => {
            println!(
                "mesh readme 2^22 samples, {threads} threads: best {:.1} ms wall, {:.1} ms CPU, {} vertices, {} triangles, \
                 area {:.4} m^2, volume {:.4} m^3, watertight {}",
                secs * 1e3,
                cpu * 1e3,
                m.vertices.len(),
                m.triangles.len(),
                m.area(),
                m.volume(),
                m.is_watertight()
            );
            if let Some(dir) = out_dir
                && let Err(e) = std::fs::File::create(dir.join("readme.stl"))
                    .and_then(|f| m.write_stl(&mut std::io::BufWriter::new(f)))
            {
                eprintln!("{e}");
            }
        }
        Err(e) => eprintln!("mesh failed: {e}"),
    }
    let b = Aabb::new([-1.1; 3], [1.1; 3]);
    let (secs, m) = best_of(5, || {
        mesh(sphere, b, MeshResolution::Samples(1 << 22), None)
    });
    if let Ok(m) = m {
        println!(
            "mesh sphere 2^22 samples: {:.1} ms, {} triangles, area {:.4} (4pi = {:.4}), \
             volume {:.4} (4pi/3 = {:.4})",
            secs * 1e3,
            m.triangles.len(),
            m.area(),
            4.0 * std::f64::consts::PI,
            m.volume(),
            4.0 / 3.0 * std::f64::consts::PI
        );
    }
}

fn bench_render(field: &dyn Field, sphere: &Sphere, out_dir: Option<&Path>) {
    let unit = Aabb::new([-1.0; 3], [1.0; 3]);
    let cases: [(&str, &dyn Field); 2] = [("sphere", sphere), ("readme", field)];
    for (name, f) in cases {
        for view in [View::Iso, View::Front, View::Side, View::Top] {
            let opts = RenderOptions {
                width: 1024,
                height: 1024,
                view,
                ..Default::default()
            };
            let cpu0 = cpu_seconds();
            let (secs, img) = best_of(10, || render(f, unit, &opts));
            let cpu = (cpu_seconds() - cpu0) / 10.0;
            let counting = Counting(f, Default::default());
            let t = Instant::now();
            render(&counting, unit, &opts);
            let single = t.elapsed().as_secs_f64();
            let evals = counting.1.into_inner();
            println!(
                "render {name} {view:?} 1024x1024: best {:.1} ms wall, {:.1} ms CPU per render \
                 (counted run {:.1} ms, {:.1} evaluations per pixel)",
                secs * 1e3,
                cpu * 1e3,
                single * 1e3,
                evals as f64 / (1024.0 * 1024.0)
            );
            if let Some(dir) = out_dir
                && let Err(e) = save_png(&img, &dir.join(format!("{name}-{view:?}.png")))
            {
                eprintln!("{e}");
            }
        }
    }
    // A drone show: 400 drones on the sphere (golden spiral).
    let n = 400;
    let drones: Vec<Point3<f64>> = (0..n)
        .map(|i| {
            let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
            let r = (1.0 - z * z).sqrt();
            let a = i as f64 * std::f64::consts::PI * (3.0 - 5f64.sqrt());
            Point3::new(r * a.cos(), r * a.sin(), z)
        })
        .collect();
    let opts = RenderOptions {
        width: 1024,
        height: 1024,
        drones: Some(drones),
        ..Default::default()
    };
    let (secs, img) = best_of(3, || render(field, unit, &opts));
    println!(
        "render readme with {n} drones 1024x1024: {:.1} ms",
        secs * 1e3
    );
    if let Some(dir) = out_dir
        && let Err(e) = save_png(&img, &dir.join("drones.png"))
    {
        eprintln!("{e}");
    }
    println!("{}", render_ascii(field, unit, 72, 32));
    println!("{}", slice_ascii(field, unit, Axis::Z, 0.3, 60, 24));
    if let Some(dir) = out_dir
        && let Err(e) = save_png(
            &slice_image(field, unit, Axis::Z, 0.3, 512, 512),
            &dir.join("slice.png"),
        )
    {
        eprintln!("{e}");
    }
}

/// Writes a picture of the benchmark to a file in the output folder.
fn save_png(
    img: &image::RgbImage,
    path: &std::path::Path,
) -> Result<(), Box<dyn std::error::Error>> {
    let mut file = std::io::BufWriter::new(std::fs::File::create(path)?);
    write_png(img, &mut file)?;
    std::io::Write::flush(&mut file)?;
    Ok(())
}
