//! Value operations: arithmetic on numbers and vectors, the shape operators `| & -`,
//! comparisons, indexing. Known numbers fold here; point-dependent ones become graph nodes.

use std::cell::RefCell;
use std::rc::Rc;

use flock_grammar::Span;
use flock_grammar::ast::{BinOp, CmpOp};

use super::Interp;
use crate::error::codes;
use crate::ir::{BinaryOp, UnaryOp, eval_binary, eval_unary};
use crate::value::*;
use crate::{EvalError, bail};

/// The numbers of a tuple or list whose items are all numbers (a vector), else `None`.
pub fn vector_of(v: &Value) -> Option<Vec<Num>> {
    let items = match v {
        Value::Tuple(t) => t.as_ref().clone(),
        Value::List(l) => l.borrow().clone(),
        _ => return None,
    };
    items
        .iter()
        .map(|x| match x {
            Value::Num(n) => Some(*n),
            Value::Bool(b) => Some(Num::Int(i64::from(*b))),
            _ => None,
        })
        .collect()
}

fn as_num(v: &Value) -> Option<Num> {
    match v {
        Value::Num(n) => Some(*n),
        Value::Bool(b) => Some(Num::Int(i64::from(*b))),
        _ => None,
    }
}

fn nums_to_value(nums: Vec<Num>) -> Value {
    Value::tuple(nums.into_iter().map(Value::Num).collect())
}

impl Interp {
    /// Turns a known number into a graph node, or returns the node.
    pub fn node_of(&mut self, n: Num) -> crate::ir::NodeId {
        match n {
            Num::Sym(id) => id,
            other => self.graph.constant(other.known().unwrap_or(f64::NAN)),
        }
    }

    fn finite(&self, v: f64, span: Span) -> Result<Num, EvalError> {
        if v.is_finite() {
            Ok(Num::Float(v))
        } else if v.is_nan() {
            Err(self
                .error(
                    codes::ARITH,
                    "this arithmetic gives NaN (not a number)",
                    span,
                )
                .help("check for `0/0`, `sqrt` of a negative number or `inf - inf`"))
        } else {
            Err(self
                .error(codes::ARITH, "this arithmetic overflows to infinity", span)
                .help("shape sizes are metres: use smaller numbers"))
        }
    }

    /// A binary operation on two numbers.
    pub fn num_binary(
        &mut self,
        op: BinaryOp,
        a: Num,
        b: Num,
        span: Span,
    ) -> Result<Num, EvalError> {
        if let (Some(x), Some(y)) = (a.known(), b.known()) {
            if let (Num::Int(i), Num::Int(j)) = (a, b) {
                let int = match op {
                    BinaryOp::Add => i.checked_add(j),
                    BinaryOp::Sub => i.checked_sub(j),
                    BinaryOp::Mul => i.checked_mul(j),
                    BinaryOp::Mod if j != 0 => {
                        Some(i.rem_euclid(j) + if j < 0 && i.rem_euclid(j) != 0 { j } else { 0 })
                    }
                    BinaryOp::Pow if (0..=62).contains(&j) => i.checked_pow(j as u32),
                    BinaryOp::Min => Some(i.min(j)),
                    BinaryOp::Max => Some(i.max(j)),
                    _ => None,
                };
                if let Some(v) = int {
                    return Ok(Num::Int(v));
                }
            }
            if matches!(op, BinaryOp::Div | BinaryOp::Mod) && y == 0.0 {
                bail!(codes::ARITH, span, "division by zero"; help = "the divisor is zero here");
            }
            if op == BinaryOp::Pow && x == 0.0 && y < 0.0 {
                bail!(codes::ARITH, span, "zero raised to a negative power");
            }
            let v = eval_binary(op, x, y);
            return self.finite(v, span);
        }
        let (na, nb) = (self.node_of(a), self.node_of(b));
        Ok(Num::Sym(self.graph.binary(op, na, nb)))
    }

    /// A unary operation on a number.
    pub fn num_unary_op(&mut self, op: UnaryOp, a: Num, span: Span) -> Result<Num, EvalError> {
        num_unary(self, op, a, span)
    }
}

