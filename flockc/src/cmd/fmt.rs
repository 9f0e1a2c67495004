//! `flockc fmt FILE... [--check]`

use flock_compiler::{Diagnostic, SourceFile};

use crate::Status;
use crate::input;
use crate::output::Output;
use crate::report;

/// Arguments of `flockc fmt`.
#[derive(clap::Args)]
pub struct Args {
    /// Files to format in place (`-`: standard input to standard output).
    #[arg(required = true, value_name = "FILE")]
    files: Vec<String>,
    /// Do not write; exit 1 if any file is not formatted.
    #[arg(long)]
    check: bool,
}

/// Formats each file.
pub fn run(args: Args) -> anyhow::Result<Status> {
    let mut status = Status::Ok;
    for arg in &args.files {
        let loaded = input::load(arg)?;
        let program = match flock_grammar::parse(&loaded.source) {
            Ok(p) => p,
            Err(errs) => {
                let file = SourceFile::new(loaded.name.clone(), loaded.source.clone());
                let diags: Vec<Diagnostic> = errs.into_iter().map(Diagnostic::from).collect();
                report::print_human(&diags, &file);
                status = Status::Errors;
                continue;
            }
        };
        let formatted = flock_grammar::format_program(&program);
        if arg == "-" {
            out!("{formatted}")?;
            continue;
        }
        if formatted == loaded.source {
            continue;
        }
        if args.check {
            eprintln!("would reformat: {}", loaded.name);
            status = Status::Errors;
        } else if std::path::Path::new(arg).exists() {
            write_atomically(arg, &formatted)?;
            eprintln!("formatted: {arg}");
        } else {
            eprintln!("note: `{arg}` is a library shape; printing it formatted instead of writing");
            out!("{formatted}")?;
        }
    }
    Ok(status)
}

/// Replaces `path` with `text` through [`Output`]: atomically, through a symbolic link to its
/// target, keeping the file's permissions.
pub fn write_atomically(path: &str, text: &str) -> anyhow::Result<()> {
    Ok(Output::write_all_and_commit(path, text.as_bytes())?)
}
