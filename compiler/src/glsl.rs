//! GLSL ES 3.00 from a [`Tape`]: the distance function for a fragment shader.
//!
//! [`emit`] writes a function `float flock_sdf(vec3 p)` that computes what the interpreter
//! ([`Tape::eval`]) computes, in the GPU's `f32`, and the few helpers it calls. A shader
//! includes the text anywhere at global scope (for example to ray-march the shape):
//!
//! ```
//! use flock_compiler::ir::{Axis, BinaryOp, Graph, UnaryOp};
//!
//! let mut g = Graph::new();
//! let x = g.input(Axis::X);
//! let half = g.constant(0.5);
//! let d = g.binary(BinaryOp::Sub, x, half);
//! let root = g.unary(UnaryOp::Abs, d);
//! let glsl = flock_compiler::glsl::emit(&g.tape(root)).unwrap();
//! assert!(glsl.contains("float flock_sdf(vec3 p) {"));
//! assert!(glsl.contains("float v2 = v0 - 0.5;"));
//! assert!(glsl.contains("return v3;"));
//! ```
//!
//! A shape that moves (its program reads the time `t`) reads it from `uniform float flock_t`,
//! which the emitted text declares; a shader that does not set it sees the shape at `t = 0`.
//!
//! # Form
//! One statement per instruction, named after its tape slot (`float v12 = ...;` is `$12` of
//! `flockc compile --emit ir`); constants are written into the statements that use them. The
//! text starts with `precision highp float;`: a distance in `mediump` would be useless, and a
//! fragment shader has no default float precision. That statement applies to the rest of the
//! including shader as well.
//!
//! # Semantics and tolerance
//! The operations follow [`crate::ir::eval_unary`] and [`crate::ir::eval_binary`]: Python's
//! floored modulo (NaN for a zero divisor), rounding half to even (`roundEven`), comparisons
//! and logic giving `1.0` or `0.0`, `select` on `c != 0`, and `min`/`max` returning their first
//! operand on ties. Where GLSL leaves a case undefined and the interpreter does not (`sqrt`
//! and `log` of negatives, `log 0`, `asin`/`acos` outside `[-1, 1]`, `atan(0, 0)`, `pow` of
//! negative bases, zeros and ones), a helper gives the interpreter's answer explicitly.
//!
//! GLSL ES 3.00 does not require NaNs or infinities: on implementations that have them (IEEE
//! GPUs, SwiftShader), NaN propagates through `min`/`max` as in the interpreter; on
//! others, points where the interpreter gives NaN or an infinity get unspecified values. The
//! constants are rounded to `f32` once, as the JIT's `f32` kernels round them.
//!
//! Values differ from the interpreter's `f64` by `f32` rounding, like the JIT's `f32` kernels,
//! plus the GPU's accuracy for the built-ins it calls: GLSL ES 3.00 (section 4.5.1) allows
//! 2.5 ulp for division, 3 ulp for `exp`/`log`, `pow` inherited from `exp2(y log2 x)`, and
//! leaves the trigonometric functions to the implementation. Vulkan's bound for `sin`/`cos` is
//! `2^-11` absolute, and SwiftShader's are off by about `1e-4` (`sin(-1.2071414)` by `9.6e-5`),
//! so `sin`, `cos` and `tan` are not the built-ins: they use the JIT's method (Cody-Waite
//! reduction, Cephes polynomials), within `1e-7` of `libm` for `|x| <= 1000`; so do `asin`
//! and `acos` (SwiftShader's `acos` is off by `7e-5`). `atan`, `exp` and `log` are the
//! built-ins, with NaN and the domain edges handled around them (SwiftShader's `exp(NaN)`,
//! `pow(x, NaN)` and `atan(y, NaN)` are not NaN). Compilers may also contract `a * b + c`
//! into a fused multiply-add.
//!
//! Each operation is checked in Chromium on signed zeros, halves, infinities, NaN and the
//! domain edges: the exact ones (arithmetic but division, `min`/`max`, rounding, comparisons,
//! logic, `select`) agree bit for bit with the interpreter rounded to `f32`, the others within
//! `1e-6` relative (measured at most `3.6e-7`, `pow`) of it or of the JIT's `f32` kernel.
//!
//! Measured in Chromium's WebGL2 on SwiftShader (`tests/tests/glsl.rs`, 643 points on each of
//! the 59 library shapes): every distance within `1.8e-4` m of the interpreter's (the worst
//! where a square root of a cancelling sum of squares meets `f32`, on a shape's axis, as for
//! the JIT), and 79 % bit for bit the JIT's `f32` kernel. The test's bound is the JIT's:
//! `1e-3` m everywhere and `1e-5` m (plus `1e-6` relative) at 95 % of the points.

