//! Splitting source text into logical lines.
//!
//! A logical line ends at a line break that is outside brackets, outside a string and not preceded
//! by a backslash, as in Python. Offsets are kept, so spans stay exact. Comments are collected on
//! the way for `flockc fmt`.

use crate::ast::{Comment, Span};

/// One logical line: its byte range and the width of its indentation.
#[derive(Clone, Debug, PartialEq)]
pub struct LogicalLine {
    /// Byte range of the line, indentation included, line break excluded.
    pub span: Span,
    /// Indentation width in columns (a tab advances to the next multiple of 8).
    pub indent: usize,
    /// Whether the line holds anything besides white space and comments.
    pub has_code: bool,
    /// Whether the indentation mixes tabs and spaces.
    pub mixed_indent: bool,
}

/// A lexical problem found while splitting lines.
#[derive(Clone, Debug, PartialEq)]
pub struct LexError {
    /// What went wrong.
    pub message: String,
    /// Where.
    pub span: Span,
    /// How to fix it.
    pub help: String,
}

/// The result of splitting a source into lines.
#[derive(Clone, Debug, Default)]
pub struct Lines {
    /// The logical lines in order.
    pub lines: Vec<LogicalLine>,
    /// Every comment in order.
    pub comments: Vec<Comment>,
    /// Unclosed strings or brackets.
    pub errors: Vec<LexError>,
}

/// Splits `source` into logical lines.
pub fn split_lines(source: &str) -> Lines {
    let bytes = source.as_bytes();
    let mut out = Lines::default();
    let mut depth: Vec<(u8, usize)> = Vec::new();
    let mut line_start = 0usize;
    let mut has_code = false;
    let mut i = 0usize;

    let finish = |out: &mut Lines, start: usize, end: usize, has_code: bool| {
        let (indent, mixed_indent) = indentation(&source[start..end]);
        out.lines.push(LogicalLine {
            span: Span::new(start, end),
            indent,
            has_code,
            mixed_indent,
        });
    };

    while i < bytes.len() {
        let c = bytes[i];
        match c {
            b'#' => {
                let end = memchr_newline(bytes, i);
                out.comments.push(Comment {
                    text: source[i + 1..end].trim_end_matches('\r').to_string(),
                    span: Span::new(i, end),
                    trailing: has_code,
                });
                i = end;
            }
            b'"' | b'\'' => {
                has_code = true;
                match scan_string(bytes, i) {
                    Ok(end) => i = end,
                    Err(end) => {
                        out.errors.push(LexError {
                            message: "unterminated string".into(),
                            span: Span::new(i, end),
                            help: format!("close the string with `{}`", c as char),
                        });
                        i = end;
                    }
                }
            }
            b'(' | b'[' | b'{' => {
                has_code = true;
                depth.push((c, i));
                i += 1;
            }
            b')' | b']' | b'}' => {
                has_code = true;
                depth.pop();
                i += 1;
            }
            b'\\' if matches!(bytes.get(i + 1), Some(b'\n')) => i += 2,
            b'\\' if bytes.get(i + 1) == Some(&b'\r') && bytes.get(i + 2) == Some(&b'\n') => i += 3,
            b'\n' if depth.is_empty() => {
                let end = if i > line_start && bytes[i - 1] == b'\r' {
                    i - 1
                } else {
                    i
                };
                finish(&mut out, line_start, end, has_code);
                i += 1;
                line_start = i;
                has_code = false;
            }
            b' ' | b'\t' | b'\r' | b'\n' | 0x0C => i += 1,
            _ => {
                has_code = true;
                i += 1;
            }
        }
    }
    if line_start < bytes.len() || out.lines.is_empty() {
        finish(&mut out, line_start, bytes.len(), has_code);
    }
    for (open, at) in depth {
        let close = match open {
            b'(' => ')',
            b'[' => ']',
            _ => '}',
        };
        out.errors.push(LexError {
            message: format!("unclosed `{}`", open as char),
            span: Span::new(at, at + 1),
            help: format!("add the matching `{close}`"),
        });
    }
    out
}

fn memchr_newline(bytes: &[u8], from: usize) -> usize {
    bytes[from..]
        .iter()
        .position(|&b| b == b'\n')
        .map_or(bytes.len(), |p| from + p)
}

/// Returns the offset one past the closing quote, or `Err(end)` if the string never closes.
fn scan_string(bytes: &[u8], start: usize) -> Result<usize, usize> {
    let quote = bytes[start];
    let triple = bytes.get(start + 1) == Some(&quote) && bytes.get(start + 2) == Some(&quote);
    let mut i = if triple { start + 3 } else { start + 1 };
    while i < bytes.len() {
        let c = bytes[i];
        if c == b'\\' {
            i += 2;
            continue;
        }
        if triple {
            if c == quote && bytes.get(i + 1) == Some(&quote) && bytes.get(i + 2) == Some(&quote) {
                return Ok(i + 3);
            }
        } else if c == quote {
            return Ok(i + 1);
        } else if c == b'\n' {
            return Err(i);
        }
        i += 1;
    }
    Err(bytes.len())
}

fn indentation(line: &str) -> (usize, bool) {
    let mut width = 0;
    let (mut tabs, mut spaces) = (false, false);
    for c in line.chars() {
        match c {
            ' ' => {
                width += 1;
                spaces = true;
            }
            '\t' => {
                width = (width / 8 + 1) * 8;
                tabs = true;
            }
            '\x0C' => {}
            _ => break,
        }
    }
    (width, tabs && spaces)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn brackets_join_lines() {
        let lines = split_lines("f = union(\n  a,  # first\n  b)\ng = 1\n");
        let code: Vec<_> = lines.lines.iter().filter(|l| l.has_code).collect();
        assert_eq!(code.len(), 2);
        assert_eq!(lines.comments.len(), 1);
        assert!(lines.comments[0].trailing);
    }

    #[test]
    fn backslash_continues() {
        let lines = split_lines("a = 1 + \\\n    2\nb = 3");
        assert_eq!(lines.lines.iter().filter(|l| l.has_code).count(), 2);
    }

    #[test]
    fn unclosed_bracket_is_reported() {
        let lines = split_lines("f = sphere(1");
        assert_eq!(lines.errors.len(), 1);
        assert_eq!(lines.errors[0].span, Span::new(10, 11));
    }

    #[test]
    fn hash_inside_string_is_not_a_comment() {
        let lines = split_lines("t = '#1'  # real");
        assert_eq!(lines.comments.len(), 1);
        assert_eq!(lines.comments[0].text, " real");
    }
}
