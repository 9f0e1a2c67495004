//! The subcommands.

mod bench;
mod check;
mod compile;
mod eval;
mod fmt;
mod shapes;

use clap::Subcommand;
use flock_compiler::{CompiledShape, Diagnostic, Severity, SourceFile};

use crate::Status;
use crate::input::{self, Input};
use crate::report::{self, Format};

/// What `flockc` can do.
#[derive(Subcommand)]
pub enum Command {
    /// Check programs for errors: exit 0 if they compile (warnings allowed), 1 on errors.
    #[command(
        after_help = "Examples:\n  flockc check shape.flock\n  flockc check --format json reply.py\n  flockc check stdlib/shapes/*.flock"
    )]
    Check(check::Args),
    /// Evaluate the signed distance (and gradient) at points; one line per point.
    #[command(
        after_help = "Examples:\n  flockc eval sphere --at 0,0,2\n  flockc eval shape.flock --points pts.csv --gradient\n  printf '0,0,0\\n1,1,1\\n' | flockc eval shape.flock --points -"
    )]
    Eval(eval::Args),
    /// Format programs canonically (idempotent; comments kept).
    #[command(
        after_help = "Examples:\n  flockc fmt shape.flock          rewrite in place\n  flockc fmt --check *.flock      exit 1 if any file would change\n  flockc fmt - < in.flock          format standard input to standard output"
    )]
    Fmt(fmt::Args),
    /// List the shape library: names, sizes and descriptions.
    Shapes(shapes::Args),
    /// Compile to a relocatable object file exporting C functions, or show the IR.
    #[command(
        after_help = "Examples:\n  flockc compile pawn -o pawn.o\n  flockc compile pawn --emit header > flock_sdf.h\n  flockc compile pawn --emit ir\n  flockc compile pawn -o pawn.o --target aarch64-unknown-linux-gnu"
    )]
    Compile(compile::Args),
    /// Measure compile time and evaluation speed of the native kernels and the interpreter.
    #[command(after_help = "Examples:\n  flockc bench pawn\n  flockc bench shape.flock --points 1000000 --format json")]
    Bench(bench::Args),
}

/// Runs a subcommand.
pub fn run(command: Command) -> anyhow::Result<Status> {
    match command {
        Command::Check(a) => check::run(a),
        Command::Eval(a) => eval::run(a),
        Command::Fmt(a) => fmt::run(a),
        Command::Shapes(a) => shapes::run(a),
        Command::Compile(a) => compile::run(a),
        Command::Bench(a) => bench::run(a),
    }
}

/// A program loaded and compiled, with its source kept for messages.
pub struct Loaded {
    /// The source, for rendering diagnostics.
    pub file: SourceFile,
    /// The compiled shape.
    pub shape: CompiledShape,
}

/// Loads and compiles `arg`; on errors prints them (human form) and returns `Err(Status::Errors)`.
pub fn load_and_compile(arg: &str) -> anyhow::Result<Result<Loaded, Status>> {
    let Input { name, source } = input::load(arg)?;
    let file = SourceFile::new(name.clone(), source.clone());
    match flock_stdlib::compile(&source, &name) {
        Ok(shape) => {
            let shown: Vec<Diagnostic> = shape
                .diagnostics
                .iter()
                .filter(|d| d.severity != Severity::Note)
                .cloned()
                .collect();
            report::print_human(&shown, &file);
            Ok(Ok(Loaded { file, shape }))
        }
        Err(diags) => {
            report::print_human(&diags, &file);
            Ok(Err(Status::Errors))
        }
    }
}

/// Prints diagnostics in the chosen format (JSON goes to standard output).
pub fn emit(diags: &[Diagnostic], file: &SourceFile, format: Format) -> anyhow::Result<()> {
    match format {
        Format::Human => report::print_human(diags, file),
        Format::Json => println!(
            "{}",
            serde_json::to_string_pretty(&report::json(diags, file))?
        ),
    }
    Ok(())
}