/// A unary operation on a number, folding known values.
pub fn num_unary(interp: &mut Interp, op: UnaryOp, a: Num, span: Span) -> Result<Num, EvalError> {
    match a {
        Num::Int(i) if op == UnaryOp::Neg => {
            Ok(i.checked_neg().map_or(Num::Float(-(i as f64)), Num::Int))
        }
        Num::Int(i) if op == UnaryOp::Abs => Ok(i
            .checked_abs()
            .map_or(Num::Float((i as f64).abs()), Num::Int)),
        Num::Sym(id) => Ok(Num::Sym(interp.graph.unary(op, id))),
        known => {
            let x = known.known().unwrap_or(f64::NAN);
            let v = eval_unary(op, x);
            if v.is_nan() {
                let what = format!("{op:?}").to_lowercase();
                bail!(codes::ARITH, span, "`{}({})` is not a number", what, x; help = "check the argument's range");
            }
            if matches!(op, UnaryOp::Floor | UnaryOp::Ceil | UnaryOp::Round) && v.abs() < 9.0e15 {
                return Ok(Num::Int(v as i64));
            }
            interp.finite(v, span)
        }
    }
}

/// Unary minus on numbers, vectors and (leniently) shapes.
pub fn negate(interp: &mut Interp, v: &Value, span: Span) -> Result<Value, EvalError> {
    if let Some(n) = as_num(v) {
        return Ok(Value::Num(num_unary(interp, UnaryOp::Neg, n, span)?));
    }
    if let Some(vec) = vector_of(v) {
        let out = vec
            .into_iter()
            .map(|n| num_unary(interp, UnaryOp::Neg, n, span))
            .collect::<Result<Vec<_>, _>>()?;
        return Ok(nums_to_value(out));
    }
    if let Value::Shape(s) = v {
        let negate = interp.operator(s.dim, "negate");
        if let Some(op) = negate {
            let args = Args {
                positional: vec![(v.clone(), span)],
                keyword: vec![],
                span,
                callee: "negate".into(),
            };
            return interp.call_value(&Value::Decorated(op), args);
        }
    }
    Err(interp.error(
        codes::OP_TYPE,
        format!("cannot negate a {}", v.type_name()),
        span,
    ))
}

fn arith_op(op: BinOp) -> Option<BinaryOp> {
    Some(match op {
        BinOp::Add => BinaryOp::Add,
        BinOp::Sub => BinaryOp::Sub,
        BinOp::Mul => BinaryOp::Mul,
        BinOp::Div => BinaryOp::Div,
        BinOp::Mod => BinaryOp::Mod,
        BinOp::Pow => BinaryOp::Pow,
        _ => return None,
    })
}