use std::fmt::Write as _;

use crate::ir::{Axis, BinaryOp, Tape, TapeOp, UnaryOp};

/// Why a tape cannot be written as GLSL.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum GlslError {
    /// The tape has no instruction, so there is no result to return.
    #[error("the tape is empty: there is no distance to return")]
    EmptyTape,
    /// An instruction reads a slot that is not computed before it.
    #[error("instruction ${at} reads ${operand}, which is not computed before it")]
    ForwardOperand {
        /// The slot of the instruction.
        at: usize,
        /// The slot it reads.
        operand: u32,
    },
}

/// The helpers, each emitted only when an instruction needs it, in this order (later helpers
/// may call earlier ones).
#[derive(Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Debug)]
enum Helper {
    Nan,
    Inf,
    Min,
    Max,
    Sqrt,
    Exp,
    Ln,
    AsinCore,
    Asin,
    Acos,
    Atan2,
    Pow,
    Mod,
    Sign,
    SinCos,
    Tan,
}

impl Helper {
    const ALL: [Helper; 16] = [
        Helper::Nan,
        Helper::Inf,
        Helper::Min,
        Helper::Max,
        Helper::Sqrt,
        Helper::Exp,
        Helper::Ln,
        Helper::AsinCore,
        Helper::Asin,
        Helper::Acos,
        Helper::Atan2,
        Helper::Pow,
        Helper::Mod,
        Helper::Sign,
        Helper::SinCos,
        Helper::Tan,
    ];

