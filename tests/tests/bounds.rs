//! Issue #13, part 1: a shape's bounds are sound (never inside the solid) and tight (within
//! `max(2 cm, 1 % of the size)` of its surface), checked against dense surface samples on every
//! library shape, the FlockGPT corpus, and random CSG programs.

use flock_compiler::bounds::{ShapeBounds, shape_bounds};
use flock_compiler::interval::Bounds;
use flock_compiler::ir::Tape;
use proptest::prelude::*;

const SEARCH_MIN: [f64; 3] = [-40.0, -40.0, -10.0];
const SEARCH_MAX: [f64; 3] = [40.0, 40.0, 40.0];

/// What dense sampling found around a shape's bounds.
struct Sampled {
    /// The extremes of surface points (grid points near the surface, projected onto it).
    surface_min: [f64; 3],
    surface_max: [f64; 3],
    /// A solid grid point outside the bounds, if there is one.
    outside: Option<[f64; 3]>,
}

/// Samples a `side`³ grid over the outer box grown by a margin: solid points must lie inside
/// the box, and grid points near the surface, projected onto it, give the surface's extent.
fn sample(tape: &Tape, min: [f64; 3], max: [f64; 3], side: usize) -> Sampled {
    let size = (0..3).map(|a| max[a] - min[a]).fold(0.0, f64::max);
    let margin = 0.05 * size + 0.05;
    let lo = min.map(|v| v - margin);
    let hi = max.map(|v| v + margin);
    let step: [f64; 3] = std::array::from_fn(|a| (hi[a] - lo[a]) / (side - 1) as f64);
    let reach = 2.0 * (step[0] * step[0] + step[1] * step[1] + step[2] * step[2]).sqrt();
    let mut out = Sampled {
        surface_min: [f64::INFINITY; 3],
        surface_max: [f64::NEG_INFINITY; 3],
        outside: None,
    };
    let mut slots = Vec::new();
    for k in 0..side {
        for j in 0..side {
            for i in 0..side {
                let p = [
                    lo[0] + step[0] * i as f64,
                    lo[1] + step[1] * j as f64,
                    lo[2] + step[2] * k as f64,
                ];
                let d = tape.eval_into(p, &mut slots);
                let inside_box = (0..3).all(|a| min[a] <= p[a] && p[a] <= max[a]);
                if d <= 0.0 && !inside_box && out.outside.is_none() {
                    out.outside = Some(p);
                }
                if d.abs() > reach {
                    continue;
                }
                if let Some(q) = project(tape, p) {
                    for (a, v) in q.into_iter().enumerate() {
                        out.surface_min[a] = out.surface_min[a].min(v);
                        out.surface_max[a] = out.surface_max[a].max(v);
                    }
                }
            }
        }
    }
    out
}

/// `p` moved onto the surface by Newton steps, if they converge.
fn project(tape: &Tape, mut p: [f64; 3]) -> Option<[f64; 3]> {
    for _ in 0..16 {
        let (d, g) = tape.eval_grad(p);
        if d.abs() < 1e-7 {
            return Some(p);
        }
        let gg = g[0] * g[0] + g[1] * g[1] + g[2] * g[2];
        if !(gg > 1e-12 && d.is_finite()) {
            return None;
        }
        p = std::array::from_fn(|a| p[a] - d * g[a] / gg);
    }
    None
}