/// `l op r` for any values. `augmented` is true for `op=` statements (only for messages).
pub fn binary_values(
    interp: &mut Interp,
    op: BinOp,
    l: &Value,
    r: &Value,
    span: Span,
    augmented: bool,
) -> Result<Value, EvalError> {
    // Shapes: `|`, `&`, `-` call union, intersection and difference of the left operand's
    // dimension; `+` is read as union, a common slip, with a warning.
    if let (Value::Shape(a), Value::Shape(b)) = (l, r) {
        let name = match op {
            BinOp::BitOr => "union",
            BinOp::BitAnd => "intersection",
            BinOp::Sub => "difference",
            BinOp::Add => {
                interp.diagnostics.push(
                    crate::Diagnostic::warning(
                        codes::W_LENIENT,
                        format!(
                            "`{}` on shapes is read as a union",
                            if augmented { "+=" } else { "+" }
                        ),
                        span,
                    )
                    .with_help(format!(
                        "write `{}` for a union, as fogleman/sdf does",
                        if augmented { "|=" } else { "|" }
                    )),
                );
                "union"
            }
            _ => {
                let hint = match op {
                    BinOp::Mul => {
                        "to scale a shape use `s.scale(2)`; to combine shapes use `|` (union), `&` (intersection) or `-` (difference)"
                    }
                    _ => "combine shapes with `|` (union), `&` (intersection) or `-` (difference)",
                };
                return Err(interp
                    .error(
                        codes::OP_TYPE,
                        format!("`{}` is not defined between shapes", op.symbol()),
                        span,
                    )
                    .help(hint));
            }
        };
        if a.dim != b.dim {
            return Err(interp
                .error(
                    codes::OP_TYPE,
                    format!("cannot combine a {}D shape with a {}D shape", a.dim, b.dim),
                    span,
                )
                .help("extrude or revolve the 2D shape first, e.g. `circle(1).extrude(0.1)`"));
        }
        let Some(op) = interp.operator(a.dim, name) else {
            bail!(
                codes::INTERNAL,
                span,
                "the standard library has no `{}`",
                name
            );
        };
        let args = Args {
            positional: vec![(l.clone(), span), (r.clone(), span)],
            keyword: vec![],
            span,
            callee: name.into(),
        };
        return interp.call_value(&Value::Decorated(op), args);
    }
    if matches!(l, Value::Shape(_)) || matches!(r, Value::Shape(_)) {
        let (shape, other) = if let Value::Shape(_) = l {
            (l, r)
        } else {
            (r, l)
        };
        let hint = match (op, other) {
            (BinOp::Mul | BinOp::Div, Value::Num(_)) => "to resize a shape use `s.scale(factor)`".to_string(),
            (BinOp::Add | BinOp::Sub, Value::Tuple(_) | Value::List(_)) => "to move a shape use `s.translate((x, y, z))`".to_string(),
            (BinOp::Add | BinOp::Sub, Value::Num(_)) => "to grow or shrink a shape use `s.dilate(r)` or `s.erode(r)`".to_string(),
            (BinOp::BitOr | BinOp::BitAnd | BinOp::Sub, Value::None) => "this value is `None`: give the variable a shape before combining, e.g. start with the first shape".to_string(),
            _ => "shapes combine with other shapes through `|`, `&` and `-`".to_string(),
        };
        let _ = shape;
        return Err(undefined_op(interp, op, l, r, span).help(hint));
    }
    match (op, l, r) {
        (BinOp::Add, Value::Str(a), Value::Str(b)) => {
            if a.len() + b.len() > 1 << 20 {
                bail!(codes::LIMIT, span, "the string would be longer than 1 MiB");
            }
            return Ok(Value::str(&format!("{a}{b}")));
        }
        (BinOp::Mul, Value::Str(a), Value::Num(Num::Int(n)))
        | (BinOp::Mul, Value::Num(Num::Int(n)), Value::Str(a)) => {
            let n = usize::try_from((*n).max(0)).unwrap_or(usize::MAX);
            if a.len().saturating_mul(n) > 1 << 20 {
                bail!(
                    codes::LIMIT,
                    span,
                    "the string would be longer than the limit of 1 MiB ({} bytes repeated {n} times)",
                    a.len()
                );
            }
            return Ok(Value::str(&a.repeat(n)));
        }
        _ => {}
    }
    // Lists keep Python's meaning of `+` (concatenation) and `* int` (repetition); tuples of
    // numbers are vectors, as numpy arrays are in fogleman/sdf programs.
    match (op, l, r) {
        (BinOp::Add, Value::List(_), Value::List(_)) => return concat(interp, l, r, span),
        (BinOp::Mul, Value::List(items), Value::Num(Num::Int(n)))
        | (BinOp::Mul, Value::Num(Num::Int(n)), Value::List(items)) => {
            let items = items.borrow().clone();
            let n = usize::try_from((*n).max(0)).unwrap_or(usize::MAX);
            let limit = interp.limits.max_loop_iterations;
            if items.len().saturating_mul(n) > limit {
                bail!(
                    codes::LIMIT,
                    span,
                    "the list would have {} items, over the limit of {limit}",
                    items.len() as u128 * n as u128;
                    help = "build long lists with a loop or `range`, which share the same limit"
                );
            }
            let mut out = Vec::with_capacity(items.len() * n);
            for _ in 0..n {
                out.extend(items.iter().cloned());
            }
            return Ok(Value::List(Rc::new(RefCell::new(out))));
        }
        _ => {}
    }
    if op == BinOp::FloorDiv {
        let q = binary_values(interp, BinOp::Div, l, r, span, augmented)?;
        return map_values(interp, &q, |interp, n| {
            num_unary(interp, UnaryOp::Floor, n, span)
        });
    }
    if op == BinOp::MatMul
        && let (Some(a), Some(b)) = (vector_of(l), vector_of(r))
    {
        return dot(interp, &a, &b, span).map(Value::Num);
    }
    let Some(arith) = arith_op(op) else {
        let hint = match op {
            BinOp::BitOr => "`|` combines shapes; for numbers use `max`/`min`, for conditions `or`",
            BinOp::BitAnd => "`&` intersects shapes; for conditions use `and`",
            BinOp::BitXor => "`^` is not power in Python: write `x ** 2`",
            _ => "see docs/language.md for the operators",
        };
        return Err(undefined_op(interp, op, l, r, span).help(hint));
    };
    match (as_num(l), as_num(r)) {
        (Some(a), Some(b)) => Ok(Value::Num(interp.num_binary(arith, a, b, span)?)),
        _ => {
            let lv = vector_of(l);
            let rv = vector_of(r);
            match (lv, rv, as_num(l), as_num(r)) {
                (Some(a), Some(b), _, _) => {
                    if a.len() != b.len() {
                        if op == BinOp::Add {
                            // Sequences of different lengths concatenate, as in Python.
                            return concat(interp, l, r, span);
                        }
                        bail!(codes::OP_TYPE, span, "vectors of different lengths ({} and {})", a.len(), b.len();
                            help = "use vectors of the same length, e.g. both `(x, y, z)`");
                    }
                    let out = a
                        .into_iter()
                        .zip(b)
                        .map(|(x, y)| interp.num_binary(arith, x, y, span))
                        .collect::<Result<Vec<_>, _>>()?;
                    Ok(nums_to_value(out))
                }
                (Some(a), None, _, Some(b)) => {
                    let out = a
                        .into_iter()
                        .map(|x| interp.num_binary(arith, x, b, span))
                        .collect::<Result<Vec<_>, _>>()?;
                    Ok(nums_to_value(out))
                }
                (None, Some(b), Some(a), _) => {
                    let out = b
                        .into_iter()
                        .map(|y| interp.num_binary(arith, a, y, span))
                        .collect::<Result<Vec<_>, _>>()?;
                    Ok(nums_to_value(out))
                }
                _ => {
                    if op == BinOp::Add && l.items().is_some() && r.items().is_some() {
                        return concat(interp, l, r, span);
                    }
                    if op == BinOp::Mul
                        && let (Some(items), Value::Num(Num::Int(n))) = (l.items(), r)
                    {
                        let n = (*n).clamp(0, 100_000) as usize;
                        if items.len().saturating_mul(n) > interp.limits.max_loop_iterations {
                            bail!(codes::LIMIT, span, "the list would be too long");
                        }
                        let mut out = Vec::new();
                        for _ in 0..n {
                            out.extend(items.iter().cloned());
                        }
                        return Ok(match l {
                            Value::Tuple(_) => Value::tuple(out),
                            _ => Value::List(Rc::new(RefCell::new(out))),
                        });
                    }
                    let mut e = undefined_op(interp, op, l, r, span);
                    if matches!(l, Value::None) || matches!(r, Value::None) {
                        e = e.help("one side is `None`: was the variable assigned a value first?");
                    }
                    Err(e)
                }
            }
        }
    }
}

