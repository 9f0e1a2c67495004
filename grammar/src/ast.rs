//! The typed syntax tree of a Flock program.
//!
//! Every node carries a [`Span`] of byte offsets into the source; line and column are computed only
//! when a diagnostic is rendered (see [`LineIndex`](crate::LineIndex)). No pest type appears here.

use std::fmt;

/// A range of bytes in the source text, `start..end`.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Span {
    /// Offset of the first byte.
    pub start: u32,
    /// Offset one past the last byte.
    pub end: u32,
}

impl Span {
    /// A span from `start` to `end` (byte offsets).
    pub fn new(start: usize, end: usize) -> Self {
        let clamp = |v: usize| u32::try_from(v).unwrap_or(u32::MAX);
        Span {
            start: clamp(start),
            end: clamp(end.max(start)),
        }
    }

    /// A span for something the compiler made, with no place in the source.
    pub const fn detached() -> Self {
        Span {
            start: u32::MAX,
            end: u32::MAX,
        }
    }

    /// Whether this span was made by [`Span::detached`].
    pub fn is_detached(self) -> bool {
        self.start == u32::MAX
    }

    /// The smallest span covering both.
    pub fn join(self, other: Span) -> Span {
        if self.is_detached() {
            return other;
        }
        if other.is_detached() {
            return self;
        }
        Span {
            start: self.start.min(other.start),
            end: self.end.max(other.end),
        }
    }

    /// The span as a `usize` range, for slicing the source.
    pub fn range(self) -> std::ops::Range<usize> {
        self.start as usize..self.end as usize
    }
}

impl fmt::Debug for Span {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.is_detached() {
            write!(f, "detached")
        } else {
            write!(f, "{}..{}", self.start, self.end)
        }
    }
}

/// A name with the place it was written.
#[derive(Clone, Debug, PartialEq)]
pub struct Ident {
    /// The name as written.
    pub name: String,
    /// Where it was written.
    pub span: Span,
}

/// A whole program: its statements and every comment (kept for `flockc fmt`).
#[derive(Clone, Debug, PartialEq)]
pub struct Program {
    /// The top-level statements in order.
    pub body: Vec<Stmt>,
    /// Every comment in the source, in order.
    pub comments: Vec<Comment>,
    /// Start offsets of the empty lines (kept, one at a time, by `flockc fmt`).
    pub blank_lines: Vec<u32>,
}

/// A `# ...` comment.
#[derive(Clone, Debug, PartialEq)]
pub struct Comment {
    /// The text after `#`, without the line break.
    pub text: String,
    /// Where the comment stands, `#` included.
    pub span: Span,
    /// Whether code precedes the comment on its line.
    pub trailing: bool,
}

/// A statement with its span.
#[derive(Clone, Debug, PartialEq)]
pub struct Stmt {
    /// What kind of statement.
    pub kind: StmtKind,
    /// The whole statement (for a compound statement, its header line).
    pub span: Span,
}

/// The kinds of statement.
#[derive(Clone, Debug, PartialEq)]
pub enum StmtKind {
    /// An expression evaluated for its effect, e.g. `f.save('out.stl')`.
    Expr(Expr),
    /// `a = b = value`; each target receives the value.
    Assign {
        /// The targets, left to right.
        targets: Vec<Target>,
        /// The assigned value.
        value: Expr,
    },
    /// `target op= value`.
    AugAssign {
        /// The target.
        target: Target,
        /// The operator before `=`.
        op: BinOp,
        /// The right-hand side.
        value: Expr,
    },
    /// A function definition.
    Def(FuncDef),
    /// `return [value]`.
    Return(Option<Expr>),
    /// `for target in iter: body`.
    For {
        /// The loop variable(s).
        target: Target,
        /// The iterated value.
        iter: Expr,
        /// The loop body.
        body: Vec<Stmt>,
    },
    /// `while cond: body` — parsed only so that it can be rejected with a precise error.
    While {
        /// The loop condition.
        cond: Expr,
        /// The loop body.
        body: Vec<Stmt>,
    },
    /// `if`/`elif`/`else`.
    If {
        /// Each `if`/`elif` condition with its body.
        branches: Vec<(Expr, Vec<Stmt>)>,
        /// The `else` body, if any.
        orelse: Option<Vec<Stmt>>,
    },
    /// `pass`.
    Pass,
    /// `break`.
    Break,
    /// `continue`.
    Continue,
    /// `import a.b as c, d` — accepted, with no effect beyond binding known module names.
    Import(Vec<ImportName>),
    /// `from module import names` or `from module import *`.
    FromImport {
        /// The module path as written, e.g. `sdf` or `sdf.d2`.
        module: String,
        /// The imported names; empty for `*`.
        names: Vec<ImportName>,
        /// Whether it was `import *`.
        star: bool,
    },
    /// `global`/`nonlocal`/`del`/`assert`: parsed so the evaluator can explain that they are not supported.
    Unsupported(&'static str),
}

/// One name in an import statement.
#[derive(Clone, Debug, PartialEq)]
pub struct ImportName {
    /// The imported (dotted) name.
    pub name: String,
    /// The `as` name, if any.
    pub alias: Option<Ident>,
    /// Where it was written.
    pub span: Span,
}

/// A `def`.
#[derive(Clone, Debug, PartialEq)]
pub struct FuncDef {
    /// The function's name.
    pub name: Ident,
    /// The parameters in order.
    pub params: Vec<Param>,
    /// The body, shared: the evaluator's closures point at it rather than copy it.
    pub body: std::sync::Arc<Vec<Stmt>>,
    /// Decorators, outermost first (`@op3`).
    pub decorators: Vec<Expr>,
}

/// A function or lambda parameter.
#[derive(Clone, Debug, PartialEq)]
pub struct Param {
    /// The parameter's name.
    pub name: Ident,
    /// The default value, if any.
    pub default: Option<Expr>,
    /// The annotation after `:`, if any (the standard library uses them to check argument types).
    pub annotation: Option<Expr>,
    /// Plain, `*args` or `**kwargs`.
    pub kind: ParamKind,
}

/// How a parameter takes its arguments.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ParamKind {
    /// An ordinary parameter, positional or by keyword.
    Plain,
    /// `*args`: the remaining positional arguments as a tuple.
    VarArgs,
    /// `**kwargs`: not supported by the evaluator, parsed for the error.
    KwArgs,
    /// A bare `*`: the parameters after it are keyword-only.
    KeywordOnlyMarker,
}

