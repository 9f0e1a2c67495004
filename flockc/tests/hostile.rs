//! The hostile-input corpus (`tests/hostile/cases.toml`): every case gives its expected exit
//! status and diagnostic, and none may crash, hang, or print a raw terminal escape.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use serde::Deserialize;

#[derive(Deserialize)]
struct Corpus {
    case: Vec<Case>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Case {
    name: String,
    args: Vec<String>,
    #[serde(default)]
    program: Option<String>,
    #[serde(default)]
    prefix: String,
    #[serde(default)]
    unit: String,
    #[serde(default)]
    repeat: usize,
    #[serde(default)]
    suffix: String,
    #[serde(default)]
    fifos: Vec<String>,
    status: i32,
    expect: String,
    #[serde(default)]
    forbid: Option<String>,
    #[serde(default)]
    max_stderr_bytes: Option<usize>,
}

impl Case {
    fn program(&self, tmp: &Path) -> String {
        let text = match &self.program {
            Some(p) => p.clone(),
            None => format!(
                "{}{}{}",
                self.prefix,
                self.unit.repeat(self.repeat),
                self.suffix
            ),
        };
        text.replace("{tmp}", &tmp.display().to_string())
    }
}

/// Generous: a case that takes this long has hung (the slowest takes seconds in a debug build).
const HUNG_AFTER: Duration = Duration::from_secs(240);

fn repo_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn corpus_dir() -> PathBuf {
    repo_root().join("tests/hostile")
}

/// Runs one case; returns what went wrong, if anything.
fn run(case: &Case) -> Result<(), String> {
    let tmp = tempfile::tempdir().map_err(|e| e.to_string())?;
    for fifo in &case.fifos {
        let made = Command::new("mkfifo")
            .arg(tmp.path().join(fifo))
            .status()
            .map_err(|e| e.to_string())?;
        if !made.success() {
            return Err(format!("mkfifo {fifo} failed"));
        }
    }
    let program = tmp.path().join("program.flock");
    std::fs::write(&program, case.program(tmp.path())).map_err(|e| e.to_string())?;
    let args: Vec<String> = case
        .args
        .iter()
        .map(|a| {
            a.replace("{program}", &program.display().to_string())
                .replace("{tmp}", &tmp.path().display().to_string())
                .replace("{root}", &repo_root().display().to_string())
        })
        .collect();
    let mut child = Command::new(env!("CARGO_BIN_EXE_flockc"))
        .args(&args)
        .env("NO_COLOR", "1")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| e.to_string())?;
    let stderr = child.stderr.take().ok_or("no stderr")?;
    let reader = std::thread::spawn(move || {
        let mut bytes = Vec::new();
        let _ = std::io::Read::read_to_end(&mut { stderr }, &mut bytes);
        bytes
    });
    let start = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().map_err(|e| e.to_string())? {
            break status;
        }
        if start.elapsed() > HUNG_AFTER {
            let _ = child.kill();
            return Err(format!("still running after {HUNG_AFTER:?}: it hangs"));
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let stderr = reader.join().map_err(|_| "stderr reader panicked")?;
    let text = String::from_utf8_lossy(&stderr);
    let shown: String = text.chars().take(600).collect();
    let code = status
        .code()
        .ok_or_else(|| format!("killed by a signal ({status}): {shown}"))?;
    if text.contains("panicked") || text.contains("overflowed its stack") {
        return Err(format!("crashed: {shown}"));
    }
    if code != case.status {
        return Err(format!(
            "exit status {code}, expected {}: {shown}",
            case.status
        ));
    }
    if !text.contains(&case.expect) {
        return Err(format!("stderr lacks `{}`: {shown}", case.expect));
    }
    if let Some(forbid) = &case.forbid
        && text.contains(forbid.as_str())
    {
        return Err(format!("stderr holds `{forbid}`: {shown}"));
    }
    if stderr.contains(&0x1b) {
        return Err(format!("stderr holds a raw escape character: {shown:?}"));
    }
    if let Some(max) = case.max_stderr_bytes
        && stderr.len() > max
    {
        return Err(format!("stderr is {} bytes, more than {max}", stderr.len()));
    }
    Ok(())
}

#[test]
fn every_hostile_input_gets_its_error_and_nothing_crashes() {
    let text =
        std::fs::read_to_string(corpus_dir().join("cases.toml")).expect("tests/hostile/cases.toml");
    let corpus: Corpus = toml::from_str(&text).expect("cases.toml parses");
    assert!(corpus.case.len() >= 20, "the corpus lost cases");
    let failures: Vec<String> = corpus
        .case
        .iter()
        .filter_map(|case| run(case).err().map(|e| format!("{}: {e}", case.name)))
        .collect();
    assert!(failures.is_empty(), "{}", failures.join("\n\n"));
}
