//! `text(font_name, text, width=None, height=None)` and `measure_text(...)`.
//!
//! fogleman/sdf rasterises a TrueType font with Pillow and turns the image into a distance
//! texture. Flock instead builds exact distances: from the built-in single-stroke font
//! ([`crate::font`]) as 2D capsules, or, when `font_name` is a readable TrueType/OpenType file,
//! from the glyph outlines (flattened to polygons; the sign is even-odd over all contours). A
//! font name that is not a readable file (`'Arial'`) falls back to the built-in font with a
//! warning (the names `flock`, `stroke`, `builtin` and `default` choose it without one). Text
//! may have several lines (`'\n'`); lines are centred. The result is a 2D shape,
//! centred on the origin, of height 1 unless `width` or `height` say otherwise.

use std::rc::Rc;

use flock_compiler::eval::Interp;
use flock_compiler::ir::{BinaryOp, UnaryOp};
use flock_compiler::value::{Args, Num, Shape, Value};
use flock_compiler::{Diagnostic, EvalError, codes};
use flock_grammar::Span;

use crate::font;

/// Pen radius of the built-in font, in cap-height units.
pub const PEN_RADIUS: f64 = 0.07;

/// Most characters one `text` call may draw.
pub const MAX_CHARS: usize = 200;

/// Laid-out text: straight segments (stroke font) or closed contours (outline font), in
/// cap-height units before scaling.
#[derive(Clone, Debug, Default)]
struct Layout {
    segments: Vec<[(f64, f64); 2]>,
    contours: Vec<Vec<(f64, f64)>>,
    min: (f64, f64),
    max: (f64, f64),
}

impl Layout {
    fn extend_bounds(&mut self, points: impl Iterator<Item = (f64, f64)>, pad: f64) {
        for (x, y) in points {
            self.min = (self.min.0.min(x - pad), self.min.1.min(y - pad));
            self.max = (self.max.0.max(x + pad), self.max.1.max(y + pad));
        }
    }
}

fn stroke_layout(text: &str, unknown: &mut Vec<char>) -> Layout {
    let mut layout = Layout {
        min: (f64::INFINITY, f64::INFINITY),
        max: (f64::NEG_INFINITY, f64::NEG_INFINITY),
        ..Layout::default()
    };
    let lines: Vec<&str> = text.split('\n').collect();
    let widths: Vec<f64> = lines
        .iter()
        .map(|l| {
            l.chars()
                .map(|c| glyph_or_fallback(c, &mut Vec::new()).advance as f64)
                .sum()
        })
        .collect();
    let widest = widths.iter().copied().fold(0.0, f64::max);
    for (i, line) in lines.iter().enumerate() {
        let mut x = (widest - widths[i]) / 2.0;
        let y = -(i as f64) * font::LINE_HEIGHT as f64;
        for c in line.chars() {
            let g = glyph_or_fallback(c, unknown);
            for stroke in g.strokes {
                for pair in stroke.windows(2) {
                    let a = (x + pair[0].0 as f64, y + pair[0].1 as f64);
                    let b = (x + pair[1].0 as f64, y + pair[1].1 as f64);
                    layout.segments.push([a, b]);
                }
            }
            x += g.advance as f64;
        }
    }
    let pts: Vec<(f64, f64)> = layout.segments.iter().flat_map(|s| [s[0], s[1]]).collect();
    layout.extend_bounds(pts.into_iter(), PEN_RADIUS);
    if layout.segments.is_empty() {
        layout.min = (0.0, 0.0);
        layout.max = (widest.max(0.1), 1.0);
    }
    layout
}

fn glyph_or_fallback(c: char, unknown: &mut Vec<char>) -> &'static font::Glyph {
    match font::glyph(c) {
        Some(g) => g,
        None => {
            if !unknown.contains(&c) {
                unknown.push(c);
            }
            font::glyph('?')
                .or_else(|| font::glyph(' '))
                .unwrap_or(&SPACE)
        }
    }
}