    /// The helpers this one calls.
    fn needs(self) -> &'static [Helper] {
        match self {
            Helper::Nan | Helper::Inf | Helper::Min | Helper::Max | Helper::Atan2 => &[],
            Helper::Exp | Helper::AsinCore => &[],
            Helper::Sqrt | Helper::Mod => &[Helper::Nan],
            Helper::Asin | Helper::Acos => &[Helper::Nan, Helper::AsinCore],
            Helper::Ln | Helper::Pow => &[Helper::Nan, Helper::Inf],
            Helper::Sign | Helper::SinCos => &[],
            Helper::Tan => &[Helper::SinCos],
        }
    }

    /// The GLSL definition. Helpers may only call helpers listed before them in [`Helper::ALL`].
    fn source(self) -> &'static str {
        match self {
            Helper::Nan => {
                "// A quiet NaN, for the cases where the interpreter gives one.\n\
                 float flock_nan() { return uintBitsToFloat(0x7fc00000u); }\n"
            }
            Helper::Inf => "float flock_inf() { return uintBitsToFloat(0x7f800000u); }\n",
            Helper::Min => {
                "// min and max propagate NaN and return the first operand on ties.\n\
                 float flock_min(float a, float b) { return isnan(a) || isnan(b) ? a + b : (b < a ? b : a); }\n"
            }
            Helper::Max => {
                "float flock_max(float a, float b) { return isnan(a) || isnan(b) ? a + b : (a < b ? b : a); }\n"
            }
            Helper::Sqrt => {
                "float flock_sqrt(float a) { return a < 0.0 ? flock_nan() : sqrt(a); }\n"
            }
            Helper::Ln => {
                "float flock_ln(float a) {\n    \
                     return a > 0.0 ? log(a) : (a == 0.0 ? -flock_inf() : flock_nan());\n\
                 }\n"
            }
            Helper::Exp => {
                "// SwiftShader's exp(NaN) is inf.\n\
                 float flock_exp(float a) { return isnan(a) ? a : exp(a); }\n"
            }
            Helper::AsinCore => {
                "// asin and acos by the JIT's method (jit/math.rs, Cephes): SwiftShader's acos is off\n\
                 // by 7e-5. For a = |x| <= 0.5 this is asin a; above, asin sqrt((1 - a) / 2).\n\
                 float flock_asin_core(float a) {\n    \
                     bool big = a > 0.5;\n    \
                     float z = big ? (1.0 - a) * 0.5 : a * a;\n    \
                     float s = big ? sqrt(z) : a;\n    \
                     float q = (((4.21632e-2 * z + 2.4181312e-2) * z + 4.5470025e-2) * z + 7.4953005e-2) * z + 0.16666752;\n    \
                     return s * z * q + s;\n\
                 }\n"
            }
            Helper::Asin => {
                "float flock_asin(float x) {\n    \
                     if (abs(x) > 1.0) return flock_nan();\n    \
                     float r = flock_asin_core(abs(x));\n    \
                     r = abs(x) > 0.5 ? 1.5707964 - (r + r) : r;\n    \
                     return (floatBitsToUint(x) >> 31) != 0u ? -r : r;\n\
                 }\n"
            }
            Helper::Acos => {
                "float flock_acos(float x) {\n    \
                     if (abs(x) > 1.0) return flock_nan();\n    \
                     float r = flock_asin_core(abs(x));\n    \
                     bool negative = (floatBitsToUint(x) >> 31) != 0u;\n    \
                     if (abs(x) > 0.5) return x < 0.0 ? 3.1415927 - (r + r) : r + r;\n    \
                     return 1.5707964 - (negative ? -r : r);\n\
                 }\n"
            }
            Helper::Atan2 => {
                "// atan2(y, x) with libm's signed zeros: GLSL leaves atan(0, 0) undefined, and\n\
                 // SwiftShader's atan(-0.0, 1.0) is pi. A zero y gives 0 or pi by the sign of x.\n\
                 float flock_atan2(float y, float x) {\n    \
                     if (isnan(x) || isnan(y)) return x + y;\n    \
                     if (y != 0.0) return atan(y, x);\n    \
                     float r = (floatBitsToUint(x) >> 31) != 0u ? 3.1415927 : 0.0;\n    \
                     return (floatBitsToUint(y) >> 31) != 0u ? -r : r;\n\
                 }\n"
            }
            Helper::Pow => {
                "// a^b by libm's rules (negative bases with integer exponents, zeros, ones), where\n\
                 // GLSL's pow is undefined for a < 0 and for a == 0 with b <= 0.\n\
                 float flock_pow(float a, float b) {\n    \
                     if (b == 0.0 || a == 1.0 || (abs(a) == 1.0 && isinf(b))) return 1.0;\n    \
                     if (isnan(a) || isnan(b)) return a + b;\n    \
                     float m = a == 0.0 ? (b < 0.0 ? flock_inf() : (b > 0.0 ? 0.0 : b)) : pow(abs(a), b);\n    \
                     if ((floatBitsToUint(a) >> 31) == 0u || isnan(a)) return m;\n    \
                     if (floor(b) != b) return a < 0.0 && !isinf(a) ? flock_nan() : m;\n    \
                     return floor(b * 0.5) != b * 0.5 ? -m : m;\n\
                 }\n"
            }
            Helper::Mod => {
                "// Python's floored modulo: the result has the sign of b; NaN when b == 0.\n\
                 float flock_mod(float a, float b) { return b == 0.0 ? flock_nan() : a - b * floor(a / b); }\n"
            }
            Helper::SinCos => {
                "// (sin x, cos x) by the JIT's f32 method (jit/math.rs): Cody-Waite reduction by pi/2\n\
                 // and Cephes' polynomials, within 1e-7 of libm for |x| <= 1000. GPU built-ins may be\n\
                 // off by 2^-11 (Vulkan's bound; SwiftShader's by about 1e-4).\n\
                 vec2 flock_sincos(float x) {\n    \
                     float j = roundEven(x * 0.63661975);\n    \
                     float r = j * (-1.5703125) + x;\n    \
                     r = j * (-4.837513e-4) + r;\n    \
                     r = j * (-7.54979e-8) + r;\n    \
                     float z = r * r;\n    \
                     float s = r * z * ((-1.9515296e-4 * z + 8.332161e-3) * z - 0.16666655) + r;\n    \
                     float c = z * z * ((2.4433157e-5 * z - 1.3887316e-3) * z + 4.1666646e-2) + (z * -0.5 + 1.0);\n    \
                     float q = j - 4.0 * floor(j * 0.25);\n    \
                     vec2 sc = q == 1.0 || q == 3.0 ? vec2(c, -s) : vec2(s, c);\n    \
                     return q >= 2.0 ? -sc : sc;\n\
                 }\n"
            }
            Helper::Tan => {
                "float flock_tan(float x) { vec2 sc = flock_sincos(x); return sc.x / sc.y; }\n"
            }
            Helper::Sign => {
                "// -1, 0 (positive, for either zero) or 1; NaN stays NaN.\n\
                 float flock_sign(float a) { return a > 0.0 ? 1.0 : (a < 0.0 ? -1.0 : (isnan(a) ? a : 0.0)); }\n"
            }
        }
    }
}

