//! Ahead-of-time objects: link the host object into a C program and compare it with the
//! interpreter; cross-compile for the other architecture.

#[path = "jit_shapes.rs"]
mod shapes;

use std::fmt::Write as _;
use std::process::Command;

use flock_compiler::ir::Tape;
use flock_compiler::jit::{JitError, c_header, clif_text, compile_object};

fn host_triple() -> Option<&'static str> {
    if !cfg!(target_os = "linux") {
        return None;
    }
    if cfg!(target_arch = "x86_64") {
        Some("x86_64-unknown-linux-gnu")
    } else if cfg!(target_arch = "aarch64") {
        Some("aarch64-unknown-linux-gnu")
    } else {
        None
    }
}

fn have_cc() -> bool {
    Command::new("cc")
        .arg("--version")
        .output()
        .is_ok_and(|o| o.status.success())
}

fn points() -> Vec<[f32; 3]> {
    let mut pts: Vec<[f32; 3]> = Vec::new();
    for i in 0..23 {
        let t = i as f32 * 0.37 - 4.0;
        pts.push([t * 0.41, (t * 1.3).sin() * 1.4, 0.2 * t - 0.3]);
    }
    pts
}

/// Builds and runs a C program that evaluates the three exported functions at `pts`; each output
/// line is `value batch grad_value dx dy dz`.
fn run_c(tape: &Tape, pts: &[[f32; 3]]) -> Vec<[f64; 6]> {
    let dir = tempfile::tempdir().expect("temporary directory");
    let triple = host_triple().expect("host triple");
    let obj = compile_object(tape, triple).expect("compile_object");
    std::fs::write(dir.path().join("shape.o"), obj).expect("write object");
    std::fs::write(dir.path().join("flock_sdf.h"), c_header()).expect("write header");
    let mut src = String::from(
        "#include <stdio.h>\n#include \"flock_sdf.h\"\nstatic const float xyz[] = {\n",
    );
    for p in pts {
        writeln!(src, "  {:e}f, {:e}f, {:e}f,", p[0], p[1], p[2]).expect("format");
    }
    let n = pts.len();
    write!(
        src,
        r#"}};
int main(void) {{
  float out[{n}];
  flock_sdf_batch(xyz, out, {n});
  for (size_t i = 0; i < {n}; i++) {{
    float g[3];
    float v = flock_sdf(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2]);
    float vg = flock_sdf_grad(xyz[3 * i], xyz[3 * i + 1], xyz[3 * i + 2], g);
    printf("%.9g %.9g %.9g %.9g %.9g %.9g\n", v, out[i], vg, g[0], g[1], g[2]);
  }}
  return 0;
}}
"#
    )
    .expect("format");
    std::fs::write(dir.path().join("main.c"), src).expect("write main.c");
    let exe = dir.path().join("prog");
    let status = Command::new("cc")
        .current_dir(dir.path())
        .args(["-O1", "-Wall", "-Werror", "main.c", "shape.o", "-o"])
        .arg(&exe)
        .status()
        .expect("run cc");
    assert!(status.success(), "cc failed");
    let out = Command::new(&exe).output().expect("run the program");
    assert!(out.status.success());
    String::from_utf8(out.stdout)
        .expect("utf-8")
        .lines()
        .map(|l| {
            let v: Vec<f64> = l
                .split_whitespace()
                .map(|w| w.parse().expect("number"))
                .collect();
            [v[0], v[1], v[2], v[3], v[4], v[5]]
        })
        .collect()
}

