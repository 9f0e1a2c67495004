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

/// The widest source line a diagnostic shows whole; a longer one is shown as a window of
/// about this many characters around the span.
pub const MAX_SHOWN_LINE_CHARS: usize = 160;

/// The longest message, label or help text shown (they can quote a model's reply).
const MAX_SHOWN_TEXT_CHARS: usize = 400;

/// `text` with every control character but line breaks and tabs written as an escape (`\x1b`,
/// `\u{9b}`), so that nothing a source or a model's reply holds can drive the terminal.
///
/// ```
/// use flock_compiler::diag::escape_controls;
/// assert_eq!(escape_controls("red\x1b[31m text\n"), "red\\x1b[31m text\n");
/// ```
pub fn escape_controls(text: &str) -> std::borrow::Cow<'_, str> {
    if !text.chars().any(is_unsafe_control) {
        return text.into();
    }
    let mut out = String::with_capacity(text.len() + 8);
    for c in text.chars() {
        if is_unsafe_control(c) {
            out.push_str(&escaped_char(c));
        } else {
            out.push(c);
        }
    }
    out.into()
}

fn is_unsafe_control(c: char) -> bool {
    c.is_control() && c != '\n' && c != '\t'
}

fn escaped_char(c: char) -> String {
    match u8::try_from(u32::from(c)) {
        Ok(b) if b < 0x80 => format!("\\x{b:02x}"),
        _ => format!("\\u{{{:x}}}", u32::from(c)),
    }
}

/// A message for the terminal: controls escaped, at most [`MAX_SHOWN_TEXT_CHARS`] characters.
fn shown_text(text: &str) -> String {
    let text = escape_controls(text);
    match text.char_indices().nth(MAX_SHOWN_TEXT_CHARS) {
        Some((cut, _)) => format!("{}…", &text[..cut]),
        None => text.into_owned(),
    }
}

/// Whether a diagnostic's lines are safe and short enough for ariadne to show whole.
fn shows_whole(d: &Diagnostic, file: &SourceFile) -> bool {
    if d.span.is_detached() {
        return true;
    }
    let text = file.text.as_str();
    let start = floor_char_boundary(text, d.span.start as usize);
    let end = floor_char_boundary(text, d.span.end as usize);
    let line_start = text[..start].rfind('\n').map_or(0, |i| i + 1);
    let line_end = text[end..].find('\n').map_or(text.len(), |i| end + i);
    let lines = &text[line_start..line_end];
    lines
        .lines()
        .all(|l| l.chars().count() <= MAX_SHOWN_LINE_CHARS)
        && !lines.chars().any(|c| is_unsafe_control(c) && c != '\r')
}

fn floor_char_boundary(text: &str, mut at: usize) -> usize {
    at = at.min(text.len());
    while !text.is_char_boundary(at) {
        at -= 1;
    }
    at
}

/// A diagnostic whose line is too long to show whole, or holds control characters: its first
/// line, cut to a window around the span, with controls escaped.
fn render_window(d: &Diagnostic, file: &SourceFile, out: &mut String) {
    use std::fmt::Write as _;
    let severity = match d.severity {
        Severity::Error => "Error",
        Severity::Warning => "Warning",
        Severity::Note => "Advice",
    };
    let text = file.text.as_str();
    let start = floor_char_boundary(text, d.span.start as usize);
    let end = floor_char_boundary(text, d.span.end as usize).max(start);
    let (line, column) = file.line_col(start);
    let line_start = text[..start].rfind('\n').map_or(0, |i| i + 1);
    let line_end = text[start..].find('\n').map_or(text.len(), |i| start + i);
    let end = end.min(line_end);
    // The window: up to a third of the width before the span, the rest after its start.
    let before: Vec<char> = text[line_start..start].chars().collect();
    let lead = before.len().min(MAX_SHOWN_LINE_CHARS / 3);
    let mut shown = String::new();
    if lead < before.len() {
        shown.push('…');
    }
    for &c in &before[before.len() - lead..] {
        shown.push_str(&shown_char(c));
    }
    let marker_at = shown.chars().count();
    let room = MAX_SHOWN_LINE_CHARS.saturating_sub(marker_at);
    let mut span_width = 0;
    let mut used = 0;
    for (i, c) in text[start..line_end].char_indices() {
        let piece = shown_char(c);
        let width = piece.chars().count();
        if used + width > room {
            shown.push('…');
            break;
        }
        used += width;
        if start + i < end {
            span_width += width;
        }
        shown.push_str(&piece);
    }
    let _ = writeln!(out, "[{}] {severity}: {}", d.code, shown_text(&d.message));
    let _ = writeln!(out, "   ╭─[ {}:{line}:{column} ]", shown_text(&file.name));
    let gutter = line.to_string();
    let pad = " ".repeat(gutter.len());
    let _ = writeln!(out, " {pad} │");
    let _ = writeln!(out, " {gutter} │ {shown}");
    let label = if d.label.is_empty() {
        &d.message
    } else {
        &d.label
    };
    let _ = writeln!(
        out,
        " {pad} │ {}{} {}",
        " ".repeat(marker_at),
        "^".repeat(span_width.max(1)),
        shown_text(label)
    );
    if !d.help.is_empty() {
        let _ = writeln!(out, " {pad} │ Help: {}", shown_text(&d.help));
    }
    for n in &d.notes {
        let _ = writeln!(out, " {pad} │ Note: {}", shown_text(n));
    }
    let _ = writeln!(out, "───╯");
}

/// One character of a shown source line: controls escaped, a carriage return dropped.
fn shown_char(c: char) -> String {
    match c {
        '\r' => String::new(),
        '\t' => " ".into(),
        c if is_unsafe_control(c) => escaped_char(c),
        c => c.into(),
    }
}

/// Renders diagnostics the way rustc does: a header, the source line with the span underlined
/// and labelled, then `help:` and `note:` lines. `color` adds ANSI colours.
///
/// A line longer than [`MAX_SHOWN_LINE_CHARS`] is shown as a window around the span, and
/// control characters (a model's reply can hold terminal escapes) are shown escaped.
pub fn render(diagnostics: &[Diagnostic], file: &SourceFile, color: bool) -> String {
    use ariadne::{Config, Label, Report, ReportKind, Source};
    let mut out = Vec::new();
    let source = Source::from(file.text.as_str());
    for d in diagnostics {
        if !shows_whole(d, file) {
            let mut text = String::new();
            render_window(d, file, &mut text);
            out.extend_from_slice(text.as_bytes());
            continue;
        }
        let d = &Diagnostic {
            message: shown_text(&d.message),
            label: shown_text(&d.label),
            help: shown_text(&d.help),
            notes: d.notes.iter().map(|n| shown_text(n)).collect(),
            ..d.clone()
        };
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
            shown_text(&j.file),
            j.line,
            j.column,
            j.code,
            shown_text(&j.message)
        ));
        if !j.help.is_empty() {
            out.push_str(&format!(" (help: {})", shown_text(&j.help)));
        }
        out.push('\n');
    }
    out
}
