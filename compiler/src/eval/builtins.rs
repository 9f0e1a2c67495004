//! The core built-ins: Python's (`len`, `range`, `min`, `abs`, ...), the math functions on
//! numbers and vectors, the `math` and `numpy` modules as LLMs use them, the fogleman/sdf
//! decorators, and shape methods (`.k`, `.save`). Primitives and operators live in the standard
//! library, written in Flock.

use std::cell::RefCell;
use std::collections::HashMap;
use std::rc::Rc;

use flock_grammar::Span;

use super::Interp;
use super::ops::{dot, map_values, vector_of};
use crate::error::codes;
use crate::ir::{BinaryOp, UnaryOp};
use crate::value::*;
use crate::{EvalError, bail};

/// The closest candidate to `name` by edit distance, if one is close enough to suggest.
///
/// ```
/// let s = flock_compiler::eval::suggest("spher", ["sphere", "box", "torus"].into_iter());
/// assert_eq!(s.as_deref(), Some("sphere"));
/// ```
pub fn suggest<'a>(name: &str, candidates: impl Iterator<Item = &'a str>) -> Option<String> {
    let mut best: Option<(f64, &str)> = None;
    for c in candidates {
        if c.starts_with('_') && !name.starts_with('_') {
            continue;
        }
        let score = strsim::jaro_winkler(&name.to_lowercase(), &c.to_lowercase());
        let close = strsim::levenshtein(name, c) <= 2 && name.len() > 2;
        if (score >= 0.85 || close) && best.is_none_or(|(s, _)| score > s) {
            best = Some((score, c));
        }
    }
    best.map(|(_, c)| c.to_string())
}

/// Hints for names LLMs reach for that fogleman/sdf does not have.
pub(crate) fn unknown_name_hint(name: &str) -> Option<String> {
    Some(match name {
        "cube" => "fogleman/sdf has no `cube`: use `box(size)`, e.g. `box(1)`".into(),
        "cone" => "use `capped_cone(a, b, ra, rb)`, e.g. `capped_cone(ORIGIN, Z, 0.5, 0)`, or `rounded_cone(r1, r2, h)`".into(),
        "cuboid" | "rectangle3d" => "use `box((width, depth, height))`".into(),
        "prism" | "triangle" => "make a 2D outline (`polygon`, `equilateral_triangle`) and `.extrude(h)` it".into(),
        "square" => "use `rectangle(size)` in 2D or `box(size)` in 3D".into(),
        "union_all" | "unite" => "use `union(a, b, ...)` or `union(*shapes)`".into(),
        "subtract" | "difference_of" => "use `a - b` or `difference(a, b)`".into(),
        "move" | "translated" | "shift" => "use `s.translate((x, y, z))`".into(),
        "rotated" | "rotate_x" | "rotate_y" | "rotate_z" => "use `s.rotate(angle, vector)`, e.g. `s.rotate(pi / 2, X)`".into(),
        "scaled" | "resize" => "use `s.scale(factor)`".into(),
        "open" | "exec" | "eval" | "input" | "__import__" | "compile" | "globals" | "locals" | "getattr" | "setattr" => {
            format!("`{name}` is not available: Flock programs cannot run code, read files or use the network")
        }
        "inf" | "nan" => "infinite or NaN numbers are not allowed in shape programs".into(),
        _ => return None,
    })
}

/// Hints for the common wrong-argument-count slips.
pub(crate) fn extra_argument_hint(name: &str, _given: usize) -> Option<String> {
    Some(match name {
        "cylinder" => "`cylinder(radius)` is infinite along Z; for a finite one use `capped_cylinder(a, b, radius)`, e.g. `capped_cylinder(-Z, Z, 0.5)`".into(),
        "sphere" => "`sphere(radius, center)`: put a sphere elsewhere with `center=(x, y, z)` or `.translate(...)`".into(),
        "torus" => "`torus(r1, r2)` lies in the XY plane; turn it with `.rotate(...)` or `.orient(...)`".into(),
        "box" => "`box(size, center)`: give the three sizes as one tuple, `box((w, d, h))`".into(),
        "plane" => "`plane(normal, point)`".into(),
        _ => return None,
    })
}

/// Hints for arguments of the wrong type.
pub(crate) fn argument_hint(name: &str, param: &str, value: &Value) -> Option<String> {
    let len = vector_of(value).map(|v| v.len());
    Some(match (name, param, len) {
        ("sphere", "radius", Some(3)) => {
            "to place a sphere use `sphere(r, center=(x, y, z))` or `.translate((x, y, z))`".into()
        }
        (_, _, Some(4)) => "a 3-vector has three numbers, `(x, y, z)`".into(),
        (_, _, Some(2)) if param.contains("offset") || param == "center" => {
            "a 3D position needs three numbers, `(x, y, z)`".into()
        }
        _ => return None,
    })
}

fn nf(name: &'static str, func: NativeFn) -> Value {
    Value::Native(Native { name, func })
}

fn module(name: &str, members: Vec<(&str, Value)>) -> Value {
    Value::Module(Rc::new(Module {
        name: name.to_string(),
        members: RefCell::new(
            members
                .into_iter()
                .map(|(k, v)| (k.to_string(), v))
                .collect::<HashMap<_, _>>(),
        ),
    }))
}

macro_rules! unary_fn {
    ($name:ident, $op:expr, $label:expr) => {
        fn $name(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
            let (v, span) = one_arg(interp, args, $label)?;
            map_values(interp, &v, |i, n| i.num_unary_op($op, n, span)).map_err(|e| at(e, span))
        }
    };
}

fn at(mut e: EvalError, span: Span) -> EvalError {
    if e.span.is_detached() {
        e.span = span;
    }
    e
}

unary_fn!(f_sqrt, UnaryOp::Sqrt, "sqrt");
unary_fn!(f_sin, UnaryOp::Sin, "sin");
unary_fn!(f_cos, UnaryOp::Cos, "cos");
unary_fn!(f_tan, UnaryOp::Tan, "tan");
unary_fn!(f_asin, UnaryOp::Asin, "asin");
unary_fn!(f_acos, UnaryOp::Acos, "acos");
unary_fn!(f_atan, UnaryOp::Atan, "atan");
unary_fn!(f_exp, UnaryOp::Exp, "exp");
unary_fn!(f_log, UnaryOp::Ln, "log");
unary_fn!(f_floor, UnaryOp::Floor, "floor");
unary_fn!(f_ceil, UnaryOp::Ceil, "ceil");
unary_fn!(f_sign, UnaryOp::Sign, "sign");
unary_fn!(f_abs, UnaryOp::Abs, "abs");

