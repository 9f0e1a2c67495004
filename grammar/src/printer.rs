//! Canonical formatting (`flockc fmt`): prints a [`Program`] back as source.
//!
//! The output is a pure function of the syntax tree and the comments, so formatting is idempotent:
//! `format(parse(format(p))) == format(p)`. Comments are kept: a comment on its own line stays
//! before the statement that follows it; a comment after code stays at the end of that line.

use crate::ast::*;

const INDENT: &str = "    ";
const MAX_WIDTH: usize = 100;

/// Formats a parsed program canonically.
///
/// ```
/// let p = flock_grammar::parse("f=sphere( 1 )|box(1.5)").unwrap();
/// assert_eq!(flock_grammar::format_program(&p), "f = sphere(1) | box(1.5)\n");
/// ```
pub fn format_program(program: &Program) -> String {
    let mut printer = Printer {
        out: String::new(),
        comments: &program.comments,
        next_comment: 0,
        blank_lines: &program.blank_lines,
    };
    printer.block(&program.body, 0);
    printer.flush_comments_before(u32::MAX, 0);
    let mut out = printer.out;
    while out.ends_with("\n\n") {
        out.pop();
    }
    if !out.is_empty() && !out.ends_with('\n') {
        out.push('\n');
    }
    out
}

struct Printer<'a> {
    out: String,
    comments: &'a [Comment],
    next_comment: usize,
    blank_lines: &'a [u32],
}

impl Printer<'_> {
    fn flush_comments_before(&mut self, offset: u32, depth: usize) {
        while let Some(c) = self.comments.get(self.next_comment) {
            if c.span.start >= offset {
                break;
            }
            self.push_indent(depth);
            self.out.push('#');
            self.out.push_str(c.text.trim_end());
            self.out.push('\n');
            self.next_comment += 1;
        }
    }

    /// Appends the trailing comments that stand on the same source line as `end` (any comment
    /// before the next statement that was written after code).
    fn trailing_comments(&mut self, end: u32, next_start: u32) {
        let mut first = true;
        while let Some(c) = self.comments.get(self.next_comment) {
            if !(c.trailing && c.span.start >= end && c.span.start < next_start) {
                break;
            }
            if first {
                self.out.push_str("  #");
                first = false;
            } else {
                self.out.push_str(" #");
            }
            self.out.push_str(c.text.trim_end());
            self.next_comment += 1;
        }
    }

    fn push_indent(&mut self, depth: usize) {
        for _ in 0..depth {
            self.out.push_str(INDENT);
        }
    }

    fn block(&mut self, body: &[Stmt], depth: usize) {
        for (i, stmt) in body.iter().enumerate() {
            let is_def = matches!(stmt.kind, StmtKind::Def(_));
            let start = match &stmt.kind {
                StmtKind::Def(def) => def
                    .decorators
                    .first()
                    .map_or(stmt.span.start, |d| d.span.start.saturating_sub(1)),
                _ => stmt.span.start,
            };
            let around_def =
                depth == 0 && (is_def || matches!(body[i - 1.min(i)].kind, StmtKind::Def(_)));
            let had_blank = i > 0 && {
                let prev_end = last_end(&body[i - 1]);
                self.blank_lines.iter().any(|&b| b > prev_end && b < start)
            };
            if i > 0 && (around_def || had_blank) {
                self.out.push('\n');
            }
            self.flush_comments_before(start, depth);
            let next_start = body.get(i + 1).map_or(u32::MAX, |s| s.span.start);
            self.stmt(stmt, depth, next_start);
        }
    }

    fn stmt(&mut self, stmt: &Stmt, depth: usize, next_start: u32) {
        match &stmt.kind {
            StmtKind::Def(def) => {
                for d in &def.decorators {
                    self.push_indent(depth);
                    self.out.push('@');
                    self.out.push_str(&expr(d));
                    self.out.push('\n');
                }
                self.push_indent(depth);
                self.out
                    .push_str(&format!("def {}({}):", def.name.name, params(&def.params)));
                self.body(&def.body, depth, stmt.span.end, next_start);
            }
            StmtKind::For {
                target: t,
                iter,
                body,
            } => {
                self.flush_comments_before(iter.span.end, depth);
                self.push_indent(depth);
                self.out
                    .push_str(&format!("for {} in {}:", target(t, false), expr_top(iter)));
                self.body(body, depth, stmt.span.end, next_start);
            }
            StmtKind::While { cond, body } => {
                self.flush_comments_before(cond.span.end, depth);
                self.push_indent(depth);
                self.out.push_str(&format!("while {}:", expr(cond)));
                self.body(body, depth, stmt.span.end, next_start);
            }
            StmtKind::If { branches, orelse } => {
                for (i, (cond, body)) in branches.iter().enumerate() {
                    self.flush_comments_before(cond.span.end, depth);
                    self.push_indent(depth);
                    let kw = if i == 0 { "if" } else { "elif" };
                    self.out.push_str(&format!("{kw} {}:", expr(cond)));
                    let next = branches.get(i + 1).map_or_else(
                        || {
                            orelse
                                .as_ref()
                                .and_then(|b| b.first())
                                .map_or(next_start, |s| s.span.start)
                        },
                        |(c, _)| c.span.start,
                    );
                    self.body(body, depth, cond.span.end, next);
                }
                if let Some(body) = orelse {
                    self.push_indent(depth);
                    self.out.push_str("else:");
                    self.body(
                        body,
                        depth,
                        body.first().map_or(stmt.span.end, |s| s.span.start),
                        next_start,
                    );
                }
            }
            _ => {
                // Comments inside the statement (between the lines of a bracketed or
                // continued expression) stay with it, on lines of their own before it.
                self.flush_comments_before(stmt.span.end, depth);
                self.push_indent(depth);
                let line = simple(stmt);
                self.out.push_str(&line);
                self.trailing_comments(stmt.span.end, next_start);
                self.out.push('\n');
            }
        }
    }

    fn body(&mut self, body: &[Stmt], depth: usize, header_end: u32, next_start: u32) {
        let first_start = body.first().map_or(next_start, |s| s.span.start);
        self.trailing_comments(header_end, first_start);
        self.out.push('\n');
        if body.is_empty() {
            self.push_indent(depth + 1);
            self.out.push_str("pass\n");
        } else {
            self.block(body, depth + 1);
        }
    }
}

