//! Shapes that move (#15): `check` and `info` say so, with the declared period and duration;
//! `eval`, `render`, `mesh` and `info` take `--time T`.

use std::process::{Command, Output};

fn flockc(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_flockc"))
        .args(args)
        .env("NO_COLOR", "1")
        .output()
        .expect("flockc runs")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// A unit sphere circling the z axis at radius 2 and height 3, once every 4 s.
const ORBIT: &str = "period = 4\nduration = 20\nf = sphere(1).translate((2 * cos(2 * pi * t / period), 2 * sin(2 * pi * t / period), 3))\n";

fn orbit_file(dir: &std::path::Path) -> String {
    let path = dir.join("orbit.flock");
    std::fs::write(&path, ORBIT).expect("write");
    path.display().to_string()
}

#[test]
fn check_says_a_program_is_dynamic() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let orbit = orbit_file(dir.path());
    let out = flockc(&["check", &orbit]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let stderr = text(&out.stderr);
    assert!(
        stderr.contains("dynamic (period 4 s, duration 20 s)"),
        "{stderr}"
    );
    let out = flockc(&["check", "--format", "json", &orbit]);
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    let codes: Vec<&str> = json
        .as_array()
        .expect("a list")
        .iter()
        .filter_map(|d| d["code"].as_str())
        .collect();
    assert_eq!(codes, ["N0002"]);
    // A static program says nothing of the kind.
    let out = flockc(&["check", "pawn"]);
    assert!(
        !text(&out.stderr).contains("dynamic"),
        "{}",
        text(&out.stderr)
    );
    // A bad period is an error.
    let bad = dir.path().join("bad.flock");
    std::fs::write(&bad, "period = -1\nf = sphere(1)\n").expect("write");
    let out = flockc(&["check", &bad.display().to_string()]);
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out.stderr).contains("E0306"), "{}", text(&out.stderr));
}

#[test]
fn eval_and_info_take_the_time() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let orbit = orbit_file(dir.path());
    let at = |time: &str| {
        let out = flockc(&["eval", &orbit, "--time", time, "--at", "0,2,3", "--interp"]);
        assert!(out.status.success(), "{}", text(&out.stderr));
        text(&out.stdout).trim().parse::<f64>().expect("a distance")
    };
    // At t = 1 s the centre is at (0, 2, 3); at 0 it is at (2, 0, 3), 2 sqrt 2 away.
    assert!((at("1") + 1.0).abs() < 1e-9);
    assert!((at("0") - (8f64.sqrt() - 1.0)).abs() < 1e-9);
    assert!((at("5") + 1.0).abs() < 1e-9, "the period is 4 s");

    let info = |time: &str| {
        let out = flockc(&["info", &orbit, "--time", time, "--format", "json"]);
        assert!(out.status.success(), "{}", text(&out.stderr));
        serde_json::from_slice::<serde_json::Value>(&out.stdout).expect("JSON")
    };
    let (i0, i1) = (info("0"), info("1"));
    assert_eq!(i1["dynamic"], true);
    assert_eq!(i1["time_s"], 1.0);
    assert_eq!(
        (i1["period_s"].as_f64(), i1["duration_s"].as_f64()),
        (Some(4.0), Some(20.0))
    );
    // The bounds follow the sphere: centred on x = 2 at t = 0, on y = 2 at t = 1.
    let centre = |i: &serde_json::Value, k: usize| {
        (i["bounds_min"][k].as_f64().expect("min") + i["bounds_max"][k].as_f64().expect("max"))
            / 2.0
    };
    assert!(
        (centre(&i0, 0) - 2.0).abs() < 0.05 && centre(&i0, 1).abs() < 0.05,
        "{i0}"
    );
    assert!(
        centre(&i1, 0).abs() < 0.05 && (centre(&i1, 1) - 2.0).abs() < 0.05,
        "{i1}"
    );
    let out = flockc(&["info", "pawn", "--format", "json"]);
    let still: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON");
    assert_eq!(still["dynamic"], false);
    assert!(still.get("time_s").is_none() && still.get("period_s").is_none());

    let out = flockc(&["eval", &orbit, "--time", "inf", "--at", "0,0,0"]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out.stderr));
}

#[test]
fn render_and_mesh_show_the_shape_at_the_time() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let orbit = orbit_file(dir.path());
    // The mean vertex of the binary STL mesh: the sphere's centre at that time.
    let mesh_centre = |time: &str| {
        let stl = dir.path().join(format!("orbit-{time}.stl"));
        let path = stl.display().to_string();
        let out = flockc(&[
            "mesh",
            &orbit,
            "--time",
            time,
            "-o",
            &path,
            "--samples",
            "20000",
        ]);
        assert!(out.status.success(), "{}", text(&out.stderr));
        let bytes = std::fs::read(&stl).expect("the mesh");
        let triangles = u32::from_le_bytes(bytes[80..84].try_into().expect("a count")) as usize;
        assert!(triangles > 100);
        let mut sum = [0.0f64; 3];
        for t in 0..triangles {
            for v in 0..3 {
                for (k, s) in sum.iter_mut().enumerate() {
                    let at = 84 + 50 * t + 12 + 12 * v + 4 * k;
                    let c = f32::from_le_bytes(bytes[at..at + 4].try_into().expect("a float"));
                    *s += f64::from(c);
                }
            }
        }
        sum.map(|s| s / (3 * triangles) as f64)
    };
    let (c0, c1) = (mesh_centre("0"), mesh_centre("1"));
    for (c, want) in [(c0, [2.0, 0.0, 3.0]), (c1, [0.0, 2.0, 3.0])] {
        assert!(
            (0..3).all(|k| (c[k] - want[k]).abs() < 0.05),
            "{c:?} vs {want:?}"
        );
    }
    let png = dir.path().join("orbit.png").display().to_string();
    let out = flockc(&[
        "render", &orbit, "--time", "1", "-o", &png, "--size", "64x48",
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let stderr = text(&out.stderr);
    assert!(
        stderr.contains("bounds -1.02,1.00,1.99 to 1.02,3.01,4.01 m"),
        "{stderr}"
    );
}
