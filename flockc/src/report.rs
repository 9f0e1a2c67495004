//! Printing diagnostics for people (rustc-like) or for programs (JSON).

use std::io::IsTerminal as _;

use clap::ValueEnum;
use flock_compiler::diag::{self, JsonDiagnostic};
use flock_compiler::{Diagnostic, SourceFile};

/// How diagnostics are printed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ValueEnum)]
pub enum Format {
    /// Annotated source, like rustc.
    #[default]
    Human,
    /// One JSON array of {severity, code, message, file, line, column, end_line, end_column, help}.
    Json,
}

/// Prints human diagnostics to standard error (coloured on a terminal).
pub fn print_human(diagnostics: &[Diagnostic], file: &SourceFile) {
    if diagnostics.is_empty() {
        return;
    }
    let color = std::io::stderr().is_terminal() && std::env::var_os("NO_COLOR").is_none();
    eprint!("{}", diag::render(diagnostics, file, color));
}

/// The JSON form of the diagnostics.
pub fn json(diagnostics: &[Diagnostic], file: &SourceFile) -> Vec<JsonDiagnostic> {
    diagnostics.iter().map(|d| diag::to_json(d, file)).collect()
}
