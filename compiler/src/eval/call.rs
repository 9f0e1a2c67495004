//! Calling functions: binding arguments to parameters (positional, keyword, defaults, `*args`),
//! checking the standard library's parameter annotations, and wrapping decorated functions.

use std::cell::RefCell;
use std::rc::Rc;

use flock_grammar::Span;
use flock_grammar::ast::{ExprKind, ParamKind};

use super::{Flow, Interp, Scope, suggest};
use crate::error::codes;
use crate::value::*;
use crate::{EvalError, bail};

/// The stack grows by this much when deep shape nesting needs it.
pub(crate) const STACK_RED_ZONE: usize = 512 * 1024;
pub(crate) const STACK_GROW: usize = 8 * 1024 * 1024;

/// The primitives whose solid is infinite: a result built on them is unbounded unless it is
/// cut by something finite.
const INFINITE_PRIMITIVES: [&str; 5] = ["plane", "slab", "cylinder", "line", "slab2d"];

impl Interp {
    /// Calls any callable value with evaluated arguments.
    pub fn call_value(&mut self, f: &Value, args: Args) -> Result<Value, EvalError> {
        self.depth += 1;
        if self.depth > self.limits.max_call_depth {
            self.depth -= 1;
            bail!(codes::LIMIT, args.span, "calls nested deeper than the limit of {}", self.limits.max_call_depth;
                help = "combine shapes in a list with `union(*shapes)` instead of nesting them one by one");
        }
        let result = stacker::maybe_grow(STACK_RED_ZONE, STACK_GROW, || self.call_inner(f, args));
        self.depth -= 1;
        result
    }

    fn call_inner(&mut self, f: &Value, mut args: Args) -> Result<Value, EvalError> {
        match f {
            Value::Func(c) => self.call_closure(c, args),
            Value::Native(n) => (n.func)(self, &mut args),
            Value::NativeClosure(func, _) => func(self, &mut args),
            Value::Bound(recv, func) => {
                args.positional.insert(0, ((**recv).clone(), args.span));
                self.call_value(func, args)
            }
            Value::Shape(s) => {
                if args.positional.len() != 1 || !args.keyword.is_empty() {
                    bail!(
                        codes::ARITY,
                        args.span,
                        "a shape is called with one point, e.g. `s(p)`"
                    );
                }
                let p = args.positional.remove(0).0;
                self.call_shape(s, p, args.span)
            }
            Value::Decorated(d) => self.call_decorated(d, args),
            Value::Overload(list) => {
                let dim = match args.positional.first() {
                    Some((Value::Shape(s), _)) => s.dim,
                    Some((other, span)) => bail!(
                        codes::ARG_TYPE,
                        *span,
                        "`{}` expects a shape as its first argument, found a {}",
                        args.callee,
                        other.type_name()
                    ),
                    None => bail!(
                        codes::ARITY,
                        args.span,
                        "`{}` expects a shape as its first argument",
                        args.callee
                    ),
                };
                match list.iter().find(|d| d.dims_in.contains(&dim)) {
                    Some(d) => {
                        let d = d.clone();
                        self.call_decorated(&d, args)
                    }
                    None => bail!(
                        codes::ARG_TYPE,
                        args.span,
                        "`{}` does not accept {}D shapes",
                        args.callee,
                        dim
                    ),
                }
            }
            Value::Decorator(d) => {
                // `sdf3(f)` called as a function, as fogleman's README does for custom SDFs.
                let Some((func, span)) = args.positional.first().cloned() else {
                    bail!(codes::ARITY, args.span, "a decorator takes a function");
                };
                let name = args.callee.clone();
                self.apply_decorator(&Value::Decorator(*d), func, &name, span)
            }
            other => Err(self
                .error(
                    codes::NOT_CALLABLE,
                    format!("a {} cannot be called", other.type_name()),
                    args.span,
                )
                .help(match other {
                    Value::Tuple(_) | Value::List(_) => {
                        "to index use `v[0]`; a missing comma between two values also causes this"
                            .to_string()
                    }
                    Value::Num(_) => {
                        "a missing `*` between a number and `(` causes this: write `2 * (x + 1)`"
                            .to_string()
                    }
                    _ => "only functions and shapes can be called".to_string(),
                })),
        }
    }