/// `op` applied to numbers or vectors, broadcasting a number against a vector (numpy's rule).
pub fn binary_values_op(
    interp: &mut Interp,
    op: BinaryOp,
    l: &Value,
    r: &Value,
    span: Span,
) -> Result<Value, EvalError> {
    match (as_num(l), as_num(r), vector_of(l), vector_of(r)) {
        (Some(a), Some(b), _, _) => Ok(Value::Num(interp.num_binary(op, a, b, span)?)),
        (_, Some(b), Some(a), _) => {
            let out = a
                .into_iter()
                .map(|x| interp.num_binary(op, x, b, span))
                .collect::<Result<Vec<_>, _>>()?;
            Ok(nums_to_value(out))
        }
        (Some(a), _, _, Some(b)) => {
            let out = b
                .into_iter()
                .map(|y| interp.num_binary(op, a, y, span))
                .collect::<Result<Vec<_>, _>>()?;
            Ok(nums_to_value(out))
        }
        (_, _, Some(a), Some(b)) if a.len() == b.len() => {
            let out = a
                .into_iter()
                .zip(b)
                .map(|(x, y)| interp.num_binary(op, x, y, span))
                .collect::<Result<Vec<_>, _>>()?;
            Ok(nums_to_value(out))
        }
        (_, _, Some(a), Some(b)) => Err(interp.error(
            codes::OP_TYPE,
            format!("vectors of different lengths ({} and {})", a.len(), b.len()),
            span,
        )),
        _ => Err(interp.error(
            codes::ARG_TYPE,
            format!(
                "expected numbers or vectors, found a {} and a {}",
                l.type_name(),
                r.type_name()
            ),
            span,
        )),
    }
}