fn one_arg(interp: &Interp, args: &mut Args, name: &str) -> Result<(Value, Span), EvalError> {
    args.keyword
        .retain(|(k, _, _)| k != "out" && k != "axis" && k != "keepdims");
    if args.positional.len() != 1 || !args.keyword.is_empty() {
        return Err(interp.error(
            codes::ARITY,
            format!(
                "`{name}` takes one argument, {} given",
                args.positional.len() + args.keyword.len()
            ),
            args.span,
        ));
    }
    Ok(args.positional[0].clone())
}

fn n_args(interp: &Interp, args: &Args, name: &str, n: usize) -> Result<(), EvalError> {
    if args.positional.len() != n {
        return Err(interp.error(
            codes::ARITY,
            format!(
                "`{name}` takes {n} arguments, {} given",
                args.positional.len()
            ),
            args.span,
        ));
    }
    Ok(())
}

fn num_arg(interp: &Interp, v: &Value, span: Span, name: &str) -> Result<Num, EvalError> {
    match v {
        Value::Num(n) => Ok(*n),
        Value::Bool(b) => Ok(Num::Int(i64::from(*b))),
        other => Err(interp.error(
            codes::ARG_TYPE,
            format!("`{name}` expects a number, found a {}", other.type_name()),
            span,
        )),
    }
}

fn int_arg(interp: &Interp, v: &Value, span: Span, name: &str) -> Result<i64, EvalError> {
    match v {
        Value::Num(Num::Int(i)) => Ok(*i),
        Value::Bool(b) => Ok(i64::from(*b)),
        Value::Num(Num::Float(f)) if f.fract() == 0.0 && f.abs() < 9e15 => Ok(*f as i64),
        Value::Num(Num::Sym(_)) => Err(interp.error(
            codes::ARG_TYPE,
            format!("`{name}` needs a number known while compiling, but this depends on the point"),
            span,
        )),
        other => Err(interp.error(
            codes::ARG_TYPE,
            format!("`{name}` expects an integer, found a {}", other.type_name()),
            span,
        )),
    }
}

/// Applies a binary number operation elementwise, broadcasting a number against a vector.
fn broadcast2(
    interp: &mut Interp,
    op: BinaryOp,
    a: &Value,
    b: &Value,
    span: Span,
) -> Result<Value, EvalError> {
    super::ops::binary_values_op(interp, op, a, b, span)
}

fn f_atan2(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    n_args(interp, args, "atan2", 2)?;
    let (a, b) = (args.positional[0].0.clone(), args.positional[1].0.clone());
    broadcast2(interp, BinaryOp::Atan2, &a, &b, args.span)
}

fn f_pow(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    n_args(interp, args, "pow", 2)?;
    let (a, b) = (args.positional[0].0.clone(), args.positional[1].0.clone());
    broadcast2(interp, BinaryOp::Pow, &a, &b, args.span)
}

fn f_mod(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    n_args(interp, args, "mod", 2)?;
    let (a, b) = (args.positional[0].0.clone(), args.positional[1].0.clone());
    broadcast2(interp, BinaryOp::Mod, &a, &b, args.span)
}

fn f_hypot(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    let values: Vec<Value> = args.positional.iter().map(|(v, _)| v.clone()).collect();
    let mut acc = Value::Num(Num::Int(0));
    for v in values {
        let sq = broadcast2(interp, BinaryOp::Mul, &v, &v, args.span)?;
        acc = broadcast2(interp, BinaryOp::Add, &acc, &sq, args.span)?;
    }
    map_values(interp, &acc, |i, n| {
        i.num_unary_op(UnaryOp::Sqrt, n, args.span)
    })
}

/// `min`/`max`: of several numbers or vectors (elementwise), or of one sequence.
fn min_max(
    interp: &mut Interp,
    args: &mut Args,
    op: BinaryOp,
    name: &str,
) -> Result<Value, EvalError> {
    args.keyword.retain(|(k, _, _)| k != "axis");
    let values: Vec<Value> = if args.positional.len() == 1 {
        let (v, span) = args.positional[0].clone();
        match v.items() {
            Some(items) => items,
            None => {
                return Err(interp.error(
                    codes::ARITY,
                    format!("`{name}` of one number: give two or more values, or a list"),
                    span,
                ));
            }
        }
    } else {
        args.positional.iter().map(|(v, _)| v.clone()).collect()
    };
    let Some((first, rest)) = values.split_first() else {
        bail!(codes::ARITY, args.span, "`{}` of nothing", name);
    };
    let mut acc = first.clone();
    for v in rest {
        acc = broadcast2(interp, op, &acc, v, args.span)?;
    }
    Ok(acc)
}

fn f_min(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    min_max(interp, args, BinaryOp::Min, "min")
}

fn f_max(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    min_max(interp, args, BinaryOp::Max, "max")
}

fn f_clamp(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    n_args(interp, args, "clamp", 3)?;
    let (x, lo, hi) = (
        args.positional[0].0.clone(),
        args.positional[1].0.clone(),
        args.positional[2].0.clone(),
    );
    let m = broadcast2(interp, BinaryOp::Min, &x, &hi, args.span)?;
    broadcast2(interp, BinaryOp::Max, &m, &lo, args.span)
}