/// The GLSL ES 3.00 source of `float flock_sdf(vec3 p)` computing `tape`, with the helpers it
/// calls; see the [module docs](self) for its form and accuracy.
///
/// # Errors
/// [`GlslError`] if the tape is empty or reads a slot before computing it (tapes from
/// [`crate::ir::Graph::tape`] never do).
pub fn emit(tape: &Tape) -> Result<String, GlslError> {
    if tape.ops.is_empty() {
        return Err(GlslError::EmptyTape);
    }
    let mut used = [false; Helper::ALL.len()];
    let mut timed = false;
    let mut body = String::new();
    for (at, op) in tape.ops.iter().enumerate() {
        let read = |s: u32| -> Result<String, GlslError> {
            match tape.ops.get(s as usize) {
                Some(_) if (s as usize) >= at => Err(GlslError::ForwardOperand { at, operand: s }),
                None => Err(GlslError::ForwardOperand { at, operand: s }),
                Some(TapeOp::Const(c)) => Ok(literal(*c)),
                Some(_) => Ok(format!("v{s}")),
            }
        };
        let (expr, helper) = match *op {
            // Constants are written where they are used.
            TapeOp::Const(_) if at + 1 < tape.ops.len() => continue,
            TapeOp::Const(c) => (literal(c), None),
            TapeOp::Input(axis) => (
                match axis {
                    Axis::X => "p.x",
                    Axis::Y => "p.y",
                    Axis::Z => "p.z",
                    Axis::T => {
                        timed = true;
                        "flock_t"
                    }
                }
                .to_string(),
                None,
            ),
            TapeOp::Unary(op, a) => unary(op, &read(a)?),
            TapeOp::Binary(op, a, b) => binary(op, &read(a)?, &read(b)?),
            TapeOp::Select(c, a, b) => (
                format!("{} != 0.0 ? {} : {}", read(c)?, read(a)?, read(b)?),
                None,
            ),
        };
        if let Some(h) = helper {
            used[h as usize] = true;
        }
        // Writing to a `String` cannot fail.
        let _ = writeln!(body, "    float v{at} = {expr};");
    }
    // Helpers of helpers: `needs` only points to earlier helpers, so one backward pass closes.
    for h in Helper::ALL.iter().rev() {
        if used[*h as usize] {
            for n in h.needs() {
                used[*n as usize] = true;
            }
        }
    }
    let mut out = String::from(
        "// Generated by flockc from a Flock shape (GLSL ES 3.00). Distances in metres.\n\
         precision highp float;\n\n",
    );
    for h in Helper::ALL {
        if used[h as usize] {
            out.push_str(h.source());
        }
    }
    if used.iter().any(|&u| u) {
        out.push('\n');
    }
    if timed {
        out.push_str("// The time t, in seconds since the shape began (0 unless the shader sets it).\nuniform float flock_t;\n\n");
    }
    out.push_str("float flock_sdf(vec3 p) {\n");
    out.push_str(&body);
    let _ = writeln!(out, "    return v{};\n}}", tape.ops.len() - 1);
    Ok(out)
}

/// A unary operation on the GLSL expression `a`, and the helper it calls.
fn unary(op: UnaryOp, a: &str) -> (String, Option<Helper>) {
    let call = |f: &str| format!("{f}({a})");
    match op {
        UnaryOp::Neg => (format!("-{a}"), None),
        UnaryOp::Abs => (call("abs"), None),
        UnaryOp::Sqrt => (call("flock_sqrt"), Some(Helper::Sqrt)),
        UnaryOp::Square => (format!("{a} * {a}"), None),
        UnaryOp::Sin => (format!("flock_sincos({a}).x"), Some(Helper::SinCos)),
        UnaryOp::Cos => (format!("flock_sincos({a}).y"), Some(Helper::SinCos)),
        UnaryOp::Tan => (call("flock_tan"), Some(Helper::Tan)),
        UnaryOp::Asin => (call("flock_asin"), Some(Helper::Asin)),
        UnaryOp::Acos => (call("flock_acos"), Some(Helper::Acos)),
        UnaryOp::Atan => (call("atan"), None),
        UnaryOp::Exp => (call("flock_exp"), Some(Helper::Exp)),
        UnaryOp::Ln => (call("flock_ln"), Some(Helper::Ln)),
        UnaryOp::Floor => (call("floor"), None),
        UnaryOp::Ceil => (call("ceil"), None),
        UnaryOp::Round => (call("roundEven"), None),
        UnaryOp::Sign => (call("flock_sign"), Some(Helper::Sign)),
        UnaryOp::Not => (format!("float({a} == 0.0)"), None),
    }
}