static SPACE: font::Glyph = font::Glyph {
    advance: 0.5,
    strokes: &[],
};

struct Flattener {
    contours: Vec<Vec<(f64, f64)>>,
    current: Vec<(f64, f64)>,
    last: (f64, f64),
    offset: (f64, f64),
    scale: f64,
}

impl Flattener {
    fn point(&self, x: f32, y: f32) -> (f64, f64) {
        (
            self.offset.0 + x as f64 * self.scale,
            self.offset.1 + y as f64 * self.scale,
        )
    }
}

const CURVE_STEPS: usize = 6;

impl ttf_parser::OutlineBuilder for Flattener {
    fn move_to(&mut self, x: f32, y: f32) {
        if self.current.len() > 2 {
            self.contours.push(std::mem::take(&mut self.current));
        }
        self.current.clear();
        self.last = self.point(x, y);
        self.current.push(self.last);
    }
    fn line_to(&mut self, x: f32, y: f32) {
        self.last = self.point(x, y);
        self.current.push(self.last);
    }
    fn quad_to(&mut self, x1: f32, y1: f32, x: f32, y: f32) {
        let (p0, c, p1) = (self.last, self.point(x1, y1), self.point(x, y));
        for i in 1..=CURVE_STEPS {
            let t = i as f64 / CURVE_STEPS as f64;
            let u = 1.0 - t;
            self.current.push((
                u * u * p0.0 + 2.0 * u * t * c.0 + t * t * p1.0,
                u * u * p0.1 + 2.0 * u * t * c.1 + t * t * p1.1,
            ));
        }
        self.last = p1;
    }
    fn curve_to(&mut self, x1: f32, y1: f32, x2: f32, y2: f32, x: f32, y: f32) {
        let (p0, c1, c2, p1) = (
            self.last,
            self.point(x1, y1),
            self.point(x2, y2),
            self.point(x, y),
        );
        for i in 1..=CURVE_STEPS {
            let t = i as f64 / CURVE_STEPS as f64;
            let u = 1.0 - t;
            let (a, b, c, d) = (u * u * u, 3.0 * u * u * t, 3.0 * u * t * t, t * t * t);
            self.current.push((
                a * p0.0 + b * c1.0 + c * c2.0 + d * p1.0,
                a * p0.1 + b * c1.1 + c * c2.1 + d * p1.1,
            ));
        }
        self.last = p1;
    }
    fn close(&mut self) {
        if self.current.len() > 2 {
            self.contours.push(std::mem::take(&mut self.current));
        }
        self.current.clear();
    }
}

fn outline_layout(data: &[u8], text: &str, unknown: &mut Vec<char>) -> Option<Layout> {
    let face = ttf_parser::Face::parse(data, 0).ok()?;
    let cap = face
        .capital_height()
        .filter(|&h| h > 0)
        .map_or(face.ascender() as f64 * 0.7, f64::from);
    if cap <= 0.0 {
        return None;
    }
    let scale = 1.0 / cap;
    let mut layout = Layout {
        min: (f64::INFINITY, f64::INFINITY),
        max: (f64::NEG_INFINITY, f64::NEG_INFINITY),
        ..Layout::default()
    };
    let lines: Vec<&str> = text.split('\n').collect();
    let advance = |c: char| {
        face.glyph_index(c)
            .and_then(|g| face.glyph_hor_advance(g))
            .map_or(0.5 / scale, f64::from)
            * scale
    };
    let widths: Vec<f64> = lines.iter().map(|l| l.chars().map(advance).sum()).collect();
    let widest = widths.iter().copied().fold(0.0, f64::max);
    for (i, line) in lines.iter().enumerate() {
        let mut x = (widest - widths[i]) / 2.0;
        let y = -(i as f64) * font::LINE_HEIGHT as f64;
        for c in line.chars() {
            match face.glyph_index(c) {
                Some(id) => {
                    let mut f = Flattener {
                        contours: Vec::new(),
                        current: Vec::new(),
                        last: (0.0, 0.0),
                        offset: (x, y),
                        scale,
                    };
                    if face.outline_glyph(id, &mut f).is_some() {
                        ttf_parser::OutlineBuilder::close(&mut f);
                        layout.contours.extend(f.contours);
                    }
                }
                None if !c.is_whitespace() => unknown.push(c),
                None => {}
            }
            x += advance(c);
        }
    }
    let pts: Vec<(f64, f64)> = layout.contours.iter().flatten().copied().collect();
    layout.extend_bounds(pts.into_iter(), 0.0);
    if layout.contours.is_empty() {
        layout.min = (0.0, 0.0);
        layout.max = (widest.max(0.1), 1.0);
    }
    Some(layout)
}