fn f_where(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    n_args(interp, args, "where", 3)?;
    let span = args.span;
    let (c, a, b) = (
        args.positional[0].0.clone(),
        args.positional[1].0.clone(),
        args.positional[2].0.clone(),
    );
    let pick = |interp: &mut Interp, c: &Value, a: &Value, b: &Value| -> Result<Value, EvalError> {
        match c {
            Value::Bool(true) => return Ok(a.clone()),
            Value::Bool(false) => return Ok(b.clone()),
            _ => {}
        }
        let cn = num_arg(interp, c, span, "where")?;
        let (an, bn) = (
            num_arg(interp, a, span, "where")?,
            num_arg(interp, b, span, "where")?,
        );
        if let Some(k) = cn.known() {
            return Ok(Value::Num(if k != 0.0 { an } else { bn }));
        }
        let (cn, an, bn) = (interp.node_of(cn), interp.node_of(an), interp.node_of(bn));
        Ok(Value::Num(Num::Sym(interp.graph.select(cn, an, bn))))
    };
    match (vector_of(&a), vector_of(&b)) {
        (Some(av), Some(bv)) if av.len() == bv.len() => {
            let cs: Vec<Value> = match vector_of(&c) {
                Some(cv) if cv.len() == av.len() => cv.into_iter().map(Value::Num).collect(),
                _ => vec![c.clone(); av.len()],
            };
            let mut out = Vec::new();
            for ((cv, x), y) in cs.iter().zip(av).zip(bv) {
                out.push(pick(interp, cv, &Value::Num(x), &Value::Num(y))?);
            }
            Ok(Value::tuple(out))
        }
        _ => pick(interp, &c, &a, &b),
    }
}

fn vec_arg(interp: &Interp, v: &Value, span: Span, name: &str) -> Result<Vec<Num>, EvalError> {
    vector_of(v).ok_or_else(|| {
        interp.error(
            codes::ARG_TYPE,
            format!("`{name}` expects a vector, found a {}", v.type_name()),
            span,
        )
    })
}

fn f_length(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    let (v, span) = one_arg(interp, args, "length")?;
    if let Value::Num(n) = v {
        return Ok(Value::Num(interp.num_unary_op(UnaryOp::Abs, n, span)?));
    }
    let vec = vec_arg(interp, &v, span, "length")?;
    let d = dot(interp, &vec, &vec, span)?;
    Ok(Value::Num(interp.num_unary_op(UnaryOp::Sqrt, d, span)?))
}

fn f_dot(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    n_args(interp, args, "dot", 2)?;
    let a = vec_arg(interp, &args.positional[0].0, args.positional[0].1, "dot")?;
    let b = vec_arg(interp, &args.positional[1].0, args.positional[1].1, "dot")?;
    Ok(Value::Num(dot(interp, &a, &b, args.span)?))
}

fn f_cross(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    n_args(interp, args, "cross", 2)?;
    let a = vec_arg(interp, &args.positional[0].0, args.positional[0].1, "cross")?;
    let b = vec_arg(interp, &args.positional[1].0, args.positional[1].1, "cross")?;
    let span = args.span;
    if a.len() != 3 || b.len() != 3 {
        bail!(codes::ARG_TYPE, span, "`cross` needs two 3-vectors");
    }
    let mut out = Vec::new();
    for (i, j) in [(1, 2), (2, 0), (0, 1)] {
        let p = interp.num_binary(BinaryOp::Mul, a[i], b[j], span)?;
        let q = interp.num_binary(BinaryOp::Mul, a[j], b[i], span)?;
        out.push(Value::Num(interp.num_binary(BinaryOp::Sub, p, q, span)?));
    }
    Ok(Value::tuple(out))
}

