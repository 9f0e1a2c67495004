//! Flock's primitives and operators, written in Flock, and the shape library.
//!
//! The standard library is Flock source (`src/prelude/*.flock`), loaded into every compilation:
//! the compiler core knows only arithmetic and math functions. What Flock cannot express (text
//! from fonts) is native Rust in this crate. The shape library is `shapes/*.flock`.
//!
//! ```
//! let shape = flock_stdlib::compile("f = sphere(1) & box(1.5)", "demo.flock").unwrap();
//! let d = shape.tape.eval([0.0, 0.0, 0.0]);
//! assert!((d + 0.75).abs() < 1e-12);
//! ```
#![deny(missing_docs)]

use std::sync::OnceLock;

use flock_compiler::{CompiledShape, Diagnostic, Limits, Prelude};

/// The Flock source of each standard-library module: (name, namespace, source).
pub const MODULES: &[(&str, Option<&str>, &str)] = &[
    ("ease", Some("ease"), include_str!("prelude/ease.flock")),
    ("dn", None, include_str!("prelude/dn.flock")),
    ("d2", None, include_str!("prelude/d2.flock")),
    ("d3", None, include_str!("prelude/d3.flock")),
];

/// The standard library, parsed once per process.
///
/// # Panics
/// Panics if the standard library itself fails to parse, which the crate's tests rule out.
pub fn prelude() -> &'static Prelude {
    static PRELUDE: OnceLock<Prelude> = OnceLock::new();
    PRELUDE.get_or_init(|| {
        let modules = MODULES.iter().map(|(n, ns, src)| (n.to_string(), ns.map(str::to_string), src.to_string())).collect();
        match Prelude::with_natives(modules, Vec::new()) {
            Ok(p) => p,
            Err(msg) => panic!("the Flock standard library does not parse: {msg}"),
        }
    })
}

/// Compiles a program with the standard library and the default limits.
pub fn compile(source: &str, file: &str) -> Result<CompiledShape, Vec<Diagnostic>> {
    flock_compiler::compile(source, file, prelude())
}

/// Compiles a program with the standard library under explicit limits.
pub fn compile_with_limits(source: &str, file: &str, limits: &Limits) -> Result<CompiledShape, Vec<Diagnostic>> {
    flock_compiler::compile_with_limits(source, file, prelude(), limits)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn eval(src: &str, p: [f64; 3]) -> f64 {
        match compile(src, "t.flock") {
            Ok(s) => s.tape.eval(p),
            Err(d) => panic!("{src}: {d:#?}"),
        }
    }

    #[test]
    fn prelude_loads() {
        assert!(prelude().interp(Limits::default()).is_ok());
    }

    #[test]
    fn readme_example() {
        let src = "from sdf import *\nf = sphere(1) & box(1.5)\nc = cylinder(0.5)\nf -= c.orient(X) | c.orient(Y) | c.orient(Z)\nf.save('out.stl')\n";
        assert!((eval(src, [0.0, 0.0, 0.0]) - 0.5).abs() < 1e-12);
        assert!((eval(src, [0.75, 0.75, 0.75]) - 0.35355339059327373).abs() < 1e-6);
    }
}
