//! The values a Flock program computes with at compile time.
//!
//! Everything is known while compiling except the point `p`: a [`Num`] is either a constant or a
//! node of the shape graph that depends on `p`. Shapes are functions of the point; calling one at
//! the symbolic point `(x, y, z)` builds the graph.

use std::cell::RefCell;
use std::collections::HashMap;
use std::fmt;
use std::rc::Rc;

use flock_grammar::Span;
use flock_grammar::ast::{Param, Stmt};

use crate::EvalError;
use crate::eval::{Interp, Scope};
use crate::ir::NodeId;

/// A number: known now, or a node of the graph (depends on the point).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Num {
    /// An integer known at compile time.
    Int(i64),
    /// A float known at compile time.
    Float(f64),
    /// A value that depends on the point.
    Sym(NodeId),
}

impl Num {
    /// The value if known at compile time.
    pub fn known(self) -> Option<f64> {
        match self {
            Num::Int(i) => Some(i as f64),
            Num::Float(f) => Some(f),
            Num::Sym(_) => None,
        }
    }
}

/// A shape: a function of the point returning a distance, with its dimension and its smoothing
/// radius (`.k()`).
#[derive(Clone)]
pub struct Shape {
    /// 2 or 3.
    pub dim: u8,
    /// The distance function: takes the point (a 2- or 3-tuple), returns a number.
    pub func: Value,
    /// The smoothing radius attached with `.k()`, read by the boolean operators: known, or a
    /// number that changes with the time `t` (never with the point).
    pub k: Option<Num>,
    /// Where the shape was made.
    pub span: Span,
}

/// A user-defined function (`def` or `lambda`) with the scope it closes over.
pub struct Closure {
    /// The function's name (`<lambda>` for lambdas).
    pub name: String,
    /// The parameters.
    pub params: Vec<Param>,
    /// Default values, evaluated when the function was defined (as in Python).
    pub defaults: Vec<Option<Value>>,
    /// The body: statements, or one expression for a lambda.
    pub body: FuncBody,
    /// The scope the function was defined in.
    pub env: Rc<RefCell<Scope>>,
    /// Where it was defined.
    pub span: Span,
    /// Whether the function comes from the standard library (errors then point at the caller).
    pub is_stdlib: bool,
}

/// The body of a [`Closure`].
pub enum FuncBody {
    /// A `def` body.
    Block(std::sync::Arc<Vec<Stmt>>),
    /// A lambda's expression.
    Expr(Rc<flock_grammar::ast::Expr>),
}

/// What a decorator made of a function.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DecoratedKind {
    /// `@sdf3`/`@sdf2`: a primitive; calling it returns a shape.
    Primitive,
    /// `@op3`/`@op2`/`@op23`/`@op32`: an operator on shapes, also a method of shapes.
    Operator,
}

/// A decorated function: calling it calls the function and wraps the returned distance function
/// as a [`Shape`] of dimension `dim_out`.
pub struct Decorated {
    /// The function's name.
    pub name: String,
    /// Primitive or operator.
    pub kind: DecoratedKind,
    /// For operators, the dimensions of the first argument it accepts (2, 3 or both).
    pub dims_in: Vec<u8>,
    /// The dimension of the shape it makes.
    pub dim_out: u8,
    /// The wrapped function.
    pub func: Value,
}

/// A function implemented in Rust.
pub type NativeFn = fn(&mut Interp, &mut Args) -> Result<Value, EvalError>;

/// A function implemented in Rust, with the name users know it by.
#[derive(Clone)]
pub struct Native {
    /// The name in messages.
    pub name: &'static str,
    /// The implementation.
    pub func: NativeFn,
}

/// A closure implemented in Rust (e.g. the distance function of `text`).
pub type NativeClosureFn = dyn Fn(&mut Interp, &mut Args) -> Result<Value, EvalError>;

/// Call arguments after evaluation.
pub struct Args {
    /// Positional arguments in order.
    pub positional: Vec<(Value, Span)>,
    /// Keyword arguments in order.
    pub keyword: Vec<(String, Value, Span)>,
    /// The whole call.
    pub span: Span,
    /// The called function's name, for messages.
    pub callee: String,
}