fn f_normalize(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    let (v, span) = one_arg(interp, args, "normalize")?;
    let vec = vec_arg(interp, &v, span, "normalize")?;
    let d = dot(interp, &vec, &vec, span)?;
    if d.known() == Some(0.0) {
        bail!(codes::ARITH, span, "cannot normalize the zero vector"; help = "give a direction with a non-zero length");
    }
    let len = interp.num_unary_op(UnaryOp::Sqrt, d, span)?;
    let out = vec
        .into_iter()
        .map(|x| {
            interp
                .num_binary(BinaryOp::Div, x, len, span)
                .map(Value::Num)
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Value::tuple(out))
}

fn f_mix(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    n_args(interp, args, "mix", 3)?;
    let (a, b, t) = (
        args.positional[0].0.clone(),
        args.positional[1].0.clone(),
        args.positional[2].0.clone(),
    );
    let span = args.span;
    let d = broadcast2(interp, BinaryOp::Sub, &b, &a, span)?;
    let m = broadcast2(interp, BinaryOp::Mul, &d, &t, span)?;
    broadcast2(interp, BinaryOp::Add, &a, &m, span)
}

fn f_radians(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    let (v, span) = one_arg(interp, args, "radians")?;
    broadcast2(
        interp,
        BinaryOp::Mul,
        &v,
        &Value::float(std::f64::consts::PI / 180.0),
        span,
    )
}

fn f_degrees(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    let (v, span) = one_arg(interp, args, "degrees")?;
    broadcast2(
        interp,
        BinaryOp::Mul,
        &v,
        &Value::float(180.0 / std::f64::consts::PI),
        span,
    )
}

fn f_round(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    let span = args.span;
    match args.positional.len() {
        1 => {
            let v = args.positional[0].0.clone();
            map_values(interp, &v, |i, n| i.num_unary_op(UnaryOp::Round, n, span))
        }
        2 => {
            let digits = int_arg(interp, &args.positional[1].0, args.positional[1].1, "round")?
                .clamp(-300, 300);
            let x = num_arg(interp, &args.positional[0].0, args.positional[0].1, "round")?;
            let scale = Num::Float(10f64.powi(digits as i32));
            let m = interp.num_binary(BinaryOp::Mul, x, scale, span)?;
            let r = interp.num_unary_op(UnaryOp::Round, m, span)?;
            let r = match r {
                Num::Int(i) => Num::Float(i as f64),
                other => other,
            };
            Ok(Value::Num(interp.num_binary(
                BinaryOp::Div,
                r,
                scale,
                span,
            )?))
        }
        _ => bail!(codes::ARITY, span, "`round` takes one or two arguments"),
    }
}

fn f_len(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    let (v, span) = one_arg(interp, args, "len")?;
    match &v {
        Value::Str(s) => Ok(Value::Num(Num::Int(s.chars().count() as i64))),
        other => match other.items() {
            Some(items) => Ok(Value::Num(Num::Int(items.len() as i64))),
            None => Err(interp.error(
                codes::ARG_TYPE,
                format!("a {} has no length", v.type_name()),
                span,
            )),
        },
    }
}

fn f_range(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    let span = args.span;
    let ints: Vec<i64> = args
        .positional
        .iter()
        .map(|(v, s)| int_arg(interp, v, *s, "range"))
        .collect::<Result<_, _>>()?;
    let (start, stop, step) = match ints.as_slice() {
        [stop] => (0, *stop, 1),
        [start, stop] => (*start, *stop, 1),
        [start, stop, step] => (*start, *stop, *step),
        _ => bail!(codes::ARITY, span, "`range` takes one to three integers"),
    };
    if step == 0 {
        bail!(codes::ARITH, span, "`range` step cannot be zero");
    }
    let (span_len, stride) = if step > 0 {
        ((stop - start).max(0), step)
    } else {
        ((start - stop).max(0), -step)
    };
    let count = span_len / stride + i64::from(span_len % stride != 0);
    if count as u64 > interp.limits.max_loop_iterations as u64 {
        bail!(codes::LIMIT, span, "`range` of {} numbers is over the loop limit of {}", count, interp.limits.max_loop_iterations;
            help = "Flock programs must finish quickly; a drone show rarely needs more than a few hundred parts");
    }
    let out = (0..count)
        .map(|i| Value::Num(Num::Int(start + i * step)))
        .collect();
    Ok(Value::List(Rc::new(RefCell::new(out))))
}

fn f_sum(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    let span = args.span;
    let Some((seq, sspan)) = args.positional.first().cloned() else {
        bail!(codes::ARITY, span, "`sum` takes a list");
    };
    let items = interp.iter_value(&seq, sspan)?;
    if items.iter().all(|v| matches!(v, Value::Shape(_))) && !items.is_empty() {
        let mut acc = items[0].clone();
        for v in &items[1..] {
            acc = super::ops::binary_values(
                interp,
                flock_grammar::ast::BinOp::BitOr,
                &acc,
                v,
                span,
                false,
            )?;
        }
        return Ok(acc);
    }
    let mut acc = args
        .positional
        .get(1)
        .map_or(Value::Num(Num::Int(0)), |(v, _)| v.clone());
    for v in &items {
        acc = super::ops::binary_values(
            interp,
            flock_grammar::ast::BinOp::Add,
            &acc,
            v,
            span,
            false,
        )?;
    }
    Ok(acc)
}

fn f_enumerate(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    let Some((seq, sspan)) = args.positional.first().cloned() else {
        bail!(codes::ARITY, args.span, "`enumerate` takes a list");
    };
    let start = match args.positional.get(1) {
        Some((v, s)) => int_arg(interp, v, *s, "enumerate")?,
        None => 0,
    };
    let items = interp.iter_value(&seq, sspan)?;
    let out = items
        .into_iter()
        .enumerate()
        .map(|(i, v)| Value::tuple(vec![Value::Num(Num::Int(start + i as i64)), v]))
        .collect();
    Ok(Value::List(Rc::new(RefCell::new(out))))
}

fn f_zip(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    let lists: Vec<Vec<Value>> = args
        .positional
        .clone()
        .iter()
        .map(|(v, s)| interp.iter_value(v, *s))
        .collect::<Result<_, _>>()?;
    let n = lists.iter().map(Vec::len).min().unwrap_or(0);
    let out = (0..n)
        .map(|i| Value::tuple(lists.iter().map(|l| l[i].clone()).collect()))
        .collect();
    Ok(Value::List(Rc::new(RefCell::new(out))))
}

fn f_reversed(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    let (v, span) = one_arg(interp, args, "reversed")?;
    let mut items = interp.iter_value(&v, span)?;
    items.reverse();
    Ok(Value::List(Rc::new(RefCell::new(items))))
}

fn f_list(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    if args.positional.is_empty() {
        return Ok(Value::List(Rc::new(RefCell::new(Vec::new()))));
    }
    let (v, span) = one_arg(interp, args, "list")?;
    Ok(Value::List(Rc::new(RefCell::new(
        interp.iter_value(&v, span)?,
    ))))
}

fn f_tuple(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    if args.positional.is_empty() {
        return Ok(Value::tuple(Vec::new()));
    }
    let (v, span) = one_arg(interp, args, "tuple")?;
    Ok(Value::tuple(interp.iter_value(&v, span)?))
}

fn f_array(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    args.keyword.retain(|(k, _, _)| k != "dtype");
    let (v, span) = one_arg(interp, args, "array")?;
    match v {
        Value::Num(_) => Ok(v),
        other => Ok(Value::tuple(interp.iter_value(&other, span)?)),
    }
}

fn f_float(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    let (v, span) = one_arg(interp, args, "float")?;
    match v {
        Value::Num(Num::Int(i)) => Ok(Value::float(i as f64)),
        Value::Num(_) => Ok(v),
        Value::Bool(b) => Ok(Value::float(f64::from(u8::from(b)))),
        Value::Str(s) => match s.trim().parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(Value::float(x)),
            Ok(_) => Err(interp
                .error(
                    codes::ARITH,
                    "infinite or NaN numbers are not allowed",
                    span,
                )
                .help("shape programs use finite sizes in metres")),
            Err(_) => Err(interp.error(codes::ARG_TYPE, format!("`{s}` is not a number"), span)),
        },
        other => Err(interp.error(
            codes::ARG_TYPE,
            format!("cannot convert a {} to a number", other.type_name()),
            span,
        )),
    }
}

fn f_int(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    let (v, span) = one_arg(interp, args, "int")?;
    match v {
        Value::Num(Num::Float(f)) if f.abs() < 9e15 => Ok(Value::Num(Num::Int(f.trunc() as i64))),
        Value::Num(Num::Int(_)) => Ok(v),
        Value::Bool(b) => Ok(Value::Num(Num::Int(i64::from(b)))),
        Value::Str(s) => s
            .trim()
            .parse::<i64>()
            .map(|i| Value::Num(Num::Int(i)))
            .map_err(|_| interp.error(codes::ARG_TYPE, format!("`{s}` is not an integer"), span)),
        other => Err(interp.error(
            codes::ARG_TYPE,
            format!("cannot convert a {} to an integer", other.type_name()),
            span,
        )),
    }
}