/// A binary operation on the GLSL expressions `a` and `b`, and the helper it calls.
fn binary(op: BinaryOp, a: &str, b: &str) -> (String, Option<Helper>) {
    let infix = |o: &str| (format!("{a} {o} {b}"), None);
    let call = |f: &str, h: Helper| (format!("{f}({a}, {b})"), Some(h));
    let test = |o: &str| (format!("float({a} {o} {b})"), None);
    match op {
        BinaryOp::Add => infix("+"),
        BinaryOp::Sub => infix("-"),
        BinaryOp::Mul => infix("*"),
        BinaryOp::Div => infix("/"),
        BinaryOp::Min => call("flock_min", Helper::Min),
        BinaryOp::Max => call("flock_max", Helper::Max),
        BinaryOp::Atan2 => call("flock_atan2", Helper::Atan2),
        BinaryOp::Pow => call("flock_pow", Helper::Pow),
        BinaryOp::Mod => call("flock_mod", Helper::Mod),
        BinaryOp::Lt => test("<"),
        BinaryOp::Le => test("<="),
        BinaryOp::Eq => test("=="),
        BinaryOp::Ne => test("!="),
        BinaryOp::And => (format!("float({a} != 0.0 && {b} != 0.0)"), None),
        BinaryOp::Or => (format!("float({a} != 0.0 || {b} != 0.0)"), None),
    }
}

