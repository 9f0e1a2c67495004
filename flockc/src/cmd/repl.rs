//! `flockc repl`: say what the swarm should form; edit it in dialogue; preview; fly.

use std::io::{IsTerminal as _, Write as _};
use std::path::PathBuf;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Context as _;
use flock_runtime::render::{self, RenderOptions};

use super::ask::{fly_program, print_attempt, temp_path};
use super::shape;
use crate::Status;
use crate::input;
use crate::llm::client::{Chat as _, ChatClient};
use crate::llm::config::{self, LlmFlags};
use crate::llm::error::HOW_TO_CONFIGURE;
use crate::llm::error::LlmError;
use crate::llm::session::{Attempt, Session, check, looks_like_code};
use crate::output::Output;

const HELP: &str = "\
Say what the swarm should form (\"a snowman\", \"make it taller\"), or type Flock code
(`f = sphere(1).translate((0, 0, 1.5))`) or a library shape's name (`pawn`).
  :help            this text
  :code            print the current program
  :undo            go back to the previous program (and forget that turn)
  :history         the dialogue so far
  :save FILE       write the current program to FILE
  :load FILE|SHAPE load a program file or a library shape
  :drones N        the number of drones (now {n})
  :fly             fly the current program (in the simulator, or through the back end)
  :backend [FLAGS] show or set where :fly goes: `sim`, or e.g.
                   `crazyswarm2 --config crazyflies.yaml`, `crazyflie --uri radio://...`,
                   `unity --unity-protocol ros1`; add `--dry-run` to rehearse
  :render          render the preview again (PNG and ASCII)
  :model [NAME]    show the model, or switch to NAME
  :quit            leave (or Ctrl-D); Ctrl-C cancels the current input";

/// Arguments of `flockc repl`.
#[derive(clap::Args)]
pub struct Args {
    #[command(flatten)]
    llm: LlmFlags,
    /// Number of drones.
    #[arg(short, default_value_t = 64)]
    n: usize,
    /// Fly without asking first.
    #[arg(long)]
    yes: bool,
    /// Do not render previews after a shape compiles.
    #[arg(long)]
    no_preview: bool,
}

/// What reading a line gave.
pub enum Read {
    /// A line (without its newline).
    Line(String),
    /// Ctrl-C: the input was cancelled.
    Interrupted,
    /// A line that could not be read as text (not UTF-8, or too long); the REPL says so and
    /// reads on.
    Invalid(String),
    /// Ctrl-D or the end of the input.
    Eof,
}

/// The longest line read; longer lines are reported and skipped.
const MAX_LINE_BYTES: u64 = 1 << 20;

/// Where lines come from: the line editor on a terminal, plain standard input otherwise.
pub trait LineSource {
    /// Reads a line after showing `prompt`.
    fn read(&mut self, prompt: &str) -> Read;
}

struct Editor {
    editor: rustyline::DefaultEditor,
    history: Option<PathBuf>,
}

impl LineSource for Editor {
    fn read(&mut self, prompt: &str) -> Read {
        use rustyline::error::ReadlineError;
        match self.editor.readline(prompt) {
            Ok(line) => {
                if !line.trim().is_empty() {
                    let _ = self.editor.add_history_entry(line.as_str());
                    if let Some(h) = &self.history {
                        let _ = self.editor.save_history(h);
                    }
                }
                Read::Line(line)
            }
            Err(ReadlineError::Interrupted) => Read::Interrupted,
            Err(ReadlineError::Io(e)) if e.kind() == std::io::ErrorKind::InvalidData => {
                Read::Invalid(format!("the line is not UTF-8 text ({e})"))
            }
            Err(_) => Read::Eof,
        }
    }
}

struct Plain<R>(R);