/// Something assigned to.
#[derive(Clone, Debug, PartialEq)]
pub enum Target {
    /// A plain name.
    Name(Ident),
    /// `a, b` or `(a, b)` or `[a, b]`.
    Tuple(Vec<Target>, Span),
    /// `*rest` inside a tuple target.
    Starred(Box<Target>, Span),
    /// `x[i]`.
    Index {
        /// The indexed value.
        value: Box<Expr>,
        /// The index.
        index: Box<Expr>,
        /// The whole target.
        span: Span,
    },
    /// `x.name`.
    Attr {
        /// The object.
        value: Box<Expr>,
        /// The attribute.
        attr: Ident,
        /// The whole target.
        span: Span,
    },
}

impl Target {
    /// The span of the whole target.
    pub fn span(&self) -> Span {
        match self {
            Target::Name(ident) => ident.span,
            Target::Tuple(_, span)
            | Target::Starred(_, span)
            | Target::Index { span, .. }
            | Target::Attr { span, .. } => *span,
        }
    }
}

/// An expression with its span.
#[derive(Clone, Debug, PartialEq)]
pub struct Expr {
    /// What kind of expression.
    pub kind: ExprKind,
    /// The whole expression.
    pub span: Span,
}

/// The kinds of expression.
#[derive(Clone, Debug, PartialEq)]
pub enum ExprKind {
    /// A number literal; `is_int` is true for `3` and false for `3.0` or `3e0`.
    Number {
        /// Its value.
        value: f64,
        /// Whether it was written as an integer.
        is_int: bool,
        /// The literal as written (kept for `fmt`).
        text: String,
    },
    /// A string literal (adjacent literals already joined), with its prefix letters.
    Str {
        /// The decoded text.
        value: String,
        /// Whether an `f` prefix was present (f-strings are rejected by the evaluator).
        formatted: bool,
    },
    /// `True` or `False`.
    Bool(bool),
    /// `None`.
    None,
    /// `...`.
    Ellipsis,
    /// A name.
    Name(String),
    /// `(a, b)`.
    Tuple(Vec<Expr>),
    /// `[a, b]`.
    List(Vec<Expr>),
    /// `{k: v}` — parsed for the error only.
    Dict(Vec<(Expr, Expr)>),
    /// `*value` inside a tuple or list display.
    Starred(Box<Expr>),
    /// `value.attr`.
    Attr {
        /// The object.
        value: Box<Expr>,
        /// The attribute name.
        attr: Ident,
    },
    /// `func(args)`.
    Call {
        /// The called value.
        func: Box<Expr>,
        /// The arguments as written.
        args: Vec<Arg>,
    },
    /// `value[index]` (several comma-separated indices make a tuple index).
    Index {
        /// The indexed value.
        value: Box<Expr>,
        /// The index.
        index: Box<Expr>,
    },
    /// `lower:upper:step` inside a subscript.
    Slice {
        /// The lower bound.
        lower: Option<Box<Expr>>,
        /// The upper bound.
        upper: Option<Box<Expr>>,
        /// The step.
        step: Option<Box<Expr>>,
    },
    /// A unary operator.
    Unary {
        /// The operator.
        op: UnaryOp,
        /// The operand.
        operand: Box<Expr>,
    },
    /// A binary operator.
    Binary {
        /// The operator.
        op: BinOp,
        /// The left operand.
        left: Box<Expr>,
        /// The right operand.
        right: Box<Expr>,
    },
    /// `a < b <= c`: a chain of comparisons.
    Compare {
        /// The first operand.
        left: Box<Expr>,
        /// Each operator with its right operand.
        rest: Vec<(CmpOp, Expr)>,
    },
    /// `a and b`, `a or b`.
    BoolOp {
        /// `and` or `or`.
        op: BoolOp,
        /// The left operand.
        left: Box<Expr>,
        /// The right operand.
        right: Box<Expr>,
    },
    /// `then if cond else otherwise`.
    IfElse {
        /// The condition.
        cond: Box<Expr>,
        /// The value when true.
        then: Box<Expr>,
        /// The value when false.
        otherwise: Box<Expr>,
    },
    /// `[elt for target in iter if cond ...]` (also generator expressions).
    ListComp {
        /// The element expression.
        elt: Box<Expr>,
        /// The `for` clauses, outermost first.
        clauses: Vec<CompFor>,
    },
    /// `lambda params: body`.
    Lambda {
        /// The parameters.
        params: Vec<Param>,
        /// The body expression.
        body: Box<Expr>,
    },
}

