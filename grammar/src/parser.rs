//! From source text to [`Program`]: logical lines are parsed with the pest grammar one at a time,
//! then statements are nested into blocks by indentation.

use pest::Parser as _;
use pest::iterators::Pair;

use crate::ast::*;
use crate::lexer::{LogicalLine, split_lines};
use crate::{Limits, SyntaxError};

#[derive(pest_derive::Parser)]
#[grammar = "flock.pest"]
struct FlockParser;

/// Parses a whole program. All syntax errors found are returned together, in source order.
///
/// ```
/// let program = flock_grammar::parse("f = sphere(1) | box(1.5)\n").unwrap();
/// assert_eq!(program.body.len(), 1);
/// ```
pub fn parse(source: &str) -> Result<Program, Vec<SyntaxError>> {
    parse_with_limits(source, &Limits::default())
}

/// Parses a whole program under explicit [`Limits`].
pub fn parse_with_limits(source: &str, limits: &Limits) -> Result<Program, Vec<SyntaxError>> {
    if source.len() > limits.max_source_bytes {
        return Err(vec![SyntaxError {
            message: format!(
                "the program is {} bytes long, over the limit of {} bytes",
                source.len(),
                limits.max_source_bytes
            ),
            span: Span::new(0, 0),
            label: "the program starts here".into(),
            help: "shape programs are short; split the data out or simplify the program".into(),
        }]);
    }
    let split = split_lines(source);
    let mut errors: Vec<SyntaxError> = split
        .errors
        .iter()
        .map(|e| SyntaxError {
            message: e.message.clone(),
            span: e.span,
            label: "here".into(),
            help: e.help.clone(),
        })
        .collect();

    let mut parsed = Vec::new();
    for line in split.lines.iter().filter(|l| l.has_code) {
        let text = &source[line.span.range()];
        if line.mixed_indent {
            errors.push(SyntaxError {
                message: "indentation mixes tabs and spaces".into(),
                span: Span::new(
                    line.span.start as usize,
                    line.span.start as usize + line.indent.min(text.len()),
                ),
                label: "this indentation".into(),
                help: "indent with spaces only (4 per level)".into(),
            });
        }
        let builder = Builder {
            base: line.span.start as usize,
            limits,
            depth: 0,
            height: 0,
        };
        match check_nesting(text, limits.max_nesting) {
            Some(offset) => errors.push(SyntaxError {
                message: format!(
                    "expression nested deeper than the limit of {}",
                    limits.max_nesting
                ),
                span: Span::new(
                    line.span.start as usize + offset,
                    line.span.start as usize + offset + 1,
                ),
                label: "too deep".into(),
                help: "name parts of the expression with assignments".into(),
            }),
            None => match FlockParser::parse(Rule::line, text) {
                Ok(mut pairs) => match builder.line(pairs.next(), line) {
                    Ok(Some(item)) => parsed.push(item),
                    Ok(None) => {}
                    Err(e) => errors.push(e),
                },
                Err(e) => errors.push(convert_pest_error(e, line.span.start as usize, text)),
            },
        }
    }
    if !errors.is_empty() {
        errors.sort_by_key(|e| e.span.start);
        return Err(errors);
    }
    let mut cursor = 0;
    let body = nest(&parsed, &mut cursor, 0, &mut errors, source);
    if !errors.is_empty() {
        return Err(errors);
    }
    Ok(Program {
        body,
        blank_lines: split
            .lines
            .iter()
            .filter(|l| !l.has_code && source[l.span.range()].trim().is_empty())
            .map(|l| l.span.start)
            .collect(),
        comments: split.comments,
    })
}

/// Bracket nesting deeper than `max` would make the recursive-descent parser recurse deeply;
/// refuse it up front. Returns the offset of the first bracket over the limit.
fn check_nesting(text: &str, max: usize) -> Option<usize> {
    let mut depth = 0usize;
    let mut unary_run = 0usize;
    let mut in_string: Option<u8> = None;
    for (i, b) in text.bytes().enumerate() {
        if let Some(q) = in_string {
            if b == q {
                in_string = None;
            }
            continue;
        }
        match b {
            b'"' | b'\'' => in_string = Some(b),
            b'#' => {
                // A comment runs to the end of its physical line.
                unary_run = 0;
                in_string = Some(b'\n');
            }
            b'(' | b'[' | b'{' => {
                depth += 1;
                if depth > max {
                    return Some(i);
                }
            }
            b')' | b']' | b'}' => depth = depth.saturating_sub(1),
            b'-' | b'+' | b'~' => {
                unary_run += 1;
                if unary_run > max {
                    return Some(i);
                }
            }
            b' ' => {}
            _ => unary_run = 0,
        }
    }
    None
}

/// A parsed logical line before nesting.
#[derive(Debug)]
enum Item {
    Simple(Vec<Stmt>, usize),
    Header(Header, usize, Span),
    Decorator(Expr, usize),
}

#[derive(Debug)]
struct Header {
    kind: HeaderKind,
    inline: Option<Vec<Stmt>>,
}

#[derive(Debug)]
enum HeaderKind {
    Def { name: Ident, params: Vec<Param> },
    For { target: Target, iter: Expr },
    If(Expr),
    Elif(Expr),
    Else,
    While(Expr),
    Unsupported(String),
}

impl Item {
    fn indent(&self) -> usize {
        match self {
            Item::Simple(_, i) | Item::Header(_, i, _) | Item::Decorator(_, i) => *i,
        }
    }
    fn span(&self) -> Span {
        match self {
            Item::Simple(stmts, _) => stmts.first().map(|s| s.span).unwrap_or_default(),
            Item::Header(_, _, span) => *span,
            Item::Decorator(e, _) => e.span,
        }
    }
}