impl<R: std::io::BufRead> LineSource for Plain<R> {
    fn read(&mut self, _prompt: &str) -> Read {
        use std::io::{BufRead as _, Read as _};
        let mut bytes = Vec::new();
        match (&mut self.0)
            .take(MAX_LINE_BYTES)
            .read_until(b'\n', &mut bytes)
        {
            Ok(0) | Err(_) => return Read::Eof,
            Ok(_) => {}
        }
        if bytes.last() != Some(&b'\n') && bytes.len() as u64 >= MAX_LINE_BYTES {
            // Skip the rest of the over-long line.
            let mut rest = Vec::new();
            let _ = self.0.read_until(b'\n', &mut rest);
            return Read::Invalid(format!(
                "the line is longer than {} MiB",
                MAX_LINE_BYTES >> 20
            ));
        }
        match String::from_utf8(bytes) {
            Ok(line) => Read::Line(line.trim_end_matches(['\n', '\r']).to_string()),
            Err(e) => Read::Invalid(format!(
                "the line is not UTF-8 text (invalid byte at offset {})",
                e.utf8_error().valid_up_to()
            )),
        }
    }
}

/// The REPL's state.
struct Repl {
    session: Session,
    /// Set by Ctrl-C while a request is in progress.
    cancel: Arc<AtomicBool>,
    /// A request is in progress.
    busy: Arc<AtomicBool>,
    client: Option<ChatClient>,
    flags: LlmFlags,
    yes: bool,
    preview: bool,
    /// `flockc fly` flags naming the back end (`--backend crazyswarm2 --config ...`); empty
    /// for the simulator.
    backend: Vec<String>,
}

fn history_path() -> Option<PathBuf> {
    let dir = config::state_dir().or_else(config::config_dir)?;
    std::fs::create_dir_all(&dir).ok()?;
    Some(dir.join("repl_history"))
}

/// Runs the REPL on the terminal, or on standard input when it is not one.
pub fn run(args: Args) -> anyhow::Result<Status> {
    let mut repl = Repl {
        session: Session::new(args.n),
        cancel: Arc::new(AtomicBool::new(false)),
        busy: Arc::new(AtomicBool::new(false)),
        client: None,
        flags: args.llm.clone(),
        yes: args.yes,
        preview: !args.no_preview,
        backend: Vec::new(),
    };
    repl.connect()?;
    // Ctrl-C during a request cancels it; elsewhere (a flight) it stops flockc as usual. While the
    // line editor reads, Ctrl-C is a key it handles itself (it cancels the input line).
    crate::interrupt::cancel_requests_with(repl.busy.clone(), repl.cancel.clone());
    if std::io::stdin().is_terminal() {
        let mut editor = rustyline::DefaultEditor::new().context("starting the line editor")?;
        let history = history_path();
        if let Some(h) = &history {
            let _ = editor.load_history(h);
        }
        outln!("Flock REPL: {} drones. :help lists the commands.", args.n)?;
        repl.run(&mut Editor { editor, history })
    } else {
        repl.run(&mut Plain(std::io::stdin().lock()))
    }
}

/// The `flockc fly` flags for `:backend ARGS`, checked by parsing them as `flockc fly` would;
/// empty for `sim`.
fn backend_flags(arg: &str) -> anyhow::Result<Vec<String>> {
    let words: Vec<String> = arg.split_whitespace().map(str::to_string).collect();
    if words.first().map(String::as_str) == Some("sim") && words.len() == 1 {
        return Ok(Vec::new());
    }
    let mut flags = vec!["--backend".to_string()];
    flags.extend(words);
    super::ask::check_fly_flags(&flags)?;
    Ok(flags)
}

impl Repl {
    /// (Re)configures the model from the flags, the environment and the config file.
    fn connect(&mut self) -> anyhow::Result<()> {
        match config::resolve(&self.flags) {
            Ok(cfg) => {
                let mut client = ChatClient::new(cfg)?;
                client.cancel = Some(self.cancel.clone());
                outln!("model: {}", client.name())?;
                self.client = Some(client);
            }
            Err(LlmError::NotConfigured) => {
                self.client = None;
                outln!(
                    "no language model is configured: Flock code typed here, :load and library shape names still work.\n{HOW_TO_CONFIGURE}"
                )?;
            }
            Err(e) => return Err(e.into()),
        }
        Ok(())
    }

