//! Loading a program as a runtime field with bounds: shared by render, mesh, slice, distribute
//! and fly.

use anyhow::bail;
use flock_compiler::Diagnostic;
use flock_compiler::bounds::{ShapeBounds, shape_bounds};
use flock_compiler::interval::Bounds;
use flock_runtime::Aabb;

use super::{Loaded, load_and_compile_at};
use crate::Status;
use crate::field::CompiledField;

/// The volume searched for a shape's bounds: the flight area, metres.
pub const SEARCH_MIN: [f64; 3] = [-40.0, -40.0, -10.0];
/// The far corner of the search volume.
pub const SEARCH_MAX: [f64; 3] = [40.0, 40.0, 40.0];

/// A compiled shape ready for the runtime.
pub struct FieldShape {
    /// The source and compiled program.
    pub loaded: Loaded,
    /// The distance field.
    pub field: CompiledField,
    /// A box containing the solid.
    pub bounds: Aabb,
    /// How the bounds were found and how tight they are; `None` for `--bounds`.
    pub found: Option<ShapeBounds>,
    /// The shape's name for reports: the library name or the file stem.
    pub name: String,
}

/// Parses `x0,y0,z0,x1,y1,z1`.
pub fn parse_bounds(text: &str) -> anyhow::Result<Aabb> {
    let v: Vec<f64> = text
        .split(',')
        .map(|s| s.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| {
            anyhow::anyhow!("`--bounds {text}`: expected six numbers `x0,y0,z0,x1,y1,z1`")
        })?;
    if v.len() != 6
        || v.iter().any(|x| !x.is_finite())
        || v[0] >= v[3]
        || v[1] >= v[4]
        || v[2] >= v[5]
    {
        bail!(
            "`--bounds {text}`: expected six finite numbers `x0,y0,z0,x1,y1,z1` with each minimum below its maximum"
        );
    }
    Ok(Aabb::new([v[0], v[1], v[2]], [v[3], v[4], v[5]]))
}

/// Compiles `arg` and finds its bounds (interval arithmetic on the tape), unless given. A
/// shape that moves is taken at time 0.
pub fn load(
    arg: &str,
    bounds: Option<&str>,
    use_jit: bool,
) -> anyhow::Result<Result<FieldShape, Status>> {
    load_at(arg, bounds, use_jit, 0.0)
}

/// [`load`], with a shape that moves taken at `time_s` seconds (`--time`).
pub fn load_at(
    arg: &str,
    bounds: Option<&str>,
    use_jit: bool,
    time_s: f64,
) -> anyhow::Result<Result<FieldShape, Status>> {
    let loaded = match load_and_compile_at(arg, time_s)? {
        Ok(l) => l,
        Err(s) => return Ok(Err(s)),
    };
    with_bounds(loaded, stem(arg), bounds, use_jit)
}

/// A program's name for reports: the file stem, or the library name.
pub(crate) fn stem(arg: &str) -> String {
    std::path::Path::new(arg)
        .file_stem()
        .and_then(|s| s.to_str())
        .unwrap_or(arg)
        .to_string()
}

/// Compiles `source` (named `name` in messages) and finds its bounds, as [`load`] does for a
/// file: how the REPL and `ask --fly` fly a program they hold in memory.
pub fn load_source(
    name: &str,
    source: &str,
    use_jit: bool,
) -> anyhow::Result<Result<FieldShape, Status>> {
    let input = crate::input::Input {
        name: name.to_string(),
        source: source.to_string(),
    };
    // A program held in memory came from the model or the REPL: fonts by name only.
    match super::compile_input(input, &crate::llm::config::model_font_access()) {
        Ok(loaded) => with_bounds(loaded, stem(name), None, use_jit),
        Err(s) => Ok(Err(s)),
    }
}

fn with_bounds(
    loaded: super::Loaded,
    name: String,
    bounds: Option<&str>,
    use_jit: bool,
) -> anyhow::Result<Result<FieldShape, Status>> {
    let (bounds, found) = match bounds {
        Some(text) => (given_bounds(&loaded, parse_bounds(text)?, &name), None),
        None => {
            let found = shape_bounds(&loaded.shape.tape, SEARCH_MIN, SEARCH_MAX);
            (bounded(&found, &loaded)?, Some(found))
        }
    };
    let (field, warning) = CompiledField::new(loaded.shape.tape.clone(), use_jit);
    if let Some(w) = warning {
        eprintln!("warning: {w}");
    }
    if let Some(f) = found.as_ref().filter(|f| !f.is_tight()) {
        eprintln!(
            "note: `{}`'s bounds are loose (up to {:.2} m from the surface found); the floor check uses the lowest surface point found",
            loaded.file.name,
            f.slack_m().iter().flatten().fold(0.0f64, |m, v| m.max(*v))
        );
    }
    Ok(Ok(FieldShape {
        loaded,
        field,
        bounds,
        found,
        name,
    }))
}