/// The requested size: fogleman/sdf's rule (height 1 by default; one given dimension fixes the
/// other by the aspect ratio; both given stretch).
fn target_size(layout: &Layout, width: Option<f64>, height: Option<f64>) -> (f64, f64, f64, f64) {
    let w0 = (layout.max.0 - layout.min.0).max(1e-9);
    let h0 = (layout.max.1 - layout.min.1).max(1e-9);
    match (width, height) {
        (Some(w), Some(h)) => (w, h, w / w0, h / h0),
        (Some(w), None) => (w, h0 * w / w0, w / w0, w / w0),
        (None, Some(h)) => (w0 * h / h0, h, h / h0, h / h0),
        (None, None) => (w0 / h0, 1.0, 1.0 / h0, 1.0 / h0),
    }
}

struct TextArgs {
    font: String,
    text: String,
    width: Option<f64>,
    height: Option<f64>,
    span: Span,
}

fn parse_args(interp: &Interp, args: &Args, name: &str) -> Result<TextArgs, EvalError> {
    let keyword = |key: &str| -> Option<(Value, Span)> {
        args.keyword
            .iter()
            .find(|(k, _, _)| k == key)
            .map(|(_, v, s)| (v.clone(), *s))
    };
    // Positional arguments fill `font_name, text, width, height` in order, unless the font is
    // left out (`text('HELLO', height=2)`, `text(text='HELLO')`): then they fill
    // `text, width, height`.
    let font_given = keyword("font_name").is_some() || keyword("name").is_some();
    let font_left_out = !font_given
        && match keyword("text") {
            Some(_) => args.positional.is_empty(),
            None => args.positional.len() == 1,
        };
    let params: &[&str] = if font_left_out {
        &["text", "width", "height"]
    } else {
        &["font_name", "text", "width", "height"]
    };
    let get = |key: &str| -> Option<(Value, Span)> {
        keyword(key).or_else(|| {
            params
                .iter()
                .position(|p| *p == key)
                .and_then(|i| args.positional.get(i).cloned())
        })
    };
    for (k, _, s) in &args.keyword {
        if ![
            "font_name",
            "name",
            "text",
            "width",
            "height",
            "pixels",
            "points",
        ]
        .contains(&k.as_str())
        {
            return Err(interp
                .error(
                    codes::UNKNOWN_KEYWORD,
                    format!("`{name}` has no parameter `{k}`"),
                    *s,
                )
                .help(format!(
                    "the signature is `{name}(font_name, text, width=None, height=None)`"
                )));
        }
    }
    let font = match get("font_name").or_else(|| keyword("name")) {
        Some((Value::Str(s), _)) => s.to_string(),
        Some((other, s)) => {
            return Err(interp
                .error(
                    codes::ARG_TYPE,
                    format!(
                        "`{name}` expects a font name first, found a {}",
                        other.type_name()
                    ),
                    s,
                )
                .help(format!(
                    "write `{name}('Arial', 'HELLO')`: the font name, then the text"
                )));
        }
        None if font_left_out => String::new(),
        None => {
            return Err(interp
                .error(
                    codes::ARITY,
                    format!("`{name}` needs a font name and a text"),
                    args.span,
                )
                .help(format!(
                    "`{name}(font_name, text, width=None, height=None)`"
                )));
        }
    };
    let text = match get("text") {
        Some((Value::Str(s), _)) => s.to_string(),
        Some((Value::Num(n), _)) => n.known().map(|x| format!("{x}")).unwrap_or_default(),
        Some((other, s)) => {
            return Err(interp.error(
                codes::ARG_TYPE,
                format!("the text must be a string, found a {}", other.type_name()),
                s,
            ));
        }
        None => {
            return Err(interp
                .error(codes::ARITY, format!("`{name}` needs a text"), args.span)
                .help(format!(
                    "`{name}(font_name, text, width=None, height=None)`"
                )));
        }
    };
    if text.chars().count() > MAX_CHARS {
        return Err(interp
            .error(
                codes::LIMIT,
                format!(
                    "the text has {} characters, over the limit of {MAX_CHARS}",
                    text.chars().count()
                ),
                args.span,
            )
            .help("a drone show writes a few words at a time"));
    }
    let size = |key: &str| -> Result<Option<f64>, EvalError> {
        match get(key) {
            None | Some((Value::None, _)) => Ok(None),
            Some((Value::Num(n), s)) => match n.known() {
                Some(x) if x > 0.0 && x.is_finite() => Ok(Some(x)),
                _ => Err(interp.error(
                    codes::ARG_TYPE,
                    format!("`{key}` must be a positive number"),
                    s,
                )),
            },
            Some((other, s)) => Err(interp.error(
                codes::ARG_TYPE,
                format!("`{key}` must be a number, found a {}", other.type_name()),
                s,
            )),
        }
    };
    Ok(TextArgs {
        font,
        text,
        width: size("width")?,
        height: size("height")?,
        span: args.span,
    })
}

