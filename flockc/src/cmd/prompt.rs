//! `flockc prompt`: print the system prompt sent to the language model.

use crate::Status;
use crate::llm::prompt::system_prompt_in;

/// Arguments of `flockc prompt`.
#[derive(clap::Args)]
pub struct Args {
    /// The number of drones the prompt states.
    #[arg(short, default_value_t = 64)]
    n: usize,
    /// The flight volume the prompt states, `x0,y0,z0,x1,y1,z1` in metres, as `flockc fly
    /// --volume` takes it (default: the simulator's, 200 x 200 x 100 m).
    #[arg(long, value_name = "x0,y0,z0,x1,y1,z1", allow_hyphen_values = true)]
    volume: Option<String>,
    /// The ceiling of that volume, metres.
    #[arg(long, value_name = "Z")]
    ceiling: Option<f64>,
}

/// Prints the prompt.
pub fn run(args: Args) -> anyhow::Result<Status> {
    let volume = super::fly::volume_from_flags(args.volume.as_deref(), args.ceiling, || {
        Ok(flock_runtime::backend::open::OUTDOOR_VOLUME)
    })?;
    out!("{}", system_prompt_in(args.n, &volume))?;
    Ok(Status::Ok)
}
