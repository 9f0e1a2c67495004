//! `flockc ask "REQUEST"`: one request to the language model, repaired until it compiles; print
//! or save the program, and optionally fly it.

use std::io::{IsTerminal as _, Write as _};

use super::fly::VolumeFlags;
use super::live::BackendArgs;
use crate::Status;
use crate::llm::client::{Chat as _, ChatClient};
use crate::llm::config::{self, LlmFlags};
use crate::llm::session::{Attempt, MAX_ATTEMPTS, Session};
use crate::output::Output;
use crate::report::Format;

/// Arguments of `flockc ask`.
#[derive(clap::Args)]
pub struct Args {
    /// What the swarm should form, in words.
    #[arg(value_name = "REQUEST")]
    request: String,
    #[command(flatten)]
    llm: LlmFlags,
    /// Number of drones.
    #[arg(short, default_value_t = 64)]
    n: usize,
    /// Write the program here.
    #[arg(short, long, value_name = "program.flock")]
    output: Option<String>,
    /// Fly the shape in the simulator (like `flockc fly --fit`).
    #[arg(long)]
    fly: bool,
    /// Fly and write the flight as an animated GIF.
    #[arg(long, value_name = "out.gif")]
    gif: Option<String>,
    /// Output: the program and a summary (human), or one JSON object.
    #[arg(long, value_enum, default_value_t = Format::Human)]
    format: Format,
    /// Fly without asking.
    #[arg(long)]
    yes: bool,
    /// The flight volume the model is told and the shape is fitted to (default: the
    /// simulator's, 200 x 200 x 100 m).
    #[command(flatten)]
    volume: super::fly::VolumeFlags,
    /// Show the request in the browser (docs/view.md): "asking the model" in the HUD, the
    /// shape as the ghost, and with `--fly` the flight live at real time; then serve on until
    /// Ctrl-C (`FLOCK_VIEW_EXIT=1`: end).
    #[arg(long)]
    view: bool,
    /// Do not open a browser (none is opened without a display either).
    #[arg(long, requires = "view")]
    no_open: bool,
}

/// Flies `source` (named `name` in messages) as `flockc fly --fit` does: compiled in memory,
/// planned by the same library calls, with `n` drones (a back end with its own drones must
/// agree, see [`flock_runtime::planning::plan::swarm`]) on `backend`.
pub fn fly_program(
    source: &str,
    name: &str,
    n: Option<usize>,
    gif: Option<&str>,
    backend: &BackendArgs,
    volume: &VolumeFlags,
    view: Option<std::sync::Arc<crate::view::hub::Hub>>,
) -> anyhow::Result<Status> {
    let mut args =
        super::fly::Args::fitted(n, gif.map(str::to_string), backend.clone(), volume.clone());
    args.attached_view = view;
    let shape = match super::shape::load_source(name, source, true)? {
        Ok(s) => s,
        Err(status) => return Ok(status),
    };
    super::fly::fly_shapes(&args, &[shape])
}

/// The drones a flight on `backend` takes, by the runtime's rule
/// ([`flock_runtime::planning::plan::swarm`]): the back end's own count, which `requested` must repeat,
/// else `requested`, else `default`.
pub fn swarm_for(
    backend: &BackendArgs,
    requested: Option<usize>,
    default: usize,
) -> anyhow::Result<flock_runtime::planning::plan::Swarm> {
    let plan = super::live::backend_plan(backend, requested.unwrap_or(default))?;
    Ok(flock_runtime::planning::plan::swarm(
        &plan, requested, default,
    )?)
}

/// The flight volume a flight on `backend` uses, as `flockc fly` decides it: `volume`'s flags,
/// else the back end's configuration's, else its default.
pub fn volume_for(
    backend: &BackendArgs,
    volume: &VolumeFlags,
) -> anyhow::Result<flock_runtime::field::Aabb> {
    let plan = super::live::backend_plan(backend, 0)?;
    super::fly::Args::fitted(None, None, backend.clone(), volume.clone()).flight_volume(&plan)
}

/// A fresh path in this process's temporary directory: `flock-PID/STEM-N.EXT`.
pub fn temp_path(stem: &str, ext: &str) -> std::path::PathBuf {
    use std::sync::atomic::{AtomicUsize, Ordering};
    static COUNT: AtomicUsize = AtomicUsize::new(0);
    let k = COUNT.fetch_add(1, Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("flock-{}", std::process::id()));
    let _ = std::fs::create_dir_all(&dir);
    dir.join(format!("{stem}-{k}.{ext}"))
}