/// The largest font file read (large CJK fonts are about 20 MiB).
const MAX_FONT_BYTES: u64 = 64 << 20;

/// The bytes of a font file: only a regular file (a FIFO named `x.ttf` would block forever, a
/// device never ends), and at most [`MAX_FONT_BYTES`].
fn read_font_file(path: &str) -> Option<Vec<u8>> {
    use std::io::Read as _;
    // Looked at before opening: opening a FIFO blocks until something writes to it.
    if !std::fs::metadata(path).ok()?.is_file() {
        return None;
    }
    let file = std::fs::File::open(path).ok()?;
    if !file.metadata().ok()?.is_file() {
        return None;
    }
    let mut bytes = Vec::new();
    file.take(MAX_FONT_BYTES + 1).read_to_end(&mut bytes).ok()?;
    (bytes.len() as u64 <= MAX_FONT_BYTES).then_some(bytes)
}

/// Which font files a program's `text(...)` may read.
///
/// A program a person hands to `flockc` may name any font file ([`FontAccess::AnyPath`], the
/// default). A program a language model wrote may not touch the file system
/// ([`FontAccess::Confined`]): it names a font by file name only, found in the configured fonts
/// folder or among the system's installed fonts; a path is an error (`E0601`) that says why and
/// reveals nothing about the file, because nothing is looked up.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub enum FontAccess {
    /// Any path to a `.ttf`, `.otf` or `.ttc` file.
    #[default]
    AnyPath,
    /// Font file names only: from `folder`, else from the installed fonts.
    Confined {
        /// The fonts folder, if one is configured.
        folder: Option<std::path::PathBuf>,
    },
}

impl FontAccess {
    /// The key under which a compile's [`Interp::extensions`] holds the access rule.
    pub const EXTENSION: &'static str = "font_access";
}

/// Where installed fonts live (searched a few folders deep).
const SYSTEM_FONT_DIRS: [&str; 3] = [
    "/usr/share/fonts",
    "/usr/local/share/fonts",
    "~/.local/share/fonts",
];