    fn run(&mut self, lines: &mut dyn LineSource) -> anyhow::Result<Status> {
        loop {
            let line = match lines.read("flock> ") {
                Read::Line(l) => l,
                Read::Interrupted => {
                    outln!("(cancelled; :quit or Ctrl-D leaves)")?;
                    continue;
                }
                Read::Invalid(why) => {
                    outln!("error: {why}; the line was skipped")?;
                    continue;
                }
                Read::Eof => break,
            };
            let line = line.trim();
            if line.is_empty() {
                continue;
            }
            if let Some(cmd) = line.strip_prefix(':') {
                let (name, arg) = match cmd.split_once(char::is_whitespace) {
                    Some((n, a)) => (n, a.trim()),
                    None => (cmd, ""),
                };
                match self.command(name, arg, lines) {
                    Ok(true) => {}
                    Ok(false) => break,
                    Err(e) => outln!("error: {e:#}")?,
                }
            } else if let Err(e) = self.input(line) {
                outln!("error: {e:#}")?;
            }
            std::io::stdout().flush()?;
        }
        Ok(Status::Ok)
    }

    /// A command; `Ok(false)` quits.
    fn command(
        &mut self,
        name: &str,
        arg: &str,
        lines: &mut dyn LineSource,
    ) -> anyhow::Result<bool> {
        match name {
            "help" | "h" | "?" => {
                outln!("{}", HELP.replace("{n}", &self.session.drones.to_string()))?
            }
            "quit" | "q" | "exit" => return Ok(false),
            "code" => match &self.session.current {
                Some(g) => out!("# from {}\n{}", g.origin, g.source)?,
                None => outln!("no program yet")?,
            },
            "undo" => {
                if self.session.undo() {
                    match &self.session.current {
                        Some(g) => out!("back to:\n{}", g.source)?,
                        None => outln!("back to no program")?,
                    }
                } else {
                    outln!("nothing to undo")?;
                }
            }
            "history" => {
                for m in self.session.messages().iter().skip(1) {
                    outln!("[{}]\n{}\n", m.role, m.content.trim_end())?;
                }
                if self.session.messages().len() <= 1 {
                    outln!("no dialogue yet")?;
                }
            }
            "save" => {
                anyhow::ensure!(!arg.is_empty(), "usage: :save FILE");
                let Some(g) = &self.session.current else {
                    anyhow::bail!("no program to save");
                };
                Output::write_all_and_commit(arg, g.source.as_bytes())?;
                outln!("wrote {arg}")?;
            }
            "load" => {
                anyhow::ensure!(!arg.is_empty(), "usage: :load FILE|SHAPE");
                let input = input::load(arg)?;
                self.use_program(&input.source, arg)?;
            }
            "drones" | "n" => {
                let n: usize = arg.parse().ok().filter(|n| *n > 0).with_context(|| {
                    format!("usage: :drones N (a positive number), not `{arg}`")
                })?;
                // A back end that names its drones flies exactly those.
                super::ask::swarm_for_flags(&self.backend, Some(n), n)?;
                self.session.set_drones(n);
                outln!("{n} drones")?;
            }
            "fly" => {
                let Some(g) = self.session.current.clone() else {
                    anyhow::bail!("no program to fly yet");
                };
                let n = self.session.drones;
                // The back end's own count (its configuration may have changed since
                // `:backend`): the flight is planned and fitted for the drones that fly.
                let n = super::ask::swarm_for_flags(&self.backend, None, n)?.drones;
                let target = if self.backend.is_empty() {
                    "in the simulator".to_string()
                } else {
                    format!("through `{}`", self.backend[1..].join(" "))
                };
                if !self.yes {
                    match lines.read(&format!("fly {n} drones {target}? [y/N] ")) {
                        Read::Line(l) if matches!(l.trim(), "y" | "Y" | "yes") => {}
                        _ => {
                            outln!("not flying")?;
                            return Ok(true);
                        }
                    }
                }
                fly_program(&g.source, None, n, None, &self.backend)?;
            }
            "backend" => {
                if !arg.is_empty() {
                    let flags = backend_flags(arg)?;
                    let was = self.session.drones;
                    let n = super::ask::swarm_for_flags(&flags, None, was)?.drones;
                    // The model is told the room this back end flies in.
                    self.session
                        .set_volume(super::ask::volume_for_flags(&flags)?);
                    self.backend = flags;
                    if n != was {
                        self.session.set_drones(n);
                        outln!("{n} drones: the back end's own (not {was})")?;
                    }
                }
                if self.backend.is_empty() {
                    outln!("backend: sim")?;
                } else {
                    outln!("backend: {}", self.backend[1..].join(" "))?;
                }
            }
            "render" => {
                let Some(g) = self.session.current.clone() else {
                    anyhow::bail!("no program to render yet");
                };
                preview(&g.source)?;
            }
            "model" => {
                if !arg.is_empty() {
                    self.flags.model = Some(arg.to_string());
                    self.connect()?;
                } else {
                    match &self.client {
                        Some(c) => outln!("model: {}", c.name())?,
                        None => outln!("no model configured\n{HOW_TO_CONFIGURE}")?,
                    }
                }
            }
            other => outln!("unknown command `:{other}`; :help lists them")?,
        }
        Ok(true)
    }