#[test]
fn linked_object_matches_the_interpreter() {
    if host_triple().is_none() || !have_cc() {
        eprintln!("skipped: no C compiler or unsupported host");
        return;
    }
    let pts = points();
    for (name, tape) in [
        ("sphere", shapes::sphere()),
        ("csg", shapes::csg()),
        ("smooth", shapes::smooth_union()),
    ] {
        let rows = run_c(&tape, &pts);
        assert_eq!(rows.len(), pts.len(), "{name}");
        for (p, row) in pts.iter().zip(&rows) {
            let p64 = p.map(f64::from);
            let want = tape.eval(p64);
            let (_, grad) = tape.eval_grad(p64);
            assert!(
                (row[0] - want).abs() <= 1e-5 * want.abs().max(0.1),
                "{name} at {p:?}: {row:?} vs {want}"
            );
            assert_eq!(row[1], row[0], "{name}: batch differs from scalar at {p:?}");
            assert_eq!(row[2], row[0], "{name}: grad value differs at {p:?}");
            for k in 0..3 {
                assert!(
                    (row[3 + k] - grad[k]).abs() <= 1e-4,
                    "{name} d{k} at {p:?}: {row:?} vs {grad:?}"
                );
            }
        }
    }
}

#[test]
fn cross_compiles_for_both_architectures() {
    let tape = shapes::csg();
    // ELF e_machine: 62 = x86-64, 183 = AArch64.
    for (triple, machine) in [
        ("x86_64-unknown-linux-gnu", 62u16),
        ("aarch64-unknown-linux-gnu", 183),
    ] {
        let obj = compile_object(&tape, triple).expect(triple);
        assert_eq!(&obj[..4], b"\x7fELF", "{triple}");
        assert_eq!(u16::from_le_bytes([obj[18], obj[19]]), machine, "{triple}");
        for sym in ["flock_sdf", "flock_sdf_batch", "flock_sdf_grad"] {
            assert!(
                obj.windows(sym.len() + 1)
                    .any(|w| &w[..sym.len()] == sym.as_bytes() && w[sym.len()] == 0)
            );
        }
    }
    let err = compile_object(&tape, "mips-unknown-linux-gnu").unwrap_err();
    assert!(matches!(err, JitError::UnsupportedTarget { .. }), "{err}");
    assert!(compile_object(&tape, "not a triple").is_err());
}

#[test]
fn clif_text_shows_the_three_functions() {
    let text = clif_text(&shapes::sphere());
    for name in ["%flock_sdf(", "%flock_sdf_batch(", "%flock_sdf_grad("] {
        assert!(text.contains(name), "{name} missing from\n{text}");
    }
    assert!(text.contains("f32x4"), "the batch function is vectorised");
    assert!(text.contains("sqrt"));
}

#[test]
fn header_declares_the_exports() {
    let h = c_header();
    assert!(h.contains("float flock_sdf(float x, float y, float z);"));
    assert!(h.contains("void flock_sdf_batch(const float *xyz, float *out, size_t n);"));
    assert!(h.contains("float flock_sdf_grad(float x, float y, float z, float *grad3);"));
}

