//! A name check before evaluation, so that every unknown name in a program is reported at once
//! (evaluation itself stops at the first error).

use std::collections::HashSet;

use flock_grammar::ast::*;

use super::{Interp, suggest};
use crate::Diagnostic;
use crate::error::codes;

/// Reports every use of a name that no scope defines.
pub fn check_names(program: &Program, interp: &Interp) -> Vec<Diagnostic> {
    let mut globals = HashSet::new();
    collect_bound(&program.body, &mut globals);
    let mut checker = Checker {
        interp,
        scopes: vec![globals],
        errors: Vec::new(),
        reported: HashSet::new(),
    };
    checker.block(&program.body);
    checker.errors
}

struct Checker<'a> {
    interp: &'a Interp,
    scopes: Vec<HashSet<String>>,
    errors: Vec<Diagnostic>,
    reported: HashSet<String>,
}

fn bind_target(t: &Target, out: &mut HashSet<String>) {
    match t {
        Target::Name(id) => {
            out.insert(id.name.clone());
        }
        Target::Tuple(items, _) => items.iter().for_each(|t| bind_target(t, out)),
        Target::Starred(t, _) => bind_target(t, out),
        Target::Index { .. } | Target::Attr { .. } => {}
    }
}

/// Names bound anywhere in a block (not inside nested functions), as Python decides locals.
fn collect_bound(body: &[Stmt], out: &mut HashSet<String>) {
    for s in body {
        match &s.kind {
            StmtKind::Assign { targets, .. } => targets.iter().for_each(|t| bind_target(t, out)),
            StmtKind::AugAssign { target, .. } => bind_target(target, out),
            StmtKind::Def(d) => {
                out.insert(d.name.name.clone());
            }
            StmtKind::For { target, body, .. } => {
                bind_target(target, out);
                collect_bound(body, out);
            }
            StmtKind::While { body, .. } => collect_bound(body, out),
            StmtKind::If { branches, orelse } => {
                for (_, b) in branches {
                    collect_bound(b, out);
                }
                if let Some(b) = orelse {
                    collect_bound(b, out);
                }
            }
            StmtKind::Import(names) => {
                for n in names {
                    let bound = n.alias.as_ref().map_or_else(
                        || n.name.split('.').next().unwrap_or("").to_string(),
                        |a| a.name.clone(),
                    );
                    out.insert(bound);
                }
            }
            StmtKind::FromImport { names, .. } => {
                for n in names {
                    out.insert(
                        n.alias
                            .as_ref()
                            .map_or_else(|| n.name.clone(), |a| a.name.clone()),
                    );
                }
            }
            _ => {}
        }
    }
}

