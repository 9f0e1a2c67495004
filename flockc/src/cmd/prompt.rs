//! `flockc prompt`: print the system prompt sent to the language model.

use crate::Status;
use crate::llm::prompt::system_prompt;

/// Arguments of `flockc prompt`.
#[derive(clap::Args)]
pub struct Args {
    /// The number of drones the prompt states.
    #[arg(short, default_value_t = 64)]
    n: usize,
}

/// Prints the prompt.
pub fn run(args: Args) -> anyhow::Result<Status> {
    out!("{}", system_prompt(args.n))?;
    Ok(Status::Ok)
}