    /// Compiles `source` and makes it current, or prints its errors.
    fn use_program(&mut self, source: &str, origin: &str) -> anyhow::Result<()> {
        let (ok, diagnostics, _) = check(source, origin);
        out!("{diagnostics}")?;
        if !ok {
            outln!("the program has errors; the current shape is unchanged")?;
            return Ok(());
        }
        self.session.set_program(source.to_string(), origin);
        outln!("ok: {origin}")?;
        self.after_compile()?;
        Ok(())
    }

    fn after_compile(&self) -> std::io::Result<()> {
        if !self.preview {
            return Ok(());
        }
        if let Some(g) = &self.session.current
            && let Err(e) = preview(&g.source)
        {
            outln!("no preview: {e:#}")?;
        }
        Ok(())
    }

    /// A line that is not a command: code, a library shape, or a request for the model.
    fn input(&mut self, line: &str) -> anyhow::Result<()> {
        if flock_stdlib::shape_source(line).is_some() {
            let input = input::load(line)?;
            return self.use_program(&input.source, line);
        }
        if looks_like_code(line) {
            let source = format!("{line}\n");
            return self.use_program(&source, "typed");
        }
        let Some(client) = &self.client else {
            outln!(
                "no language model is configured, so only Flock code and library shapes work here.\n{HOW_TO_CONFIGURE}"
            )?;
            return Ok(());
        };
        let mut out = std::io::stdout();
        let mut on_delta = |d: &str| {
            // A reply can hold terminal escapes: show them, do not obey them.
            let _ = write!(out, "{}", flock_compiler::diag::escape_controls(d));
            let _ = out.flush();
        };
        let mut k = 0;
        let mut on_attempt = |a: &Attempt| {
            k += 1;
            // As with the deltas, a failed write here shows at the next line printed.
            let _ = outln!();
            print_attempt(a, k);
        };
        self.cancel.store(false, Ordering::SeqCst);
        self.busy.store(true, Ordering::SeqCst);
        let result = self
            .session
            .request(client, line, &mut on_delta, &mut on_attempt);
        self.busy.store(false, Ordering::SeqCst);
        let outcome = match result {
            Ok(o) => o,
            Err(LlmError::Cancelled) => {
                outln!("\n(request cancelled; the shape is unchanged)")?;
                return Ok(());
            }
            Err(e) => return Err(e.into()),
        };
        if outcome.ok {
            self.after_compile()?;
        } else {
            match &outcome.program {
                Some(_) => outln!(
                    "no valid program after {} attempts; keeping the last good shape (:code shows it)",
                    outcome.attempts.len()
                )?,
                None => outln!("no valid program after {} attempts", outcome.attempts.len())?,
            }
        }
        Ok(())
    }
}