/// Where a statement ends in the source, its nested blocks included.
fn last_end(stmt: &Stmt) -> u32 {
    let nested = match &stmt.kind {
        StmtKind::Def(d) => d.body.last(),
        StmtKind::For { body, .. } | StmtKind::While { body, .. } => body.last(),
        StmtKind::If { branches, orelse } => orelse
            .as_ref()
            .and_then(|b| b.last())
            .or_else(|| branches.last().and_then(|(_, b)| b.last())),
        _ => None,
    };
    nested.map_or(stmt.span.end, last_end).max(stmt.span.end)
}

fn simple(stmt: &Stmt) -> String {
    match &stmt.kind {
        StmtKind::Expr(e) => expr_top(e),
        StmtKind::Assign { targets, value } => {
            let mut s = String::new();
            for t in targets {
                s.push_str(&target(t, false));
                s.push_str(" = ");
            }
            s.push_str(&expr_top(value));
            s
        }
        StmtKind::AugAssign {
            target: t,
            op,
            value,
        } => format!("{} {}= {}", target(t, false), op.symbol(), expr_top(value)),
        StmtKind::Return(None) => "return".into(),
        StmtKind::Return(Some(e)) => format!("return {}", expr_top(e)),
        StmtKind::Pass => "pass".into(),
        StmtKind::Break => "break".into(),
        StmtKind::Continue => "continue".into(),
        StmtKind::Import(names) => format!(
            "import {}",
            names.iter().map(import_name).collect::<Vec<_>>().join(", ")
        ),
        StmtKind::FromImport {
            module,
            names,
            star,
        } => {
            if *star {
                format!("from {module} import *")
            } else {
                format!(
                    "from {module} import {}",
                    names.iter().map(import_name).collect::<Vec<_>>().join(", ")
                )
            }
        }
        StmtKind::Unsupported(what) => format!("{what} ..."),
        StmtKind::Def(_) | StmtKind::For { .. } | StmtKind::While { .. } | StmtKind::If { .. } => {
            String::new()
        }
    }
}