/// A font file called `name` (compared without case, with or without its extension) in
/// `folder`, or else among the installed fonts.
fn find_named_font(name: &str, folder: Option<&std::path::Path>) -> Option<std::path::PathBuf> {
    let wanted = name.to_ascii_lowercase();
    let matches = |file: &std::ffi::OsStr| {
        let file = file.to_string_lossy().to_ascii_lowercase();
        file == wanted
            || [".ttf", ".otf", ".ttc"]
                .iter()
                .any(|ext| file == format!("{wanted}{ext}"))
    };
    let home = std::env::var_os("HOME").map(std::path::PathBuf::from);
    let system = SYSTEM_FONT_DIRS
        .iter()
        .filter_map(|d| match d.strip_prefix("~/") {
            Some(rest) => home.as_ref().map(|h| h.join(rest)),
            None => Some(std::path::PathBuf::from(d)),
        });
    let mut dirs: Vec<(std::path::PathBuf, usize)> = folder
        .map(|f| (f.to_path_buf(), 0))
        .into_iter()
        .chain(system.map(|d| (d, 0)))
        .collect();
    // Breadth-first, at most 4 folders deep and 10,000 entries in all.
    let mut seen = 0usize;
    let mut i = 0;
    while i < dirs.len() && seen < 10_000 {
        let (dir, depth) = dirs[i].clone();
        i += 1;
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for entry in entries.flatten() {
            seen += 1;
            let Ok(kind) = entry.file_type() else {
                continue;
            };
            if kind.is_dir() && depth < 4 {
                dirs.push((entry.path(), depth + 1));
            } else if kind.is_file() && matches(&entry.file_name()) {
                return Some(entry.path());
            }
        }
    }
    None
}

/// The built-in stroke font's own names: they choose it without a warning.
fn is_builtin_font_name(name: &str) -> bool {
    ["", "flock", "stroke", "builtin", "default"].contains(&name.to_ascii_lowercase().as_str())
}

/// The font file `a.font` names under the compile's [`FontAccess`], or `None` for the stroke
/// font; an error if a confined program names a path.
fn font_file_for(interp: &Interp, a: &TextArgs) -> Result<Option<Vec<u8>>, EvalError> {
    let access = interp
        .extensions
        .get(FontAccess::EXTENSION)
        .and_then(|e| e.downcast_ref::<FontAccess>())
        .cloned()
        .unwrap_or_default();
    let lower = a.font.to_ascii_lowercase();
    match access {
        FontAccess::AnyPath => {
            // Only font files are read: a program cannot probe other paths through the warning.
            let is_font_path = [".ttf", ".otf", ".ttc"]
                .iter()
                .any(|ext| lower.ends_with(ext));
            Ok(if is_font_path {
                read_font_file(&a.font)
            } else {
                None
            })
        }
        FontAccess::Confined { folder } => {
            if is_builtin_font_name(&a.font) {
                return Ok(None);
            }
            let is_path = a.font.contains(['/', '\\'])
                || a.font.starts_with('.')
                || a.font.starts_with('~')
                || a.font.contains(':');
            if is_path {
                return Err(interp
                    .error(
                        codes::TEXT,
                        format!(
                            "`{}` is a path: a program written by a language model may name fonts only by file name",
                            a.font
                        ),
                        a.span,
                    )
                    .help("name an installed font by its file name (`DejaVuSans.ttf`), put the font in the fonts folder (`fonts_dir` in flockc's config, or $FLOCK_FONTS), or use the built-in font (`text('flock', ...)`)"));
            }
            Ok(find_named_font(&a.font, folder.as_deref())
                .and_then(|p| read_font_file(&p.to_string_lossy())))
        }
    }
}