/// A constant as a GLSL expression of the same `f32` value.
///
/// Finite values are the shortest decimal that reads back as the `f32` (Rust's `{:?}` of
/// `f32`, which always has a `.` or an exponent, as a GLSL float literal must). A negative one
/// is parenthesised so that it can follow any operator. NaN, the infinities (including `f64`
/// constants beyond the `f32` range) and `-0.0` have no literal, and are written by their bits.
fn literal(c: f64) -> String {
    let v = c as f32;
    if v.is_nan() {
        return "uintBitsToFloat(0x7fc00000u)".to_string();
    }
    if v.is_infinite() || (v == 0.0 && v.is_sign_negative()) {
        return format!("uintBitsToFloat(0x{:08x}u)", v.to_bits());
    }
    if v < 0.0 {
        format!("({v:?})")
    } else {
        format!("{v:?}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ir::Graph;

    #[test]
    fn literals_are_glsl_float_literals_of_the_f32_value() {
        assert_eq!(literal(0.5), "0.5");
        assert_eq!(literal(2.0), "2.0");
        assert_eq!(literal(-0.25), "(-0.25)");
        assert_eq!(literal(1e-7), "1e-7");
        assert_eq!(literal(1e30), "1e30");
        assert_eq!(literal(1e300), "uintBitsToFloat(0x7f800000u)");
        assert_eq!(literal(-1e300), "uintBitsToFloat(0xff800000u)");
        assert_eq!(literal(f64::NAN), "uintBitsToFloat(0x7fc00000u)");
        assert_eq!(literal(-0.0), "uintBitsToFloat(0x80000000u)");
        // The shortest decimal of the f32 rounding of 0.1 (f64), which reads back exactly.
        let text = literal(0.1);
        assert_eq!(text.parse::<f32>(), Ok(0.1f64 as f32));
        assert_eq!(literal(f64::from(f32::MAX)), "3.4028235e38");
    }

    #[test]
    fn a_moving_shape_reads_the_time_from_a_uniform_and_a_static_one_declares_none() {
        let mut g = Graph::new();
        let x = g.input(Axis::X);
        let t = g.input(Axis::T);
        let moving = g.binary(BinaryOp::Sub, x, t);
        let timed = emit(&g.tape(moving)).unwrap_or_default();
        assert!(timed.contains("uniform float flock_t;"), "{timed}");
        assert!(
            timed.contains("float v2 = v0 - v1;") && timed.contains("= flock_t;"),
            "{timed}"
        );
        let still = emit(&g.tape(x)).unwrap_or_default();
        assert!(!still.contains("flock_t"), "{still}");
    }

    #[test]
    fn only_the_helpers_in_use_are_emitted_with_their_dependencies() {
        let mut g = Graph::new();
        let x = g.input(Axis::X);
        let y = g.input(Axis::Y);
        let m = g.binary(BinaryOp::Min, x, y);
        let plain = emit(&g.tape(m)).unwrap_or_default();
        assert!(plain.contains("float flock_min("), "{plain}");
        assert!(!plain.contains("flock_nan"), "{plain}");
        assert!(!plain.contains("flock_max"), "{plain}");
        let l = g.unary(UnaryOp::Ln, m);
        let with_ln = emit(&g.tape(l)).unwrap_or_default();
        for f in ["flock_min", "flock_ln", "flock_nan", "flock_inf"] {
            assert!(with_ln.contains(&format!("float {f}(")), "{f} in {with_ln}");
        }
        // Definitions come before their first use.
        let def = |f: &str| with_ln.find(&format!("float {f}(")).unwrap_or(usize::MAX);
        assert!(def("flock_nan") < def("flock_ln") && def("flock_ln") < def("flock_sdf"));
    }

    /// The order of [`Helper::ALL`] is the order of definition, so a helper may only call the
    /// helpers it lists in `needs`, and those must come before it.
    #[test]
    fn helpers_call_only_earlier_helpers_they_declare() {
        let name = |h: Helper| {
            let src = h.source();
            let start = src.find("flock_").unwrap_or(0);
            let end = src[start..].find('(').map_or(src.len(), |i| start + i);
            src[start..end].to_string()
        };
        for (i, h) in Helper::ALL.iter().enumerate() {
            assert_eq!(*h as usize, i, "{h:?} is out of place in ALL");
            let own = name(*h);
            for (j, other) in Helper::ALL.iter().enumerate() {
                let called = h.source().contains(&format!("{}(", name(*other)));
                if name(*other) != own && called {
                    assert!(
                        h.needs().contains(other),
                        "{h:?} calls {other:?} undeclared"
                    );
                    assert!(j < i, "{h:?} calls {other:?}, defined after it");
                }
            }
        }
    }

    #[test]
    fn statements_follow_the_tape_slots_with_constants_inlined() {
        let mut g = Graph::new();
        let x = g.input(Axis::X);
        let z = g.input(Axis::Z);
        let k = g.constant(-3.0);
        let m = g.binary(BinaryOp::Mod, x, k);
        let c = g.binary(BinaryOp::Lt, m, z);
        let s = g.select(c, x, z);
        let text = emit(&g.tape(s)).unwrap_or_default();
        let body: Vec<&str> = text
            .lines()
            .skip_while(|l| !l.starts_with("float flock_sdf"))
            .collect();
        assert_eq!(
            body,
            [
                "float flock_sdf(vec3 p) {",
                "    float v0 = p.x;",
                "    float v1 = p.z;",
                "    float v3 = flock_mod(v0, (-3.0));",
                "    float v4 = float(v3 < v1);",
                "    float v5 = v4 != 0.0 ? v0 : v1;",
                "    return v5;",
                "}",
            ]
        );
    }

    #[test]
    fn a_constant_shape_returns_its_literal() {
        let mut g = Graph::new();
        let k = g.constant(1e300);
        let text = emit(&g.tape(k)).unwrap_or_default();
        assert!(
            text.contains("float v0 = uintBitsToFloat(0x7f800000u);\n    return v0;"),
            "{text}"
        );
    }

    #[test]
    fn malformed_tapes_are_errors() {
        assert_eq!(emit(&Tape::default()), Err(GlslError::EmptyTape));
        let forward = Tape {
            ops: vec![TapeOp::Input(Axis::X), TapeOp::Binary(BinaryOp::Add, 0, 1)],
        };
        assert_eq!(
            emit(&forward),
            Err(GlslError::ForwardOperand { at: 1, operand: 1 })
        );
        let missing = Tape {
            ops: vec![TapeOp::Unary(UnaryOp::Neg, 7)],
        };
        assert_eq!(
            emit(&missing),
            Err(GlslError::ForwardOperand { at: 0, operand: 7 })
        );
    }
}