/// Renders a PNG preview (prints its path) and a small ASCII preview.
fn preview(source: &str) -> anyhow::Result<()> {
    let src = temp_path("preview", "flock");
    std::fs::write(&src, source).with_context(|| format!("writing {}", src.display()))?;
    let loaded = shape::load(&src.display().to_string(), None, true);
    let _ = std::fs::remove_file(&src);
    let s = match loaded? {
        Ok(s) => s,
        Err(_) => anyhow::bail!("the program does not compile"),
    };
    let png = src.with_extension("png");
    let options = RenderOptions {
        width: 480,
        height: 360,
        ..RenderOptions::default()
    };
    let img = render::render(&s.field, s.bounds, &options);
    super::render::write_picture(&img, &png.display().to_string())?;
    outln!("{}", render::render_ascii(&s.field, s.bounds, 48, 20))?;
    let b = s.bounds;
    outln!(
        "preview: {} (bounds {:.2},{:.2},{:.2} to {:.2},{:.2},{:.2} m)",
        png.display(),
        b.min[0],
        b.min[1],
        b.min[2],
        b.max[0],
        b.max[1],
        b.max[2]
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plain_source_reads_lines_until_eof() {
        let mut src = Plain(std::io::Cursor::new("a\r\n:quit\n"));
        assert!(matches!(src.read(">"), Read::Line(l) if l == "a"));
        assert!(matches!(src.read(">"), Read::Line(l) if l == ":quit"));
        assert!(matches!(src.read(">"), Read::Eof));
    }

    #[test]
    fn a_line_that_is_not_text_is_reported_and_reading_goes_on() {
        let mut src = Plain(std::io::Cursor::new(b"ok\n\xff\xfe bad\nnext\n".to_vec()));
        assert!(matches!(src.read(">"), Read::Line(l) if l == "ok"));
        assert!(matches!(src.read(">"), Read::Invalid(why) if why.contains("UTF-8")));
        assert!(matches!(src.read(">"), Read::Line(l) if l == "next"));
        let long = [
            vec![b'x'; MAX_LINE_BYTES as usize + 10],
            b"\nafter\n".to_vec(),
        ]
        .concat();
        let mut src = Plain(std::io::Cursor::new(long));
        assert!(matches!(src.read(">"), Read::Invalid(why) if why.contains("longer")));
        assert!(matches!(src.read(">"), Read::Line(l) if l == "after"));
    }

    #[test]
    fn typed_code_and_shapes_work_without_a_model() {
        let mut repl = Repl {
            session: Session::new(64),
            cancel: Arc::new(AtomicBool::new(false)),
            busy: Arc::new(AtomicBool::new(false)),
            client: None,
            flags: LlmFlags::default(),
            yes: true,
            preview: false,
            backend: Vec::new(),
        };
        let script = "f = sphere(1).translate((0, 0, 1.5))\n:code\npawn\n:undo\n:drones 32\nf = nope(\n:quit\n";
        let mut src = Plain(std::io::Cursor::new(script));
        assert_eq!(repl.run(&mut src).unwrap(), Status::Ok);
        assert_eq!(repl.session.drones, 32);
        let g = repl.session.current.as_ref().unwrap();
        assert!(g.source.contains("sphere(1)"), "{}", g.source);
    }

    #[test]
    fn backend_flags_are_checked_before_they_are_kept() {
        let flags = backend_flags("crazyswarm2 --config cf.yaml --dry-run").unwrap();
        assert_eq!(
            flags,
            [
                "--backend",
                "crazyswarm2",
                "--config",
                "cf.yaml",
                "--dry-run"
            ]
        );
        assert!(backend_flags("sim").unwrap().is_empty());
        let e = backend_flags("nonsense").unwrap_err().to_string();
        assert!(e.starts_with("invalid value 'nonsense'"), "{e}");
        assert!(backend_flags("unity --no-such-flag").is_err());
    }
}