    fn call_decorated(&mut self, d: &Rc<Decorated>, args: Args) -> Result<Value, EvalError> {
        let span = self.user_span(args.span);
        if !self.code_is_stdlib && INFINITE_PRIMITIVES.contains(&d.name.as_str()) {
            self.infinite_calls.push((d.name.to_string(), span));
        }
        if d.kind == DecoratedKind::Operator {
            match args.positional.first() {
                Some((Value::Shape(s), _)) if d.dims_in.contains(&s.dim) => {}
                Some((Value::Shape(s), sspan)) => {
                    let want = d
                        .dims_in
                        .iter()
                        .map(|x| format!("{x}D"))
                        .collect::<Vec<_>>()
                        .join(" or ");
                    let help = if s.dim == 2 {
                        "extrude the 2D shape first, e.g. `circle(1).extrude(0.2)`".to_string()
                    } else {
                        "this operator works on 2D shapes such as `circle` or `rectangle`"
                            .to_string()
                    };
                    return Err(self
                        .error(
                            codes::ARG_TYPE,
                            format!(
                                "`{}` works on {want} shapes, but this is a {}D shape",
                                d.name, s.dim
                            ),
                            *sspan,
                        )
                        .help(help));
                }
                Some((other, aspan)) => {
                    return Err(self
                        .error(
                            codes::ARG_TYPE,
                            format!(
                                "`{}` expects a shape as its first argument, found a {}",
                                d.name,
                                other.type_name()
                            ),
                            *aspan,
                        )
                        .help(format!(
                            "call it on a shape: `s.{}(...)` or `{}(s, ...)`",
                            d.name, d.name
                        )));
                }
                None => bail!(
                    codes::ARITY,
                    args.span,
                    "`{}` expects a shape as its first argument",
                    d.name
                ),
            }
        }
        let in_dim = match args.positional.first() {
            Some((Value::Shape(s), _)) => s.dim,
            _ => 3,
        };
        let result = self.call_value(&d.func, args)?;
        // An operator defined for both dimensions keeps the dimension of its input.
        let dim_out = if d.dims_in.len() > 1 {
            in_dim
        } else {
            d.dim_out
        };
        match result {
            Value::Shape(s) if s.dim == dim_out => Ok(Value::Shape(s)),
            f if f.is_callable() => Ok(Value::Shape(Rc::new(Shape {
                dim: dim_out,
                func: f,
                k: None,
                span,
            }))),
            other => bail!(
                codes::BAD_DISTANCE,
                span,
                "`{}` returned a {}, not a distance function",
                d.name,
                other.type_name()
            ),
        }
    }

    fn call_closure(&mut self, c: &Rc<Closure>, args: Args) -> Result<Value, EvalError> {
        let ptr = Rc::as_ptr(c);
        if self.active.contains(&ptr) {
            bail!(codes::UNSUPPORTED, args.span, "`{}` calls itself: recursion is not allowed in Flock", c.name;
                help = "every Flock program must terminate: use a `for` loop over `range(n)` instead");
        }
        let scope = self.child_scope(c.env.clone());
        let call_span = args.span;
        self.bind(c, args, &scope)?;
        let was_stdlib = self.code_is_stdlib;
        let entering_stdlib = c.is_stdlib && !was_stdlib;
        if entering_stdlib {
            self.user_call_spans.push(call_span);
        }
        self.code_is_stdlib = c.is_stdlib;
        self.active.push(ptr);
        let result = match &c.body {
            FuncBody::Block(body) => self.exec_block(body, &scope).map(|flow| match flow {
                Flow::Return(v) => v,
                _ => Value::None,
            }),
            FuncBody::Expr(e) => self.eval(e, &scope),
        };
        self.active.pop();
        self.code_is_stdlib = was_stdlib;
        if entering_stdlib {
            self.user_call_spans.pop();
        }
        result.map_err(|mut e| {
            if e.foreign && !was_stdlib {
                e.span = call_span;
                e.foreign = false;
                if c.name != "f" && c.name != "<lambda>" {
                    e.notes.push(format!("while calling `{}`", c.name));
                }
            }
            e
        })
    }