/// Checks one shape; returns what is wrong with its bounds, if anything.
/// A bound that reports itself loose ([`ShapeBounds::is_tight`] false) need only be sound,
/// unless `must_be_tight`.
fn check(name: &str, tape: &Tape, side: usize, must_be_tight: bool) -> Result<ShapeBounds, String> {
    let b = shape_bounds(tape, SEARCH_MIN, SEARCH_MAX);
    let Bounds::Finite { min, max } = b.bounds else {
        return Err(format!("{name}: not bounded: {:?}", b.bounds));
    };
    let s = sample(tape, min, max, side);
    if let Some(p) = s.outside {
        return Err(format!(
            "{name}: solid at {p:?}, outside the bounds {min:?} to {max:?}"
        ));
    }
    // Sampled extremes lie on the surface: the bounds contain them, and are within the
    // tolerance of them (the samples fall short of the true extreme by a little, allowed for).
    // A grid misses thin parts that the search's own probes found: those are solid points of
    // the same field (distance at most zero), so they count as surface reached too.
    let surface_min: [f64; 3] = std::array::from_fn(|a| s.surface_min[a].min(b.inner_min[a]));
    let surface_max: [f64; 3] = std::array::from_fn(|a| s.surface_max[a].max(b.inner_max[a]));
    let s = Sampled {
        surface_min,
        surface_max,
        outside: None,
    };
    let size = (0..3)
        .map(|a| s.surface_max[a] - s.surface_min[a])
        .fold(0.0, f64::max);
    let tolerance = 0.02f64.max(0.01 * size);
    for a in 0..3 {
        let (lo_err, hi_err) = (s.surface_min[a] - min[a], max[a] - s.surface_max[a]);
        if lo_err < -1e-6 || hi_err < -1e-6 {
            return Err(format!(
                "{name}: axis {a}: surface {:.4}..{:.4} beyond the bounds {:.4}..{:.4}",
                s.surface_min[a], s.surface_max[a], min[a], max[a]
            ));
        }
        if (lo_err > tolerance || hi_err > tolerance) && (must_be_tight || b.is_tight()) {
            return Err(format!(
                "{name}: axis {a}: bounds {:.4}..{:.4} are {lo_err:.4} / {hi_err:.4} m from the surface {:.4}..{:.4} (tolerance {tolerance:.3} m)",
                min[a], max[a], s.surface_min[a], s.surface_max[a]
            ));
        }
    }
    if must_be_tight && !b.is_tight() {
        return Err(format!(
            "{name}: bounds are tight but report themselves loose: slack {:?}",
            b.slack_m()
        ));
    }
    Ok(b)
}

/// Library shapes whose bounds are known to be loose: sound, and reported loose, but not yet
/// within the tolerance. The tetrahedron's rotated flat base: interval arithmetic over a wide
/// box of rotated coordinates stays loose, and the distance at a thin box's centre bounds
/// nothing (issue #13, open).
const KNOWN_LOOSE: &[&str] = &["tetrahedron"];