fn f_str(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    let (v, _) = one_arg(interp, args, "str")?;
    Ok(Value::str(&match v {
        Value::Str(s) => s.to_string(),
        Value::Num(Num::Int(i)) => i.to_string(),
        Value::Num(Num::Float(f)) => format!("{f:?}"),
        other => format!("{other:?}"),
    }))
}

fn f_bool(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    let (v, span) = one_arg(interp, args, "bool")?;
    Ok(Value::Bool(interp.truthy(&v, span)?))
}

fn f_any_all(interp: &mut Interp, args: &mut Args, all: bool) -> Result<Value, EvalError> {
    let (v, span) = one_arg(interp, args, if all { "all" } else { "any" })?;
    let items = interp.iter_value(&v, span)?;
    for item in &items {
        let t = interp.truthy(item, span)?;
        if t != all {
            return Ok(Value::Bool(!all));
        }
    }
    Ok(Value::Bool(all))
}

fn f_any(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    f_any_all(interp, args, false)
}

fn f_all(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    f_any_all(interp, args, true)
}

fn f_print(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    interp.diagnostics.push(
        crate::Diagnostic::warning(
            codes::W_NO_EFFECT,
            "`print` has no effect in Flock",
            args.span,
        )
        .with_help("Flock programs have no output besides their shape; remove the call"),
    );
    Ok(Value::None)
}

fn logical(
    interp: &mut Interp,
    args: &mut Args,
    op: BinaryOp,
    name: &str,
) -> Result<Value, EvalError> {
    let span = args.span;
    let values: Vec<Value> = args.positional.iter().map(|(v, _)| v.clone()).collect();
    let Some((first, rest)) = values.split_first() else {
        bail!(
            codes::ARITY,
            span,
            "`{}` takes two or more conditions",
            name
        );
    };
    let truth = |interp: &mut Interp, v: &Value| -> Result<Num, EvalError> {
        match v {
            Value::Bool(b) => Ok(Num::Int(i64::from(*b))),
            Value::Num(n) => Ok(*n),
            other => Err(interp.error(
                codes::ARG_TYPE,
                format!("`{name}` expects conditions, found a {}", other.type_name()),
                span,
            )),
        }
    };
    let mut acc = truth(interp, first)?;
    for v in rest {
        let n = truth(interp, v)?;
        acc = interp.num_binary(op, acc, n, span)?;
    }
    Ok(match acc {
        Num::Sym(_) => Value::Num(acc),
        known => Value::Bool(known.known().is_some_and(|x| x != 0.0)),
    })
}

fn f_logical_and(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    logical(interp, args, BinaryOp::And, "logical_and")
}

fn f_logical_or(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    logical(interp, args, BinaryOp::Or, "logical_or")
}

fn f_logical_not(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    let (v, span) = one_arg(interp, args, "logical_not")?;
    match v {
        Value::Bool(b) => Ok(Value::Bool(!b)),
        Value::Num(n) => match interp.num_unary_op(UnaryOp::Not, n, span)? {
            Num::Sym(id) => Ok(Value::Num(Num::Sym(id))),
            known => Ok(Value::Bool(known.known().is_some_and(|x| x != 0.0))),
        },
        other => Err(interp.error(
            codes::ARG_TYPE,
            format!(
                "`logical_not` expects a condition, found a {}",
                other.type_name()
            ),
            span,
        )),
    }
}

/// `fail(message)`: the standard library's way to reject arguments with a clear message.
fn f_fail(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    let msg = match args.positional.first() {
        Some((Value::Str(s), _)) => s.to_string(),
        _ => "invalid arguments".to_string(),
    };
    let mut e = interp.error(codes::ARG_TYPE, msg, args.span);
    e.foreign = true;
    Err(e)
}

/// `_is_number(v)`: whether `v` is a number (for the standard library's argument handling).
fn f_is_number(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    n_args(interp, args, "_is_number", 1)?;
    Ok(Value::Bool(matches!(
        args.positional[0].0,
        Value::Num(_) | Value::Bool(_)
    )))
}

/// `_is_known(v)`: whether `v` is a number known while compiling, not one that depends on
/// the point or the time (the standard library skips its compile-time special cases, such as
/// exact zeros of a rotation, for the others).
fn f_is_known(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    n_args(interp, args, "_is_known", 1)?;
    Ok(Value::Bool(match &args.positional[0].0 {
        Value::Num(n) => n.known().is_some(),
        Value::Bool(_) => true,
        _ => false,
    }))
}

/// `_check_scale(factors)`: the standard library's `scale` calls it with its per-axis factors;
/// a factor that is zero or negative (known at compile time) gets warning `W0204` at the user's
/// call: a negative factor turns the shape inside out (its distance changes sign), a zero one
/// flattens it to nothing. Returns `None`.
fn f_check_scale(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    let (v, span) = one_arg(interp, args, "_check_scale")?;
    let factors: Vec<Option<f64>> = match &v {
        Value::Tuple(items) => items
            .iter()
            .map(|x| match x {
                Value::Num(n) => n.known(),
                _ => None,
            })
            .collect(),
        _ => Vec::new(),
    };
    let shown: Vec<String> = factors
        .iter()
        .map(|f| f.map_or_else(|| "?".to_string(), |f| format!("{f}")))
        .collect();
    let shown = format!("(({}))", shown.join(", "));
    let negative = factors.iter().any(|f| f.is_some_and(|f| f < 0.0));
    let zero = factors.iter().any(|f| f == &Some(0.0));
    if negative || zero {
        let (message, help) = if negative {
            (
                format!(
                    "`scale{shown}` turns the shape inside out: a negative factor reflects the point but not the distance, so inside becomes outside and the shape is unbounded"
                ),
                "to reflect a shape use `mirror`: `s.mirror(Y)` is the reflection alone, `s | s.mirror(Y)` keeps both; use positive factors in `scale`",
            )
        } else {
            (
                format!("`scale{shown}` flattens the shape: a zero factor divides by zero"),
                "use a small positive factor, or leave that axis at 1",
            )
        };
        let at = interp.user_span(span);
        interp
            .diagnostics
            .push(crate::Diagnostic::warning(codes::W_INSIDE_OUT, message, at).with_help(help));
    }
    Ok(Value::None)
}

