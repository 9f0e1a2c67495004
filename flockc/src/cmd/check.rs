//! `flockc check FILE...`

use flock_compiler::{Diagnostic, Severity, SourceFile};

use crate::Status;
use crate::input;
use crate::report::{self, Format};

/// Arguments of `flockc check`.
#[derive(clap::Args)]
pub struct Args {
    /// Programs to check (paths, `-` for standard input, or library shape names).
    #[arg(required = true, value_name = "FILE")]
    files: Vec<String>,
    /// How to print diagnostics: `human` (annotated source) or `json` (for tools and LLMs).
    #[arg(long, value_enum, default_value_t = Format::Human)]
    format: Format,
}

/// Samples the shape inside its bounds and warns if a distance there is NaN or infinite.
fn non_finite_warning(tape: &flock_compiler::ir::Tape) -> Option<Diagnostic> {
    use flock_compiler::interval::{Bounds, find_non_finite, shape_bounds};
    let (min, max) = match shape_bounds(tape, super::shape::SEARCH_MIN, super::shape::SEARCH_MAX) {
        Bounds::Finite { min, max } => (min, max),
        _ => return None,
    };
    let (p, d) = find_non_finite(tape, min, max, 25)?;
    Some(
        Diagnostic::warning(
            flock_compiler::codes::W_NONFINITE,
            format!("the distance is {d} at ({:.3}, {:.3}, {:.3}), inside the shape's bounds", p[0], p[1], p[2]),
            flock_grammar::Span::detached(),
        )
        .with_help("look for a division by a value that can be zero, or `sqrt`/`log` of a value that can be negative; drones cannot be placed where the distance is not a number"),
    )
}

/// Checks every file; all diagnostics are reported, then the exit status says whether any failed.
pub fn run(args: Args) -> anyhow::Result<Status> {
    let mut failed = 0usize;
    let mut all_json = Vec::new();
    for arg in &args.files {
        let loaded = input::load(arg)?;
        let file = SourceFile::new(loaded.name.clone(), loaded.source.clone());
        let diags: Vec<Diagnostic> = match flock_stdlib::compile(&loaded.source, &loaded.name) {
            Ok(shape) => {
                let mut d = shape.diagnostics;
                d.extend(non_finite_warning(&shape.tape));
                d
            }
            Err(d) => {
                failed += 1;
                d
            }
        };
        match args.format {
            Format::Human => {
                report::print_human(&diags, &file);
                if !diags.iter().any(|d| d.severity == Severity::Error) {
                    eprintln!("ok: {}", loaded.name);
                }
            }
            Format::Json => all_json.extend(report::json(&diags, &file)),
        }
    }
    if args.format == Format::Json {
        outln!("{}", serde_json::to_string_pretty(&all_json)?)?;
    } else if args.files.len() > 1 {
        eprintln!(
            "{} of {} programs compiled",
            args.files.len() - failed,
            args.files.len()
        );
    }
    Ok(if failed > 0 {
        Status::Errors
    } else {
        Status::Ok
    })
}