/// A value.
#[derive(Clone)]
pub enum Value {
    /// `None`.
    None,
    /// `True`/`False`.
    Bool(bool),
    /// A number (maybe depending on the point).
    Num(Num),
    /// A string.
    Str(Rc<str>),
    /// An immutable tuple; tuples of numbers are also vectors.
    Tuple(Rc<Vec<Value>>),
    /// A mutable list.
    List(Rc<RefCell<Vec<Value>>>),
    /// A 2D or 3D shape.
    Shape(Rc<Shape>),
    /// A user function.
    Func(Rc<Closure>),
    /// A decorated function (primitive or operator).
    Decorated(Rc<Decorated>),
    /// Operators of one name for several dimensions (`translate` on 2D and 3D shapes).
    Overload(Rc<Vec<Rc<Decorated>>>),
    /// A built-in function.
    Native(Native),
    /// A built-in closure.
    NativeClosure(Rc<NativeClosureFn>, &'static str),
    /// A method bound to its receiver (`s.translate`).
    Bound(Rc<Value>, Rc<Value>),
    /// A module (`np`, `math`, `ease`, `sdf`).
    Module(Rc<Module>),
    /// A decorator (`@sdf3`, `@op3`, ...).
    Decorator(Decorator),
}

/// The decorators of fogleman/sdf.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Decorator {
    /// `@sdf3`
    Sdf3,
    /// `@sdf2`
    Sdf2,
    /// `@op3`
    Op3,
    /// `@op2`
    Op2,
    /// `@op23` (2D in, 3D out)
    Op23,
    /// `@op32` (3D in, 2D out)
    Op32,
}

/// A namespace of values.
pub struct Module {
    /// The module's name.
    pub name: String,
    /// Its members.
    pub members: RefCell<HashMap<String, Value>>,
}

impl Value {
    /// A short name of the value's type, for messages ("number", "3D shape", ...).
    pub fn type_name(&self) -> String {
        match self {
            Value::None => "None value".into(),
            Value::Bool(_) => "bool".into(),
            Value::Num(Num::Int(_)) => "number".into(),
            Value::Num(Num::Float(_)) => "number".into(),
            Value::Num(Num::Sym(_)) => "number that depends on the point".into(),
            Value::Str(_) => "string".into(),
            Value::Tuple(t) => format!("tuple of {}", t.len()),
            Value::List(l) => format!("list of {}", l.borrow().len()),
            Value::Shape(s) => format!("{}D shape", s.dim),
            Value::Func(_) | Value::Native(_) | Value::NativeClosure(..) | Value::Bound(..) => {
                "function".into()
            }
            Value::Decorated(d) if d.kind == DecoratedKind::Primitive => "shape constructor".into(),
            Value::Decorated(_) | Value::Overload(_) => "shape operator".into(),
            Value::Module(_) => "module".into(),
            Value::Decorator(_) => "decorator".into(),
        }
    }

    /// A number known at compile time.
    pub fn float(v: f64) -> Value {
        Value::Num(Num::Float(v))
    }

    /// A tuple from values.
    pub fn tuple(items: Vec<Value>) -> Value {
        Value::Tuple(Rc::new(items))
    }

    /// A string.
    pub fn str(s: &str) -> Value {
        Value::Str(Rc::from(s))
    }

    /// Whether calling the value is possible.
    pub fn is_callable(&self) -> bool {
        matches!(
            self,
            Value::Func(_)
                | Value::Native(_)
                | Value::NativeClosure(..)
                | Value::Bound(..)
                | Value::Decorated(_)
                | Value::Overload(_)
                | Value::Shape(_)
                | Value::Decorator(_)
        )
    }

    /// The items of a tuple or list.
    pub fn items(&self) -> Option<Vec<Value>> {
        match self {
            Value::Tuple(t) => Some(t.as_ref().clone()),
            Value::List(l) => Some(l.borrow().clone()),
            _ => None,
        }
    }
}

impl fmt::Debug for Value {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Value::None => write!(f, "None"),
            Value::Bool(b) => write!(f, "{}", if *b { "True" } else { "False" }),
            Value::Num(Num::Int(i)) => write!(f, "{i}"),
            Value::Num(Num::Float(x)) => write!(f, "{x:?}"),
            Value::Num(Num::Sym(id)) => write!(f, "<point-dependent #{}>", id.index()),
            Value::Str(s) => write!(f, "{s:?}"),
            Value::Tuple(t) => f.debug_tuple("").field(&t).finish(),
            Value::List(l) => write!(f, "{:?}", l.borrow()),
            other => write!(f, "<{}>", other.type_name()),
        }
    }
}
