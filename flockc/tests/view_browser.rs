//! The live view in a real browser: headless Chromium (WebGL2 on SwiftShader) opens the page
//! during a simulated 16-drone flight, and the HUD, the title, the picture and the console
//! are checked through the DevTools protocol.
//!
//! Without Chromium the test prints a loud skip; with `FLOCK_REQUIRE_CHROMIUM=1` (CI) it
//! fails instead.

mod view_common;

use base64::Engine as _;
use serde_json::{Value, json};
use std::io::{BufRead as _, BufReader};
use std::net::TcpStream;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use tungstenite::Message;
use view_common::*;

/// The Chromium to run: `$FLOCK_CHROMIUM`, else the first of the usual names on `PATH`.
fn find_chromium() -> Option<std::path::PathBuf> {
    if let Some(p) = std::env::var_os("FLOCK_CHROMIUM") {
        return Some(p.into());
    }
    let path = std::env::var_os("PATH")?;
    ["chromium", "chromium-browser", "google-chrome"]
        .iter()
        .flat_map(|name| std::env::split_paths(&path).map(move |dir| dir.join(name)))
        .find(|p| p.is_file())
}

/// A Chromium process, killed when dropped.
struct Browser(Child);

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// The DevTools protocol over one WebSocket: commands with ids, events kept as they come.
struct DevTools {
    ws: tungstenite::WebSocket<TcpStream>,
    next_id: u64,
    session: Option<String>,
    /// Console errors and uncaught exceptions seen so far.
    errors: Vec<String>,
}

impl DevTools {
    fn connect(url: &str) -> DevTools {
        let authority = url
            .strip_prefix("ws://")
            .and_then(|r| r.split('/').next())
            .expect("a ws:// URL");
        let stream = TcpStream::connect(authority).expect("connect to DevTools");
        stream
            .set_read_timeout(Some(Duration::from_secs(30)))
            .expect("timeout");
        let (ws, _) = tungstenite::client(url, stream).expect("DevTools handshake");
        DevTools {
            ws,
            next_id: 0,
            session: None,
            errors: Vec::new(),
        }
    }

    fn note_event(&mut self, v: &Value) {
        match v["method"].as_str() {
            Some("Runtime.consoleAPICalled") if v["params"]["type"] == "error" => self
                .errors
                .push(format!("console.error: {}", v["params"]["args"])),
            Some("Runtime.exceptionThrown") => self
                .errors
                .push(format!("exception: {}", v["params"]["exceptionDetails"])),
            Some("Log.entryAdded") if v["params"]["entry"]["level"] == "error" => self
                .errors
                .push(format!("log: {}", v["params"]["entry"]["text"])),
            _ => {}
        }
    }

    fn call(&mut self, method: &str, params: Value) -> Value {
        self.next_id += 1;
        let id = self.next_id;
        let mut message = json!({ "id": id, "method": method, "params": params });
        if let Some(s) = &self.session {
            message["sessionId"] = json!(s);
        }
        self.ws
            .send(Message::text(message.to_string()))
            .expect("send to DevTools");
        loop {
            let Message::Text(text) = self.ws.read().expect("read from DevTools") else {
                continue;
            };
            let v: Value = serde_json::from_str(text.as_str()).expect("JSON from DevTools");
            if v["id"] == id {
                assert!(v.get("error").is_none(), "{method}: {}", v["error"]);
                return v["result"].clone();
            }
            self.note_event(&v);
        }
    }

    fn eval(&mut self, expression: &str) -> Value {
        let r = self.call(
            "Runtime.evaluate",
            json!({ "expression": expression, "returnByValue": true }),
        );
        r["result"]["value"].clone()
    }
}

/// Bright blobs: 4-connected regions of at least 3 pixels brighter than `threshold`.
fn bright_blobs(img: &image::RgbaImage, threshold: u8) -> usize {
    let (w, h) = img.dimensions();
    let bright = |x: u32, y: u32| {
        let p = img.get_pixel(x, y);
        let luma = (u32::from(p[0]) * 3 + u32::from(p[1]) * 6 + u32::from(p[2])) / 10;
        luma > u32::from(threshold)
    };
    let mut seen = vec![false; (w * h) as usize];
    let mut blobs = 0;
    for y in 0..h {
        for x in 0..w {
            if seen[(y * w + x) as usize] || !bright(x, y) {
                continue;
            }
            let mut stack = vec![(x, y)];
            seen[(y * w + x) as usize] = true;
            let mut area = 0;
            while let Some((cx, cy)) = stack.pop() {
                area += 1;
                let next = [
                    (cx.wrapping_sub(1), cy),
                    (cx + 1, cy),
                    (cx, cy.wrapping_sub(1)),
                    (cx, cy + 1),
                ];
                for (nx, ny) in next {
                    if nx < w && ny < h && !seen[(ny * w + nx) as usize] && bright(nx, ny) {
                        seen[(ny * w + nx) as usize] = true;
                        stack.push((nx, ny));
                    }
                }
            }
            if area >= 3 {
                blobs += 1;
            }
        }
    }
    blobs
}