/// `save(path, shape)` and `shape.save(path, ...)`: marks the program's result; writes nothing.
fn f_save(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    let shape = args
        .positional
        .iter()
        .find(|(v, _)| matches!(v, Value::Shape(_)))
        .cloned();
    match shape {
        Some((v, _)) => {
            interp.mark_saved(v, args.span);
            Ok(Value::None)
        }
        None => Err(interp
            .error(codes::ARG_TYPE, "`save` needs a shape", args.span)
            .help("call it on the shape: `f.save('out.stl')`")),
    }
}

fn f_noop_method(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    interp.diagnostics.push(
        crate::Diagnostic::warning(
            codes::W_NO_EFFECT,
            format!("`{}` has no effect in Flock", args.callee),
            args.span,
        )
        .with_help("use `flockc mesh` or `flockc render` to see the shape"),
    );
    Ok(Value::None)
}

/// `shape.k(r)`: a copy of the shape carrying smoothing radius `r` (fogleman/sdf mutates the
/// shape instead; see docs/language.md).
fn f_k(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    let span = args.span;
    let Some((Value::Shape(s), _)) = args.positional.first().cloned() else {
        bail!(
            codes::ARG_TYPE,
            span,
            "`k` is a method of shapes: `s.k(0.1)`"
        );
    };
    let k = match args
        .positional
        .get(1)
        .map(|(v, s)| (v.clone(), *s))
        .or_else(|| {
            args.keyword
                .iter()
                .find(|(n, _, _)| n == "k")
                .map(|(_, v, s)| (v.clone(), *s))
        }) {
        None | Some((Value::None, _)) => None,
        Some((v, vs)) => match num_arg(interp, &v, vs, "k")? {
            Num::Sym(id) if !interp.graph.reads_point(id) => Some(Num::Sym(id)),
            n => match n.known() {
                Some(x) if x.is_finite() && x >= 0.0 => Some(Num::Float(x)),
                Some(_) => bail!(
                    codes::ARG_TYPE,
                    vs,
                    "the smoothing radius must be a number of at least 0"
                ),
                None => bail!(
                    codes::ARG_TYPE,
                    vs,
                    "the smoothing radius must be known while compiling, not depend on the point";
                    help = "a radius that changes with time is fine: `s.k(0.2 + 0.1 * sin(t))`"
                ),
            },
        },
    };
    Ok(Value::Shape(Rc::new(Shape {
        dim: s.dim,
        func: s.func.clone(),
        k,
        span: s.span,
    })))
}

fn f_append(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    let span = args.span;
    let Some((Value::List(list), _)) = args.positional.first().cloned() else {
        bail!(codes::ARG_TYPE, span, "`append` is a method of lists");
    };
    for (v, _) in args.positional.iter().skip(1) {
        list.borrow_mut().push(v.clone());
    }
    if list.borrow().len() > interp.limits.max_loop_iterations {
        bail!(
            codes::LIMIT,
            span,
            "the list grew past {} items",
            interp.limits.max_loop_iterations
        );
    }
    Ok(Value::None)
}

fn f_extend(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    let span = args.span;
    let (Some((Value::List(list), _)), Some((other, ospan))) = (
        args.positional.first().cloned(),
        args.positional.get(1).cloned(),
    ) else {
        bail!(
            codes::ARG_TYPE,
            span,
            "`extend` is a method of lists and takes a list"
        );
    };
    let items = interp.iter_value(&other, ospan)?;
    list.borrow_mut().extend(items);
    Ok(Value::None)
}

/// Converts a value to the kind a standard-library annotation names, if it is one.
pub(crate) fn conform(_interp: &mut Interp, kind: &str, v: &Value) -> Option<Value> {
    let vec_len = |n: usize| {
        vector_of(v)
            .filter(|x| x.len() == n)
            .map(|x| Value::tuple(x.into_iter().map(Value::Num).collect()))
    };
    match kind {
        "any" => Some(v.clone()),
        "float" => match v {
            Value::Num(_) => Some(v.clone()),
            Value::Bool(b) => Some(Value::Num(Num::Int(i64::from(*b)))),
            _ => None,
        },
        "int" => match v {
            Value::Num(Num::Int(_)) => Some(v.clone()),
            Value::Num(Num::Float(f)) if f.fract() == 0.0 && f.abs() < 9e15 => {
                Some(Value::Num(Num::Int(*f as i64)))
            }
            _ => None,
        },
        "vec2" => vec_len(2),
        "vec3" => vec_len(3),
        "vec4" => vec_len(4),
        "shape" => matches!(v, Value::Shape(_)).then(|| v.clone()),
        "shape2" => matches!(v, Value::Shape(s) if s.dim == 2).then(|| v.clone()),
        "shape3" => matches!(v, Value::Shape(s) if s.dim == 3).then(|| v.clone()),
        "ease" => v.is_callable().then(|| v.clone()),
        "str" => matches!(v, Value::Str(_)).then(|| v.clone()),
        "bool" => matches!(v, Value::Bool(_)).then(|| v.clone()),
        "None" => matches!(v, Value::None).then(|| Value::None),
        "points2" => {
            let items = v.items()?;
            let pts: Option<Vec<Value>> = items
                .iter()
                .map(|p| {
                    vector_of(p)
                        .filter(|x| x.len() == 2)
                        .map(|x| Value::tuple(x.into_iter().map(Value::Num).collect()))
                })
                .collect();
            pts.filter(|p| p.len() >= 3).map(Value::tuple)
        }
        "shapes" => {
            let items = v.items()?;
            items
                .iter()
                .all(|s| matches!(s, Value::Shape(_)))
                .then(|| Value::tuple(items))
        }
        _ => None,
    }
}

const FORBIDDEN_MODULES: &[&str] = &[
    "os",
    "sys",
    "subprocess",
    "socket",
    "requests",
    "urllib",
    "http",
    "pathlib",
    "shutil",
    "io",
    "builtins",
    "importlib",
    "pickle",
    "ctypes",
    "threading",
    "multiprocessing",
    "asyncio",
    "tempfile",
    "glob",
    "json",
    "time",
    "datetime",
];