fn concat(interp: &Interp, l: &Value, r: &Value, span: Span) -> Result<Value, EvalError> {
    let (Some(mut a), Some(b)) = (l.items(), r.items()) else {
        return Err(interp.error(codes::OP_TYPE, "cannot concatenate these values", span));
    };
    if a.len() + b.len() > interp.limits.max_loop_iterations {
        bail!(
            codes::LIMIT,
            span,
            "the sequence would have {} items, over the limit of {}",
            a.len() + b.len(),
            interp.limits.max_loop_iterations
        );
    }
    a.extend(b);
    Ok(match l {
        Value::Tuple(_) => Value::tuple(a),
        _ => Value::List(Rc::new(RefCell::new(a))),
    })
}

/// "`op` is not defined between a X and a Y".
fn undefined_op(interp: &Interp, op: BinOp, l: &Value, r: &Value, span: Span) -> EvalError {
    let msg = format!(
        "`{}` is not defined between a {} and a {}",
        op.symbol(),
        l.type_name(),
        r.type_name()
    );
    interp.error(codes::OP_TYPE, msg, span)
}

/// The dot product of two vectors.
pub fn dot(interp: &mut Interp, a: &[Num], b: &[Num], span: Span) -> Result<Num, EvalError> {
    if a.len() != b.len() {
        bail!(
            codes::OP_TYPE,
            span,
            "dot product of vectors of different lengths ({} and {})",
            a.len(),
            b.len()
        );
    }
    let mut acc = Num::Int(0);
    for (x, y) in a.iter().zip(b) {
        let m = interp.num_binary(BinaryOp::Mul, *x, *y, span)?;
        acc = interp.num_binary(BinaryOp::Add, acc, m, span)?;
    }
    Ok(acc)
}

/// Applies a number function to a number or to each component of a vector.
pub fn map_values(
    interp: &mut Interp,
    v: &Value,
    mut f: impl FnMut(&mut Interp, Num) -> Result<Num, EvalError>,
) -> Result<Value, EvalError> {
    if let Some(n) = as_num(v) {
        return Ok(Value::Num(f(interp, n)?));
    }
    if let Some(vec) = vector_of(v) {
        let out = vec
            .into_iter()
            .map(|n| f(interp, n))
            .collect::<Result<Vec<_>, _>>()?;
        return Ok(nums_to_value(out));
    }
    Err(interp.error(
        codes::ARG_TYPE,
        format!("expected a number or a vector, found a {}", v.type_name()),
        Span::detached(),
    ))
}

fn cmp_op(op: CmpOp) -> Option<(BinaryOp, bool)> {
    Some(match op {
        CmpOp::Lt => (BinaryOp::Lt, false),
        CmpOp::Le => (BinaryOp::Le, false),
        CmpOp::Gt => (BinaryOp::Lt, true),
        CmpOp::Ge => (BinaryOp::Le, true),
        CmpOp::Eq => (BinaryOp::Eq, false),
        CmpOp::Ne => (BinaryOp::Ne, false),
        _ => return None,
    })
}

