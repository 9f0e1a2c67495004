//! `flockc repl`: say what the swarm should form; edit it in dialogue; preview; fly.

use std::io::{IsTerminal as _, Write as _};
use std::path::PathBuf;

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Context as _;
use flock_runtime::visual::picture::{self as render, RenderOptions};

use super::ask::{fly_program, print_attempt, swarm_for, temp_path};
use super::live::BackendArgs;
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
  :ask REQUEST     send REQUEST to the model, even if it reads like code
  :run CODE        read CODE as Flock code, even if it reads like words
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
    /// The flight volume the model is told and `:fly` fits to (default: the back end's; the
    /// simulator's is 200 x 200 x 100 m).
    #[command(flatten)]
    volume: super::fly::VolumeFlags,
    /// Show the dialogue in the browser (docs/view.md): each new shape as the ghost, and
    /// `:fly` live, at real time on the simulator.
    #[arg(long)]
    view: bool,
    /// The view's port (default: a free one).
    #[arg(long, value_name = "PORT", requires = "view")]
    view_port: Option<u16>,
    /// Do not open a browser (none is opened without a display either).
    #[arg(long, requires = "view")]
    no_open: bool,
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
    /// Where `:fly` goes (the simulator unless `:backend` said otherwise).
    backend: BackendArgs,
    /// What the user typed after `:backend`, to show; `None` for the simulator.
    backend_words: Option<String>,
    /// `--volume`/`--ceiling` as given on the command line, for every back end.
    volume: super::fly::VolumeFlags,
    /// The live view (`--view`).
    view: Option<crate::view::live::SessionView>,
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
        backend: BackendArgs::default(),
        backend_words: None,
        volume: args.volume.clone(),
        view: None,
    };
    repl.session
        .set_volume(super::ask::volume_for(&repl.backend, &repl.volume)?);
    if args.view {
        let flags = crate::view::live::ServeFlags {
            port: args.view_port,
            open: !args.no_open,
            ..Default::default()
        };
        repl.view = Some(crate::view::live::SessionView::start(&flags, args.n)?);
    }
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

