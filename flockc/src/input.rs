//! Where programs come from: a file, standard input (`-`), or a library shape by name.

use std::io::Read as _;
use std::path::Path;

use anyhow::{Context as _, bail};

/// A program's text and the name messages use for it.
pub struct Input {
    /// A path, `<stdin>`, or `<library>/NAME.flock`.
    pub name: String,
    /// The source text.
    pub source: String,
}

/// Reads `arg`: `-` is standard input; an existing path is a file; otherwise a library shape.
pub fn load(arg: &str) -> anyhow::Result<Input> {
    if arg == "-" {
        let mut source = String::new();
        std::io::stdin()
            .read_to_string(&mut source)
            .context("reading the program from standard input")?;
        return Ok(Input {
            name: "<stdin>".into(),
            source,
        });
    }
    let path = Path::new(arg);
    if path.exists() {
        let bytes = std::fs::read(path).with_context(|| format!("reading {arg}"))?;
        let source = String::from_utf8(bytes).map_err(|e| {
            anyhow::anyhow!(
                "{arg} is not UTF-8 text (invalid byte at offset {})",
                e.utf8_error().valid_up_to()
            )
        })?;
        return Ok(Input {
            name: arg.to_string(),
            source,
        });
    }
    if let Some(source) = flock_stdlib::shape_source(arg) {
        return Ok(Input {
            name: format!("<library>/{arg}.flock"),
            source: source.to_string(),
        });
    }
    let names: Vec<&str> = flock_stdlib::SHAPES.iter().map(|(n, _)| *n).collect();
    match flock_compiler::eval::suggest(arg, names.iter().copied()) {
        Some(s) => bail!(
            "no file `{arg}` and no library shape of that name\nhint: did you mean the library shape `{s}`? (`flockc shapes` lists them)"
        ),
        None => bail!(
            "no file `{arg}` and no library shape of that name\nhint: `flockc shapes` lists the library shapes"
        ),
    }
}
