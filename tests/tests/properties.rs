//! Property tests: random valid programs compile and evaluate without panicking, formatting is
//! idempotent and keeps the meaning, and random text never panics the compiler.

use proptest::prelude::*;

fn num() -> impl Strategy<Value = String> {
    (1u32..300).prop_map(|n| format!("{:.2}", n as f64 / 100.0))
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
        (num(), num()).prop_map(|(r, h)| format!("rounded_cylinder({r}, 0.05, {h})")),
        num().prop_map(|r| format!("octahedron({r})")),
        num().prop_map(|h| format!("pyramid({h})")),
        (num(), num()).prop_map(|(r, h)| format!("circle({r}).extrude({h})")),
        num().prop_map(|r| format!("hexagon({r}).revolve(1)")),
        Just("text('Arial', 'Hi').extrude(0.1)".to_string()),
    ]
}

fn shape() -> impl Strategy<Value = String> {
    primitive().prop_recursive(4, 24, 2, |inner| {
        prop_oneof![
            (inner.clone(), inner.clone()).prop_map(|(a, b)| format!("({a} | {b})")),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| format!("({a} & {b})")),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| format!("({a} - {b})")),
            (inner.clone(), inner.clone(), num())
                .prop_map(|(a, b, k)| format!("union({a}, {b}, k={k})")),
            (inner.clone(), vec3()).prop_map(|(a, v)| format!("{a}.translate({v})")),
            (inner.clone(), num()).prop_map(|(a, s)| format!("{a}.scale({s})")),
            (inner.clone(), num(), vec3()).prop_map(|(a, t, v)| format!("{a}.rotate({t}, {v})")),
            (inner.clone(), vec3()).prop_map(|(a, v)| format!("{a}.orient({v})")),
            (inner.clone(), num()).prop_map(|(a, k)| format!("{a}.twist({k})")),
            (inner.clone(), num()).prop_map(|(a, r)| format!("{a}.shell({r})")),
            (inner.clone(), 2u32..6).prop_map(|(a, n)| format!("{a}.circular_array({n}, 1)")),
            (inner, num()).prop_map(|(a, r)| format!("{a}.repeat({r}, 2)")),
        ]
    })
}

fn point() -> impl Strategy<Value = [f64; 3]> {
    (-3.0f64..3.0, -3.0f64..3.0, -3.0f64..3.0).prop_map(|(x, y, z)| [x, y, z])
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 128, .. ProptestConfig::default() })]

    #[test]
    fn random_programs_evaluate(s in shape(), pts in proptest::collection::vec(point(), 8)) {
        let src = format!("from sdf import *\nf = {s}\n");
        let compiled = flock_stdlib::compile(&src, "p.flock");
        prop_assert!(compiled.is_ok(), "{src}: {:?}", compiled.err());
        let compiled = compiled.unwrap();
        for p in pts {
            let (d, g) = compiled.tape.eval_grad(p);
            prop_assert!(!d.is_nan(), "{src} at {p:?}: {d}");
            let _ = g;
        }
    }

    #[test]
    fn formatting_is_idempotent_and_keeps_meaning(s in shape(), p in point()) {
        let src = format!("from sdf import *\nc = 0.5  # a comment\n\n\nf    =   {s}\n# trailing\n");
        let program = flock_grammar::parse(&src).expect("parses");
        let once = flock_grammar::format_program(&program);
        let twice = flock_grammar::format_source(&once).expect("formatted output parses");
        prop_assert_eq!(&once, &twice);
        prop_assert!(once.contains("# a comment") && once.contains("# trailing"));
        let a = flock_stdlib::compile(&src, "a").expect("compiles").tape.eval(p);
        let b = flock_stdlib::compile(&once, "b").expect("compiles").tape.eval(p);
        prop_assert!(a == b || (a.is_nan() && b.is_nan()), "{a} != {b}");
    }

    #[test]
    fn random_text_never_panics(src in "\\PC{0,200}") {
        let _ = flock_stdlib::compile(&src, "r.flock");
    }

    #[test]
    fn random_token_soup_never_panics(tokens in proptest::collection::vec(prop_oneof![
        Just("sphere"), Just("("), Just(")"), Just("["), Just("]"), Just(","), Just("1"), Just("-"), Just("|"),
        Just("f"), Just("="), Just("\n"), Just("    "), Just("def"), Just(":"), Just("for"), Just("in"), Just("range"),
        Just("if"), Just("else"), Just("lambda"), Just("."), Just("k"), Just("*"), Just("**"), Just("'"), Just("#"),
        Just("return"), Just("x"), Just("p"), Just("@sdf3"), Just("None"), Just("and"), Just("not"),
    ], 0..60)) {
        let src: String = tokens.join(" ");
        let _ = flock_stdlib::compile(&src, "t.flock");
        if let Some(formatted) = flock_grammar::format_source(&src) {
            prop_assert_eq!(flock_grammar::format_source(&formatted), Some(formatted.clone()), "fmt not idempotent for {:?}", src);
        }
    }
}