/// The module value for an import.
pub(crate) fn import_module(
    interp: &mut Interp,
    name: &str,
    span: Span,
) -> Result<Value, EvalError> {
    let name = name.trim_start_matches('.');
    match name {
        "sdf" | "sdf.d3" | "sdf.d2" | "sdf.dn" | "sdf.core" | "sdf.text" | "sdf.util" => Ok(module(name, Vec::new())),
        "sdf.ease" | "ease" => interp.builtin("ease").ok_or_else(|| interp.error(codes::INTERNAL, "the standard library has no `ease`", span)),
        "numpy" | "np" => interp.builtin("np").ok_or_else(|| interp.error(codes::INTERNAL, "no numpy module", span)),
        "math" => interp.builtin("math").ok_or_else(|| interp.error(codes::INTERNAL, "no math module", span)),
        "functools" | "itertools" | "typing" | "__future__" => Ok(module(name, Vec::new())),
        "random" | "numpy.random" => Err(interp.error(codes::UNKNOWN_MODULE, "the `random` module is not available", span).help("Flock programs are deterministic: place parts with a formula or a fixed list of positions")),
        _ => {
            let root = name.split('.').next().unwrap_or(name);
            if FORBIDDEN_MODULES.contains(&root) {
                return Err(interp
                    .error(codes::UNKNOWN_MODULE, format!("module `{name}` is not available"), span)
                    .help("Flock programs cannot read or write files, use the network or run commands; they only describe a shape"));
            }
            Err(interp.error(codes::UNKNOWN_MODULE, format!("unknown module `{name}`"), span).help("Flock knows `sdf` (write `from sdf import *`), `numpy` and `math`"))
        }
    }
}

fn swizzle(v: &Value, name: &str) -> Option<Value> {
    let vec = vector_of(v)?;
    if name.is_empty() || name.len() > 3 {
        return None;
    }
    let mut out = Vec::new();
    for c in name.chars() {
        let i = match c {
            'x' => 0,
            'y' => 1,
            'z' => 2,
            _ => return None,
        };
        out.push(Value::Num(*vec.get(i)?));
    }
    if out.len() == 1 {
        out.pop()
    } else {
        Some(Value::tuple(out))
    }
}

/// `value.name` for every kind of value.
pub(crate) fn get_attr(
    interp: &mut Interp,
    v: &Value,
    name: &str,
    span: Span,
) -> Result<Value, EvalError> {
    match v {
        Value::Module(m) => {
            if let Some(x) = m.members.borrow().get(name) {
                return Ok(x.clone());
            }
            if m.name.starts_with("sdf") {
                let found = match name {
                    "d2" | "d3" | "dn" => Some(module(&format!("sdf.{name}"), Vec::new())),
                    _ => interp.builtin(name),
                };
                if let Some(x) = found {
                    // `sdf.d2.translate` means the 2D operator.
                    if let Value::Overload(list) = &x {
                        let want = if m.name == "sdf.d2" { 2 } else { 3 };
                        if let Some(d) = list.iter().find(|d| d.dims_in.contains(&want)) {
                            return Ok(Value::Decorated(d.clone()));
                        }
                    }
                    if m.name == "sdf.d2"
                        && let Some(x2) = interp.builtin(&format!("{name}2d"))
                    {
                        return Ok(x2);
                    }
                    return Ok(x);
                }
            }
            let members: Vec<String> = m.members.borrow().keys().cloned().collect();
            let mut e = interp.error(
                codes::UNKNOWN_ATTR,
                format!("module `{}` has no `{name}`", m.name),
                span,
            );
            if let Some(s) = suggest(name, members.iter().map(String::as_str)) {
                e = e.help(format!("did you mean `{}.{s}`?", m.name));
            } else if m.name == "math" || m.name == "numpy" {
                e = e.help("see docs/language.md for the math functions Flock supports");
            }
            Err(e)
        }
        Value::Shape(s) => {
            match name {
                "k" => return Ok(Value::Bound(Rc::new(v.clone()), Rc::new(nf("k", f_k)))),
                "_k" => return Ok(s.k.map_or(Value::None, Value::Num)),
                "save" => {
                    return Ok(Value::Bound(
                        Rc::new(v.clone()),
                        Rc::new(nf("save", f_save)),
                    ));
                }
                "generate" | "show_slice" | "sample_slice" => {
                    return Ok(Value::Bound(
                        Rc::new(v.clone()),
                        Rc::new(nf("generate", f_noop_method)),
                    ));
                }
                "dim" => return Ok(Value::Num(Num::Int(i64::from(s.dim)))),
                _ => {}
            }
            if let Some(op) = interp.operator(s.dim, name) {
                return Ok(Value::Bound(
                    Rc::new(v.clone()),
                    Rc::new(Value::Decorated(op)),
                ));
            }
            let other = if s.dim == 2 { 3 } else { 2 };
            let mut e = interp
                .error(
                    codes::UNKNOWN_ATTR,
                    format!("{}D shapes have no method `{name}`", s.dim),
                    span,
                )
                .label("unknown method");
            if interp.operator(other, name).is_some() {
                e = e.help(if s.dim == 3 {
                    format!("`{name}` works on 2D shapes; this shape is 3D")
                } else {
                    format!("`{name}` works on 3D shapes: extrude the 2D shape first, e.g. `.extrude(0.2).{name}(...)`")
                });
            } else if let Some(sug) =
                suggest(name, interp.method_names(s.dim).iter().map(String::as_str))
            {
                e = e.help(format!("did you mean `{sug}`?"));
            } else {
                e = e.help("see docs/language.md for the operators of shapes");
            }
            Err(e)
        }
        Value::List(_) if name == "append" => Ok(Value::Bound(
            Rc::new(v.clone()),
            Rc::new(nf("append", f_append)),
        )),
        Value::List(_) if name == "extend" => Ok(Value::Bound(
            Rc::new(v.clone()),
            Rc::new(nf("extend", f_extend)),
        )),
        Value::Tuple(_) | Value::List(_) => swizzle(v, name).ok_or_else(|| {
            interp
                .error(
                    codes::UNKNOWN_ATTR,
                    format!("a {} has no attribute `{name}`", v.type_name()),
                    span,
                )
                .help("vectors have `.x`, `.y`, `.z` (and `.xy` ...); index with `v[0]`")
        }),
        other => Err(interp.error(
            codes::UNKNOWN_ATTR,
            format!("a {} has no attribute `{name}`", other.type_name()),
            span,
        )),
    }
}