fn nest(
    items: &[Item],
    cursor: &mut usize,
    indent: usize,
    errors: &mut Vec<SyntaxError>,
    source: &str,
) -> Vec<Stmt> {
    let mut body: Vec<Stmt> = Vec::new();
    let mut decorators: Vec<Expr> = Vec::new();
    while *cursor < items.len() {
        let item = &items[*cursor];
        let item_indent = item.indent();
        if item_indent < indent {
            break;
        }
        if item_indent > indent {
            errors.push(SyntaxError {
                message: "unexpected indentation".into(),
                span: line_start_span(item.span(), source),
                label: "this line is indented more than the one before".into(),
                help:
                    "remove the extra indentation, or end the line before with `:` to open a block"
                        .into(),
            });
            *cursor += 1;
            continue;
        }
        *cursor += 1;
        match item {
            Item::Simple(stmts, _) => {
                if let Some(d) = decorators.first() {
                    errors.push(decorator_without_def(d.span));
                    decorators.clear();
                }
                body.extend(stmts.iter().cloned());
            }
            Item::Decorator(expr, _) => decorators.push(expr.clone()),
            Item::Header(header, _, span) => {
                let block = header_block(header, *span, items, cursor, indent, errors, source);
                let span = *span;
                match &header.kind {
                    HeaderKind::Def { name, params } => {
                        body.push(Stmt {
                            kind: StmtKind::Def(FuncDef {
                                name: name.clone(),
                                params: params.clone(),
                                body: std::sync::Arc::new(block),
                                decorators: std::mem::take(&mut decorators),
                            }),
                            span,
                        });
                        continue;
                    }
                    HeaderKind::For { target, iter } => body.push(Stmt {
                        kind: StmtKind::For { target: target.clone(), iter: iter.clone(), body: block },
                        span,
                    }),
                    HeaderKind::While(cond) => body.push(Stmt {
                        kind: StmtKind::While { cond: cond.clone(), body: block },
                        span,
                    }),
                    HeaderKind::If(cond) => body.push(Stmt {
                        kind: StmtKind::If { branches: vec![(cond.clone(), block)], orelse: None },
                        span,
                    }),
                    HeaderKind::Elif(_) | HeaderKind::Else
                        if !matches!(body.last(), Some(Stmt { kind: StmtKind::If { orelse: None, .. }, .. })) =>
                    {
                        errors.push(SyntaxError {
                            message: format!("`{}` without a matching `if`", if matches!(header.kind, HeaderKind::Else) { "else" } else { "elif" }),
                            span,
                            label: "no `if` before this at the same indentation".into(),
                            help: "indent it like the `if` it belongs to".into(),
                        });
                    }
                    HeaderKind::Elif(cond) => {
                        if let Some(Stmt { kind: StmtKind::If { branches, .. }, span: if_span }) = body.last_mut() {
                            branches.push((cond.clone(), block));
                            *if_span = if_span.join(span);
                        }
                    }
                    HeaderKind::Else => {
                        if let Some(Stmt { kind: StmtKind::If { orelse, .. }, .. }) = body.last_mut() {
                            *orelse = Some(block);
                        }
                    }
                    HeaderKind::Unsupported(kw) => errors.push(SyntaxError {
                        message: format!("`{kw}` statements are not part of Flock"),
                        span,
                        label: "not supported".into(),
                        help: match kw.as_str() {
                            "class" => "define shapes with functions (`def`) instead of classes".into(),
                            "try" | "except" | "finally" => "Flock programs cannot fail at run time, so there is nothing to catch; remove the `try`".into(),
                            _ => "remove it; Flock programs are pure functions of the point".into(),
                        },
                    }),
                }
                if let Some(d) = decorators.first() {
                    errors.push(decorator_without_def(d.span));
                    decorators.clear();
                }
            }
        }
    }
    if let Some(d) = decorators.first() {
        errors.push(decorator_without_def(d.span));
    }
    body
}

fn decorator_without_def(span: Span) -> SyntaxError {
    SyntaxError {
        message: "decorator without a function".into(),
        span,
        label: "this decorator".into(),
        help: "put a `def` on the line after the decorator".into(),
    }
}

fn line_start_span(span: Span, source: &str) -> Span {
    let start = source[..span.start as usize]
        .rfind('\n')
        .map_or(0, |p| p + 1);
    Span::new(start, span.start as usize)
}

fn header_block(
    header: &Header,
    span: Span,
    items: &[Item],
    cursor: &mut usize,
    indent: usize,
    errors: &mut Vec<SyntaxError>,
    source: &str,
) -> Vec<Stmt> {
    if let Some(inline) = &header.inline {
        return inline.clone();
    }
    match items.get(*cursor) {
        Some(next) if next.indent() > indent => {
            let inner = next.indent();
            nest(items, cursor, inner, errors, source)
        }
        _ => {
            if !matches!(header.kind, HeaderKind::Unsupported(_)) {
                errors.push(SyntaxError {
                    message: "expected an indented block".into(),
                    span,
                    label: "this line ends with `:`, so a block must follow".into(),
                    help: "indent the next line by 4 spaces, or write `pass` there".into(),
                });
            }
            Vec::new()
        }
    }
}

/// Below this much free stack, a recursive step continues on a new segment ...
const STACK_RED_ZONE: usize = 128 * 1024;
/// ... of this size.
const STACK_GROW: usize = 4 * 1024 * 1024;

struct Builder<'a> {
    base: usize,
    limits: &'a Limits,
    /// Nested expressions above the node being built (brackets, calls, prefix operators).
    depth: usize,
    /// Levels of the syntax tree above the node being built: every operator of a chain counts,
    /// so that `1 + 1 + ... + 1` cannot build a tree too deep for the passes that walk it.
    height: usize,
}

type R<T> = Result<T, SyntaxError>;

