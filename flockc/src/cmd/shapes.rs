//! `flockc shapes`

use crate::Status;

/// Arguments of `flockc shapes`.
#[derive(clap::Args)]
pub struct Args {
    /// Print the source of this shape instead of the list.
    #[arg(long, value_name = "NAME")]
    show: Option<String>,
}

/// Lists the library: each shape's name, size, the drone counts it is drawn well by (from its
/// header) and description.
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
    let size = |src| flock_stdlib::shape_size(src).unwrap_or("?");
    let size_width = flock_stdlib::SHAPES
        .iter()
        .map(|(_, src)| size(src).len())
        .max()
        .unwrap_or(1);
    for (name, src) in flock_stdlib::SHAPES {
        let drones = flock_stdlib::shape_drone_range(src)
            .map_or("?".to_string(), |(lo, hi)| format!("{lo}-{hi}"));
        outln!(
            "{name:width$}  {:size_width$}  {drones:>7} drones  {}",
            size(src),
            flock_stdlib::shape_description(src)
        )?;
    }
    eprintln!(
        "{} shapes; use a name wherever a FILE is expected, e.g. `flockc render pawn`",
        flock_stdlib::SHAPES.len()
    );
    Ok(Status::Ok)
}