    /// Binds call arguments to a closure's parameters, Python's way.
    fn bind(
        &mut self,
        c: &Closure,
        args: Args,
        scope: &Rc<RefCell<Scope>>,
    ) -> Result<(), EvalError> {
        let Args {
            positional,
            keyword,
            span,
            ..
        } = args;
        let sig = || signature(c);
        let mut bound: Vec<Option<(Value, Span)>> = vec![None; c.params.len()];
        let var_index = c.params.iter().position(|p| p.kind == ParamKind::VarArgs);
        let kw_only_from = c
            .params
            .iter()
            .position(|p| matches!(p.kind, ParamKind::VarArgs | ParamKind::KeywordOnlyMarker))
            .unwrap_or(c.params.len());
        let mut extra = Vec::new();
        let mut slot = 0;
        for (v, vspan) in positional {
            if slot < kw_only_from {
                bound[slot] = Some((v, vspan));
                slot += 1;
            } else if var_index.is_some() {
                extra.push(v);
            } else {
                let n_pos = kw_only_from;
                let given = slot + 1 + extra.len();
                let mut e = self
                    .error(
                        codes::ARITY,
                        format!(
                            "`{}` takes {} positional argument{} but more were given",
                            c.name,
                            n_pos,
                            if n_pos == 1 { "" } else { "s" }
                        ),
                        vspan,
                    )
                    .label("unexpected argument")
                    .help(format!("the signature is `{}`", sig()));
                if let Some(h) = super::builtins::extra_argument_hint(&c.name, given) {
                    e = e.note(h);
                }
                e.foreign = false;
                return Err(e);
            }
        }
        if let Some(vi) = var_index {
            bound[vi] = Some((Value::tuple(extra), span));
        }
        for (name, v, kspan) in keyword {
            let Some(i) = c
                .params
                .iter()
                .position(|p| p.name.name == name && p.kind == ParamKind::Plain)
            else {
                let names = c
                    .params
                    .iter()
                    .filter(|p| p.kind == ParamKind::Plain)
                    .map(|p| p.name.name.as_str());
                let mut e = self
                    .error(
                        codes::UNKNOWN_KEYWORD,
                        format!("`{}` has no parameter `{}`", c.name, name),
                        kspan,
                    )
                    .label("unknown keyword argument");
                e = match suggest(&name, names) {
                    Some(s) => e.help(format!("did you mean `{s}`? the signature is `{}`", sig())),
                    None => e.help(format!("the signature is `{}`", sig())),
                };
                e.foreign = false;
                return Err(e);
            };
            if bound[i].is_some() {
                let mut e = self
                    .error(
                        codes::ARITY,
                        format!("`{}` got two values for `{}`", c.name, name),
                        kspan,
                    )
                    .help(format!("the signature is `{}`", sig()));
                e.foreign = false;
                return Err(e);
            }
            bound[i] = Some((v, kspan));
        }
        for (i, p) in c.params.iter().enumerate() {
            if p.kind == ParamKind::KeywordOnlyMarker {
                continue;
            }
            let (value, vspan, from_default) = match bound[i].take() {
                Some((v, s)) => (v, s, false),
                None => match &c.defaults[i] {
                    Some(d) => (d.clone(), span, true),
                    None => {
                        let mut e = self
                            .error(
                                codes::ARITY,
                                format!("`{}` is missing its argument `{}`", c.name, p.name.name),
                                span,
                            )
                            .label(format!("`{}` not given", p.name.name))
                            .help(format!("the signature is `{}`", sig()));
                        e.foreign = false;
                        return Err(e);
                    }
                },
            };
            let value = match (&p.annotation, from_default) {
                (Some(ann), false) if c.is_stdlib => {
                    self.check_annotation(c, &p.name.name, ann, value, vspan)?
                }
                _ => value,
            };
            scope.borrow_mut().set(&p.name.name, value);
        }
        Ok(())
    }