/// The back end `:backend ARGS` names: `sim`, or the words `flockc fly` takes after
/// `--backend` (`crazyswarm2 --config crazyflies.yaml --dry-run`), read as `flockc fly` reads
/// them.
fn parse_backend(arg: &str) -> anyhow::Result<Option<BackendArgs>> {
    if arg.split_whitespace().eq(["sim"]) {
        return Ok(None);
    }
    BackendArgs::from_words(arg).map(Some)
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
                swarm_for(&self.backend, Some(n), n)?;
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
                let n = swarm_for(&self.backend, None, n)?.drones;
                let target = match &self.backend_words {
                    None => "in the simulator".to_string(),
                    Some(words) => format!("through `{words}`"),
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
                let hub = self.view.as_ref().map(crate::view::live::SessionView::hub);
                fly_program(
                    &g.source,
                    &g.origin,
                    Some(n),
                    None,
                    &self.backend,
                    &self.volume,
                    hub,
                )?;
            }
            "backend" => {
                if !arg.is_empty() {
                    let chosen = parse_backend(arg)?;
                    let backend = chosen.clone().unwrap_or_default();
                    let was = self.session.drones;
                    let n = swarm_for(&backend, None, was)?.drones;
                    // The model is told the room this back end flies in.
                    self.session
                        .set_volume(super::ask::volume_for(&backend, &self.volume)?);
                    self.backend = backend;
                    self.backend_words =
                        chosen.map(|_| arg.split_whitespace().collect::<Vec<_>>().join(" "));
                    if n != was {
                        self.session.set_drones(n);
                        outln!("{n} drones: the back end's own (not {was})")?;
                    }
                }
                outln!(
                    "backend: {}",
                    self.backend_words.as_deref().unwrap_or("sim")
                )?;
            }
            "ask" => {
                anyhow::ensure!(!arg.is_empty(), "usage: :ask REQUEST");
                self.request(arg)?;
            }
            "run" => {
                anyhow::ensure!(!arg.is_empty(), "usage: :run CODE");
                self.typed_code(arg)?;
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

    fn after_compile(&mut self) -> std::io::Result<()> {
        if let (Some(view), Some(g)) = (&mut self.view, &self.session.current) {
            view.show(&g.origin, &g.source, self.session.drones);
        }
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
        match read_as(line) {
            Reading::Code => self.typed_code(line),
            Reading::Request => self.request(line),
        }
    }

    /// Typed code. A line that uses a name of the current program (`f = f.scale(0.5)`)
    /// continues it; one that stands alone (`f = sphere(1)`) replaces it. A line with a syntax
    /// error gets its diagnostic, not a trip to the model.
    fn typed_code(&mut self, line: &str) -> anyhow::Result<()> {
        let alone = format!("{line}\n");
        let (ok, diagnostics, json) = check(&alone, "typed");
        let needs_current = !ok
            && json
                .iter()
                .any(|d| d.code == flock_compiler::codes::UNKNOWN_NAME);
        if let (true, Some(current)) = (needs_current, &self.session.current) {
            let continued = format!("{}\n{alone}", current.source.trim_end());
            if check(&continued, "typed").0 {
                let origin = format!("{} + typed", current.origin);
                return self.use_program(&continued, &origin);
            }
        }
        if !ok {
            out!("{diagnostics}")?;
            outln!(
                "the program has errors; the current shape is unchanged (`:ask TEXT` sends the line to the model)"
            )?;
            return Ok(());
        }
        self.use_program(&alone, "typed")
    }

    /// A request for the model.
    fn request(&mut self, line: &str) -> anyhow::Result<()> {
        let Some(client) = &self.client else {
            outln!(
                "no language model is configured, so this line cannot go to one: type Flock code (`:run CODE` forces it) or a library shape (`flockc shapes`); `flockc repl --help` says how to configure a model"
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
        if let Some(view) = &mut self.view {
            view.set_phase("asking the model");
        }
        self.cancel.store(false, Ordering::SeqCst);
        self.busy.store(true, Ordering::SeqCst);
        let result = self
            .session
            .request(client, line, &mut on_delta, &mut on_attempt);
        self.busy.store(false, Ordering::SeqCst);
        if let Some(view) = &mut self.view {
            view.set_phase(match self.session.current {
                Some(_) => "shape",
                None => "waiting for a shape",
            });
        }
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

/// How the REPL reads a typed line that is not a command or a library shape's name.
#[derive(Debug, PartialEq, Eq)]
enum Reading {
    /// Flock code, even if it does not parse.
    Code,
    /// Words for the model.
    Request,
}

/// Reads `line` as code if it parses as a program that looks like one
/// ([`looks_like_code`]), or if it is clearly meant as code though it does not parse: it
/// starts with a keyword (`def`, `for`, `from`, `import`), an assignment (`f = `, `f |= `), or
/// a call or method (`sphere(`, `f.scale(`). Anything else is a request.
fn read_as(line: &str) -> Reading {
    if looks_like_code(line) {
        return Reading::Code;
    }
    let t = line.trim_start();
    let keyword = ["def ", "for ", "from ", "import "]
        .iter()
        .any(|k| t.starts_with(k));
    let name_len = t
        .char_indices()
        .take_while(|&(i, c)| c == '_' || c.is_ascii_alphabetic() || (i > 0 && c.is_ascii_digit()))
        .count();
    let after = &t[name_len..];
    let call = name_len > 0 && (after.starts_with('(') || after.starts_with('.'));
    let rest = after.trim_start();
    let assignment = name_len > 0
        && ["=", "+=", "-=", "*=", "/=", "|=", "&="]
            .iter()
            .any(|op| rest.starts_with(op))
        && !rest.starts_with("==");
    if keyword || call || assignment {
        Reading::Code
    } else {
        Reading::Request
    }
}

/// Renders a PNG preview (prints its path) and a small ASCII preview.
fn preview(source: &str) -> anyhow::Result<()> {
    let s = match shape::load_source("preview", source, true)? {
        Ok(s) => s,
        Err(_) => anyhow::bail!("the program does not compile"),
    };
    let png = temp_path("preview", "png");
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

    fn test_repl() -> Repl {
        Repl {
            session: Session::new(64),
            cancel: Arc::new(AtomicBool::new(false)),
            busy: Arc::new(AtomicBool::new(false)),
            client: None,
            flags: LlmFlags::default(),
            yes: true,
            preview: false,
            backend: BackendArgs::default(),
            backend_words: None,
            volume: crate::cmd::fly::VolumeFlags::default(),
            view: None,
        }
    }

    #[test]
    fn typed_code_and_shapes_work_without_a_model() {
        let mut repl = test_repl();
        let script = "f = sphere(1).translate((0, 0, 1.5))\n:code\npawn\n:undo\n:drones 32\nf = nope(\n:quit\n";
        let mut src = Plain(std::io::Cursor::new(script));
        assert_eq!(repl.run(&mut src).unwrap(), Status::Ok);
        assert_eq!(repl.session.drones, 32);
        let g = repl.session.current.as_ref().unwrap();
        assert!(g.source.contains("sphere(1)"), "{}", g.source);
    }

    #[test]
    fn lines_meant_as_code_are_read_as_code() {
        for code in [
            "f = sphere(1)",
            "f = nope(",
            "f |= box(1",
            "sphere(1",
            "f.scale(0.5",
            "for i in range(3:",
            "def g(:",
        ] {
            assert_eq!(read_as(code), Reading::Code, "{code}");
        }
        for words in [
            "a snowman",
            "make it taller",
            "what is two plus two?",
            "a pawn (three metres)",
            "x == y, is that right",
        ] {
            assert_eq!(read_as(words), Reading::Request, "{words}");
        }
    }

    #[test]
    fn typed_code_continues_the_current_program() {
        let mut repl = test_repl();
        let script = "pawn\nf = f.scale(0.5)\n:quit\n";
        repl.run(&mut Plain(std::io::Cursor::new(script))).unwrap();
        let g = repl.session.current.as_ref().unwrap();
        assert!(
            g.source.trim_end().ends_with("f = f.scale(0.5)"),
            "{}",
            g.source
        );
        assert!(
            g.source.lines().count() > 2,
            "the pawn is kept: {}",
            g.source
        );
        // A line that stands alone replaces the program.
        let script = "f = sphere(1).translate((0, 0, 2))\n:quit\n";
        repl.run(&mut Plain(std::io::Cursor::new(script))).unwrap();
        let g = repl.session.current.as_ref().unwrap();
        assert_eq!(g.source, "f = sphere(1).translate((0, 0, 2))\n");
        // A syntax error leaves it unchanged and asks no model.
        let script = "f = f.scale(0.5\n:quit\n";
        repl.run(&mut Plain(std::io::Cursor::new(script))).unwrap();
        let g = repl.session.current.as_ref().unwrap();
        assert_eq!(g.source, "f = sphere(1).translate((0, 0, 2))\n");
        assert_eq!(repl.session.messages().len(), 1, "nothing went to a model");
    }

    #[test]
    fn the_backend_is_read_as_fly_reads_it() {
        let b = parse_backend("crazyswarm2 --config cf.yaml --dry-run")
            .unwrap()
            .unwrap();
        assert!(!b.is_sim() && b.dry_run());
        assert!(parse_backend("sim").unwrap().is_none());
        assert!(parse_backend(" sim ").unwrap().is_none());
        let e = parse_backend("nonsense").unwrap_err().to_string();
        assert!(e.starts_with("invalid value 'nonsense'"), "{e}");
        assert!(parse_backend("unity --no-such-flag").is_err());
        assert!(parse_backend("sim --dry-run").unwrap().unwrap().is_sim());
    }
}
