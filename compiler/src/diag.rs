//! Diagnostics: errors, warnings and notes with a span, a label and a help line, rendered for
//! people (rustc-like, through ariadne) or as JSON for the LLM repair loop.

use flock_grammar::{LineIndex, Span, SyntaxError};
use serde::Serialize;

/// How serious a diagnostic is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Severity {
    /// The program cannot be compiled.
    Error,
    /// The program compiles, but probably not as meant.
    Warning,
    /// Information, e.g. which shape was taken as the result.
    Note,
}

/// A message about a place in a program.
#[derive(Clone, Debug, PartialEq)]
pub struct Diagnostic {
    /// How serious.
    pub severity: Severity,
    /// A stable code, e.g. `E0101`; see docs/language.md.
    pub code: &'static str,
    /// The problem, lowercase, code in backticks.
    pub message: String,
    /// Where.
    pub span: Span,
    /// A short label shown under the span.
    pub label: String,
    /// How to fix it (may be empty).
    pub help: String,
    /// Extra context, e.g. "while calling `translate`".
    pub notes: Vec<String>,
}

impl Diagnostic {
    /// An error.
    pub fn error(code: &'static str, message: impl Into<String>, span: Span) -> Self {
        Diagnostic {
            severity: Severity::Error,
            code,
            message: message.into(),
            span,
            label: String::new(),
            help: String::new(),
            notes: Vec::new(),
        }
    }

    /// A warning.
    pub fn warning(code: &'static str, message: impl Into<String>, span: Span) -> Self {
        Diagnostic {
            severity: Severity::Warning,
            ..Diagnostic::error(code, message, span)
        }
    }

    /// A note.
    pub fn note(code: &'static str, message: impl Into<String>, span: Span) -> Self {
        Diagnostic {
            severity: Severity::Note,
            ..Diagnostic::error(code, message, span)
        }
    }

    /// Sets the label.
    pub fn with_label(mut self, label: impl Into<String>) -> Self {
        self.label = label.into();
        self
    }

    /// Sets the help line.
    pub fn with_help(mut self, help: impl Into<String>) -> Self {
        self.help = help.into();
        self
    }

    /// Adds a note.
    pub fn with_note(mut self, note: impl Into<String>) -> Self {
        self.notes.push(note.into());
        self
    }
}

impl From<SyntaxError> for Diagnostic {
    fn from(e: SyntaxError) -> Self {
        Diagnostic::error("E0001", e.message, e.span)
            .with_label(e.label)
            .with_help(e.help)
    }
}

/// A source file, for rendering diagnostics about it.
#[derive(Clone, Debug)]
pub struct SourceFile {
    /// The name shown in messages (a path, or `<stdin>`).
    pub name: String,
    /// The text.
    pub text: String,
    index: LineIndex,
}

impl SourceFile {
    /// A named source.
    pub fn new(name: impl Into<String>, text: impl Into<String>) -> Self {
        let text = text.into();
        let index = LineIndex::new(&text);
        SourceFile {
            name: name.into(),
            text,
            index,
        }
    }

    /// 1-based line and column of a byte offset.
    pub fn line_col(&self, offset: usize) -> (usize, usize) {
        self.index.line_col(&self.text, offset)
    }
}

/// The machine-readable form of a diagnostic (`--format json`).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct JsonDiagnostic {
    /// `error`, `warning` or `note`.
    pub severity: Severity,
    /// The stable code.
    pub code: String,
    /// The problem.
    pub message: String,
    /// The file name.
    pub file: String,
    /// 1-based start line.
    pub line: usize,
    /// 1-based start column.
    pub column: usize,
    /// 1-based end line.
    pub end_line: usize,
    /// 1-based end column (exclusive).
    pub end_column: usize,
    /// How to fix it.
    pub help: String,
}

/// Converts a diagnostic to its JSON form.
pub fn to_json(d: &Diagnostic, file: &SourceFile) -> JsonDiagnostic {
    let (line, column, end_line, end_column) = if d.span.is_detached() {
        (1, 1, 1, 1)
    } else {
        let (l, c) = file.line_col(d.span.start as usize);
        let (el, ec) = file.line_col(d.span.end as usize);
        (l, c, el, ec)
    };
    let mut help = d.help.clone();
    for n in &d.notes {
        if !help.is_empty() {
            help.push_str("; ");
        }
        help.push_str(n);
    }
    JsonDiagnostic {
        severity: d.severity,
        code: d.code.to_string(),
        message: d.message.clone(),
        file: file.name.clone(),
        line,
        column,
        end_line,
        end_column,
        help,
    }
}

/// Renders diagnostics the way rustc does: a header, the source line with the span underlined
/// and labelled, then `help:` and `note:` lines. `color` adds ANSI colours.
pub fn render(diagnostics: &[Diagnostic], file: &SourceFile, color: bool) -> String {
    use ariadne::{Config, Label, Report, ReportKind, Source};
    let mut out = Vec::new();
    let source = Source::from(file.text.as_str());
    for d in diagnostics {
        let kind = match d.severity {
            Severity::Error => ReportKind::Error,
            Severity::Warning => ReportKind::Warning,
            Severity::Note => ReportKind::Advice,
        };
        let range = if d.span.is_detached() {
            0..0
        } else {
            // ariadne counts characters, not bytes.
            let to_chars = |b: usize| {
                file.text
                    .get(..b.min(file.text.len()))
                    .map_or(0, |s| s.chars().count())
            };
            to_chars(d.span.start as usize)
                ..to_chars(d.span.end as usize).max(to_chars(d.span.start as usize) + 1)
        };
        let mut report = Report::build(kind, (file.name.as_str(), range.clone()))
            .with_config(Config::default().with_color(color).with_compact(false))
            .with_code(d.code)
            .with_message(&d.message);
        if !d.span.is_detached() {
            let label = if d.label.is_empty() {
                d.message.clone()
            } else {
                d.label.clone()
            };
            report = report.with_label(Label::new((file.name.as_str(), range)).with_message(label));
        }
        if !d.help.is_empty() {
            report = report.with_help(&d.help);
        }
        for n in &d.notes {
            report = report.with_note(n);
        }
        let _ = report
            .finish()
            .write((file.name.as_str(), source.clone()), &mut out);
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// Renders diagnostics one per line, `file:line:col: severity[code]: message (help: ...)`,
/// for logs and for the LLM prompt.
pub fn render_short(diagnostics: &[Diagnostic], file: &SourceFile) -> String {
    let mut out = String::new();
    for d in diagnostics {
        let j = to_json(d, file);
        let sev = match d.severity {
            Severity::Error => "error",
            Severity::Warning => "warning",
            Severity::Note => "note",
        };
        out.push_str(&format!(
            "{}:{}:{}: {sev}[{}]: {}",
            j.file, j.line, j.column, j.code, j.message
        ));
        if !j.help.is_empty() {
            out.push_str(&format!(" (help: {})", j.help));
        }
        out.push('\n');
    }
    out
}