/// `l op r` for a comparison operator. Point-dependent numbers give a point-dependent 1/0.
pub fn compare(
    interp: &mut Interp,
    op: CmpOp,
    l: &Value,
    r: &Value,
    span: Span,
) -> Result<Value, EvalError> {
    match op {
        CmpOp::Is | CmpOp::IsNot => {
            let same = match (l, r) {
                (Value::None, Value::None) => true,
                (Value::None, _) | (_, Value::None) => false,
                (Value::Bool(a), Value::Bool(b)) => a == b,
                (Value::Shape(a), Value::Shape(b)) => Rc::ptr_eq(a, b),
                _ => values_equal(l, r).unwrap_or(false),
            };
            return Ok(Value::Bool(same == (op == CmpOp::Is)));
        }
        CmpOp::In | CmpOp::NotIn => {
            let found = match r {
                Value::Str(s) => match l {
                    Value::Str(sub) => s.contains(sub.as_ref()),
                    _ => false,
                },
                other => match other.items() {
                    Some(items) => items.iter().any(|x| values_equal(l, x).unwrap_or(false)),
                    None => bail!(
                        codes::OP_TYPE,
                        span,
                        "`in` needs a list, tuple or string on the right"
                    ),
                },
            };
            return Ok(Value::Bool(found == (op == CmpOp::In)));
        }
        _ => {}
    }
    let Some((bop, swap)) = cmp_op(op) else {
        bail!(codes::INTERNAL, span, "unknown comparison")
    };
    match (as_num(l), as_num(r)) {
        (Some(a), Some(b)) => {
            let (a, b) = if swap { (b, a) } else { (a, b) };
            match (a.known(), b.known()) {
                (Some(x), Some(y)) => Ok(Value::Bool(eval_binary(bop, x, y) != 0.0)),
                _ => Ok(Value::Num(interp.num_binary(bop, a, b, span)?)),
            }
        }
        _ => {
            if matches!(op, CmpOp::Eq | CmpOp::Ne) {
                let Some(eq) = values_equal(l, r) else {
                    return Err(interp
                        .error(
                            codes::POINT_BRANCH,
                            "this comparison of vectors depends on the point",
                            span,
                        )
                        .help("compare components, e.g. `p[0] == 0`, or use `where(...)`"));
                };
                return Ok(Value::Bool(eq == (op == CmpOp::Eq)));
            }
            if let (Value::Str(a), Value::Str(b)) = (l, r) {
                let (a, b) = if swap { (b, a) } else { (a, b) };
                return Ok(Value::Bool(match bop {
                    BinaryOp::Lt => a < b,
                    _ => a <= b,
                }));
            }
            let mut e = interp.error(
                codes::OP_TYPE,
                format!(
                    "cannot compare a {} with a {}",
                    l.type_name(),
                    r.type_name()
                ),
                span,
            );
            if let Value::Shape(_) = l {
                e = e.help(
                    "a shape is not a number: to compare distances, call it at a point, `s(p) < 0`",
                );
            }
            Err(e)
        }
    }
}

fn values_equal(a: &Value, b: &Value) -> Option<bool> {
    Some(match (a, b) {
        (Value::None, Value::None) => true,
        (Value::Str(x), Value::Str(y)) => x == y,
        (Value::Shape(x), Value::Shape(y)) => Rc::ptr_eq(x, y),
        _ => match (as_num(a), as_num(b)) {
            (Some(x), Some(y)) => x.known()? == y.known()?,
            _ => match (a.items(), b.items()) {
                (Some(x), Some(y)) => {
                    x.len() == y.len()
                        && x.iter()
                            .zip(&y)
                            .all(|(p, q)| values_equal(p, q).unwrap_or(false))
                }
                _ => false,
            },
        },
    })
}

/// `a and b` for two comparison results (chained comparisons).
pub fn logical_and(
    interp: &mut Interp,
    a: &Value,
    b: &Value,
    span: Span,
) -> Result<Value, EvalError> {
    match (a, b) {
        (Value::Bool(x), Value::Bool(y)) => Ok(Value::Bool(*x && *y)),
        _ => {
            let (Some(x), Some(y)) = (as_num(a), as_num(b)) else {
                bail!(codes::OP_TYPE, span, "cannot combine these comparisons");
            };
            Ok(Value::Num(interp.num_binary(BinaryOp::And, x, y, span)?))
        }
    }
}

fn normalize_index(i: i64, len: usize) -> Option<usize> {
    let idx = if i < 0 { i + len as i64 } else { i };
    (0..len as i64).contains(&idx).then_some(idx as usize)
}

