//! `flockc ask` and `flockc repl` against a mock OpenAI-compatible server on 127.0.0.1.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpListener;
use std::path::PathBuf;
use std::process::{Command, Output, Stdio};
use std::sync::{Arc, Mutex};
use std::time::Duration;

mod view_common;

/// One scripted answer of the mock server.
enum Reply {
    /// A non-streamed completion with this content.
    Content(&'static str),
    /// A streamed completion in these pieces.
    Stream(Vec<&'static str>),
    /// A raw status, extra headers and body.
    Raw(u16, &'static str, &'static str),
    /// Sleep this long, then answer with the content.
    Slow(Duration, &'static str),
    /// A streamed reply: the first piece, a pause, then the second.
    StallingStream(&'static str, Duration, &'static str),
    /// A stream that never ends: a piece every interval, for at most the given time.
    Trickle(Duration, Duration),
    /// A stream that never ends and never pauses: event after event, for at most the time.
    Flood(Duration),
}

struct Mock {
    url: String,
    bodies: Arc<Mutex<Vec<String>>>,
}

fn completion(content: &str) -> String {
    serde_json::json!({
        "id": "x", "object": "chat.completion",
        "choices": [{"index": 0, "message": {"role": "assistant", "content": content}, "finish_reason": "stop"}]
    })
    .to_string()
}

fn read_request(stream: &mut std::net::TcpStream) -> Option<String> {
    let mut reader = BufReader::new(stream.try_clone().ok()?);
    let mut len = 0usize;
    loop {
        let mut line = String::new();
        if reader.read_line(&mut line).ok()? == 0 {
            return None;
        }
        let l = line.trim_end();
        if l.is_empty() {
            break;
        }
        if let Some((k, v)) = l.split_once(':')
            && k.eq_ignore_ascii_case("content-length")
        {
            len = v.trim().parse().unwrap_or(0);
        }
    }
    let mut body = vec![0; len];
    reader.read_exact(&mut body).ok()?;
    Some(String::from_utf8_lossy(&body).into_owned())
}

fn sse(piece: &str) -> String {
    let chunk = serde_json::json!({"choices": [{"index": 0, "delta": {"content": piece}}]});
    format!("data: {chunk}\n\n")
}

fn respond(stream: &mut std::net::TcpStream, reply: &Reply) {
    let endless = match reply {
        Reply::Trickle(every, at_most) => Some((Some(*every), *at_most)),
        Reply::Flood(at_most) => Some((None, *at_most)),
        _ => None,
    };
    if let Some((every, at_most)) = endless {
        let _ = write!(
            stream,
            "HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\nConnection: close\r\n\r\n"
        );
        let piece = sse(&"x".repeat(if every.is_none() { 4096 } else { 1 }));
        let start = std::time::Instant::now();
        // Bounded, as every test loop here: it stops when the client hangs up, or after
        // `at_most`.
        while start.elapsed() < at_most {
            if stream.write_all(piece.as_bytes()).is_err() {
                return;
            }
            if let Some(every) = every {
                let _ = stream.flush();
                std::thread::sleep(every);
            }
        }
        return;
    }
    if let Reply::StallingStream(a, pause, b) = reply {
        let _ = write!(
            stream,
            "HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\nConnection: close\r\n\r\n{}",
            sse(a)
        );
        let _ = stream.flush();
        std::thread::sleep(*pause);
        let _ = write!(stream, "{}data: [DONE]\n\n", sse(b));
        let _ = stream.flush();
        return;
    }
    let (status, headers, body) = match reply {
        Reply::Content(c) => (
            200,
            "Content-Type: application/json\r\n".to_string(),
            completion(c),
        ),
        Reply::Slow(d, c) => {
            std::thread::sleep(*d);
            (
                200,
                "Content-Type: application/json\r\n".to_string(),
                completion(c),
            )
        }
        Reply::Raw(s, h, b) => (
            *s,
            format!("Content-Type: application/json\r\n{h}"),
            b.to_string(),
        ),
        Reply::StallingStream(..) | Reply::Trickle(..) | Reply::Flood(_) => unreachable!(),
        Reply::Stream(parts) => {
            let mut body = String::new();
            for p in parts {
                body.push_str(&sse(p));
            }
            body.push_str("data: [DONE]\n\n");
            (200, "Content-Type: text/event-stream\r\n".to_string(), body)
        }
    };
    let _ = write!(
        stream,
        "HTTP/1.1 {status} X\r\n{headers}Content-Length: {}\r\nConnection: close\r\n\r\n{body}",
        body.len()
    );
    let _ = stream.flush();
}

/// Starts a server that answers the replies in order, one connection each.
fn mock(replies: Vec<Reply>) -> Mock {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let url = format!("http://{}/v1", listener.local_addr().unwrap());
    let bodies = Arc::new(Mutex::new(Vec::new()));
    let seen = bodies.clone();
    std::thread::spawn(move || {
        for reply in replies {
            let Ok((mut stream, _)) = listener.accept() else {
                return;
            };
            let Some(body) = read_request(&mut stream) else {
                continue;
            };
            seen.lock().unwrap().push(body);
            respond(&mut stream, &reply);
        }
    });
    Mock { url, bodies }
}

fn home() -> PathBuf {
    use std::sync::atomic::{AtomicUsize, Ordering};
    static N: AtomicUsize = AtomicUsize::new(0);
    let d = std::env::temp_dir().join(format!(
        "flock-llm-test-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn flockc(args: &[&str], stdin: &str) -> Output {
    flockc_in(&home(), args, stdin)
}

fn flockc_in(h: &std::path::Path, args: &[&str], stdin: &str) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_flockc"))
        .args(args)
        .env("HOME", h)
        .env_remove("OPENAI_API_KEY")
        .env_remove("OPENAI_BASE_URL")
        .env_remove("FLOCK_MODEL")
        .env_remove("FLOCK_CONFIG")
        .env_remove("XDG_CONFIG_HOME")
        .env_remove("XDG_STATE_HOME")
        .env("FLOCK_LLM_BACKOFF_MS", "10")
        .env("NO_COLOR", "1")
        .current_dir(h)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(stdin.as_bytes())
        .unwrap();
    child.wait_with_output().unwrap()
}

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn ask(m: &Mock, extra: &[&str]) -> Output {
    let mut args = vec![
        "ask",
        "a ball",
        "--llm-url",
        m.url.as_str(),
        "--model",
        "mock",
    ];
    args.extend_from_slice(extra);
    flockc(&args, "")
}

const BALL: &str =
    "Here you go:\n```python\nfrom sdf import *\nf = sphere(1).translate((0, 0, 1.5))\n```\n";
const TALL: &str =
    "```python\nfrom sdf import *\nf = sphere(1).scale((1, 1, 2)).translate((0, 0, 2.5))\n```";

#[test]
fn llm_non_streaming_reply() {
    let m = mock(vec![Reply::Content(BALL)]);
    let out = ask(&m, &["--no-stream"]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    assert!(text(&out.stdout).contains("f = sphere(1).translate((0, 0, 1.5))"));
    let bodies = m.bodies.lock().unwrap();
    let req: serde_json::Value = serde_json::from_str(&bodies[0]).unwrap();
    assert_eq!(req["stream"], false);
    assert_eq!(req["model"], "mock");
    assert_eq!(req["messages"][0]["role"], "system");
    assert!(
        req["messages"][0]["content"]
            .as_str()
            .unwrap()
            .contains("capped_cone(")
    );
    assert_eq!(req["messages"][1]["content"], "a ball");
}

#[test]
fn llm_streaming_reply_and_output_file() {
    let m = mock(vec![Reply::Stream(vec![
        "Sure.\n```py",
        "thon\nf = sphere(1)",
        ".translate((0, 0, 1.5))\n``",
        "`\n",
    ])]);
    let out = ask(&m, &["-o", "ball.flock"]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let req: serde_json::Value = serde_json::from_str(&m.bodies.lock().unwrap()[0]).unwrap();
    assert_eq!(req["stream"], true);
    assert!(
        text(&out.stderr).contains("Sure."),
        "the stream is shown as it arrives"
    );
    assert!(text(&out.stdout).contains("sphere(1).translate"));
}

#[test]
fn llm_broken_program_repaired_on_second_attempt() {
    let m = mock(vec![
        Reply::Content("```python\nf = spheer(1).translate((0, 0, 1.5))\n```"),
        Reply::Content(BALL),
    ]);
    let out = ask(&m, &["--format", "json", "--no-stream"]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(j["ok"], true);
    assert_eq!(j["attempts"], 2);
    assert!(j["program"].as_str().unwrap().contains("sphere(1)"));
    assert_eq!(j["history"][0]["ok"], false);
    let bodies = m.bodies.lock().unwrap();
    assert_eq!(bodies.len(), 2);
    let second: serde_json::Value = serde_json::from_str(&bodies[1]).unwrap();
    let msgs = second["messages"].as_array().unwrap();
    let last = msgs.last().unwrap()["content"].as_str().unwrap();
    assert!(last.contains("does not compile"), "{last}");
    assert!(
        last.contains("reply1.flock:1:"),
        "the diagnostics reach the model: {last}"
    );
    assert!(last.contains("spheer"), "{last}");
    assert_eq!(msgs[msgs.len() - 2]["role"], "assistant");
}

/// A program that compiles but cannot fly (a bare plane is unbounded) is not "ok": the repair
/// loop tells the model why (E0305), and the next reply is taken.
#[test]
fn llm_unflyable_shape_is_sent_back_for_repair() {
    let m = mock(vec![
        Reply::Content("```python\nf = plane()\n```"),
        Reply::Content(BALL),
    ]);
    let out = ask(&m, &["--format", "json", "--no-stream"]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(j["ok"], true);
    assert_eq!(j["attempts"], 2);
    assert_eq!(j["history"][0]["ok"], false);
    let bodies = m.bodies.lock().unwrap();
    let second: serde_json::Value = serde_json::from_str(&bodies[1]).unwrap();
    let msgs = second["messages"].as_array().unwrap();
    let last = msgs.last().unwrap()["content"].as_str().unwrap();
    assert!(
        last.contains("E0305") && last.contains("unbounded"),
        "{last}"
    );
}

#[test]
fn llm_unauthorized() {
    let m = mock(vec![Reply::Raw(
        401,
        "",
        r#"{"error":{"message":"Incorrect API key"}}"#,
    )]);
    let out = ask(&m, &[]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out.stderr).contains("refused the API key"),
        "{}",
        text(&out.stderr)
    );
}

#[test]
fn llm_unknown_model() {
    let m = mock(vec![Reply::Raw(
        404,
        "",
        r#"{"error":{"message":"model 'mock' not found"}}"#,
    )]);
    let out = ask(&m, &[]);
    assert_eq!(out.status.code(), Some(2));
    let e = text(&out.stderr);
    assert!(
        e.contains("`mock` is unknown") && e.contains("not found"),
        "{e}"
    );
}

#[test]
fn llm_rate_limited_then_success() {
    let m = mock(vec![
        Reply::Raw(
            429,
            "Retry-After: 0\r\n",
            r#"{"error":{"message":"slow down"}}"#,
        ),
        Reply::Content(BALL),
    ]);
    let out = ask(&m, &["--no-stream"]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    assert_eq!(m.bodies.lock().unwrap().len(), 2);
}

#[test]
fn llm_server_error_retries_then_fails() {
    let m = mock(vec![
        Reply::Raw(500, "", r#"{"error":{"message":"boom"}}"#),
        Reply::Raw(502, "", "bad gateway"),
        Reply::Raw(500, "", r#"{"error":{"message":"boom"}}"#),
    ]);
    let out = ask(&m, &[]);
    assert_eq!(out.status.code(), Some(2));
    let e = text(&out.stderr);
    assert!(e.contains("HTTP 500 after 3 tries: boom"), "{e}");
    assert_eq!(m.bodies.lock().unwrap().len(), 3);
}

#[test]
fn llm_timeout() {
    let m = mock(vec![Reply::Slow(Duration::from_secs(4), BALL)]);
    let out = ask(&m, &["--timeout", "1", "--no-stream"]);
    assert_eq!(out.status.code(), Some(2));
    let e = text(&out.stderr);
    assert!(e.contains("did not answer within 1 s"), "{e}");
}

#[test]
fn llm_malformed_json() {
    let m = mock(vec![Reply::Raw(200, "", "{\"choices\": [oops")]);
    let out = ask(&m, &["--no-stream"]);
    assert_eq!(out.status.code(), Some(2));
    let e = text(&out.stderr);
    assert!(e.contains("not an OpenAI chat completion"), "{e}");
}

#[test]
fn llm_empty_reply() {
    let m = mock(vec![Reply::Content("")]);
    let out = ask(&m, &["--no-stream"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out.stderr).contains("empty reply"),
        "{}",
        text(&out.stderr)
    );
}

#[test]
fn llm_file_and_network_access_cannot_compile() {
    const EVIL: &str = "```python\nimport os\nimport socket\nf = open('/etc/passwd').read()\nos.system('rm -rf /')\n```";
    let m = mock(vec![
        Reply::Content(EVIL),
        Reply::Content(EVIL),
        Reply::Content(EVIL),
    ]);
    let out = ask(&m, &["--format", "json", "--no-stream"]);
    assert_eq!(out.status.code(), Some(1), "{}", text(&out.stderr));
    let j: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(j["ok"], false);
    assert_eq!(j["attempts"], 3);
    assert!(j["program"].is_null());
    assert!(!j["diagnostics"].as_array().unwrap().is_empty());
}

#[test]
fn llm_text_answer_is_shown_in_the_sky() {
    let m = mock(vec![Reply::Content(
        "Hello there, friend! How are you today?",
    )]);
    let out = ask(&m, &["--no-stream"]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let o = text(&out.stdout);
    assert!(o.contains("text('Flock', 'Hello there, friend!'"), "{o}");
}

#[test]
fn llm_not_configured_says_how() {
    let out = flockc(&["ask", "a ball"], "");
    assert_eq!(out.status.code(), Some(2));
    let e = text(&out.stderr);
    for s in [
        "OPENAI_API_KEY",
        "http://localhost:11434/v1",
        "http://localhost:8080/v1",
    ] {
        assert!(e.contains(s), "{s} missing: {e}");
    }
}

#[test]
fn llm_connection_refused() {
    let port = TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let url = format!("http://127.0.0.1:{port}/v1");
    let out = flockc(&["ask", "a ball", "--llm-url", &url], "");
    assert_eq!(out.status.code(), Some(2));
    let e = text(&out.stderr);
    assert!(e.contains("cannot connect") && e.contains("Ollama"), "{e}");
}

/// Issue #18: `ask` tells the model the room it will fly in. Under a 2.5 m ceiling the prompt
/// bounds z by the ceiling margin (2.5 - 0.3 m); without one, by the simulator's 100 m.
#[test]
fn ask_states_the_flight_volume_in_the_prompt() {
    let system_prompt = |extra: &[&str]| {
        let m = mock(vec![Reply::Content(BALL)]);
        let mut args = vec!["--no-stream"];
        args.extend_from_slice(extra);
        let out = ask(&m, &args);
        assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
        let bodies = m.bodies.lock().unwrap();
        let req: serde_json::Value = serde_json::from_str(&bodies[0]).unwrap();
        req["messages"][0]["content"]
            .as_str()
            .unwrap_or_default()
            .to_string()
    };
    let room = system_prompt(&["--ceiling", "2.5"]);
    assert!(room.contains("z within 0.3..2.2 m"), "{room}");
    let outdoors = system_prompt(&[]);
    assert!(outdoors.contains("z within 0.3..99.7 m"), "{outdoors}");
}

#[test]
fn llm_prompt_command() {
    let out = flockc(&["prompt", "-n", "128"], "");
    assert_eq!(out.status.code(), Some(0));
    let p = text(&out.stdout);
    assert!(p.contains("128 drones") && p.contains("- sphere(") && p.contains("ease.linear("));
}

#[test]
fn llm_repl_multi_turn_edit() {
    let m = mock(vec![Reply::Content(BALL), Reply::Stream(vec![TALL])]);
    let script = "a ball\nmake it taller\n:code\n:undo\n:history\n:quit\n";
    let out = flockc(&["repl", "--llm-url", &m.url, "--no-preview"], script);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let o = text(&out.stdout);
    assert!(o.contains("scale((1, 1, 2))"), "{o}");
    let after_undo = o.split("back to:").nth(1).expect("undo output");
    assert!(
        after_undo.contains("sphere(1).translate((0, 0, 1.5))"),
        "{o}"
    );
    let bodies = m.bodies.lock().unwrap();
    let second: serde_json::Value = serde_json::from_str(&bodies[1]).unwrap();
    let msgs = second["messages"].as_array().unwrap();
    assert_eq!(msgs.len(), 4, "system, request, reply, edit");
    assert!(msgs[2]["content"].as_str().unwrap().contains("sphere(1)"));
    assert_eq!(msgs[3]["content"], "make it taller");
}

#[test]
fn llm_repl_without_a_model_runs_code_and_library_shapes() {
    let script = "a ball please\npawn\nf = sphere(1).translate((0, 0, 1.5))\n:save out.flock\n:drones 16\n:fly\nn\n:quit\n";
    let out = flockc(&["repl"], script);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let o = text(&out.stdout);
    assert!(o.contains("no language model is configured"), "{o}");
    assert!(o.contains("http://localhost:11434/v1"), "{o}");
    assert!(o.contains("ok: pawn") && o.contains("ok: typed"), "{o}");
    assert!(o.contains("16 drones") && o.contains("not flying"), "{o}");
    let png = o
        .lines()
        .rev()
        .filter_map(|l| l.strip_prefix("preview: "))
        .map(|l| l.split(" (").next().unwrap().to_string())
        .next()
        .expect("a preview path");
    assert!(std::path::Path::new(&png).exists(), "{png}");
    let saved = o.lines().find(|l| l.starts_with("wrote ")).expect("saved");
    assert!(saved.ends_with("out.flock"));
}

#[test]
fn llm_eval_suite_table() {
    let m = mock(vec![
        Reply::Content(BALL),
        Reply::Content(TALL),
        Reply::Content("```python\nf = nope(\n```"),
        Reply::Content("```python\nf = nope(\n```"),
        Reply::Content("```python\nf = nope(\n```"),
    ]);
    let h = home();
    let suite = h.join("suite.toml");
    std::fs::write(
        &suite,
        r#"
[[case]]
name = "edit"
turns = [
  { request = "a ball", reference = "from sdf import *\nf = sphere(1).translate((0, 0, 1.5))\n" },
  { request = "taller", reference = "from sdf import *\nf = sphere(1).scale((1, 1, 2)).translate((0, 0, 2.5))\n" },
]

[[case]]
name = "pawn"
turns = [{ request = "a chess pawn", reference = "pawn" }]
"#,
    )
    .unwrap();
    let json = h.join("results.json");
    let out = flockc(
        &[
            "eval-llm",
            "--suite",
            suite.to_str().unwrap(),
            "--llm-url",
            &m.url,
            "--no-stream",
            "--json",
            json.to_str().unwrap(),
        ],
        "",
    );
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let o = text(&out.stdout);
    assert!(o.contains("valid program          1/2 (50%)"), "{o}");
    assert!(o.contains("edits applied          1/1 (100%)"), "{o}");
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let r = j["results"].as_array().unwrap();
    assert_eq!(r.len(), 3);
    assert!((r[0]["iou"].as_f64().unwrap() - 1.0).abs() < 1e-9);
    assert_eq!(r[2]["valid"], false);
    assert_eq!(r[2]["attempts"], 3);
}

#[test]
fn llm_ask_and_fly() {
    let m = mock(vec![Reply::Content(BALL)]);
    let out = ask(&m, &["--no-stream", "--fly", "--yes", "-n", "16"]);
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let o = text(&out.stdout);
    assert!(o.contains("16 drones") && o.contains("formed_s"), "{o}");
}

#[test]
fn llm_repl_ctrl_c_cancels_the_request() {
    let m = mock(vec![Reply::StallingStream(
        "```python\nf = sphere(1)",
        Duration::from_secs(3),
        ".translate((0, 0, 1.5))\n```",
    )]);
    let h = home();
    let mut child = Command::new(env!("CARGO_BIN_EXE_flockc"))
        .args(["repl", "--llm-url", &m.url, "--no-preview"])
        .env("HOME", &h)
        .env_remove("OPENAI_API_KEY")
        .env_remove("OPENAI_BASE_URL")
        .env_remove("FLOCK_MODEL")
        .env_remove("FLOCK_CONFIG")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    child
        .stdin
        .take()
        .unwrap()
        .write_all(b"a ball\n:code\n:quit\n")
        .unwrap();
    let start = std::time::Instant::now();
    while m.bodies.lock().unwrap().is_empty() {
        assert!(start.elapsed() < Duration::from_secs(20), "no request");
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(300));
    let killed = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let o = text(&out.stdout);
    assert!(o.contains("request cancelled"), "{o}");
    assert!(o.contains("no program yet"), "{o}");
}

#[test]
fn llm_config_file_is_read() {
    let m = mock(vec![Reply::Content(BALL)]);
    let h = home();
    std::fs::create_dir_all(h.join(".config/flock")).unwrap();
    std::fs::write(
        h.join(".config/flock/config.toml"),
        format!("base_url = \"{}\"\nmodel = \"from-file\"\napi_key = \"k123\"\nstream = false\n\n[other]\nx = 1\n", m.url),
    )
    .unwrap();
    let out = flockc_in(&h, &["ask", "a ball"], "");
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let req: serde_json::Value = serde_json::from_str(&m.bodies.lock().unwrap()[0]).unwrap();
    assert_eq!(req["model"], "from-file");
    assert_eq!(req["stream"], false);
}

/// A slow stream that never ends is cut off by `--timeout`, which covers the whole reply.
#[test]
fn an_endless_slow_stream_ends_at_the_timeout() {
    let m = mock(vec![Reply::Trickle(
        Duration::from_millis(200),
        Duration::from_secs(60),
    )]);
    let out = ask(&m, &["--timeout", "2"]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out.stderr));
    let err = text(&out.stderr);
    assert!(err.contains("did not answer within 2 s"), "{err}");
}

/// A fast stream that never ends is cut off at the reply size limit, long before memory runs
/// out.
#[test]
fn an_endless_fast_stream_ends_at_the_size_limit() {
    let m = mock(vec![Reply::Flood(Duration::from_secs(60))]);
    let out = ask(&m, &["--timeout", "60"]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out.stderr));
    let err = text(&out.stderr);
    assert!(err.contains("more than 4 MiB in one reply"), "{err}");
}

#[test]
fn ask_view_shows_the_request_then_the_shape_then_the_flight() {
    // The slow reply leaves time to see "asking the model".
    let m = mock(vec![Reply::Slow(Duration::from_secs(3), BALL)]);
    let served = view_common::serve(
        &[
            "ask",
            "a ball",
            "--llm-url",
            &m.url,
            "--model",
            "mock",
            "--no-stream",
            "--view",
            "--no-open",
            "--fly",
            "--yes",
            "-n",
            "16",
        ],
        &[("FLOCK_VIEW_EXIT", "1")],
    );
    let (mut ws, _) =
        tungstenite::connect(format!("ws://{}/ws", served.authority())).expect("the socket opens");
    let mut phases = Vec::new();
    let mut shape = None;
    loop {
        match ws
            .read()
            .expect("a message before the flight's first frame")
        {
            tungstenite::Message::Text(t) => {
                let v: serde_json::Value = serde_json::from_str(t.as_str()).expect("JSON");
                match v["type"].as_str() {
                    Some("hud") => phases.push(v["phase"].as_str().unwrap_or_default().to_string()),
                    Some("shape") => shape = Some(v),
                    _ => {}
                }
            }
            tungstenite::Message::Binary(b) if view_common::kind(&b) == 1 => {
                assert_eq!(view_common::decode_frame(&b).positions_m.len(), 16);
                break;
            }
            _ => {}
        }
    }
    assert_eq!(
        phases.first().map(String::as_str),
        Some("asking the model"),
        "{phases:?}"
    );
    let shape = shape.expect("the shape before the flight");
    assert_eq!(shape["name"], "flight");
    assert_eq!(shape["drones"], 16);
}