impl Builder<'_> {
    /// The span of a pair without the white space and comments pest's implicit rules may have
    /// consumed at its end (before an optional trailing `,` or `;` that was not there).
    fn span(&self, pair: &Pair<'_, Rule>) -> Span {
        let s = pair.as_span();
        let end = s.start() + content_end(pair.as_str());
        Span::new(self.base + s.start(), self.base + end)
    }

    fn line(&self, pair: Option<Pair<'_, Rule>>, line: &LogicalLine) -> R<Option<Item>> {
        let Some(pair) = pair else { return Ok(None) };
        let Some(inner) = pair.into_inner().find(|p| p.as_rule() != Rule::EOI) else {
            return Ok(None);
        };
        let indent = line.indent;
        Ok(Some(match inner.as_rule() {
            Rule::decorator => {
                let expr = self.expr(first(inner)?)?;
                Item::Decorator(expr, indent)
            }
            Rule::compound_header => {
                let span = self.span(&inner);
                let header = self.header(first(inner)?)?;
                Item::Header(header, indent, span)
            }
            Rule::simple_stmts => Item::Simple(self.simple_stmts(inner)?, indent),
            _ => return Err(internal(self.span(&inner))),
        }))
    }

    fn header(&self, pair: Pair<'_, Rule>) -> R<Header> {
        let rule = pair.as_rule();
        let mut inner: Vec<Pair<'_, Rule>> = pair.into_inner().collect();
        let inline = match inner.last() {
            Some(p) if p.as_rule() == Rule::simple_stmts => {
                let p = inner.pop().ok_or_else(|| internal(Span::default()))?;
                Some(self.simple_stmts(p)?)
            }
            _ => None,
        };
        let kind = match rule {
            Rule::def_header => {
                let mut it = inner.into_iter().skip(1);
                let name = self.ident(it.next().ok_or_else(|| internal(Span::default()))?);
                let mut params = Vec::new();
                for p in it {
                    if p.as_rule() == Rule::params {
                        params = self.params(p)?;
                    }
                }
                HeaderKind::Def { name, params }
            }
            Rule::for_header => {
                let target = self.for_targets(
                    inner
                        .get(1)
                        .cloned()
                        .ok_or_else(|| internal(Span::default()))?,
                )?;
                let iter = self.expr_list(
                    inner
                        .get(3)
                        .cloned()
                        .ok_or_else(|| internal(Span::default()))?,
                )?;
                HeaderKind::For { target, iter }
            }
            Rule::if_header | Rule::elif_header | Rule::while_header => {
                let cond = self.expr(
                    inner
                        .get(1)
                        .cloned()
                        .ok_or_else(|| internal(Span::default()))?,
                )?;
                match rule {
                    Rule::if_header => HeaderKind::If(cond),
                    Rule::elif_header => HeaderKind::Elif(cond),
                    _ => HeaderKind::While(cond),
                }
            }
            Rule::else_header => HeaderKind::Else,
            Rule::unsupported_header => HeaderKind::Unsupported(
                inner
                    .first()
                    .map(|p| p.as_str().to_string())
                    .unwrap_or_default(),
            ),
            _ => return Err(internal(Span::default())),
        };
        Ok(Header { kind, inline })
    }

    fn simple_stmts(&self, pair: Pair<'_, Rule>) -> R<Vec<Stmt>> {
        pair.into_inner().map(|p| self.simple_stmt(p)).collect()
    }

    fn simple_stmt(&self, pair: Pair<'_, Rule>) -> R<Stmt> {
        let span = self.span(&pair);
        let rule = pair.as_rule();
        let kind = match rule {
            Rule::pass_stmt => StmtKind::Pass,
            Rule::break_stmt => StmtKind::Break,
            Rule::continue_stmt => StmtKind::Continue,
            Rule::return_stmt => {
                let value = pair
                    .into_inner()
                    .nth(1)
                    .map(|p| self.expr_list(p))
                    .transpose()?;
                StmtKind::Return(value)
            }
            Rule::global_stmt => StmtKind::Unsupported("global"),
            Rule::del_stmt => StmtKind::Unsupported("del"),
            Rule::assert_stmt => StmtKind::Unsupported("assert"),
            Rule::import_stmt => {
                let mut names = Vec::new();
                for p in pair.into_inner().filter(|p| p.as_rule() == Rule::dotted_as) {
                    let pspan = self.span(&p);
                    let it = p.into_inner();
                    names.push(self.import_name(it, pspan));
                }
                StmtKind::Import(names)
            }
            Rule::from_stmt => {
                let mut module = String::new();
                let mut names = Vec::new();
                let mut star = false;
                for p in pair.into_inner() {
                    match p.as_rule() {
                        Rule::from_module => module = p.as_str().split_whitespace().collect(),
                        Rule::import_star => star = true,
                        Rule::import_names => {
                            for n in p.into_inner() {
                                let nspan = self.span(&n);
                                let it = n.into_inner();
                                names.push(self.import_name(it, nspan));
                            }
                        }
                        _ => {}
                    }
                }
                StmtKind::FromImport {
                    module,
                    names,
                    star,
                }
            }
            Rule::assign => {
                let mut parts: Vec<Pair<'_, Rule>> = pair.into_inner().collect();
                let value = parts.pop().ok_or_else(|| internal(span))?;
                let value = self.expr_list(value)?;
                let targets = parts
                    .into_iter()
                    .map(|p| self.target_list(p))
                    .collect::<R<Vec<_>>>()?;
                StmtKind::Assign { targets, value }
            }
            Rule::aug_assign => {
                let mut it = pair.into_inner();
                let target = self.target(it.next().ok_or_else(|| internal(span))?)?;
                let op_pair = it.next().ok_or_else(|| internal(span))?;
                let op = match op_pair.as_str() {
                    "|=" => BinOp::BitOr,
                    "&=" => BinOp::BitAnd,
                    "-=" => BinOp::Sub,
                    "+=" => BinOp::Add,
                    "*=" => BinOp::Mul,
                    "/=" => BinOp::Div,
                    "//=" => BinOp::FloorDiv,
                    "%=" => BinOp::Mod,
                    "**=" => BinOp::Pow,
                    _ => BinOp::BitXor,
                };
                let value = self.expr_list(it.next().ok_or_else(|| internal(span))?)?;
                StmtKind::AugAssign { target, op, value }
            }
            Rule::expr_stmt => StmtKind::Expr(self.expr_list(first(pair)?)?),
            _ => return Err(internal(span)),
        };
        Ok(Stmt { kind, span })
    }

    /// `name` or `a.b` with an optional `as alias`, from the pairs of `dotted_as` or `ident_as`.
    fn import_name<'i>(
        &self,
        mut it: impl Iterator<Item = Pair<'i, Rule>>,
        span: Span,
    ) -> ImportName {
        let name = it
            .next()
            .map(|n| n.as_str().split_whitespace().collect::<String>())
            .unwrap_or_default();
        let alias = it
            .find(|p| p.as_rule() == Rule::ident)
            .map(|p| self.ident(p));
        ImportName { name, alias, span }
    }

    fn target_list(&self, pair: Pair<'_, Rule>) -> R<Target> {
        let span = self.span(&pair);
        let trailing_comma = pair.as_str().trim_end().ends_with(',');
        let mut targets = pair
            .into_inner()
            .map(|p| self.target(p))
            .collect::<R<Vec<_>>>()?;
        if targets.len() == 1 && !trailing_comma {
            return targets.pop().ok_or_else(|| internal(span));
        }
        Ok(Target::Tuple(targets, span))
    }

    fn target(&self, pair: Pair<'_, Rule>) -> R<Target> {
        let span = self.span(&pair);
        let inner = first(pair)?;
        match inner.as_rule() {
            Rule::target_list => match self.target_list(inner)? {
                t @ Target::Tuple(..) => Ok(t),
                single => Ok(Target::Tuple(vec![single], span)),
            },
            Rule::starred_target => {
                let t = self.expr_to_target(self.postfix(first(inner)?)?)?;
                Ok(Target::Starred(Box::new(t), span))
            }
            Rule::postfix => self.expr_to_target(self.postfix(inner)?),
            _ => Err(internal(span)),
        }
    }

    fn expr_to_target(&self, expr: Expr) -> R<Target> {
        let span = expr.span;
        match expr.kind {
            ExprKind::Name(name) => Ok(Target::Name(Ident { name, span })),
            ExprKind::Index { value, index } => Ok(Target::Index { value, index, span }),
            ExprKind::Attr { value, attr } => Ok(Target::Attr { value, attr, span }),
            ExprKind::Tuple(items) | ExprKind::List(items) => Ok(Target::Tuple(
                items
                    .into_iter()
                    .map(|e| self.expr_to_target(e))
                    .collect::<R<Vec<_>>>()?,
                span,
            )),
            _ => Err(SyntaxError {
                message: "cannot assign to this expression".into(),
                span,
                label: "not a name".into(),
                help: "assign to a name, e.g. `f = ...`; use `==` to compare".into(),
            }),
        }
    }

    fn for_targets(&self, pair: Pair<'_, Rule>) -> R<Target> {
        let span = self.span(&pair);
        let trailing_comma = pair.as_str().trim_end().ends_with(',');
        let mut items = Vec::new();
        for t in pair.into_inner() {
            let inner = first(t)?;
            items.push(match inner.as_rule() {
                Rule::ident => Target::Name(self.ident(inner)),
                _ => match self.for_targets(inner)? {
                    tuple @ Target::Tuple(..) => tuple,
                    single => Target::Tuple(vec![single], span),
                },
            });
        }
        if items.len() == 1 && !trailing_comma {
            return items.pop().ok_or_else(|| internal(span));
        }
        Ok(Target::Tuple(items, span))
    }

    fn params(&self, pair: Pair<'_, Rule>) -> R<Vec<Param>> {
        let mut params = Vec::new();
        for p in pair.into_inner() {
            let rule = p.as_rule();
            let pspan = self.span(&p);
            let mut it = p.into_inner();
            match rule {
                Rule::plain_param | Rule::lambda_plain => {
                    let name = self.ident(it.next().ok_or_else(|| internal(pspan))?);
                    let mut default = None;
                    let mut annotation = None;
                    for part in it {
                        match part.as_rule() {
                            Rule::annotation => annotation = Some(self.expr(part)?),
                            Rule::expr => default = Some(self.expr(part)?),
                            _ => {}
                        }
                    }
                    params.push(Param {
                        name,
                        default,
                        annotation,
                        kind: ParamKind::Plain,
                    });
                }
                Rule::var_param | Rule::kw_param => {
                    let name = self.ident(it.next().ok_or_else(|| internal(pspan))?);
                    let kind = if rule == Rule::var_param {
                        ParamKind::VarArgs
                    } else {
                        ParamKind::KwArgs
                    };
                    params.push(Param {
                        name,
                        default: None,
                        annotation: None,
                        kind,
                    });
                }
                Rule::bare_star => params.push(Param {
                    name: Ident {
                        name: "*".into(),
                        span: pspan,
                    },
                    default: None,
                    annotation: None,
                    kind: ParamKind::KeywordOnlyMarker,
                }),
                _ => return Err(internal(pspan)),
            }
        }
        Ok(params)
    }

    fn ident(&self, pair: Pair<'_, Rule>) -> Ident {
        Ident {
            name: pair.as_str().to_string(),
            span: self.span(&pair),
        }
    }

    fn expr_list(&self, pair: Pair<'_, Rule>) -> R<Expr> {
        let span = self.span(&pair);
        let trailing_comma = pair.as_str().trim_end().ends_with(',');
        let mut items = pair
            .into_inner()
            .map(|p| self.expr(p))
            .collect::<R<Vec<_>>>()?;
        if items.len() == 1 && !trailing_comma {
            return items.pop().ok_or_else(|| internal(span));
        }
        Ok(Expr {
            kind: ExprKind::Tuple(items),
            span,
        })
    }

    fn deeper(&self, span: Span) -> R<Builder<'_>> {
        if self.depth >= self.limits.max_nesting {
            return Err(SyntaxError {
                message: format!(
                    "expression nested deeper than the limit of {}",
                    self.limits.max_nesting
                ),
                span,
                label: "too deep".into(),
                help: "name parts of the expression with assignments".into(),
            });
        }
        Ok(Builder {
            depth: self.depth + 1,
            ..self.below(1, span)?
        })
    }

    /// A builder for a node `levels` below the one being built: the first operand of a chain
    /// of `n` operators sits `n` levels below the chain's root.
    fn below(&self, levels: usize, span: Span) -> R<Builder<'_>> {
        let height = self.height.saturating_add(levels);
        if height > self.limits.max_depth {
            return Err(SyntaxError {
                message: format!(
                    "expression too deep: its syntax tree would be more than {} levels deep",
                    self.limits.max_depth
                ),
                span,
                label: "too long a chain".into(),
                help: "split the expression into named parts, or build it in a `for` loop (`f = f | part`) or with `sum(...)`".into(),
            });
        }
        Ok(Builder {
            base: self.base,
            limits: self.limits,
            depth: self.depth,
            height,
        })
    }

    /// This builder, for a node at the same level.
    fn same(&self) -> Builder<'_> {
        Builder {
            base: self.base,
            limits: self.limits,
            depth: self.depth,
            height: self.height,
        }
    }

    /// Builds an expression. The recursion follows pest's rules (a dozen per bracket level),
    /// so it runs on a stack grown as needed: the tree's depth is bounded by `max_depth`, not by
    /// the thread's stack.
    fn expr(&self, pair: Pair<'_, Rule>) -> R<Expr> {
        stacker::maybe_grow(STACK_RED_ZONE, STACK_GROW, || self.expr_here(pair))
    }

    fn expr_here(&self, pair: Pair<'_, Rule>) -> R<Expr> {
        let span = self.span(&pair);
        let rule = pair.as_rule();
        // Depth counts nested expressions (each passes through `expr` once), not precedence levels.
        let b = if rule == Rule::expr {
            self.deeper(span)?
        } else {
            self.same()
        };
        match rule {
            Rule::expr | Rule::slice_part | Rule::annotation => b.expr(first(pair)?),
            Rule::lambda => {
                let mut params = Vec::new();
                let mut body = None;
                for p in pair.into_inner() {
                    match p.as_rule() {
                        Rule::params | Rule::lambda_params => params = b.params(p)?,
                        Rule::expr => body = Some(b.expr(p)?),
                        _ => {}
                    }
                }
                let body = body.ok_or_else(|| internal(span))?;
                Ok(Expr {
                    kind: ExprKind::Lambda {
                        params,
                        body: Box::new(body),
                    },
                    span,
                })
            }
            Rule::cond_expr => {
                let mut it = pair.into_inner();
                let then = b.expr(it.next().ok_or_else(|| internal(span))?)?;
                let rest: Vec<_> = it
                    .filter(|p| !matches!(p.as_rule(), Rule::kw_if | Rule::kw_else))
                    .collect();
                if rest.is_empty() {
                    return Ok(then);
                }
                let mut rest = rest.into_iter();
                let cond = b.expr(rest.next().ok_or_else(|| internal(span))?)?;
                let otherwise = b.expr(rest.next().ok_or_else(|| internal(span))?)?;
                Ok(Expr {
                    kind: ExprKind::IfElse {
                        cond: Box::new(cond),
                        then: Box::new(then),
                        otherwise: Box::new(otherwise),
                    },
                    span,
                })
            }
            Rule::or_expr | Rule::and_expr => {
                let op = if rule == Rule::or_expr {
                    BoolOp::Or
                } else {
                    BoolOp::And
                };
                let operands: Vec<_> = pair
                    .into_inner()
                    .filter(|p| !matches!(p.as_rule(), Rule::kw_or | Rule::kw_and))
                    .collect();
                let n = operands.len();
                let mut it = operands.into_iter().enumerate();
                let (_, first_operand) = it.next().ok_or_else(|| internal(span))?;
                let mut left = b.below(n - 1, span)?.expr(first_operand)?;
                for (j, p) in it {
                    let right = b.below(n - j, span)?.expr(p)?;
                    let s = left.span.join(right.span);
                    left = Expr {
                        kind: ExprKind::BoolOp {
                            op,
                            left: Box::new(left),
                            right: Box::new(right),
                        },
                        span: s,
                    };
                }
                Ok(left)
            }
            Rule::not_expr => {
                let parts: Vec<_> = pair.into_inner().collect();
                let (operand, nots) = parts.split_last().ok_or_else(|| internal(span))?;
                let mut expr = b.below(nots.len(), span)?.expr(operand.clone())?;
                // `not not x`: the innermost `not` is the last one written.
                for not in nots.iter().rev() {
                    let start = self.span(not).start as usize;
                    expr = Expr {
                        span: Span::new(start, expr.span.end as usize),
                        kind: ExprKind::Unary {
                            op: UnaryOp::Not,
                            operand: Box::new(expr),
                        },
                    };
                }
                Ok(expr)
            }
            Rule::comparison => {
                let mut it = pair.into_inner();
                let left = b.expr(it.next().ok_or_else(|| internal(span))?)?;
                let mut rest = Vec::new();
                while let Some(op) = it.next() {
                    let op = match first(op)?.as_rule() {
                        Rule::eq => CmpOp::Eq,
                        Rule::ne => CmpOp::Ne,
                        Rule::le => CmpOp::Le,
                        Rule::ge => CmpOp::Ge,
                        Rule::lt => CmpOp::Lt,
                        Rule::gt => CmpOp::Gt,
                        Rule::is_not => CmpOp::IsNot,
                        Rule::is => CmpOp::Is,
                        Rule::not_in => CmpOp::NotIn,
                        _ => CmpOp::In,
                    };
                    let right = b.expr(it.next().ok_or_else(|| internal(span))?)?;
                    rest.push((op, right));
                }
                if rest.is_empty() {
                    return Ok(left);
                }
                Ok(Expr {
                    kind: ExprKind::Compare {
                        left: Box::new(left),
                        rest,
                    },
                    span,
                })
            }
            Rule::bitor | Rule::bitxor | Rule::bitand | Rule::shift | Rule::arith | Rule::term => {
                let parts: Vec<_> = pair.into_inner().collect();
                // Operands and operators alternate: n operands, n - 1 operators.
                let n = parts.len().div_ceil(2);
                let mut it = parts.into_iter();
                let mut left = b
                    .below(n - 1, span)?
                    .expr(it.next().ok_or_else(|| internal(span))?)?;
                let mut j = 0;
                while let Some(op) = it.next() {
                    j += 1;
                    let op = match op.as_rule() {
                        Rule::op_bitor => BinOp::BitOr,
                        Rule::op_bitxor => BinOp::BitXor,
                        Rule::op_bitand => BinOp::BitAnd,
                        Rule::op_shift if op.as_str().starts_with("<<") => BinOp::Shl,
                        Rule::op_shift => BinOp::Shr,
                        Rule::op_add => BinOp::Add,
                        Rule::op_sub => BinOp::Sub,
                        Rule::op_mul => BinOp::Mul,
                        Rule::op_floordiv => BinOp::FloorDiv,
                        Rule::op_div => BinOp::Div,
                        Rule::op_mod => BinOp::Mod,
                        _ => BinOp::MatMul,
                    };
                    let right = b
                        .below(n - j, span)?
                        .expr(it.next().ok_or_else(|| internal(span))?)?;
                    let s = left.span.join(right.span);
                    left = Expr {
                        kind: ExprKind::Binary {
                            op,
                            left: Box::new(left),
                            right: Box::new(right),
                        },
                        span: s,
                    };
                }
                Ok(left)
            }
            Rule::factor => {
                let mut it = pair.into_inner();
                let p = it.next().ok_or_else(|| internal(span))?;
                let Some(op) = prefix_op(p.as_rule()) else {
                    return b.expr(p);
                };
                let operand = b
                    .below(1, span)?
                    .expr(it.next().ok_or_else(|| internal(span))?)?;
                Ok(prefixed(op, operand, span))
            }
            Rule::power => {
                // `a ** b ** c` is `a ** (b ** c)`, and `a ** -b ** c` is `a ** -(b ** c)`:
                // folded from the right, without recursion.
                let parts: Vec<_> = pair
                    .into_inner()
                    .filter(|p| p.as_rule() != Rule::op_pow)
                    .collect();
                let (base, exponents) = parts.split_first().ok_or_else(|| internal(span))?;
                if exponents.is_empty() {
                    return b.postfix(base.clone());
                }
                let prefixes: usize = exponents
                    .iter()
                    .map(|e| e.clone().into_inner().count() - 1)
                    .sum();
                let inner = b.below(exponents.len() + prefixes, span)?;
                let base = inner.postfix(base.clone())?;
                let mut exponent: Option<Expr> = None;
                for operand in exponents.iter().rev() {
                    let mut pieces: Vec<_> = operand.clone().into_inner().collect();
                    let value = pieces.pop().ok_or_else(|| internal(span))?;
                    let mut value = inner.postfix(value)?;
                    if let Some(right) = exponent.take() {
                        value = Expr {
                            span: value.span.join(right.span),
                            kind: ExprKind::Binary {
                                op: BinOp::Pow,
                                left: Box::new(value),
                                right: Box::new(right),
                            },
                        };
                    }
                    for prefix in pieces.iter().rev() {
                        let op = prefix_op(prefix.as_rule()).ok_or_else(|| internal(span))?;
                        let at = self.span(prefix).join(value.span);
                        value = prefixed(op, value, at);
                    }
                    exponent = Some(value);
                }
                let exponent = exponent.ok_or_else(|| internal(span))?;
                Ok(Expr {
                    kind: ExprKind::Binary {
                        op: BinOp::Pow,
                        left: Box::new(base),
                        right: Box::new(exponent),
                    },
                    span,
                })
            }
            Rule::postfix => b.postfix(pair),
            _ => b.atom(pair),
        }
    }

    fn postfix(&self, pair: Pair<'_, Rule>) -> R<Expr> {
        let span_all = self.span(&pair);
        let mut it = pair.into_inner();
        let atom = it.next().ok_or_else(|| internal(Span::default()))?;
        let trailers: Vec<_> = it.collect();
        // Each trailer (`.attr`, `(args)`, `[index]`) wraps what stands before it.
        let mut expr = self.below(trailers.len(), span_all)?.atom(atom)?;
        let n = trailers.len();
        for (k, trailer) in trailers.into_iter().enumerate() {
            let tspan = self.span(&trailer);
            let span = expr.span.join(tspan);
            let b = self.below(n - k, span)?;
            expr = match trailer.as_rule() {
                Rule::call => {
                    let args = trailer
                        .into_inner()
                        .map(|a| b.arg(a))
                        .collect::<R<Vec<_>>>()?;
                    Expr {
                        kind: ExprKind::Call {
                            func: Box::new(expr),
                            args,
                        },
                        span,
                    }
                }
                Rule::subscript => {
                    let trailing = trailer
                        .as_str()
                        .trim_end_matches(']')
                        .trim_end()
                        .ends_with(',');
                    let mut items = trailer
                        .into_inner()
                        .map(|p| b.subscript_item(p))
                        .collect::<R<Vec<_>>>()?;
                    let index = if items.len() == 1 && !trailing {
                        items.pop().ok_or_else(|| internal(span))?
                    } else {
                        Expr {
                            kind: ExprKind::Tuple(items),
                            span: tspan,
                        }
                    };
                    Expr {
                        kind: ExprKind::Index {
                            value: Box::new(expr),
                            index: Box::new(index),
                        },
                        span,
                    }
                }
                Rule::attribute => {
                    let attr = b.ident(first(trailer)?);
                    Expr {
                        kind: ExprKind::Attr {
                            value: Box::new(expr),
                            attr,
                        },
                        span,
                    }
                }
                _ => return Err(internal(span)),
            };
        }
        Ok(expr)
    }

    fn subscript_item(&self, pair: Pair<'_, Rule>) -> R<Expr> {
        if pair.as_rule() != Rule::slice {
            return self.expr(pair);
        }
        let span = self.span(&pair);
        // Walk the raw children: slice_part, ':' separators are implicit, so track position by text.
        let text = pair.as_str();
        let parts: Vec<Pair<'_, Rule>> = pair.into_inner().collect();
        let mut slots: [Option<Box<Expr>>; 3] = [None, None, None];
        let base = span.start as usize - self.base;
        let colons: Vec<usize> = text.match_indices(':').map(|(i, _)| i + base).collect();
        for p in parts {
            let start = p.as_span().start();
            let slot = colons.iter().filter(|&&c| c < start).count().min(2);
            slots[slot] = Some(Box::new(self.expr(p)?));
        }
        let [lower, upper, step] = slots;
        Ok(Expr {
            kind: ExprKind::Slice { lower, upper, step },
            span,
        })
    }

    fn arg(&self, pair: Pair<'_, Rule>) -> R<Arg> {
        let span = self.span(&pair);
        match pair.as_rule() {
            Rule::kwarg => {
                let mut it = pair.into_inner();
                let name = self.ident(it.next().ok_or_else(|| internal(span))?);
                let value = self.expr(it.next().ok_or_else(|| internal(span))?)?;
                Ok(Arg::Keyword(name, value))
            }
            Rule::star_arg => Ok(Arg::Star(self.expr(first(pair)?)?)),
            Rule::dstar_arg => Ok(Arg::DoubleStar(self.expr(first(pair)?)?)),
            Rule::pos_arg => {
                if pair
                    .clone()
                    .into_inner()
                    .any(|p| p.as_rule() == Rule::comp_for)
                {
                    Ok(Arg::Positional(self.comprehension(pair, span)?))
                } else {
                    Ok(Arg::Positional(self.expr(first(pair)?)?))
                }
            }
            _ => Ok(Arg::Positional(self.expr(pair)?)),
        }
    }

    fn comprehension(&self, pair: Pair<'_, Rule>, span: Span) -> R<Expr> {
        let mut it = pair.into_inner();
        let elt = self.star_or_expr(it.next().ok_or_else(|| internal(span))?)?;
        self.comp_from_parts(elt, it, span)
    }

    fn atom(&self, pair: Pair<'_, Rule>) -> R<Expr> {
        let span = self.span(&pair);
        let kind = match pair.as_rule() {
            Rule::number => return self.number(pair),
            Rule::strings => {
                let mut value = String::new();
                let mut formatted = false;
                for s in pair.into_inner() {
                    let (text, f) = self.string(s)?;
                    value.push_str(&text);
                    formatted |= f;
                }
                ExprKind::Str { value, formatted }
            }
            Rule::kw_true => ExprKind::Bool(true),
            Rule::kw_false => ExprKind::Bool(false),
            Rule::kw_none => ExprKind::None,
            Rule::ellipsis => ExprKind::Ellipsis,
            Rule::ident => ExprKind::Name(pair.as_str().to_string()),
            Rule::paren => {
                let trailing = pair
                    .clone()
                    .into_inner()
                    .any(|p| p.as_rule() == Rule::trailing_comma);
                let inner: Vec<Pair<'_, Rule>> = pair
                    .into_inner()
                    .filter(|p| p.as_rule() != Rule::trailing_comma)
                    .collect();
                if inner.iter().any(|p| p.as_rule() == Rule::comp_for) {
                    let mut pairs = inner.into_iter();
                    let elt = self.star_or_expr(pairs.next().ok_or_else(|| internal(span))?)?;
                    return self.comp_from_parts(elt, pairs, span);
                }
                let mut items = inner
                    .into_iter()
                    .map(|p| self.star_or_expr(p))
                    .collect::<R<Vec<_>>>()?;
                if items.len() == 1 && !trailing {
                    let mut e = items.pop().ok_or_else(|| internal(span))?;
                    e.span = span;
                    return Ok(e);
                }
                ExprKind::Tuple(items)
            }
            Rule::list => {
                if pair
                    .clone()
                    .into_inner()
                    .any(|p| p.as_rule() == Rule::comp_for)
                {
                    let mut pairs = pair.into_inner();
                    let elt = self.star_or_expr(pairs.next().ok_or_else(|| internal(span))?)?;
                    return self.comp_from_parts(elt, pairs, span);
                }
                ExprKind::List(
                    pair.into_inner()
                        .map(|p| self.star_or_expr(p))
                        .collect::<R<Vec<_>>>()?,
                )
            }
            Rule::dict => {
                let mut items = Vec::new();
                for item in pair.into_inner() {
                    let mut it = item.into_inner();
                    let k = self.expr(it.next().ok_or_else(|| internal(span))?)?;
                    let v = self.expr(it.next().ok_or_else(|| internal(span))?)?;
                    items.push((k, v));
                }
                ExprKind::Dict(items)
            }
            _ => return Err(internal(span)),
        };
        Ok(Expr { kind, span })
    }

    fn comp_from_parts<'i>(
        &self,
        elt: Expr,
        clauses_in: impl Iterator<Item = Pair<'i, Rule>>,
        span: Span,
    ) -> R<Expr> {
        let mut clauses = Vec::new();
        for clause in clauses_in {
            let mut parts = clause
                .into_inner()
                .filter(|p| !matches!(p.as_rule(), Rule::kw_for | Rule::kw_in));
            let target = self.for_targets(parts.next().ok_or_else(|| internal(span))?)?;
            let iter = self.expr(parts.next().ok_or_else(|| internal(span))?)?;
            let mut conds = Vec::new();
            for c in parts {
                if let Some(cond) = c.into_inner().find(|p| p.as_rule() != Rule::kw_if) {
                    conds.push(self.expr(cond)?);
                }
            }
            clauses.push(CompFor {
                target,
                iter,
                conds,
            });
        }
        Ok(Expr {
            kind: ExprKind::ListComp {
                elt: Box::new(elt),
                clauses,
            },
            span,
        })
    }

    fn star_or_expr(&self, pair: Pair<'_, Rule>) -> R<Expr> {
        if pair.as_rule() == Rule::star_expr {
            let span = self.span(&pair);
            let inner = self.expr(first(pair)?)?;
            return Ok(Expr {
                kind: ExprKind::Starred(Box::new(inner)),
                span,
            });
        }
        self.expr(pair)
    }

    fn number(&self, pair: Pair<'_, Rule>) -> R<Expr> {
        let span = self.span(&pair);
        let text = pair.as_str();
        let clean: String = text.chars().filter(|&c| c != '_').collect();
        let (value, is_int) = if let Some(hex) = clean
            .strip_prefix("0x")
            .or_else(|| clean.strip_prefix("0X"))
        {
            (
                u64::from_str_radix(hex, 16)
                    .map(|v| v as f64)
                    .unwrap_or(f64::INFINITY),
                true,
            )
        } else {
            let is_int = !clean.contains(['.', 'e', 'E']);
            (clean.parse::<f64>().unwrap_or(f64::INFINITY), is_int)
        };
        if !value.is_finite() {
            return Err(SyntaxError {
                message: format!("number `{text}` is too large"),
                span,
                label: "does not fit in a 64-bit float".into(),
                help: "shape sizes are metres: use a number below 1e300".into(),
            });
        }
        Ok(Expr {
            kind: ExprKind::Number {
                value,
                is_int,
                text: text.to_string(),
            },
            span,
        })
    }

    fn string(&self, pair: Pair<'_, Rule>) -> R<(String, bool)> {
        let span = self.span(&pair);
        let mut prefix = String::new();
        let mut body = "";
        for p in pair.into_inner() {
            match p.as_rule() {
                Rule::string_prefix => prefix = p.as_str().to_ascii_lowercase(),
                _ => body = p.as_str(),
            }
        }
        let quote_len = if body.starts_with("\"\"\"") || body.starts_with("'''") {
            3
        } else {
            1
        };
        if body.len() < 2 * quote_len {
            return Err(internal(span));
        }
        let inner = &body[quote_len..body.len() - quote_len];
        let raw = prefix.contains('r');
        let text = if raw {
            inner.to_string()
        } else {
            unescape(inner)
        };
        Ok((text, prefix.contains('f')))
    }
}