/// Lays the text out, warning about fallbacks.
fn layout_for(interp: &mut Interp, a: &TextArgs) -> Result<(Layout, bool), EvalError> {
    let mut unknown = Vec::new();
    let from_file = font_file_for(interp, a)?;
    let (layout, outline) = match from_file
        .as_deref()
        .and_then(|data| outline_layout(data, &a.text, &mut unknown))
    {
        Some(l) => (l, true),
        None => {
            if !is_builtin_font_name(&a.font) {
                interp.diagnostics.push(
                    Diagnostic::warning("W0104", format!("font `{}` is not a readable font file; using Flock's built-in stroke font", a.font), a.span)
                        .with_help("pass the path of a .ttf or .otf file to use an outline font"),
                );
            }
            (stroke_layout(&a.text, &mut unknown), false)
        }
    };
    if !unknown.is_empty() {
        let list: String = unknown
            .iter()
            .map(|c| format!("`{c}`"))
            .collect::<Vec<_>>()
            .join(", ");
        interp.diagnostics.push(
            Diagnostic::warning("W0105", format!("the font has no glyph for {list}; drawn as `?`"), a.span)
                .with_help("the built-in font covers printable ASCII; use an outline font file for other characters"),
        );
    }
    Ok((layout, outline))
}

/// `measure_text(name, text, width=None, height=None)`: the `(width, height)` that `text` with
/// the same arguments would have.
pub fn measure_text(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    let a = parse_args(interp, args, "measure_text")?;
    let (layout, _) = layout_for(interp, &a)?;
    let (w, h, _, _) = target_size(&layout, a.width, a.height);
    Ok(Value::tuple(vec![Value::float(w), Value::float(h)]))
}

/// `text(font_name, text, width=None, height=None, pixels=..., points=...)`: a 2D shape.
pub fn text(interp: &mut Interp, args: &mut Args) -> Result<Value, EvalError> {
    let a = parse_args(interp, args, "text")?;
    let (layout, outline) = layout_for(interp, &a)?;
    let (_, _, sx, sy) = target_size(&layout, a.width, a.height);
    let cx = 0.5 * (layout.min.0 + layout.max.0);
    let cy = 0.5 * (layout.min.1 + layout.max.1);
    // Map layout coordinates to the shape's: centred, scaled.
    let map = move |(x, y): (f64, f64)| ((x - cx) * sx, (y - cy) * sy);
    let radius = PEN_RADIUS * sx.min(sy);
    let segments: Vec<[(f64, f64); 2]> = layout
        .segments
        .iter()
        .map(|s| [map(s[0]), map(s[1])])
        .collect();
    let contours: Vec<Vec<(f64, f64)>> = layout
        .contours
        .iter()
        .map(|c| c.iter().map(|&p| map(p)).collect())
        .collect();
    let func = move |interp: &mut Interp, args: &mut Args| -> Result<Value, EvalError> {
        let span = args.span;
        let p = args
            .positional
            .first()
            .map(|(v, _)| v.clone())
            .unwrap_or(Value::None);
        let Some(pv) = flock_compiler::eval::vector_of(&p).filter(|v| v.len() >= 2) else {
            return Err(interp.error(
                codes::BAD_DISTANCE,
                "text is a 2D shape: call it with a 2D point",
                span,
            ));
        };
        let (px, py) = (pv[0], pv[1]);
        if outline {
            outline_distance(interp, &contours, px, py, span)
        } else {
            stroke_distance(interp, &segments, radius, px, py, span)
        }
    };
    let span = a.span;
    Ok(Value::Shape(Rc::new(Shape {
        dim: 2,
        func: Value::NativeClosure(Rc::new(func), "text"),
        k: None,
        span,
    })))
}

struct Ops<'a> {
    interp: &'a mut Interp,
    span: Span,
}

impl Ops<'_> {
    fn b(&mut self, op: BinaryOp, a: Num, b: Num) -> Result<Num, EvalError> {
        self.interp.num_binary(op, a, b, self.span)
    }
    fn u(&mut self, op: UnaryOp, a: Num) -> Result<Num, EvalError> {
        self.interp.num_unary_op(op, a, self.span)
    }
}