/// Prints one attempt's result to standard error.
pub fn print_attempt(a: &Attempt, n: usize) {
    if a.ok {
        if a.text_answer {
            eprintln!("attempt {n}/{MAX_ATTEMPTS}: the reply is text; it is shown in the sky");
        } else {
            eprintln!("attempt {n}/{MAX_ATTEMPTS}: the program compiles");
        }
    } else {
        eprintln!("attempt {n}/{MAX_ATTEMPTS}: the program has errors:");
        for line in a.diagnostics.lines() {
            eprintln!("  {line}");
        }
    }
}

/// Asks once and reports.
pub fn run(args: Args) -> anyhow::Result<Status> {
    let cfg = config::resolve(&args.llm)?;
    let client = ChatClient::new(cfg)?;
    let human = args.format == Format::Human;
    if human {
        eprintln!("asking {} ...", client.name());
    }
    let mut view = if args.view {
        let flags = crate::view::live::ServeFlags {
            open: !args.no_open,
            ..Default::default()
        };
        let mut view = crate::view::live::SessionView::start(&flags, args.n)?;
        view.set_phase("asking the model");
        Some(view)
    } else {
        None
    };
    let status = ask_and_fly(&args, &client, view.as_mut())?;
    if let Some(view) = view {
        view.serve_on();
    }
    Ok(status)
}

/// [`run`] once the client (and the view) are set up.
fn ask_and_fly(
    args: &Args,
    client: &ChatClient,
    mut view: Option<&mut crate::view::live::SessionView>,
) -> anyhow::Result<Status> {
    let human = args.format == Format::Human;
    let mut session = Session::new(args.n);
    session.set_volume(args.volume.or_simulator()?);
    let mut k = 0;
    let mut on_delta = |d: &str| {
        if human {
            // A reply can hold terminal escapes: show them, do not obey them.
            eprint!("{}", flock_compiler::diag::escape_controls(d));
        }
    };
    let mut on_attempt = |a: &Attempt| {
        k += 1;
        if human {
            eprintln!();
            print_attempt(a, k);
        }
    };
    let outcome = session.request(client, &args.request, &mut on_delta, &mut on_attempt)?;
    if let Some(view) = view.as_deref_mut() {
        match (&outcome.program, outcome.ok) {
            (Some(p), true) => view.show(args.output.as_deref().unwrap_or("flight"), p, args.n),
            _ => view.set_phase("no valid program"),
        }
    }
    if let (true, Some(path), Some(program)) = (outcome.ok, &args.output, &outcome.program) {
        Output::write_all_and_commit(path, program.as_bytes())?;
        if human {
            eprintln!("wrote {path}");
        }
    }
    if human {
        match (&outcome.program, outcome.ok) {
            (Some(p), true) => out!("{p}")?,
            _ => eprintln!("no valid program after {} attempts", outcome.attempts.len()),
        }
    } else {
        let json = serde_json::json!({
            "ok": outcome.ok,
            "request": outcome.request,
            "model": client.config.model,
            "program": if outcome.ok { outcome.program.clone() } else { None },
            "attempts": outcome.attempts.len(),
            "text_answer": outcome.attempts.last().is_some_and(|a| a.ok && a.text_answer),
            "diagnostics": outcome.attempts.last().map(|a| a.diagnostics_json.clone()).unwrap_or_default(),
            "history": outcome.attempts,
        });
        outln!("{}", serde_json::to_string_pretty(&json)?)?;
    }
    std::io::stdout().flush()?;
    if !outcome.ok {
        return Ok(Status::Errors);
    }
    let Some(program) = outcome.program else {
        return Ok(Status::Errors);
    };
    if args.fly || args.gif.is_some() {
        if !args.yes && std::io::stdin().is_terminal() && !confirm(args.n)? {
            eprintln!("not flying");
            return Ok(Status::Ok);
        }
        let status = fly_program(
            &program,
            args.output.as_deref().unwrap_or("flight"),
            Some(args.n),
            args.gif.as_deref(),
            &BackendArgs::default(),
            &args.volume,
            view.map(|v| v.hub()),
        )?;
        return Ok(status);
    }
    Ok(Status::Ok)
}

fn confirm(n: usize) -> anyhow::Result<bool> {
    eprint!("fly {n} drones in the simulator? [y/N] ");
    std::io::stderr().flush()?;
    let mut line = String::new();
    std::io::stdin().read_line(&mut line)?;
    Ok(matches!(line.trim(), "y" | "Y" | "yes"))
}