/// Links `tape`'s object into a C program that evaluates the timed functions at `pts` at each
/// of `times`; each output row is `sdf_t batch_t grad_t_value dx dy dz sdf`, the last the
/// untimed function.
fn run_c_timed(tape: &Tape, pts: &[[f32; 3]], times: &[f32]) -> Vec<[f64; 7]> {
    let dir = tempfile::tempdir().expect("temporary directory");
    let triple = host_triple().expect("host triple");
    let obj = compile_object(tape, triple).expect("compile_object");
    std::fs::write(dir.path().join("shape.o"), obj).expect("write object");
    std::fs::write(dir.path().join("flock_sdf.h"), c_header()).expect("write header");
    let mut src = String::from(
        "#include <stdio.h>\n#include \"flock_sdf.h\"\nstatic const float xyz[] = {\n",
    );
    for p in pts {
        writeln!(src, "  {:e}f, {:e}f, {:e}f,", p[0], p[1], p[2]).expect("format");
    }
    src.push_str("};\nstatic const float times[] = {\n");
    for t in times {
        writeln!(src, "  {t:e}f,").expect("format");
    }
    let (n, nt) = (pts.len(), times.len());
    write!(
        src,
        r#"}};
int main(void) {{
  float out[{n}];
  for (size_t k = 0; k < {nt}; k++) {{
    float t = times[k];
    flock_sdf_batch_t(xyz, out, {n}, t);
    for (size_t i = 0; i < {n}; i++) {{
      float g[3];
      const float *p = xyz + 3 * i;
      float v = flock_sdf_t(p[0], p[1], p[2], t);
      float vg = flock_sdf_grad_t(p[0], p[1], p[2], g, t);
      printf("%.9g %.9g %.9g %.9g %.9g %.9g %.9g\n", v, out[i], vg, g[0], g[1], g[2],
             flock_sdf(p[0], p[1], p[2]));
    }}
  }}
  return 0;
}}
"#
    )
    .expect("format");
    std::fs::write(dir.path().join("main.c"), src).expect("write main.c");
    let exe = dir.path().join("prog");
    let status = Command::new("cc")
        .current_dir(dir.path())
        .args(["-O1", "-Wall", "-Werror", "main.c", "shape.o", "-o"])
        .arg(&exe)
        .status()
        .expect("run cc");
    assert!(status.success(), "cc failed");
    let out = Command::new(&exe).output().expect("run the program");
    assert!(out.status.success());
    String::from_utf8(out.stdout)
        .expect("utf-8")
        .lines()
        .map(|l| {
            let v: Vec<f64> = l
                .split_whitespace()
                .map(|w| w.parse().expect("number"))
                .collect();
            [v[0], v[1], v[2], v[3], v[4], v[5], v[6]]
        })
        .collect()
}

/// The `_t` functions of an object file take the time, last; the untimed ones evaluate a
/// dynamic shape at time 0, and a static shape's `_t` functions ignore the time.
#[test]
fn linked_object_takes_the_time() {
    if host_triple().is_none() || !have_cc() {
        eprintln!("skipped: no C compiler or unsupported host");
        return;
    }
    let pts = points();
    let times = [0.0f32, 0.5, 2.0, 7.25];
    for (name, tape) in [("orbit", shapes::orbit()), ("csg", shapes::csg())] {
        let rows = run_c_timed(&tape, &pts, &times);
        assert_eq!(rows.len(), pts.len() * times.len(), "{name}");
        for (k, &t) in times.iter().enumerate() {
            for (i, p) in pts.iter().enumerate() {
                let row = rows[k * pts.len() + i];
                let p64 = p.map(f64::from);
                let want = tape.eval_t(p64, f64::from(t));
                let (_, grad) = tape.eval_grad_t(p64, f64::from(t));
                assert!(
                    (row[0] - want).abs() <= 1e-5 * want.abs().max(0.1),
                    "{name} at {p:?}, t = {t}: {row:?} vs {want}"
                );
                assert_eq!(row[1], row[0], "{name}: batch_t differs at {p:?}, t = {t}");
                assert_eq!(
                    row[2], row[0],
                    "{name}: grad_t value differs at {p:?}, t = {t}"
                );
                for d in 0..3 {
                    assert!(
                        (row[3 + d] - grad[d]).abs() <= 1e-4,
                        "{name} d{d} at {p:?}, t = {t}: {row:?} vs {grad:?}"
                    );
                }
                let at_zero = tape.eval_t(p64, 0.0);
                assert!(
                    (row[6] - at_zero).abs() <= 1e-5 * at_zero.abs().max(0.1),
                    "{name}: flock_sdf at {p:?} is not the shape at time 0"
                );
            }
        }
    }
}

#[test]
fn header_declares_the_timed_exports() {
    let h = c_header();
    assert!(h.contains("float flock_sdf_t(float x, float y, float z, float t);"));
    assert!(h.contains("void flock_sdf_batch_t(const float *xyz, float *out, size_t n, float t);"));
    assert!(
        h.contains("float flock_sdf_grad_t(float x, float y, float z, float *grad3, float t);")
    );
}