#[test]
fn chromium_shows_a_16_drone_flight() {
    let Some(chromium) = find_chromium() else {
        let why = "Chromium was not found (install the `chromium` package, or set FLOCK_CHROMIUM)";
        if std::env::var("FLOCK_REQUIRE_CHROMIUM").as_deref() == Ok("1") {
            panic!("FLOCK_REQUIRE_CHROMIUM=1 but {why}");
        }
        eprintln!(
            "\n**********\nSKIPPED the browser test of the live view: {why}\n(set FLOCK_REQUIRE_CHROMIUM=1 to make this a failure)\n**********\n"
        );
        return;
    };
    let dir = tempfile::tempdir().expect("tempdir");
    let glsl = dir.path().join("sphere.glsl");
    std::fs::write(&glsl, SPHERE_GLSL).expect("write");
    let profile = dir.path().join("chromium-profile");
    let mut child = Command::new(&chromium)
        .args([
            "--headless",
            "--no-sandbox",
            "--use-angle=swiftshader",
            "--enable-unsafe-swiftshader",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--no-first-run",
            "--window-size=960,720",
            "--remote-debugging-port=0",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .arg("about:blank")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("Chromium starts");
    let stderr = child.stderr.take().expect("stderr");
    let _browser = Browser(child);
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if let Some(url) = line.strip_prefix("DevTools listening on ") {
                let _ = tx.send(url.trim().to_string());
            }
        }
    });
    let devtools_url = rx
        .recv_timeout(Duration::from_secs(60))
        .expect("Chromium printed its DevTools URL");
    let mut dt = DevTools::connect(&devtools_url);
    let target = dt.call("Target.createTarget", json!({ "url": "about:blank" }));
    let attached = dt.call(
        "Target.attachToTarget",
        json!({ "targetId": target["targetId"], "flatten": true }),
    );
    dt.session = attached["sessionId"].as_str().map(str::to_string);
    dt.call("Runtime.enable", json!({}));
    dt.call("Log.enable", json!({}));
    dt.call("Page.enable", json!({}));
    // The flight starts once the browser is up, so that a slow start cannot miss the hold,
    // and at half real time: the page loads while the swarm takes off, and the 5 s hold
    // lasts 10 s, long enough to watch it.
    let served = serve(
        &[
            "fly",
            "sphere",
            "-n",
            "16",
            "--view",
            "--no-open",
            "--view-speed",
            "0.5",
            "--ghost-glsl",
            glsl.to_str().expect("utf-8"),
        ],
        &[],
    );
    dt.call("Page.navigate", json!({ "url": served.url }));

    // Wait for the swarm to hold the shape, as the HUD says.
    let start = Instant::now();
    loop {
        let hud = dt
            .eval("(document.getElementById('hud') || {}).textContent || ''")
            .as_str()
            .unwrap_or_default()
            .to_string();
        if hud.contains("hold") {
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(150),
            "the HUD never showed the hold: {hud:?}"
        );
        std::thread::sleep(Duration::from_millis(500));
    }
    // A moment for the trails to settle on the formation.
    std::thread::sleep(Duration::from_millis(1500));
    let hud = dt
        .eval("document.getElementById('hud').textContent")
        .as_str()
        .unwrap_or_default()
        .to_string();
    assert!(hud.contains("hold"), "the hold is over: {hud:?}");
    assert!(hud.contains("16 drones"), "{hud:?}");
    assert!(hud.contains("sphere"), "{hud:?}");
    assert_eq!(dt.eval("document.title"), "sphere");
    let vr_hidden = dt.eval("document.getElementById('vr').hidden");
    assert_eq!(vr_hidden, true, "no WebXR here, so no VR button");

    let shot = dt.call("Page.captureScreenshot", json!({ "format": "png" }));
    let png = base64::engine::general_purpose::STANDARD
        .decode(shot["data"].as_str().expect("image data"))
        .expect("base64");
    let out = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("view_sphere_16.png");
    std::fs::write(&out, &png).expect("write the screenshot");
    eprintln!("screenshot: {}", out.display());
    // The canvas alone, without the HUD's text, for the picture's checks.
    let canvas_url = dt.eval("document.getElementById('view').toDataURL('image/png')");
    let canvas_png = base64::engine::general_purpose::STANDARD
        .decode(
            canvas_url
                .as_str()
                .and_then(|u| u.strip_prefix("data:image/png;base64,"))
                .expect("a PNG data URL"),
        )
        .expect("base64");
    let img = image::load_from_memory(&canvas_png)
        .expect("a PNG")
        .to_rgba8();

    // Not blank: many pixels differ from the background.
    let background = *img.get_pixel(img.width() / 2, img.height() - 2);
    let differing = img.pixels().filter(|p| **p != background).count();
    assert!(
        differing > (img.width() * img.height() / 50) as usize,
        "only {differing} pixels differ from the background"
    );
    // The ghost is drawn: bluish pixels that are neither background nor drones.
    let ghostly = img
        .pixels()
        .filter(|p| p[2] > p[0].saturating_add(25) && p[2] > 50 && p[2] < 200)
        .count();
    assert!(ghostly > 2000, "only {ghostly} ghost pixels");
    let blobs = bright_blobs(&img, 200);
    eprintln!("{blobs} bright blobs, {ghostly} ghost pixels, {differing} pixels not background");
    assert!(
        (12..=20).contains(&blobs),
        "{blobs} bright blobs for 16 drones"
    );

    // Any console error seen while the page ran fails the test.
    dt.eval("1");
    assert!(dt.errors.is_empty(), "console errors: {:#?}", dt.errors);
}
