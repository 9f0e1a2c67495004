//! `flockc prompt`: print the system prompt sent to the language model.

use crate::Status;
use crate::llm::prompt::system_prompt_in;

/// Arguments of `flockc prompt`.
#[derive(clap::Args)]
pub struct Args {
    /// The number of drones the prompt states.
    #[arg(short, default_value_t = 64)]
    n: usize,
    /// The flight volume (default: the simulator's, 200 x 200 x 100 m).
    #[command(flatten)]
    volume: super::fly::VolumeFlags,
}

/// Prints the prompt.
pub fn run(args: Args) -> anyhow::Result<Status> {
    let volume = args.volume.or_simulator()?;
    out!("{}", system_prompt_in(args.n, &volume))?;
    Ok(Status::Ok)
}
