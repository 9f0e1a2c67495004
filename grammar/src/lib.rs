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
    /// Deepest accepted syntax tree of one expression, counting every operator of a chain
    /// (`1 + 1 + 1` is two levels deep), so that no pass over the tree recurses deeper.
    pub max_depth: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_source_bytes: 1 << 20,
            max_nesting: 64,
            max_depth: 1_000,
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

/// Source text as the parser expects it: a leading byte-order mark dropped, and `\r\n` (and a
/// lone `\r`) line ends turned into `\n`, as Python reads source files. Call it on text from
/// files and model replies before parsing, and show diagnostics against the result.
///
/// ```
/// assert_eq!(flock_grammar::normalize_source("\u{feff}x = 1\r\ny = 2\r".into()), "x = 1\ny = 2\n");
/// ```
pub fn normalize_source(text: String) -> String {
    let text = match text.strip_prefix('\u{feff}') {
        Some(rest) => rest.to_string(),
        None => text,
    };
    if !text.contains('\r') {
        return text;
    }
    text.replace("\r\n", "\n").replace('\r', "\n")
}

/// Formats source text canonically; `None` if it does not parse.
///
/// ```
/// assert_eq!(flock_grammar::format_source("x=1").as_deref(), Some("x = 1\n"));
/// ```
pub fn format_source(source: &str) -> Option<String> {
    parse(source).ok().map(|p| format_program(&p))
}

#[cfg(test)]
mod tests {
    use super::parse;

    /// Every Python keyword is reserved (`as` was once matched before `assert` and `async`,
    /// which then passed as names); names that merely start with one are not.
    #[test]
    fn keywords_are_not_names() {
        for kw in [
            "and", "as", "assert", "async", "await", "break", "class", "continue", "def", "del",
            "elif", "else", "except", "finally", "for", "from", "global", "if", "import", "in",
            "is", "lambda", "nonlocal", "not", "or", "pass", "raise", "return", "try", "while",
            "with", "yield", "False", "None", "True",
        ] {
            assert!(
                parse(&format!("{kw} = 1\n")).is_err(),
                "`{kw}` taken as a name"
            );
            for name in [format!("{kw}x"), format!("{kw}_1"), format!("x{kw}")] {
                assert!(
                    parse(&format!("{name} = 1\n")).is_ok(),
                    "`{name}` is a name, not the keyword `{kw}`"
                );
            }
        }
    }
}
