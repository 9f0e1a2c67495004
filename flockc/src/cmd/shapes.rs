//! `flockc shapes`

use crate::Status;

/// Arguments of `flockc shapes`.
#[derive(clap::Args)]
pub struct Args {
    /// Print the source of this shape instead of the list.
    #[arg(long, value_name = "NAME")]
    show: Option<String>,
}

/// Lists the library.
pub fn run(args: Args) -> anyhow::Result<Status> {
    if let Some(name) = args.show {
        return match flock_stdlib::shape_source(&name) {
            Some(src) => {
                out!("{src}")?;
                Ok(Status::Ok)
            }
            None => anyhow::bail!("no library shape `{name}`\nhint: `flockc shapes` lists them"),
        };
    }
    let width = flock_stdlib::SHAPES
        .iter()
        .map(|(n, _)| n.len())
        .max()
        .unwrap_or(4);
    for (name, src) in flock_stdlib::SHAPES {
        outln!("{name:width$}  {}", flock_stdlib::shape_description(src))?;
    }
    eprintln!(
        "{} shapes; use a name wherever a FILE is expected, e.g. `flockc render pawn`",
        flock_stdlib::SHAPES.len()
    );
    Ok(Status::Ok)
}