/// The length of `text` without trailing white space and comments.
fn content_end(text: &str) -> usize {
    let bytes = text.as_bytes();
    let mut end = bytes.len();
    loop {
        while end > 0 && matches!(bytes[end - 1], b' ' | b'\t' | b'\r' | b'\n' | 0x0C) {
            end -= 1;
        }
        // Is there a comment on this physical line? Scan it from its start, minding strings.
        let line_start = bytes[..end]
            .iter()
            .rposition(|&b| b == b'\n')
            .map_or(0, |p| p + 1);
        let mut quote: Option<u8> = None;
        let mut comment = None;
        let mut i = line_start;
        while i < end {
            let b = bytes[i];
            match quote {
                Some(_) if b == b'\\' => i += 1,
                Some(q) if b == q => quote = None,
                Some(_) => {}
                None if b == b'"' || b == b'\'' => quote = Some(b),
                None if b == b'#' => {
                    comment = Some(i);
                    break;
                }
                None => {}
            }
            i += 1;
        }
        match comment {
            Some(c) if c < end => end = c,
            _ => return end,
        }
    }
}

fn unescape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    let mut chars = s.chars();
    while let Some(c) = chars.next() {
        if c != '\\' {
            out.push(c);
            continue;
        }
        match chars.next() {
            Some('n') => out.push('\n'),
            Some('t') => out.push('\t'),
            Some('r') => out.push('\r'),
            Some('0') => out.push('\0'),
            Some('\\') => out.push('\\'),
            Some('\'') => out.push('\''),
            Some('"') => out.push('"'),
            Some('\n') => {}
            Some(other) => {
                out.push('\\');
                out.push(other);
            }
            None => out.push('\\'),
        }
    }
    out
}

