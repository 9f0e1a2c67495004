//! Where programs come from: a file, standard input (`-`), or a library shape by name.

use std::io::Read;
use std::path::Path;

use anyhow::{Context as _, bail};

/// A program's text and the name messages use for it.
pub struct Input {
    /// A path, `<stdin>`, or `<library>/NAME.flock`.
    pub name: String,
    /// The source text.
    pub source: String,
}

/// The largest program read, as the compiler's limit (`E0001` past it).
pub const MAX_PROGRAM_BYTES: u64 = 1 << 20;

/// The largest data file read: points, start positions, suites, configs (a CSV of 100,000
/// points is about 3 MiB).
pub const MAX_DATA_BYTES: u64 = 64 << 20;

/// Reads all of `reader`, but at most `limit` bytes: a larger input (or an endless one, such
/// as `/dev/zero`) is an error that names `what` and the limit, found while reading.
pub fn read_bounded(mut reader: impl Read, limit: u64, what: &str) -> anyhow::Result<Vec<u8>> {
    let mut bytes = Vec::new();
    (&mut reader)
        .take(limit + 1)
        .read_to_end(&mut bytes)
        .with_context(|| format!("reading {what}"))?;
    if bytes.len() as u64 > limit {
        bail!(
            "{what} is larger than the limit of {}\nhint: is it the right file?",
            human_bytes(limit)
        );
    }
    Ok(bytes)
}

/// Reads the file at `path` as UTF-8 text of at most `limit` bytes; see [`read_bounded`].
pub fn read_text(path: &Path, limit: u64) -> anyhow::Result<String> {
    let name = path.display().to_string();
    let file = std::fs::File::open(path).with_context(|| format!("reading {name}"))?;
    if file.metadata().is_ok_and(|m| m.is_dir()) {
        bail!("{name} is a folder, not a file");
    }
    text(read_bounded(file, limit, &name)?, &name)
}

/// `bytes` as text: a UTF-8 byte-order mark is dropped, and an error names the first byte
/// that is not UTF-8.
fn text(bytes: Vec<u8>, name: &str) -> anyhow::Result<String> {
    let text = String::from_utf8(bytes).map_err(|e| {
        anyhow::anyhow!(
            "{name} is not UTF-8 text (invalid byte at offset {})\nhint: save it as UTF-8",
            e.utf8_error().valid_up_to()
        )
    })?;
    Ok(match text.strip_prefix('\u{feff}') {
        Some(rest) => rest.to_string(),
        None => text,
    })
}

fn human_bytes(n: u64) -> String {
    if n >= 1 << 20 {
        format!("{} MiB", n >> 20)
    } else {
        format!("{} KiB", n >> 10)
    }
}

/// Reads `arg`: `-` is standard input; an existing path is a file; otherwise a library shape.
/// Line ends are normalised (`\r\n` to `\n`) and a byte-order mark is dropped, so that
/// columns in messages and the text in strings are the same whatever the editor saved.
pub fn load(arg: &str) -> anyhow::Result<Input> {
    if arg == "-" {
        let bytes = read_bounded(
            std::io::stdin(),
            MAX_PROGRAM_BYTES,
            "the program on standard input",
        )?;
        return Ok(Input {
            name: "<stdin>".into(),
            source: flock_grammar::normalize_source(text(bytes, "<stdin>")?),
        });
    }
    let path = Path::new(arg);
    if path.exists() {
        return Ok(Input {
            name: arg.to_string(),
            source: flock_grammar::normalize_source(read_text(path, MAX_PROGRAM_BYTES)?),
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