/// Installs the core built-ins.
pub(crate) fn install(interp: &mut Interp) {
    let pi = Value::float(std::f64::consts::PI);
    let common: Vec<(&'static str, Value)> = vec![
        ("sqrt", nf("sqrt", f_sqrt)),
        ("sin", nf("sin", f_sin)),
        ("cos", nf("cos", f_cos)),
        ("tan", nf("tan", f_tan)),
        ("exp", nf("exp", f_exp)),
        ("log", nf("log", f_log)),
        ("floor", nf("floor", f_floor)),
        ("ceil", nf("ceil", f_ceil)),
        ("hypot", nf("hypot", f_hypot)),
        ("radians", nf("radians", f_radians)),
        ("degrees", nf("degrees", f_degrees)),
        ("pi", pi.clone()),
    ];
    for (name, v) in &common {
        interp.define_builtin(name, v.clone());
    }
    let globals: Vec<(&'static str, Value)> = vec![
        ("asin", nf("asin", f_asin)),
        ("acos", nf("acos", f_acos)),
        ("atan", nf("atan", f_atan)),
        ("atan2", nf("atan2", f_atan2)),
        ("sign", nf("sign", f_sign)),
        ("abs", nf("abs", f_abs)),
        ("min", nf("min", f_min)),
        ("max", nf("max", f_max)),
        ("minimum", nf("minimum", f_min)),
        ("maximum", nf("maximum", f_max)),
        ("clamp", nf("clamp", f_clamp)),
        ("clip", nf("clip", f_clamp)),
        ("where", nf("where", f_where)),
        ("length", nf("length", f_length)),
        ("norm", nf("norm", f_length)),
        ("dot", nf("dot", f_dot)),
        ("cross", nf("cross", f_cross)),
        ("normalize", nf("normalize", f_normalize)),
        ("mix", nf("mix", f_mix)),
        ("lerp", nf("lerp", f_mix)),
        ("pow", nf("pow", f_pow)),
        ("round", nf("round", f_round)),
        ("len", nf("len", f_len)),
        ("range", nf("range", f_range)),
        ("sum", nf("sum", f_sum)),
        ("enumerate", nf("enumerate", f_enumerate)),
        ("zip", nf("zip", f_zip)),
        ("reversed", nf("reversed", f_reversed)),
        ("list", nf("list", f_list)),
        ("tuple", nf("tuple", f_tuple)),
        ("float", nf("float", f_float)),
        ("int", nf("int", f_int)),
        ("str", nf("str", f_str)),
        ("bool", nf("bool", f_bool)),
        ("any", nf("any", f_any)),
        ("all", nf("all", f_all)),
        ("print", nf("print", f_print)),
        ("_is_number", nf("_is_number", f_is_number)),
        ("_check_scale", nf("_check_scale", f_check_scale)),
        ("_is_known", nf("_is_known", f_is_known)),
        ("logical_and", nf("logical_and", f_logical_and)),
        ("logical_or", nf("logical_or", f_logical_or)),
        ("logical_not", nf("logical_not", f_logical_not)),
        ("fail", nf("fail", f_fail)),
        ("save", nf("save", f_save)),
        ("tau", Value::float(std::f64::consts::TAU)),
        ("sdf3", Value::Decorator(Decorator::Sdf3)),
        ("sdf2", Value::Decorator(Decorator::Sdf2)),
        ("op3", Value::Decorator(Decorator::Op3)),
        ("op2", Value::Decorator(Decorator::Op2)),
        ("op23", Value::Decorator(Decorator::Op23)),
        ("op32", Value::Decorator(Decorator::Op32)),
    ];
    for (name, v) in &globals {
        interp.define_builtin(name, v.clone());
    }
    let mut math: Vec<(&str, Value)> = common.clone();
    math.extend([
        ("asin", nf("asin", f_asin)),
        ("acos", nf("acos", f_acos)),
        ("atan", nf("atan", f_atan)),
        ("atan2", nf("atan2", f_atan2)),
        ("fabs", nf("fabs", f_abs)),
        ("pow", nf("pow", f_pow)),
        ("fmod", nf("fmod", f_mod)),
        ("copysign", nf("copysign", f_sign)),
        ("e", Value::float(std::f64::consts::E)),
        ("tau", Value::float(std::f64::consts::TAU)),
    ]);
    interp.define_builtin("math", module("math", math));
    let mut np: Vec<(&str, Value)> = common;
    np.extend([
        ("arcsin", nf("arcsin", f_asin)),
        ("arccos", nf("arccos", f_acos)),
        ("arctan", nf("arctan", f_atan)),
        ("arctan2", nf("arctan2", f_atan2)),
        ("abs", nf("abs", f_abs)),
        ("absolute", nf("absolute", f_abs)),
        ("sign", nf("sign", f_sign)),
        ("round", nf("round", f_round)),
        ("minimum", nf("minimum", f_min)),
        ("maximum", nf("maximum", f_max)),
        ("min", nf("min", f_min)),
        ("max", nf("max", f_max)),
        ("amin", nf("amin", f_min)),
        ("amax", nf("amax", f_max)),
        ("clip", nf("clip", f_clamp)),
        ("where", nf("where", f_where)),
        ("logical_and", nf("logical_and", f_logical_and)),
        ("logical_or", nf("logical_or", f_logical_or)),
        ("logical_not", nf("logical_not", f_logical_not)),
        ("dot", nf("dot", f_dot)),
        ("cross", nf("cross", f_cross)),
        ("array", nf("array", f_array)),
        ("asarray", nf("asarray", f_array)),
        ("power", nf("power", f_pow)),
        ("mod", nf("mod", f_mod)),
        ("deg2rad", nf("deg2rad", f_radians)),
        ("rad2deg", nf("rad2deg", f_degrees)),
        ("e", Value::float(std::f64::consts::E)),
        (
            "linalg",
            module("numpy.linalg", vec![("norm", nf("norm", f_length))]),
        ),
    ]);
    let np = module("numpy", np);
    interp.define_builtin("np", np.clone());
    interp.define_builtin("numpy", np);
}