fn import_name(n: &ImportName) -> String {
    match &n.alias {
        Some(a) => format!("{} as {}", n.name, a.name),
        None => n.name.clone(),
    }
}

fn params(ps: &[Param]) -> String {
    ps.iter()
        .map(|p| match p.kind {
            ParamKind::Plain => {
                let mut s = p.name.name.clone();
                if let Some(a) = &p.annotation {
                    s.push_str(": ");
                    s.push_str(&expr(a));
                }
                if let Some(d) = &p.default {
                    s.push_str(if p.annotation.is_some() { " = " } else { "=" });
                    s.push_str(&expr(d));
                }
                s
            }
            ParamKind::VarArgs => format!("*{}", p.name.name),
            ParamKind::KwArgs => format!("**{}", p.name.name),
            ParamKind::KeywordOnlyMarker => "*".into(),
        })
        .collect::<Vec<_>>()
        .join(", ")
}

fn target(t: &Target, nested: bool) -> String {
    match t {
        Target::Name(i) => i.name.clone(),
        Target::Tuple(items, _) => {
            let inner = items
                .iter()
                .map(|t| target(t, true))
                .collect::<Vec<_>>()
                .join(", ");
            let inner = if items.len() == 1 {
                format!("{inner},")
            } else {
                inner
            };
            if nested { format!("({inner})") } else { inner }
        }
        Target::Starred(t, _) => format!("*{}", target(t, true)),
        Target::Index { value, index, .. } => {
            format!("{}[{}]", expr_prec(value, PREC_POSTFIX), subscript(index))
        }
        Target::Attr { value, attr, .. } => {
            format!("{}.{}", expr_prec(value, PREC_POSTFIX), attr.name)
        }
    }
}

/// An expression at statement level, where a bare tuple needs no parentheses.
fn expr_top(e: &Expr) -> String {
    match &e.kind {
        ExprKind::Tuple(items) if !items.is_empty() => {
            let s = items.iter().map(expr).collect::<Vec<_>>().join(", ");
            if items.len() == 1 { format!("{s},") } else { s }
        }
        _ => expr(e),
    }
}

const PREC_LAMBDA: u8 = 0;
const PREC_IFELSE: u8 = 1;
const PREC_OR: u8 = 2;
const PREC_AND: u8 = 3;
const PREC_NOT: u8 = 4;
const PREC_CMP: u8 = 5;
const PREC_BITOR: u8 = 6;
const PREC_BITXOR: u8 = 7;
const PREC_BITAND: u8 = 8;
const PREC_SHIFT: u8 = 9;
const PREC_ARITH: u8 = 10;
const PREC_TERM: u8 = 11;
const PREC_UNARY: u8 = 12;
const PREC_POW: u8 = 13;
const PREC_POSTFIX: u8 = 14;

fn binop_prec(op: BinOp) -> u8 {
    match op {
        BinOp::BitOr => PREC_BITOR,
        BinOp::BitXor => PREC_BITXOR,
        BinOp::BitAnd => PREC_BITAND,
        BinOp::Shl | BinOp::Shr => PREC_SHIFT,
        BinOp::Add | BinOp::Sub => PREC_ARITH,
        BinOp::Mul | BinOp::Div | BinOp::FloorDiv | BinOp::Mod | BinOp::MatMul => PREC_TERM,
        BinOp::Pow => PREC_POW,
    }
}

fn prec(e: &Expr) -> u8 {
    match &e.kind {
        ExprKind::Lambda { .. } => PREC_LAMBDA,
        ExprKind::IfElse { .. } => PREC_IFELSE,
        ExprKind::BoolOp { op: BoolOp::Or, .. } => PREC_OR,
        ExprKind::BoolOp {
            op: BoolOp::And, ..
        } => PREC_AND,
        ExprKind::Unary {
            op: UnaryOp::Not, ..
        } => PREC_NOT,
        ExprKind::Compare { .. } => PREC_CMP,
        ExprKind::Binary { op, .. } => binop_prec(*op),
        ExprKind::Unary { .. } => PREC_UNARY,
        ExprKind::Number { value, .. } if *value < 0.0 || (value.is_sign_negative()) => PREC_UNARY,
        _ => PREC_POSTFIX,
    }
}