fn first(pair: Pair<'_, Rule>) -> R<Pair<'_, Rule>> {
    let span = pair.as_span();
    pair.into_inner()
        .next()
        .ok_or_else(|| internal(Span::new(span.start(), span.end())))
}

fn internal(span: Span) -> SyntaxError {
    SyntaxError {
        message: "internal parser error: unexpected syntax tree shape".into(),
        span,
        label: "while parsing this".into(),
        help: "this is a bug in Flock; please report it with the program".into(),
    }
}

/// Turns pest's error (a position and the rules it expected) into words people use.
/// The prefix operator a rule stands for, if it is one.
fn prefix_op(rule: Rule) -> Option<UnaryOp> {
    match rule {
        Rule::op_neg => Some(UnaryOp::Neg),
        Rule::op_pos => Some(UnaryOp::Pos),
        Rule::op_invert => Some(UnaryOp::Invert),
        _ => None,
    }
}

/// `op operand`; `-5` is folded into a literal so that `fmt` and constant tables see a number.
fn prefixed(op: UnaryOp, operand: Expr, span: Span) -> Expr {
    if let (
        UnaryOp::Neg,
        ExprKind::Number {
            value,
            is_int,
            text,
        },
    ) = (op, &operand.kind)
    {
        return Expr {
            kind: ExprKind::Number {
                value: -value,
                is_int: *is_int,
                text: format!("-{text}"),
            },
            span,
        };
    }
    Expr {
        kind: ExprKind::Unary {
            op,
            operand: Box::new(operand),
        },
        span,
    }
}

fn convert_pest_error(err: pest::error::Error<Rule>, base: usize, text: &str) -> SyntaxError {
    use pest::error::{ErrorVariant, InputLocation};
    let pos = match err.location {
        InputLocation::Pos(p) => p,
        InputLocation::Span((s, _)) => s,
    };
    let expected: Vec<Rule> = match &err.variant {
        ErrorVariant::ParsingError { positives, .. } => positives.clone(),
        ErrorVariant::CustomError { .. } => Vec::new(),
    };
    let rest = &text[pos.min(text.len())..];
    let found = describe_found(rest);
    let mut words: Vec<&'static str> = expected.iter().filter_map(|r| rule_words(*r)).collect();
    words.sort_unstable();
    words.dedup();
    let expected_text = match words.as_slice() {
        [] => "something else".to_string(),
        [one] => one.to_string(),
        many => {
            let (last, init) = many.split_last().map(|(l, i)| (*l, i)).unwrap_or(("", &[]));
            format!("{} or {}", init.join(", "), last)
        }
    };
    let end = pos + rest.chars().next().map_or(0, char::len_utf8);
    let help = hint_for(text, pos, rest);
    SyntaxError {
        message: format!("expected {expected_text}, found {found}"),
        span: Span::new(base + pos, base + end.max(pos)),
        label: format!("expected {expected_text}"),
        help,
    }
}

fn describe_found(rest: &str) -> String {
    let rest = rest.trim_start_matches([' ', '\t']);
    match rest.chars().next() {
        None | Some('\n') | Some('\r') => "the end of the line".into(),
        Some(c) if c.is_alphanumeric() || c == '_' => {
            let word: String = rest
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            format!("`{word}`")
        }
        Some(c) => format!("`{c}`"),
    }
}

fn hint_for(text: &str, pos: usize, rest: &str) -> String {
    let before = text[..pos.min(text.len())].trim_end();
    let first_word = text.split_whitespace().next().unwrap_or("");
    if matches!(first_word, "def" | "for" | "if" | "elif" | "else" | "while")
        && !text.trim_end().ends_with(':')
        && !text.contains(':')
    {
        return format!("a `{first_word}` line ends with `:`");
    }
    if rest.trim_start().starts_with('=') && !rest.trim_start().starts_with("==") {
        return "to compare, use `==`; to assign, put the name on the left of `=` on its own line"
            .into();
    }
    if before.ends_with(',') || before.ends_with('(') {
        return "an argument or value is missing here".into();
    }
    if rest.starts_with(|c: char| c.is_alphanumeric() || c == '(' || c == '"' || c == '\'') {
        return "two expressions stand side by side: is an operator or a comma missing?".into();
    }
    "check the syntax near here against the language reference (docs/language.md)".into()
}

fn rule_words(rule: Rule) -> Option<&'static str> {
    Some(match rule {
        Rule::expr
        | Rule::expr_list
        | Rule::cond_expr
        | Rule::or_expr
        | Rule::and_expr
        | Rule::not_expr
        | Rule::comparison
        | Rule::bitor
        | Rule::bitxor
        | Rule::bitand
        | Rule::shift
        | Rule::arith
        | Rule::term
        | Rule::factor
        | Rule::power
        | Rule::postfix
        | Rule::number
        | Rule::strings
        | Rule::string
        | Rule::ident
        | Rule::paren
        | Rule::list
        | Rule::pos_arg
        | Rule::lambda
        | Rule::star_expr
        | Rule::kwarg
        | Rule::star_arg => "an expression",
        Rule::simple_stmts
        | Rule::assign
        | Rule::aug_assign
        | Rule::expr_stmt
        | Rule::compound_header
        | Rule::decorator => "a statement",
        Rule::op_bitor
        | Rule::op_bitxor
        | Rule::op_bitand
        | Rule::op_add
        | Rule::op_sub
        | Rule::op_mul
        | Rule::op_div
        | Rule::op_floordiv
        | Rule::op_mod
        | Rule::op_pow
        | Rule::op_shift
        | Rule::op_matmul
        | Rule::comp_op => "an operator",
        Rule::call => "`(`",
        Rule::subscript => "`[`",
        Rule::attribute => "`.`",
        Rule::aug_op => "`=`",
        Rule::EOI => "the end of the line",
        Rule::params | Rule::plain_param => "a parameter",
        Rule::for_targets | Rule::for_target | Rule::target | Rule::target_list => "a name",
        Rule::kw_in => "`in`",
        Rule::kw_else => "`else`",
        Rule::kw_import => "`import`",
        Rule::comp_for => "`for`",
        Rule::trailing_comma => "`,`",
        _ => return None,
    })
}