/// One `for ... in ... if ...` clause of a comprehension.
#[derive(Clone, Debug, PartialEq)]
pub struct CompFor {
    /// The loop variable(s).
    pub target: Target,
    /// The iterated value.
    pub iter: Expr,
    /// The `if` filters.
    pub conds: Vec<Expr>,
}

/// A call argument.
#[derive(Clone, Debug, PartialEq)]
pub enum Arg {
    /// A positional argument.
    Positional(Expr),
    /// `name=value`.
    Keyword(Ident, Expr),
    /// `*values`: spread a list or tuple.
    Star(Expr),
    /// `**mapping`: not supported, parsed for the error.
    DoubleStar(Expr),
}

impl Arg {
    /// The span of the whole argument.
    pub fn span(&self) -> Span {
        match self {
            Arg::Positional(e) | Arg::Star(e) | Arg::DoubleStar(e) => e.span,
            Arg::Keyword(name, e) => name.span.join(e.span),
        }
    }
}

/// Unary operators.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum UnaryOp {
    /// `-x`
    Neg,
    /// `+x`
    Pos,
    /// `not x`
    Not,
    /// `~x`
    Invert,
}

/// Binary operators.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BinOp {
    /// `+`
    Add,
    /// `-`
    Sub,
    /// `*`
    Mul,
    /// `/`
    Div,
    /// `//`
    FloorDiv,
    /// `%`
    Mod,
    /// `**`
    Pow,
    /// `@`
    MatMul,
    /// `|`
    BitOr,
    /// `&`
    BitAnd,
    /// `^`
    BitXor,
    /// `<<`
    Shl,
    /// `>>`
    Shr,
}

impl BinOp {
    /// The operator as written.
    pub fn symbol(self) -> &'static str {
        match self {
            BinOp::Add => "+",
            BinOp::Sub => "-",
            BinOp::Mul => "*",
            BinOp::Div => "/",
            BinOp::FloorDiv => "//",
            BinOp::Mod => "%",
            BinOp::Pow => "**",
            BinOp::MatMul => "@",
            BinOp::BitOr => "|",
            BinOp::BitAnd => "&",
            BinOp::BitXor => "^",
            BinOp::Shl => "<<",
            BinOp::Shr => ">>",
        }
    }
}

/// Comparison operators.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum CmpOp {
    /// `==`
    Eq,
    /// `!=`
    Ne,
    /// `<`
    Lt,
    /// `<=`
    Le,
    /// `>`
    Gt,
    /// `>=`
    Ge,
    /// `is`
    Is,
    /// `is not`
    IsNot,
    /// `in`
    In,
    /// `not in`
    NotIn,
}

impl CmpOp {
    /// The operator as written.
    pub fn symbol(self) -> &'static str {
        match self {
            CmpOp::Eq => "==",
            CmpOp::Ne => "!=",
            CmpOp::Lt => "<",
            CmpOp::Le => "<=",
            CmpOp::Gt => ">",
            CmpOp::Ge => ">=",
            CmpOp::Is => "is",
            CmpOp::IsNot => "is not",
            CmpOp::In => "in",
            CmpOp::NotIn => "not in",
        }
    }
}

/// `and` / `or`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BoolOp {
    /// `and`
    And,
    /// `or`
    Or,
}