fn expr_prec(e: &Expr, min: u8) -> String {
    let s = expr(e);
    if prec(e) < min { format!("({s})") } else { s }
}

fn expr(e: &Expr) -> String {
    match &e.kind {
        ExprKind::Number { text, .. } => text.clone(),
        ExprKind::Str { value, formatted } => {
            let prefix = if *formatted { "f" } else { "" };
            format!("{prefix}{}", quote(value))
        }
        ExprKind::Bool(true) => "True".into(),
        ExprKind::Bool(false) => "False".into(),
        ExprKind::None => "None".into(),
        ExprKind::Ellipsis => "...".into(),
        ExprKind::Name(n) => n.clone(),
        ExprKind::Tuple(items) => match items.len() {
            1 => format!("({},)", expr(&items[0])),
            _ => format!(
                "({})",
                items.iter().map(expr).collect::<Vec<_>>().join(", ")
            ),
        },
        ExprKind::List(items) => wrap_list("[", items.iter().map(expr).collect(), "]"),
        ExprKind::Dict(items) => format!(
            "{{{}}}",
            items
                .iter()
                .map(|(k, v)| format!("{}: {}", expr(k), expr(v)))
                .collect::<Vec<_>>()
                .join(", ")
        ),
        ExprKind::Starred(inner) => format!("*{}", expr_prec(inner, PREC_BITOR)),
        ExprKind::Attr { value, attr } => format!("{}.{}", attr_base(value), attr.name),
        ExprKind::Call { func, args } => {
            let items = args.iter().map(arg).collect::<Vec<_>>();
            let head = expr_prec(func, PREC_POSTFIX);
            let open = format!("{head}(");
            wrap_list(&open, items, ")")
        }
        ExprKind::Index { value, index } => {
            format!("{}[{}]", expr_prec(value, PREC_POSTFIX), subscript(index))
        }
        ExprKind::Slice { lower, upper, step } => {
            let part = |p: &Option<Box<Expr>>| p.as_ref().map(|e| expr(e)).unwrap_or_default();
            match step {
                Some(_) => format!("{}:{}:{}", part(lower), part(upper), part(step)),
                None => format!("{}:{}", part(lower), part(upper)),
            }
        }
        ExprKind::Unary { op, operand } => match op {
            UnaryOp::Not => format!("not {}", expr_prec(operand, PREC_NOT)),
            UnaryOp::Neg => format!("-{}", expr_prec(operand, PREC_UNARY)),
            UnaryOp::Pos => format!("+{}", expr_prec(operand, PREC_UNARY)),
            UnaryOp::Invert => format!("~{}", expr_prec(operand, PREC_UNARY)),
        },
        ExprKind::Binary { op, left, right } => {
            let p = binop_prec(*op);
            if *op == BinOp::Pow {
                // Right-associative; the left operand binds tighter than unary minus.
                let l = expr_prec(left, PREC_POSTFIX);
                let r = expr_prec(right, PREC_UNARY);
                format!("{l} ** {r}")
            } else {
                let l = expr_prec(left, p);
                let r = expr_prec(right, p + 1);
                format!("{l} {} {r}", op.symbol())
            }
        }
        ExprKind::Compare { left, rest } => {
            let mut s = expr_prec(left, PREC_CMP + 1);
            for (op, right) in rest {
                s.push_str(&format!(
                    " {} {}",
                    op.symbol(),
                    expr_prec(right, PREC_CMP + 1)
                ));
            }
            s
        }
        ExprKind::BoolOp { op, left, right } => {
            let (p, word) = match op {
                BoolOp::Or => (PREC_OR, "or"),
                BoolOp::And => (PREC_AND, "and"),
            };
            format!("{} {word} {}", expr_prec(left, p), expr_prec(right, p + 1))
        }
        ExprKind::IfElse {
            cond,
            then,
            otherwise,
        } => format!(
            "{} if {} else {}",
            expr_prec(then, PREC_OR),
            expr_prec(cond, PREC_OR),
            expr_prec(otherwise, PREC_IFELSE)
        ),
        ExprKind::ListComp { elt, clauses } => {
            let mut s = format!("[{}", expr(elt));
            for c in clauses {
                s.push_str(&format!(
                    " for {} in {}",
                    target(&c.target, false),
                    expr_prec(&c.iter, PREC_OR)
                ));
                for cond in &c.conds {
                    s.push_str(&format!(" if {}", expr_prec(cond, PREC_OR)));
                }
            }
            s.push(']');
            s
        }
        ExprKind::Lambda { params: ps, body } => {
            if ps.is_empty() {
                format!("lambda: {}", expr(body))
            } else {
                format!("lambda {}: {}", params(ps), expr(body))
            }
        }
    }
}

