//! Conformance against fogleman/sdf: every case of `tests/golden/golden.json` (written by
//! `tests/golden/generate.py` from sdf-fork, or from the current upstream formula where sdf-fork
//! is older) must give the same distances within 1e-5 relative (1e-7 absolute near zero).

use serde_json::Value;

const REL_TOL: f64 = 1e-5;
const ABS_TOL: f64 = 1e-7;

fn program_for(case: &Value) -> String {
    let source = case["source_fixed"]
        .as_str()
        .or_else(|| case["source"].as_str())
        .unwrap_or_default();
    match case["dim"].as_u64() {
        // A 2D shape is checked through an extrusion so tall that it changes nothing at z = 0.
        Some(2) => format!("{source}\nf = f.extrude(2e9)\n"),
        // An easing function is checked as the shape whose distance at (t, 0, 0) is e(t).
        Some(1) => format!(
            "{}\n@sdf3\ndef _probe():\n    def g(p):\n        return _e(p[0])\n    return g\nf = _probe()\n",
            source.replacen("f = ", "_e = ", 1)
        ),
        _ => source.to_string(),
    }
}

#[test]
fn golden_values_match_fogleman_sdf() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/golden/golden.json"))
        .expect("golden.json is committed");
    let golden: Value = serde_json::from_str(&text).expect("golden.json parses");
    let prelude = golden["prelude"].as_str().unwrap_or_default();
    let cases = golden["cases"].as_array().expect("cases");
    let mut failures = Vec::new();
    let mut checked_points = 0usize;
    for case in cases {
        let name = case["name"].as_str().unwrap_or("?");
        let src = format!("{prelude}\n{}", program_for(case));
        let shape = match flock_stdlib::compile(&src, name) {
            Ok(s) => s,
            Err(d) => {
                failures.push(format!(
                    "{name}: does not compile: {}",
                    d.iter()
                        .map(|d| d.message.clone())
                        .collect::<Vec<_>>()
                        .join("; ")
                ));
                continue;
            }
        };
        let expected = if case.get("distances_fixed").is_some() {
            &case["distances_fixed"]
        } else {
            &case["distances"]
        };
        let points = case["points"].as_array().expect("points");
        let expected = expected.as_array().expect("distances");
        let mut worst: Option<(f64, Vec<f64>, f64, f64)> = None;
        for (p, e) in points.iter().zip(expected) {
            let coords: Vec<f64> = p
                .as_array()
                .expect("point")
                .iter()
                .filter_map(Value::as_f64)
                .collect();
            let point = [
                coords.first().copied().unwrap_or(0.0),
                coords.get(1).copied().unwrap_or(0.0),
                coords.get(2).copied().unwrap_or(0.0),
            ];
            let Some(e) = e.as_f64() else { continue };
            let got = shape.tape.eval(point);
            checked_points += 1;
            let err = (got - e).abs();
            let allowed = ABS_TOL.max(REL_TOL * e.abs());
            if (err.is_nan() || err > allowed) && worst.as_ref().is_none_or(|w| err > w.0) {
                worst = Some((err, coords, got, e));
            }
        }
        if let Some((err, p, got, e)) = worst {
            failures.push(format!(
                "{name}: at {p:?} got {got}, expected {e} (error {err:.3e})"
            ));
        }
    }
    eprintln!(
        "golden: {} cases, {checked_points} points, {} failing",
        cases.len(),
        failures.len()
    );
    assert!(
        failures.is_empty(),
        "{} of {} golden cases differ from fogleman/sdf:\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n")
    );
}
