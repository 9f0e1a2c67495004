//! Fuzzes the whole front end on arbitrary UTF-8 text:
//! parse -> format (must re-parse and be idempotent) -> compile under tight limits ->
//! evaluate the tape (value and gradient) at fixed points -> render diagnostics.
//! Nothing here may panic, overflow the stack or hang.
#![no_main]

use flock_compiler::{Limits, SourceFile, diag};
use libfuzzer_sys::fuzz_target;

const POINTS: [[f64; 3]; 5] = [
    [0.0, 0.0, 0.0],
    [0.3, -0.7, 1.2],
    [1.0, 1.0, 1.0],
    [-2.5, 0.25, -4.0],
    [100.0, -50.0, 3.0],
];

fuzz_target!(|data: &[u8]| {
    let Ok(src) = std::str::from_utf8(data) else {
        return;
    };

    // Round trip through the pretty-printer.
    if let Ok(program) = flock_grammar::parse(src) {
        let once = flock_grammar::format_program(&program);
        let reparsed = match flock_grammar::parse(&once) {
            Ok(p) => p,
            Err(errs) => panic!(
                "formatted program does not parse again\n--- source ---\n{src}\n--- formatted ---\n{once}\n--- errors ---\n{errs:?}"
            ),
        };
        let twice = flock_grammar::format_program(&reparsed);
        assert_eq!(
            once, twice,
            "format_program is not idempotent\n--- source ---\n{src}"
        );
    }

    // Compile with small limits so every run stays fast.
    let limits = Limits {
        max_steps: 200_000,
        max_graph_nodes: 50_000,
        max_loop_iterations: 10_000,
        ..Default::default()
    };
    let file = SourceFile::new("f", src);
    match flock_stdlib::compile_with_limits(src, "fuzz.flock", &limits) {
        Ok(shape) => {
            for p in POINTS {
                let _ = shape.tape.eval(p);
                let _ = shape.tape.eval_grad(p);
            }
            let _ = diag::render(&shape.diagnostics, &file, false);
        }
        Err(diags) => {
            let _ = diag::render(&diags, &file, false);
        }
    }
});