/// `v[i]`.
pub fn index(interp: &mut Interp, v: &Value, i: &Value, span: Span) -> Result<Value, EvalError> {
    let items = match v {
        Value::Tuple(t) => t.as_ref().clone(),
        Value::List(l) => l.borrow().clone(),
        Value::Str(s) => s.chars().map(|c| Value::str(&c.to_string())).collect(),
        other => {
            return Err(interp
                .error(
                    codes::INDEX,
                    format!("a {} cannot be indexed", other.type_name()),
                    span,
                )
                .help(match other {
                    Value::Shape(_) => "a shape is a function of the point: call it, `s(p)`",
                    _ => "only tuples, lists and strings can be indexed",
                }));
        }
    };
    let idx = match i {
        Value::Num(Num::Int(n)) => *n,
        Value::Bool(b) => i64::from(*b),
        Value::Num(Num::Float(f)) if f.fract() == 0.0 => *f as i64,
        other => {
            return Err(interp.error(codes::INDEX, format!("an index must be an integer, found a {}", other.type_name()), span).help(match other {
                Value::Num(Num::Sym(_)) => "the index depends on the point: use `where(...)` or `min`/`max` to pick between values",
                _ => "use a whole number, e.g. `v[0]`",
            }));
        }
    };
    match normalize_index(idx, items.len()) {
        Some(k) => Ok(items[k].clone()),
        None => Err(interp.error(
            codes::INDEX,
            format!(
                "index {idx} is out of range for a sequence of {}",
                items.len()
            ),
            span,
        )),
    }
}

/// `v[lo:hi:step]`.
pub fn slice(
    interp: &mut Interp,
    v: &Value,
    lo: Option<i64>,
    hi: Option<i64>,
    step: Option<i64>,
    span: Span,
) -> Result<Value, EvalError> {
    let Some(items) = v.items() else {
        if let Value::Str(s) = v {
            let chars: Vec<Value> = s.chars().map(|c| Value::str(&c.to_string())).collect();
            let sliced = slice(interp, &Value::tuple(chars), lo, hi, step, span)?;
            let text: String = sliced
                .items()
                .unwrap_or_default()
                .iter()
                .filter_map(|c| {
                    if let Value::Str(s) = c {
                        Some(s.to_string())
                    } else {
                        None
                    }
                })
                .collect();
            return Ok(Value::str(&text));
        }
        return Err(interp.error(
            codes::INDEX,
            format!("a {} cannot be sliced", v.type_name()),
            span,
        ));
    };
    let len = items.len() as i64;
    let step = step.unwrap_or(1);
    if step == 0 {
        return Err(interp.error(codes::INDEX, "slice step cannot be zero", span));
    }
    let clampi = |i: i64, lo_b: i64, hi_b: i64| {
        if i < 0 {
            (i + len).clamp(lo_b, hi_b)
        } else {
            i.clamp(lo_b, hi_b)
        }
    };
    let mut out = Vec::new();
    if step > 0 {
        let start = lo.map_or(0, |i| clampi(i, 0, len));
        let stop = hi.map_or(len, |i| clampi(i, 0, len));
        let mut i = start;
        while i < stop {
            out.push(items[i as usize].clone());
            i += step;
        }
    } else {
        let start = lo.map_or(len - 1, |i| clampi(i, -1, len - 1));
        let stop = hi.map_or(-1, |i| clampi(i, -1, len - 1));
        let mut i = start;
        while i > stop {
            out.push(items[i as usize].clone());
            i += step;
        }
    }
    Ok(match v {
        Value::List(_) => Value::List(Rc::new(RefCell::new(out))),
        _ => Value::tuple(out),
    })
}

/// `list[i] = value`.
pub fn set_index(
    interp: &mut Interp,
    v: &Value,
    i: &Value,
    value: Value,
    span: Span,
) -> Result<(), EvalError> {
    let Value::List(list) = v else {
        return Err(interp
            .error(
                codes::INDEX,
                format!("a {} cannot be changed in place", v.type_name()),
                span,
            )
            .help("only lists can be assigned to by index; tuples are immutable"));
    };
    let Value::Num(Num::Int(idx)) = i else {
        bail!(codes::INDEX, span, "an index must be an integer");
    };
    let len = list.borrow().len();
    match normalize_index(*idx, len) {
        Some(k) => {
            list.borrow_mut()[k] = value;
            Ok(())
        }
        None => bail!(
            codes::INDEX,
            span,
            "index {} is out of range for a list of {}",
            idx,
            len
        ),
    }
}
