//! The Flock shape language's pest grammar and a parser to a typed AST with byte spans.
//!
//! Flock's surface syntax is the subset of Python that language models write for the
//! fogleman/sdf library. This crate knows only syntax: [`parse`] turns source text into a
//! [`Program`] whose nodes carry [`Span`]s; meaning is given by the compiler crate.
//!
//! ```
//! use flock_grammar::{parse, ast::StmtKind};
//!
//! let program = parse("from sdf import *\nf = sphere(1) & box(1.5)\nf.save('out.stl')\n").unwrap();
//! assert_eq!(program.body.len(), 3);
//! assert!(matches!(program.body[1].kind, StmtKind::Assign { .. }));
//! ```
#![deny(missing_docs)]

pub mod ast;
mod lexer;
mod line_index;
mod parser;
mod printer;

pub use ast::{Program, Span};
pub use line_index::LineIndex;
pub use parser::{parse, parse_with_limits};
pub use printer::format_program;

/// Limits that keep parsing bounded on any input.
#[derive(Clone, Debug)]
pub struct Limits {
    /// Largest accepted source, in bytes.
    pub max_source_bytes: usize,
    /// Deepest accepted nesting of brackets and unary operators within one line.
    pub max_nesting: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_source_bytes: 1 << 20,
            max_nesting: 64,
        }
    }
}

/// A syntax error: what is wrong, where, and how to fix it.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct SyntaxError {
    /// The problem, lowercase, code in backticks.
    pub message: String,
    /// Where the problem is.
    pub span: Span,
    /// A short label for the span.
    pub label: String,
    /// How to fix it.
    pub help: String,
}

/// Formats source text canonically; `None` if it does not parse.
///
/// ```
/// assert_eq!(flock_grammar::format_source("x=1").as_deref(), Some("x = 1\n"));
/// ```
pub fn format_source(source: &str) -> Option<String> {
    parse(source).ok().map(|p| format_program(&p))
}