#[test]
fn library_shape_bounds_are_sound_and_tight() {
    let mut problems = Vec::new();
    for (name, source) in flock_stdlib::SHAPES {
        let shape = flock_stdlib::compile(source, name)
            .unwrap_or_else(|d| panic!("{name} does not compile: {d:?}"));
        if let Err(e) = check(name, &shape.tape, 40, !KNOWN_LOOSE.contains(name)) {
            problems.push(e);
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

#[test]
fn corpus_bounds_are_sound_and_tight() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/corpus/flockgpt");
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .expect("corpus dir")
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "py"))
        .collect();
    files.sort();
    let mut problems = Vec::new();
    let mut loose = Vec::new();
    let mut checked = 0;
    for path in &files {
        let name = path.display().to_string();
        let source = std::fs::read_to_string(path).expect("read");
        // Programs broken in fogleman/sdf are rejected elsewhere (`corpus.rs`).
        let Ok(shape) = flock_stdlib::compile(&source, &name) else {
            continue;
        };
        let b = shape_bounds(&shape.tape, SEARCH_MIN, SEARCH_MAX);
        // Unbounded programs (a bare plane) have no box to check.
        if !matches!(b.bounds, Bounds::Finite { .. }) {
            continue;
        }
        checked += 1;
        if !b.is_tight() {
            loose.push(name.clone());
        }
        if let Err(e) = check(&name, &shape.tape, 40, false) {
            problems.push(e);
        }
    }
    assert!(checked >= 30, "only {checked} corpus programs were checked");
    // Loose bounds are sound and say so; a few remain (issue #13, open): 011.py's flat faces
    // under a smooth blend.
    assert!(loose.len() <= 2, "loose bounds: {loose:?}");
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

/// The minimal case of issue #13: a smooth union of a box standing 0.5 m above the floor and
/// a sphere on top. Its bounds reached down to 0.17 m, and `fly` refused it as below the floor.
#[test]
fn issue_13_smooth_union_of_box_and_sphere_is_tight_at_the_floor() {
    let src = "f = box(3, center=(0, 0, 2.0)) | sphere(0.8, center=(0, 0, 4.3)).k(0.1)";
    let shape = flock_stdlib::compile(src, "min.flock").expect("compiles");
    let b = check("min.flock", &shape.tape, 96, true).unwrap_or_else(|e| panic!("{e}"));
    let (min, max) = b.outer().expect("bounded");
    assert!(min[2] <= 0.5 && min[2] > 0.48, "lowest {:.3} m", min[2]);
    assert!(
        max[2] >= 5.1 && max[2] <= 5.1 + b.tolerance_m(),
        "highest {:.3} m",
        max[2]
    );
}

/// Smooth unions, differences, blends, twists, bends and text: the operators whose intervals
/// are loose without per-box simplification.
#[test]
fn bounds_of_blends_twists_bends_and_text_are_tight() {
    let programs = [
        "f = union(sphere(1, center=(0, 0, 1.5)), sphere(0.7, center=(0, 0, 2.6)), k=0.3)",
        "f = difference(box(2, center=(0, 0, 1.5)), sphere(1.2, center=(0, 0, 2.5)), k=0.2)",
        "f = blend(sphere(1), box(1.5), k=0.5).translate((0, 0, 2))",
        "f = box((1, 1, 3)).twist(0.8).translate((0, 0, 2))",
        "f = box((3, 0.4, 0.4)).bend(0.3).translate((0, 0, 2))",
        "f = text('Flock', height=1).extrude(0.2).orient(Y).translate((0, 0, 1.5))",
        "f = capped_cone((0, 0, 0.5), (0, 0, 2), 1, 0.3) | torus(1, 0.2).translate((0, 0, 2.2))",
    ];
    let mut problems = Vec::new();
    for src in programs {
        let shape =
            flock_stdlib::compile(src, "p.flock").unwrap_or_else(|d| panic!("{src}: {d:?}"));
        if let Err(e) = check(src, &shape.tape, 96, true) {
            problems.push(e);
        }
    }
    // A smooth intersection whose blend runs along a flat face: the blend's interval stays loose
    // there (issue #13, open). Sound, and reported loose.
    let src =
        "f = intersection(box(2, center=(0, 0, 1.5)), sphere(1.3, center=(0, 0, 1.5)), k=0.2)";
    let shape = flock_stdlib::compile(src, "p.flock").unwrap_or_else(|d| panic!("{src}: {d:?}"));
    if let Err(e) = check(src, &shape.tape, 64, false) {
        problems.push(e);
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}

fn num() -> impl Strategy<Value = String> {
    (10u32..200).prop_map(|n| format!("{:.2}", n as f64 / 100.0))
}

fn vec3() -> impl Strategy<Value = String> {
    (num(), num(), num()).prop_map(|(a, b, c)| format!("({a}, -{b}, {c})"))
}

fn primitive() -> impl Strategy<Value = String> {
    prop_oneof![
        num().prop_map(|r| format!("sphere({r})")),
        vec3().prop_map(|s| format!("box({s})")),
        (num(), num()).prop_map(|(a, b)| format!("torus({a}, {b})")),
        (vec3(), num()).prop_map(|(a, r)| format!("capsule(ORIGIN, {a}, {r})")),
        num().prop_map(|r| format!("octahedron({r})")),
        (num(), num()).prop_map(|(r, h)| format!("circle({r}).extrude({h})")),
    ]
}

fn csg() -> impl Strategy<Value = String> {
    primitive().prop_recursive(3, 12, 2, |inner| {
        prop_oneof![
            (inner.clone(), inner.clone()).prop_map(|(a, b)| format!("({a} | {b})")),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| format!("({a} & {b})")),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| format!("({a} - {b})")),
            (inner.clone(), inner.clone(), num())
                .prop_map(|(a, b, k)| format!("union({a}, {b}, k={k})")),
            (inner.clone(), inner.clone(), num())
                .prop_map(|(a, b, k)| format!("difference({a}, {b}, k={k})")),
            (inner.clone(), vec3()).prop_map(|(a, v)| format!("{a}.translate({v})")),
            (inner.clone(), num()).prop_map(|(a, s)| format!("{a}.scale({s})")),
            (inner.clone(), num(), vec3()).prop_map(|(a, t, v)| format!("{a}.rotate({t}, {v})")),
            (inner, num()).prop_map(|(a, k)| format!("{a}.twist({k})")),
        ]
    })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 16, .. ProptestConfig::default() })]

    /// Random CSG programs: every solid sample lies within the bounds, and the bounds are within
    /// the tolerance of the surface samples (or report themselves loose).
    #[test]
    fn random_csg_bounds_are_sound_and_tight(s in csg()) {
        let src = format!("f = {s}\n");
        let shape = flock_stdlib::compile(&src, "p.flock");
        prop_assume!(shape.is_ok());
        let Ok(shape) = shape else { unreachable!() };
        let b = shape_bounds(&shape.tape, SEARCH_MIN, SEARCH_MAX);
        // An empty difference has no box.
        prop_assume!(matches!(b.bounds, Bounds::Finite { .. }));
        match check(&src, &shape.tape, 40, false) {
            Ok(_) => {}
            Err(e) => prop_assert!(false, "{}", e),
        }
    }
}