    /// Checks (and converts) an argument against a standard-library annotation such as `float`,
    /// `vec3`, `float | vec3`, `shape`, `ease` or `points2`.
    fn check_annotation(
        &mut self,
        c: &Closure,
        param: &str,
        ann: &flock_grammar::ast::Expr,
        value: Value,
        span: Span,
    ) -> Result<Value, EvalError> {
        let mut kinds = Vec::new();
        annotation_names(ann, &mut kinds);
        for kind in &kinds {
            if let Some(v) = super::builtins::conform(self, kind, &value) {
                return Ok(v);
            }
        }
        let wanted = kinds
            .iter()
            .map(|k| describe_kind(k))
            .collect::<Vec<_>>()
            .join(" or ");
        let mut e = self
            .error(
                codes::ARG_TYPE,
                format!(
                    "argument `{param}` of `{}` expects {wanted}, found a {}",
                    c.name,
                    value.type_name()
                ),
                span,
            )
            .label(format!("expected {wanted}"))
            .help(format!("the signature is `{}`", signature(c)));
        if let Some(h) = super::builtins::argument_hint(&c.name, param, &value) {
            e = e.note(h);
        }
        e.foreign = false;
        Err(e)
    }
}

fn annotation_names(e: &flock_grammar::ast::Expr, out: &mut Vec<String>) {
    match &e.kind {
        ExprKind::Name(n) => out.push(n.clone()),
        ExprKind::Binary { left, right, .. } => {
            annotation_names(left, out);
            annotation_names(right, out);
        }
        ExprKind::None => out.push("None".into()),
        _ => {}
    }
}

fn describe_kind(k: &str) -> &'static str {
    match k {
        "float" => "a number",
        "int" => "an integer",
        "vec3" => "a 3-vector `(x, y, z)`",
        "vec2" => "a 2-vector `(x, y)`",
        "vec4" => "four numbers",
        "shape" => "a shape",
        "shape2" => "a 2D shape",
        "shape3" => "a 3D shape",
        "ease" => "an easing function such as `ease.in_out_quad`",
        "points2" => "a list of 2D points",
        "str" => "a string",
        "bool" => "True or False",
        "None" => "None",
        _ => "a value",
    }
}

/// The signature of a function as users write calls to it: `sphere(radius=1, center=ORIGIN)`.
pub fn signature(c: &Closure) -> String {
    let params: Vec<String> = c
        .params
        .iter()
        .map(|p| match p.kind {
            ParamKind::Plain => match &p.default {
                Some(d) => format!("{}={}", p.name.name, default_text(d)),
                None => p.name.name.clone(),
            },
            ParamKind::VarArgs => format!("*{}", p.name.name),
            ParamKind::KwArgs => format!("**{}", p.name.name),
            ParamKind::KeywordOnlyMarker => "*".into(),
        })
        .collect();
    format!("{}({})", c.name, params.join(", "))
}

fn default_text(e: &flock_grammar::ast::Expr) -> String {
    match &e.kind {
        ExprKind::Number { text, .. } => text.clone(),
        ExprKind::Name(n) => n.clone(),
        ExprKind::None => "None".into(),
        ExprKind::Bool(b) => {
            if *b {
                "True".into()
            } else {
                "False".into()
            }
        }
        ExprKind::Attr { value, attr } => format!("{}.{}", default_text(value), attr.name),
        ExprKind::Unary { operand, .. } => format!("-{}", default_text(operand)),
        ExprKind::Tuple(items) => format!(
            "({})",
            items
                .iter()
                .map(default_text)
                .collect::<Vec<_>>()
                .join(", ")
        ),
        _ => "...".into(),
    }
}