impl Checker<'_> {
    fn known(&self, name: &str) -> bool {
        self.scopes.iter().any(|s| s.contains(name))
            || self.interp.builtin(name).is_some()
            || name == super::TIME
    }

    fn use_name(&mut self, name: &str, span: flock_grammar::Span) {
        if self.known(name) || !self.reported.insert(name.to_string()) {
            return;
        }
        let mut candidates: Vec<String> =
            self.scopes.iter().flat_map(|s| s.iter().cloned()).collect();
        self.interp.builtins.borrow().visible_names(&mut candidates);
        let mut d = Diagnostic::error(codes::UNKNOWN_NAME, format!("unknown name `{name}`"), span)
            .with_label("not defined");
        d = match super::builtins::unknown_name_hint(name) {
            Some(h) => d.with_help(h),
            None => match suggest(name, candidates.iter().map(String::as_str)) {
                Some(s) => d.with_help(format!("did you mean `{s}`?")),
                None => d.with_help("define it with an assignment before using it, or see docs/language.md for the built-ins"),
            },
        };
        self.errors.push(d);
    }

    fn block(&mut self, body: &[Stmt]) {
        for s in body {
            self.stmt(s);
        }
    }

    fn function(&mut self, params: &[Param], body: Option<&[Stmt]>, expr: Option<&Expr>) {
        for p in params {
            if let Some(d) = &p.default {
                self.expr(d);
            }
        }
        let mut locals: HashSet<String> = params.iter().map(|p| p.name.name.clone()).collect();
        if let Some(b) = body {
            collect_bound(b, &mut locals);
        }
        self.scopes.push(locals);
        if let Some(b) = body {
            self.block(b);
        }
        if let Some(e) = expr {
            self.expr(e);
        }
        self.scopes.pop();
    }

    fn stmt(&mut self, s: &Stmt) {
        match &s.kind {
            StmtKind::Expr(e) => self.expr(e),
            StmtKind::Assign { targets, value } => {
                self.expr(value);
                targets.iter().for_each(|t| self.target(t));
            }
            StmtKind::AugAssign { target, value, .. } => {
                self.target(target);
                self.expr(value);
            }
            StmtKind::Def(d) => {
                d.decorators.iter().for_each(|e| self.expr(e));
                self.function(&d.params, Some(&d.body), None);
            }
            StmtKind::Return(Some(e)) => self.expr(e),
            StmtKind::For { iter, body, .. } => {
                self.expr(iter);
                self.block(body);
            }
            StmtKind::While { cond, body } => {
                self.expr(cond);
                self.block(body);
            }
            StmtKind::If { branches, orelse } => {
                for (c, b) in branches {
                    self.expr(c);
                    self.block(b);
                }
                if let Some(b) = orelse {
                    self.block(b);
                }
            }
            _ => {}
        }
    }

    fn target(&mut self, t: &Target) {
        match t {
            Target::Index { value, index, .. } => {
                self.expr(value);
                self.expr(index);
            }
            Target::Attr { value, .. } => self.expr(value),
            Target::Tuple(items, _) => items.iter().for_each(|t| self.target(t)),
            Target::Starred(t, _) => self.target(t),
            Target::Name(_) => {}
        }
    }

    fn expr(&mut self, e: &Expr) {
        match &e.kind {
            ExprKind::Name(n) => self.use_name(n, e.span),
            ExprKind::Tuple(items) | ExprKind::List(items) => {
                items.iter().for_each(|x| self.expr(x))
            }
            ExprKind::Dict(items) => items.iter().for_each(|(k, v)| {
                self.expr(k);
                self.expr(v);
            }),
            ExprKind::Starred(x) => self.expr(x),
            ExprKind::Attr { value, .. } => self.expr(value),
            ExprKind::Call { func, args } => {
                self.expr(func);
                for a in args {
                    match a {
                        Arg::Positional(x)
                        | Arg::Star(x)
                        | Arg::DoubleStar(x)
                        | Arg::Keyword(_, x) => self.expr(x),
                    }
                }
            }
            ExprKind::Index { value, index } => {
                self.expr(value);
                self.expr(index);
            }
            ExprKind::Slice { lower, upper, step } => {
                for p in [lower, upper, step].into_iter().flatten() {
                    self.expr(p);
                }
            }
            ExprKind::Unary { operand, .. } => self.expr(operand),
            ExprKind::Binary { left, right, .. } | ExprKind::BoolOp { left, right, .. } => {
                self.expr(left);
                self.expr(right);
            }
            ExprKind::Compare { left, rest } => {
                self.expr(left);
                rest.iter().for_each(|(_, r)| self.expr(r));
            }
            ExprKind::IfElse {
                cond,
                then,
                otherwise,
            } => {
                self.expr(cond);
                self.expr(then);
                self.expr(otherwise);
            }
            ExprKind::ListComp { elt, clauses } => {
                let mut scope = HashSet::new();
                for c in clauses {
                    bind_target(&c.target, &mut scope);
                }
                // The first iterable is evaluated outside the comprehension's scope.
                if let Some(first) = clauses.first() {
                    self.expr(&first.iter);
                }
                self.scopes.push(scope);
                for (i, c) in clauses.iter().enumerate() {
                    if i > 0 {
                        self.expr(&c.iter);
                    }
                    c.conds.iter().for_each(|x| self.expr(x));
                }
                self.expr(elt);
                self.scopes.pop();
            }
            ExprKind::Lambda { params, body } => self.function(params, None, Some(body)),
            ExprKind::Number { .. }
            | ExprKind::Str { .. }
            | ExprKind::Bool(_)
            | ExprKind::None
            | ExprKind::Ellipsis => {}
        }
    }
}