/// `1 .real` would be needed for an int literal followed by an attribute; parenthesise instead.
fn attr_base(value: &Expr) -> String {
    match &value.kind {
        ExprKind::Number { .. } => format!("({})", expr(value)),
        _ => expr_prec(value, PREC_POSTFIX),
    }
}

fn subscript(index: &Expr) -> String {
    match &index.kind {
        ExprKind::Tuple(items) if !items.is_empty() => {
            let s = items.iter().map(expr).collect::<Vec<_>>().join(", ");
            if items.len() == 1 { format!("{s},") } else { s }
        }
        _ => expr(index),
    }
}

fn arg(a: &Arg) -> String {
    match a {
        Arg::Positional(e) => expr(e),
        Arg::Keyword(name, e) => format!("{}={}", name.name, expr(e)),
        Arg::Star(e) => format!("*{}", expr_prec(e, PREC_BITOR)),
        Arg::DoubleStar(e) => format!("**{}", expr_prec(e, PREC_BITOR)),
    }
}

/// Joins items inside brackets, breaking one item per line when the line would be too long.
/// The wrapped form re-parses to the same tree, so formatting stays idempotent.
fn wrap_list(open: &str, items: Vec<String>, close: &str) -> String {
    let flat = format!("{open}{}{close}", items.join(", "));
    if flat.len() <= MAX_WIDTH || items.len() < 2 || flat.contains('\n') {
        return flat;
    }
    let mut s = String::from(open);
    s.push('\n');
    for item in items {
        s.push_str(INDENT);
        s.push_str(&item.replace('\n', &format!("\n{INDENT}")));
        s.push_str(",\n");
    }
    s.push_str(close);
    s
}

fn quote(s: &str) -> String {
    let q = if s.contains('\'') && !s.contains('"') {
        '"'
    } else {
        '\''
    };
    let mut out = String::new();
    out.push(q);
    for c in s.chars() {
        match c {
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\t' => out.push_str("\\t"),
            '\r' => out.push_str("\\r"),
            '\0' => out.push_str("\\0"),
            c if c == q => {
                out.push('\\');
                out.push(c);
            }
            c => out.push(c),
        }
    }
    out.push(q);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trailing_comments_stay_on_their_line() {
        let p = crate::parse("x=1  # a\nif x:  # b\n    y = 2  # c\n# d\nz = 3\n").expect("parses");
        assert_eq!(
            format_program(&p),
            "x = 1  # a\nif x:  # b\n    y = 2  # c\n# d\nz = 3\n",
            "{:?} {:?}",
            p.comments,
            p.body
        );
    }

    #[test]
    fn a_comment_inside_a_statement_stays_in_its_block() {
        let source = "for i in range(2):\n    x = (1 +\n# c\n 2)\ny = 3\n";
        let once = format_program(&crate::parse(source).expect("parses"));
        assert_eq!(once, "for i in range(2):\n    # c\n    x = 1 + 2\ny = 3\n");
        let twice = format_program(&crate::parse(&once).expect("parses again"));
        assert_eq!(once, twice);
    }
}
