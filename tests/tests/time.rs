//! Time `t` in the language (#15): every builtin with `t` in its arguments, through the JIT
//! and the interpreter at several times; dynamic programs; `period` and `duration`; static
//! programs unchanged by the existence of `t`.

use flock_compiler::jit::{JitFunction, Tiers};
use flock_compiler::{CompiledShape, codes};
use serde_json::Value;

/// The times every dynamic check runs at.
const TIMES: [f64; 5] = [0.0, 0.5, 1.25, 3.0, 11.0];

fn compile(source: &str) -> CompiledShape {
    match flock_stdlib::compile(source, "time.flock") {
        Ok(s) => s,
        Err(d) => panic!(
            "{source}\ndoes not compile: {}",
            d.iter()
                .map(|d| d.message.clone())
                .collect::<Vec<_>>()
                .join("; ")
        ),
    }
}

/// `source` with every decimal literal `v` made to breathe with time, `(v * (1 + 0.125 *
/// sin(t)))`: at `t = 0` the program is the same shape, at other times each argument that
/// was a number is a number that depends on `t`.
fn with_breathing_literals(source: &str) -> (String, usize) {
    let chars: Vec<char> = source.chars().collect();
    let (mut out, mut count, mut i) = (String::new(), 0, 0);
    let mut in_string = None;
    while i < chars.len() {
        let c = chars[i];
        if let Some(q) = in_string {
            out.push(c);
            if c == q {
                in_string = None;
            }
            i += 1;
            continue;
        }
        if c == '\'' || c == '"' {
            in_string = Some(c);
            out.push(c);
            i += 1;
            continue;
        }
        let starts_number = c.is_ascii_digit()
            && (i == 0 || !(chars[i - 1].is_alphanumeric() || chars[i - 1] == '_'));
        if !starts_number {
            out.push(c);
            i += 1;
            continue;
        }
        let start = i;
        while i < chars.len() && (chars[i].is_ascii_digit() || chars[i] == '.') {
            i += 1;
        }
        if i < chars.len() && matches!(chars[i], 'e' | 'E') {
            i += 1;
            if i < chars.len() && matches!(chars[i], '+' | '-') {
                i += 1;
            }
            while i < chars.len() && chars[i].is_ascii_digit() {
                i += 1;
            }
        }
        let literal: String = chars[start..i].iter().collect();
        if literal.contains('.') {
            out.push_str(&format!("({literal} * (1 + 0.125 * sin(t)))"));
            count += 1;
        } else {
            out.push_str(&literal);
        }
    }
    (out, count)
}

/// The golden cases' common prelude (`from sdf import *`) and the cases.
fn golden() -> (String, Vec<Value>) {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/golden/golden.json"))
        .expect("golden.json is committed");
    let golden: Value = serde_json::from_str(&text).expect("golden.json parses");
    let prelude = golden["prelude"].as_str().unwrap_or_default().to_string();
    (prelude, golden["cases"].as_array().expect("cases").clone())
}

/// The points of a golden case.
fn points_of(case: &Value) -> Vec<[f64; 3]> {
    case["points"]
        .as_array()
        .expect("points")
        .iter()
        .map(|p| {
            let c = p.as_array().expect("a point");
            let at = |i: usize| c.get(i).and_then(Value::as_f64).unwrap_or(0.0);
            [at(0), at(1), at(2)]
        })
        .collect()
}

/// The JIT (both tiers, value and gradient kernels) equals the interpreter at `t`.
fn assert_jit_matches(name: &str, tape: &flock_compiler::ir::Tape, pts: &[[f64; 3]]) {
    for tiers in [Tiers::QuickOnly, Tiers::Blocking] {
        let f = JitFunction::with_tiers(tape, tiers).expect("compiles");
        for t in TIMES {
            for p in pts {
                let want = tape.eval_t(*p, t);
                let got = f64::from(f.eval_t(p[0] as f32, p[1] as f32, p[2] as f32, t as f32));
                // The f32 kernels round the point and the time to f32; the distance changes
                // with them at the surface's speed (these shapes move by at most a few m/s).
                let tol = 2e-5 * (1.0 + want.abs() + t);
                assert!(
                    (got - want).abs() <= tol || (got.is_nan() && want.is_nan()),
                    "{name} at {p:?}, t = {t}: jit {got}, interpreter {want}"
                );
                let (wv, wg) = tape.eval_grad_t(*p, t);
                let (v, g) = f.eval_grad_f64_t(*p, t);
                assert!(
                    (v - wv).abs() <= 1e-9 * (1.0 + wv.abs()),
                    "{name}: grad value"
                );
                for k in 0..3 {
                    assert!(
                        (g[k] - wg[k]).abs() <= 1e-9 * (1.0 + wg[k].abs()),
                        "{name} d{k} at {p:?}, t = {t}: {g:?} vs {wg:?}"
                    );
                }
            }
        }
    }
}