fn c(x: f64) -> Num {
    Num::Float(x)
}

/// Squared distance from p to segment a-b, and the terms the even-odd test needs.
fn segment_sq(
    o: &mut Ops<'_>,
    px: Num,
    py: Num,
    a: (f64, f64),
    b: (f64, f64),
) -> Result<Num, EvalError> {
    let (ex, ey) = (b.0 - a.0, b.1 - a.1);
    let ee = ex * ex + ey * ey;
    let wx = o.b(BinaryOp::Sub, px, c(a.0))?;
    let wy = o.b(BinaryOp::Sub, py, c(a.1))?;
    if ee <= 1e-18 {
        let xx = o.u(UnaryOp::Square, wx)?;
        let yy = o.u(UnaryOp::Square, wy)?;
        return o.b(BinaryOp::Add, xx, yy);
    }
    let t1 = o.b(BinaryOp::Mul, wx, c(ex / ee))?;
    let t2 = o.b(BinaryOp::Mul, wy, c(ey / ee))?;
    let t = o.b(BinaryOp::Add, t1, t2)?;
    let t = o.b(BinaryOp::Max, t, c(0.0))?;
    let t = o.b(BinaryOp::Min, t, c(1.0))?;
    let tx = o.b(BinaryOp::Mul, t, c(ex))?;
    let ty = o.b(BinaryOp::Mul, t, c(ey))?;
    let dx = o.b(BinaryOp::Sub, wx, tx)?;
    let dy = o.b(BinaryOp::Sub, wy, ty)?;
    let xx = o.u(UnaryOp::Square, dx)?;
    let yy = o.u(UnaryOp::Square, dy)?;
    o.b(BinaryOp::Add, xx, yy)
}

fn stroke_distance(
    interp: &mut Interp,
    segments: &[[(f64, f64); 2]],
    radius: f64,
    px: Num,
    py: Num,
    span: Span,
) -> Result<Value, EvalError> {
    let mut o = Ops { interp, span };
    if segments.is_empty() {
        return Ok(Value::float(1e3));
    }
    let mut best: Option<Num> = None;
    for s in segments {
        let d = segment_sq(&mut o, px, py, s[0], s[1])?;
        best = Some(match best {
            None => d,
            Some(b) => o.b(BinaryOp::Min, b, d)?,
        });
    }
    let d2 = best.unwrap_or(c(1e6));
    let d = o.u(UnaryOp::Sqrt, d2)?;
    Ok(Value::Num(o.b(BinaryOp::Sub, d, c(radius))?))
}