impl FieldShape {
    /// The lowest point the floor check refuses on: the bounds' lowest where they are tight,
    /// else the lowest solid found (a loose bound alone never refuses a flight).
    pub fn lowest_sure_z_m(&self) -> f64 {
        match &self.found {
            Some(f) if f.slack_m()[0][2] > f.tolerance_m() && f.inner_min[2].is_finite() => {
                f.inner_min[2]
            }
            _ => self.bounds.min[2],
        }
    }
}

/// Points an unbounded result's diagnostic at the part of the program that may cause it: the
/// first suspect ([`flock_compiler::CompiledShape::unbounded_suspects`]) becomes its span and
/// label, the others notes; with no suspect it is left as it is.
pub fn at_unbounded_part(
    d: Diagnostic,
    suspects: &[flock_compiler::Suspect],
    file: &flock_compiler::SourceFile,
) -> Diagnostic {
    let Some((first, rest)) = suspects.split_first() else {
        return d;
    };
    let mut d = Diagnostic {
        span: first.span,
        ..d
    }
    .with_label(first.what.clone());
    for s in rest {
        let (line, column) = file.line_col(s.span.start as usize);
        d = d.with_note(format!("also {line}:{column}: {}", s.what));
    }
    d
}

/// The suspects as lines for a plain error message: `note: 3:5: `plane` is infinite`.
fn suspects_text(
    suspects: &[flock_compiler::Suspect],
    file: &flock_compiler::SourceFile,
) -> String {
    suspects
        .iter()
        .map(|s| {
            let (line, column) = file.line_col(s.span.start as usize);
            format!("\nnote: {}:{line}:{column}: {}", file.name, s.what)
        })
        .collect()
}

/// `--bounds` as given, with its floor raised to the lowest solid found inside it (so that the
/// floor check speaks of the shape, not of an empty part of the box: #18, "`pawn` reaches
/// 0.00 m" for `--bounds` with z0 = 0), and a note for each face the solid reaches, where the
/// box cuts the shape off.
fn given_bounds(loaded: &super::Loaded, given: Aabb, name: &str) -> Aabb {
    let found = shape_bounds(&loaded.shape.tape, given.min.into(), given.max.into());
    let (lo, hi) = (found.inner_min, found.inner_max);
    if !(lo.iter().chain(&hi).all(|x| x.is_finite())) {
        return given;
    }
    let tol = found.tolerance_m();
    let mut out = given;
    if lo[2] - tol > given.min[2] {
        out.min[2] = lo[2] - tol;
    }
    let axes = ["x", "y", "z"];
    let mut cut = Vec::new();
    for a in 0..3 {
        if lo[a] <= given.min[a] + tol && !(a == 2 && given.min[2] <= 0.0) {
            cut.push(format!("{} = {:.2} m", axes[a], given.min[a]));
        }
        if hi[a] >= given.max[a] - tol {
            cut.push(format!("{} = {:.2} m", axes[a], given.max[a]));
        }
    }
    if !cut.is_empty() {
        eprintln!(
            "note: `{name}` reaches the faces of `--bounds` at {}: the part beyond is not flown\nhint: widen `--bounds`, or leave it out to have the bounds found",
            cut.join(", ")
        );
    }
    out
}

/// The box of a bounded shape, or the error that says why it has none.
fn bounded(found: &ShapeBounds, loaded: &Loaded) -> anyhow::Result<Aabb> {
    let name = &loaded.file.name;
    Ok(match found.bounds {
        Bounds::Finite { min, max } => Aabb::new(min, max),
        Bounds::Unbounded { .. } => bail!(
            "`{}` is unbounded: it reaches beyond the flight volume {:?} to {:?}{}\nhint: intersect it with a box or slab (e.g. `f = f & box(4)` or `f & slab(z0=0.5, z1=4)`), reflect with `mirror` rather than a negative `scale`, or pass `--bounds x0,y0,z0,x1,y1,z1`",
            name,
            SEARCH_MIN,
            SEARCH_MAX,
            suspects_text(&loaded.shape.unbounded_suspects, &loaded.file)
        ),
        Bounds::Empty => bail!(
            "`{}` has no inside within the flight volume: every distance is positive\nhint: check signs (`a - b` removes b from a) and sizes, or pass `--bounds`",
            name
        ),
        Bounds::TooCostly {
            work_limit,
            tape_len,
        } => bail!(
            "`{name}`: finding its bounds would take more than {work_limit} instruction evaluations (its distance function has {tape_len} instructions)\nhint: simplify the shape (each term of a `sum` inside a shape function adds instructions), or give the bounds yourself with `--bounds x0,y0,z0,x1,y1,z1`, which skips the search"
        ),
    })
}

/// A progress bar on standard error (hidden when it is not a terminal).
pub fn progress_bar(len: u64, message: &str) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(len);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{msg:>10} [{bar:40.cyan/blue}] {percent:>3}% {elapsed_precise} {wide_msg}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    bar.set_message(message.to_string());
    bar
}