/// Every golden case (a builtin with its arguments, as fogleman/sdf's users write them) with its
/// decimal numbers made to depend on `t`: it compiles to a dynamic shape that is the static
/// one at `t = 0`, and whose JIT equals the interpreter at every time.
#[test]
fn every_builtin_takes_t_in_its_arguments() {
    let mut failures = Vec::new();
    let mut dynamic = 0;
    let (prelude, cases) = golden();
    for case in cases {
        let name = case["name"].as_str().unwrap_or("?").to_string();
        let source = case["source"].as_str().unwrap_or_default();
        let source = match case["dim"].as_u64() {
            Some(2) => format!("{prelude}\n{source}\nf = f.extrude(2e9)\n"),
            Some(3) => format!("{prelude}\n{source}"),
            // Easing functions are checked through the shapes that take them.
            _ => continue,
        };
        let (moving, literals) = with_breathing_literals(&source);
        if literals == 0 {
            continue;
        }
        let (still, moving) = match (
            flock_stdlib::compile(&source, &name),
            flock_stdlib::compile(&moving, &name),
        ) {
            (Ok(s), Ok(m)) => (s, m),
            (_, Err(d)) => {
                failures.push(format!("{name}: {}", d[0].message));
                continue;
            }
            (Err(_), _) => continue,
        };
        if !moving.motion.dynamic {
            failures.push(format!("{name}: not dynamic"));
            continue;
        }
        dynamic += 1;
        let pts = points_of(&case);
        for p in &pts {
            let (a, b) = (still.tape.eval(*p), moving.tape.eval_t(*p, 0.0));
            assert!(
                (a - b).abs() <= 1e-12 * (1.0 + a.abs()) || (a.is_nan() && b.is_nan()),
                "{name} at {p:?}: static {a}, dynamic at t = 0 {b}\n{moving}",
                moving = moving.tape
            );
        }
        assert_jit_matches(&name, &moving.tape, &pts);
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    assert!(
        dynamic > 100,
        "only {dynamic} golden cases were made dynamic"
    );
}

/// The examples: an orbit, a spin, a heartbeat, a transition whose blend moves, text
/// that scrolls; each is dynamic and its JIT equals the interpreter at every time.
#[test]
fn dynamic_programs_move_and_compile_to_matching_code() {
    let programs = [
        (
            "orbit",
            "f = sphere(1).translate((2 * cos(t), 2 * sin(t), 3))",
        ),
        ("spin", "f = torus(2, 0.2).rotate(t * 0.5, X)"),
        ("beat", "f = sphere(1).scale(1 + 0.1 * sin(2 * pi * t))"),
        (
            "morph",
            "a = sphere(1, (0, 0, 3))\nb = box(1.5, (0, 0, 3))\nw = 2 + t\nf = transition_linear(a, b, (0, 0, w - 1), (0, 0, w + 1))",
        ),
        (
            "scroll",
            "f = text('HI', 1).extrude(0.2).translate((-t, 0, 0))",
        ),
        (
            "smooth",
            "f = union(sphere(1), sphere(1, (1.5, 0, 0)), k=0.3 + 0.2 * sin(t))",
        ),
    ];
    let pts: Vec<[f64; 3]> = (0..40)
        .map(|i| {
            let a = f64::from(i) * 0.37;
            [
                2.0 * a.cos(),
                1.5 * (a * 1.3).sin(),
                3.0 + 0.8 * (a * 0.7).cos(),
            ]
        })
        .collect();
    for (name, source) in programs {
        let shape = compile(source);
        assert!(shape.motion.dynamic, "{name} should be dynamic");
        assert_eq!(
            (shape.motion.period_s, shape.motion.duration_s),
            (None, None)
        );
        let moved = pts
            .iter()
            .any(|p| (shape.tape.eval_t(*p, 0.0) - shape.tape.eval_t(*p, 1.25)).abs() > 1e-3);
        assert!(moved, "{name} does not move between t = 0 and t = 1.25");
        assert_jit_matches(name, &shape.tape, &pts);
    }
    // The orbit's centre is where the program says, at its own time.
    let orbit = compile(programs[0].1);
    for t in TIMES {
        let centre = [2.0 * t.cos(), 2.0 * t.sin(), 3.0];
        assert!((orbit.tape.eval_t(centre, t) + 1.0).abs() < 1e-12);
    }
}

/// A program's own `t` shadows the time: such programs stay static.
#[test]
fn a_program_that_binds_t_is_static() {
    for source in [
        "t = 2\nf = sphere(t)",
        "def g(t):\n    return sphere(t)\nf = g(1)",
        "s = [sphere(t) for t in [1, 2]]\nf = s[1]",
        "f = sphere(1).translate((0, 0, ease.in_out_quad(0.5)))",
    ] {
        let shape = compile(source);
        assert!(!shape.motion.dynamic, "{source}");
        assert!(!shape.tape.reads_time(), "{source}");
    }
}

/// A static program's graph has no time node: the time's input is made only on first use, so
/// node numbering (and hence operand order and the tape) is what it was before `t` existed.
/// (`shapes.rs` snapshots every library shape's node and instruction counts and values.)
#[test]
fn static_programs_make_no_time_node() {
    assert!(
        compile("f = sphere(1 + 0 * t)")
            .tape
            .to_string()
            .contains("input t")
    );
    for (name, source) in flock_stdlib::SHAPES {
        let shape = compile(source);
        assert!(!shape.motion.dynamic, "{name}");
        assert!(!shape.tape.to_string().contains("input t"), "{name}");
    }
}

#[test]
fn period_and_duration_are_read_and_validated() {
    let shape = compile("period = 4\nduration = 20.5\nf = sphere(1).rotate(2 * pi * t / period)");
    assert_eq!(shape.motion.period_s, Some(4.0));
    assert_eq!(shape.motion.duration_s, Some(20.5));
    assert!(shape.motion.dynamic);
    for (source, found) in [
        ("period = 0\nf = sphere(1)", "`0`"),
        ("period = -2\nf = sphere(1)", "`-2`"),
        ("duration = (1, 2)\nf = sphere(1)", "tuple"),
        ("duration = 'long'\nf = sphere(1)", "a string"),
        ("period = 2 + t\nf = sphere(1)", "changes with `t`"),
    ] {
        let errors = match flock_stdlib::compile(source, "bad.flock") {
            Ok(_) => panic!("{source} compiled"),
            Err(e) => e,
        };
        assert_eq!(errors[0].code, codes::BAD_TIMING, "{source}");
        assert!(
            errors[0].message.contains(found),
            "{source}: {}",
            errors[0].message
        );
        // The error points at the value.
        let span = errors[0].span;
        let at = &source[span.start as usize..span.end as usize];
        assert!(
            source.lines().next().is_some_and(|l| l.ends_with(at)),
            "{source}: {at}"
        );
    }
}

/// A branch on the time cannot be decided while compiling, and the message says it is the
/// time, not the point.
#[test]
fn a_branch_on_t_is_an_error_that_names_t() {
    let errors = match flock_stdlib::compile(
        "if t > 1:\n    f = sphere(1)\nelse:\n    f = box(1)",
        "b.flock",
    ) {
        Ok(_) => panic!("a branch on t compiled"),
        Err(e) => e,
    };
    assert_eq!(errors[0].code, codes::POINT_BRANCH);
    assert!(
        errors[0].message.contains("the time `t`"),
        "{}",
        errors[0].message
    );
}