fn outline_distance(
    interp: &mut Interp,
    contours: &[Vec<(f64, f64)>],
    px: Num,
    py: Num,
    span: Span,
) -> Result<Value, EvalError> {
    let mut o = Ops { interp, span };
    let mut best: Option<Num> = None;
    let mut sign = c(1.0);
    for contour in contours {
        let n = contour.len();
        for i in 0..n {
            let vi = contour[i];
            let vj = contour[(i + n - 1) % n];
            let d = segment_sq(&mut o, px, py, vi, vj)?;
            best = Some(match best {
                None => d,
                Some(b) => o.b(BinaryOp::Min, b, d)?,
            });
            // Even-odd: the ray to +x crosses this edge.
            let c1 = o.b(BinaryOp::Le, c(vi.1), py)?;
            let c2 = o.b(BinaryOp::Lt, py, c(vj.1))?;
            let (ex, ey) = (vj.0 - vi.0, vj.1 - vi.1);
            let wx = o.b(BinaryOp::Sub, px, c(vi.0))?;
            let wy = o.b(BinaryOp::Sub, py, c(vi.1))?;
            let l = o.b(BinaryOp::Mul, wy, c(ex))?;
            let r = o.b(BinaryOp::Mul, wx, c(ey))?;
            let c3 = o.b(BinaryOp::Lt, r, l)?;
            let all = o.b(BinaryOp::And, c1, c2)?;
            let all = o.b(BinaryOp::And, all, c3)?;
            let n1 = o.u(UnaryOp::Not, c1)?;
            let n2 = o.u(UnaryOp::Not, c2)?;
            let n3 = o.u(UnaryOp::Not, c3)?;
            let none = o.b(BinaryOp::And, n1, n2)?;
            let none = o.b(BinaryOp::And, none, n3)?;
            let flip = o.b(BinaryOp::Or, all, none)?;
            let neg = o.u(UnaryOp::Neg, sign)?;
            sign = match flip.known() {
                Some(k) => {
                    if k != 0.0 {
                        neg
                    } else {
                        sign
                    }
                }
                None => {
                    let (f, a, b) = (
                        o.interp.node_of(flip),
                        o.interp.node_of(neg),
                        o.interp.node_of(sign),
                    );
                    Num::Sym(o.interp.graph.select(f, a, b))
                }
            };
        }
    }
    let Some(d2) = best else {
        return Ok(Value::float(1e3));
    };
    let d = o.u(UnaryOp::Sqrt, d2)?;
    Ok(Value::Num(o.b(BinaryOp::Mul, sign, d)?))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn confined(folder: Option<&std::path::Path>) -> FontAccess {
        FontAccess::Confined {
            folder: folder.map(std::path::Path::to_path_buf),
        }
    }

    #[test]
    fn a_confined_program_may_not_name_a_font_by_path() {
        let dir = tempfile::tempdir().expect("tempdir");
        let existing = dir.path().join("real.ttf");
        std::fs::write(&existing, b"not a font").expect("write");
        let message = |font: &str| {
            let src = format!("f = text('{font}', 'HI').extrude(0.2)\n");
            let Err(errors) = crate::compile_with_fonts(&src, "m.flock", &confined(None)) else {
                panic!("a path is refused: {font}");
            };
            assert_eq!(errors[0].code, codes::TEXT, "{errors:?}");
            errors[0].message.replace(font, "FONT")
        };
        // The same words whether the file exists, is not a font, or is missing: nothing is
        // looked up, so nothing is revealed.
        let real = message(&existing.display().to_string());
        assert_eq!(real, message("/etc/passwd"));
        assert_eq!(real, message("/no/such/file.ttf"));
        assert_eq!(real, message("../fonts/x.ttf"));
        assert!(real.contains("path"), "{real}");
        // A person's program keeps today's rule: a path that is not a font falls back to the
        // stroke font with a warning.
        let shape = crate::compile("f = text('/etc/passwd', 'HI').extrude(0.2)\n", "p.flock")
            .expect("compiles");
        assert!(shape.diagnostics.iter().any(|d| d.code == "W0104"));
    }

    #[test]
    fn confined_fonts_are_found_by_file_name_in_the_fonts_folder() {
        let dir = tempfile::tempdir().expect("tempdir");
        let nested = dir.path().join("a").join("b");
        std::fs::create_dir_all(&nested).expect("mkdir");
        std::fs::write(nested.join("MyFont.otf"), b"x").expect("write");
        let found = find_named_font("myfont", Some(dir.path())).expect("found by name");
        assert_eq!(found, nested.join("MyFont.otf"));
        assert_eq!(
            find_named_font("MYFONT.OTF", Some(dir.path())),
            Some(nested.join("MyFont.otf"))
        );
        assert_eq!(
            find_named_font("no-such-font-anywhere", Some(dir.path())),
            None
        );
        // The built-in names need no lookup and give no warning.
        let shape = crate::compile_with_fonts(
            "f = text('flock', 'HI').extrude(0.2)\n",
            "m.flock",
            &confined(Some(dir.path())),
        )
        .expect("compiles");
        assert!(shape.diagnostics.is_empty(), "{:?}", shape.diagnostics);
    }
}
