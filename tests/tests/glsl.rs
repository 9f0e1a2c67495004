//! The GLSL target (`flock_compiler::glsl`, `flockc compile --emit glsl`) against GLSL
//! implementations Flock did not write.
//!
//! - Khronos' reference compiler, `glslangValidator` (Debian `glslang-tools`), accepts the GLSL
//!   of every library shape and of every FlockGPT corpus program that compiles, wrapped in a
//!   GLSL ES 3.00 fragment shader.
//! - Headless Chromium runs the GLSL of every library shape in WebGL2 on SwiftShader (a CPU
//!   implementation of the GPU pipeline, so no result depends on this machine's graphics) at
//!   643 points each, and the distances read back agree with the interpreter's within the JIT's
//!   `f32` tolerance; and every tape operation follows the interpreter on the values that
//!   exercise its rules (signed zeros, halves, infinities, NaN, domain edges).
//!
//! A tool that is missing makes its test print a loud skip, unless `FLOCK_REQUIRE_GLSL=1`
//! (glslangValidator) or `FLOCK_REQUIRE_CHROMIUM=1` (Chromium) is set, as `.ci/run` does, when
//! the test fails.

use std::path::{Path, PathBuf};
use std::process::Command;

/// Every library shape's name and tape.
fn library_tapes() -> Vec<(String, flock_compiler::ir::Tape)> {
    flock_stdlib::SHAPES
        .iter()
        .map(|(name, source)| {
            let shape = flock_stdlib::compile(source, name)
                .unwrap_or_else(|d| panic!("{name} does not compile: {d:?}"));
            (name.to_string(), shape.tape)
        })
        .collect()
}

/// Every FlockGPT corpus program that compiles (`corpus.rs` checks which do and why the others
/// do not), by file name.
fn corpus_tapes() -> Vec<(String, flock_compiler::ir::Tape)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("corpus/flockgpt");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "py"))
        .collect();
    files.sort();
    files
        .iter()
        .filter_map(|path| {
            let name = path.file_name()?.to_str()?.to_string();
            let source = std::fs::read_to_string(path).ok()?;
            let shape = flock_stdlib::compile(&source, &name).ok()?;
            Some((name, shape.tape))
        })
        .collect()
}

/// Whether `program` runs (`program ARGS` exits, successfully or not). When it does not: a
/// failure if the environment variable `require` is `1`, else a loud skip message.
fn available(program: &str, args: &[&str], require: &str, package: &str) -> bool {
    if Command::new(program).args(args).output().is_ok() {
        return true;
    }
    let why = format!("`{program}` is not installed (Debian package `{package}`)");
    if std::env::var(require).as_deref() == Ok("1") {
        panic!("{require}=1 but {why}");
    }
    eprintln!(
        "\n==== SKIPPED: {why}; `apt-get install -y {package}`, or set {require}=1 to make this \
         a failure ====\n"
    );
    false
}

/// A fresh directory for one test's files under the tests' target tmp dir.
fn scratch(test: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("glsl-{test}"));
    // Leftovers of an earlier run would only be overwritten, but a stale file must not pass.
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    dir
}

/// `glsl` (the emitter's output) in the smallest GLSL ES 3.00 fragment shader that uses it.
fn fragment_shader(glsl: &str) -> String {
    format!(
        "#version 300 es\nprecision highp float;\nout vec4 flock_color;\n\n{glsl}\n\
         void main() {{ flock_color = vec4(flock_sdf(vec3(gl_FragCoord.xy, 0.5))); }}\n"
    )
}

#[test]
fn glsl_of_every_library_shape_and_corpus_program_compiles_with_glslang() {
    if !available(
        "glslangValidator",
        &["--version"],
        "FLOCK_REQUIRE_GLSL",
        "glslang-tools",
    ) {
        return;
    }
    let library = library_tapes();
    let corpus = corpus_tapes();
    assert!(library.len() >= 40, "{} library shapes", library.len());
    assert!(
        corpus.len() >= 43,
        "{} corpus programs compile",
        corpus.len()
    );
    let dir = scratch("glslang");
    let mut failures = Vec::new();
    for (name, tape) in library.iter().chain(&corpus) {
        let glsl = flock_compiler::glsl::emit(tape).unwrap_or_else(|e| panic!("{name}: {e}"));
        let path = dir.join(format!("{name}.frag"));
        std::fs::write(&path, fragment_shader(&glsl))
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let out = Command::new("glslangValidator")
            .args(["-S", "frag"])
            .arg(&path)
            .output()
            .unwrap_or_else(|e| panic!("glslangValidator: {e}"));
        if !out.status.success() {
            failures.push(format!(
                "{name} ({}): {}{}",
                path.display(),
                String::from_utf8_lossy(&out.stdout),
                String::from_utf8_lossy(&out.stderr)
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
    eprintln!(
        "glslangValidator accepts the GLSL of {} library shapes and {} corpus programs",
        library.len(),
        corpus.len()
    );
}

/// One shader for Chromium to run: the GLSL of a tape and the points to evaluate it at.
struct Job {
    name: String,
    glsl: String,
    points: Vec<[f32; 3]>,
}

/// Pixels per row of a job's render target (one pixel per point).
const PAGE_WIDTH: usize = 64;

/// The page that runs `jobs` in WebGL2. Each point's coordinates go in as their bit patterns
/// (an `RGBA32UI` texture), each distance comes out as its bit pattern (`floatBitsToUint`
/// split into the four bytes of an `RGBA8` pixel), so nothing is rounded on the way; the
/// script writes one line per job, `name hex hex ...` or `name ERROR log`, and `done` into
/// `#result`. Everything is synchronous, so it is finished before `--dump-dom` reads the DOM.
fn page(jobs: &[Job]) -> String {
    let jobs: Vec<serde_json::Value> = jobs
        .iter()
        .map(|j| {
            let bits: Vec<u32> = j
                .points
                .iter()
                .flat_map(|p| [p[0].to_bits(), p[1].to_bits(), p[2].to_bits(), 0])
                .collect();
            serde_json::json!({ "name": j.name, "glsl": j.glsl, "points": bits })
        })
        .collect();
    // `</` would end the script element early.
    let jobs = serde_json::Value::from(jobs)
        .to_string()
        .replace("</", "<\\/");
    format!(
        r##"<!doctype html>
<html><body><pre id="result">not run</pre>
<script>
"use strict";
const JOBS = {jobs};
const WIDTH = {PAGE_WIDTH};
const VERTEX = `#version 300 es
void main() {{
    // One triangle that covers the viewport.
    vec2 c = vec2(float((gl_VertexID & 1) << 2), float((gl_VertexID & 2) << 1)) - 1.0;
    gl_Position = vec4(c, 0.0, 1.0);
}}`;
const MAIN = `
uniform highp usampler2D flock_points;
out vec4 flock_bytes;
void main() {{
    uvec4 t = texelFetch(flock_points, ivec2(gl_FragCoord.xy), 0);
    uint b = floatBitsToUint(flock_sdf(uintBitsToFloat(t.xyz)));
    flock_bytes = vec4(uvec4(b, b >> 8, b >> 16, b >> 24) & 255u) / 255.0;
}}`;
function shader(gl, kind, source) {{
    const s = gl.createShader(kind);
    gl.shaderSource(s, source);
    gl.compileShader(s);
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
    return s;
}}
function run(gl, job) {{
    const n = job.points.length / 4;
    const h = Math.ceil(n / WIDTH);
    const program = gl.createProgram();
    gl.attachShader(program, shader(gl, gl.VERTEX_SHADER, VERTEX));
    gl.attachShader(program, shader(gl, gl.FRAGMENT_SHADER,
        "#version 300 es\nprecision highp float;\nprecision highp int;\n" + job.glsl + MAIN));
    gl.linkProgram(program);
    if (!gl.getProgramParameter(program, gl.LINK_STATUS)) throw new Error(gl.getProgramInfoLog(program));
    const texels = new Uint32Array(WIDTH * h * 4);
    texels.set(job.points);
    const points = gl.createTexture();
    gl.bindTexture(gl.TEXTURE_2D, points);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MIN_FILTER, gl.NEAREST);
    gl.texParameteri(gl.TEXTURE_2D, gl.TEXTURE_MAG_FILTER, gl.NEAREST);
    gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA32UI, WIDTH, h, 0, gl.RGBA_INTEGER, gl.UNSIGNED_INT, texels);
    const target = gl.createTexture();
    gl.bindTexture(gl.TEXTURE_2D, target);
    gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA8, WIDTH, h, 0, gl.RGBA, gl.UNSIGNED_BYTE, null);
    const fb = gl.createFramebuffer();
    gl.bindFramebuffer(gl.FRAMEBUFFER, fb);
    gl.framebufferTexture2D(gl.FRAMEBUFFER, gl.COLOR_ATTACHMENT0, gl.TEXTURE_2D, target, 0);
    gl.viewport(0, 0, WIDTH, h);
    gl.useProgram(program);
    gl.activeTexture(gl.TEXTURE0);
    gl.bindTexture(gl.TEXTURE_2D, points);
    gl.uniform1i(gl.getUniformLocation(program, "flock_points"), 0);
    gl.drawArrays(gl.TRIANGLES, 0, 3);
    const bytes = new Uint8Array(WIDTH * h * 4);
    gl.readPixels(0, 0, WIDTH, h, gl.RGBA, gl.UNSIGNED_BYTE, bytes);
    const words = [];
    for (let i = 0; i < n; i++) {{
        const b = bytes.subarray(4 * i, 4 * i + 4);
        words.push((((b[3] << 24) | (b[2] << 16) | (b[1] << 8) | b[0]) >>> 0).toString(16));
    }}
    gl.deleteProgram(program);
    gl.deleteTexture(points);
    gl.deleteTexture(target);
    gl.deleteFramebuffer(fb);
    return words.join(" ");
}}
const lines = [];
try {{
    const gl = document.createElement("canvas").getContext("webgl2");
    if (!gl) throw new Error("no WebGL2");
    const info = gl.getExtension("WEBGL_debug_renderer_info");
    lines.push("renderer " + gl.getParameter(info ? info.UNMASKED_RENDERER_WEBGL : gl.RENDERER));
    for (const job of JOBS) {{
        try {{
            lines.push(job.name + " " + run(gl, job));
        }} catch (e) {{
            lines.push(job.name + " ERROR " + String(e.message).replace(/\s+/g, " "));
        }}
    }}
    lines.push("done");
}} catch (e) {{
    lines.push("FAILED " + e.message);
}}
document.getElementById("result").textContent = lines.join("\n");
</script></body></html>
"##
    )
}

/// How long Chromium may take for one page before the test gives up on it.
const CHROMIUM_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(300);

/// Runs `jobs` in headless Chromium (WebGL2 on SwiftShader, a CPU implementation of the GPU
/// pipeline, so the results do not depend on this machine's graphics), and returns each job's
/// distances in order. `None` if Chromium is not installed (after the skip rule of
/// [`available`]). A job whose shader does not compile, or a page that does not finish, fails
/// the test.
fn run_in_chromium(test: &str, jobs: &[Job]) -> Option<(String, Vec<Vec<f32>>)> {
    if !available(
        "chromium",
        &["--version"],
        "FLOCK_REQUIRE_CHROMIUM",
        "chromium",
    ) {
        return None;
    }
    let dir = scratch(test);
    let html = dir.join("page.html");
    std::fs::write(&html, page(jobs)).unwrap_or_else(|e| panic!("{}: {e}", html.display()));
    let profile = tempfile::Builder::new()
        .prefix("chromium-profile-")
        .tempdir_in(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    let dom_path = dir.join("dom.html");
    let log_path = dir.join("chromium.log");
    let create =
        |p: &Path| std::fs::File::create(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    let mut child = Command::new("chromium")
        .args([
            "--headless",
            "--no-sandbox",
            "--use-angle=swiftshader",
            "--enable-unsafe-swiftshader",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--no-first-run",
        ])
        .arg(format!("--user-data-dir={}", profile.path().display()))
        .arg("--dump-dom")
        .arg(format!("file://{}", html.display()))
        .stdout(create(&dom_path))
        .stderr(create(&log_path))
        .spawn()
        .unwrap_or_else(|e| panic!("chromium: {e}"));
    let started = std::time::Instant::now();
    loop {
        match child.try_wait() {
            Ok(Some(_)) => break,
            Ok(None) if started.elapsed() > CHROMIUM_TIMEOUT => {
                let _ = child.kill();
                let _ = child.wait();
                panic!(
                    "chromium did not finish {} in {CHROMIUM_TIMEOUT:?}",
                    html.display()
                );
            }
            Ok(None) => std::thread::sleep(std::time::Duration::from_millis(50)),
            Err(e) => panic!("waiting for chromium: {e}"),
        }
    }
    let dom = std::fs::read_to_string(&dom_path).unwrap_or_default();
    let log = || std::fs::read_to_string(&log_path).unwrap_or_default();
    let result = dom
        .split_once("<pre id=\"result\">")
        .and_then(|(_, rest)| rest.split_once("</pre>"))
        .map(|(text, _)| text)
        .unwrap_or_else(|| panic!("no #result in Chromium's DOM:\n{dom}\n{}", log()));
    let mut lines = result.lines();
    let renderer = lines.next().unwrap_or_default().to_string();
    assert!(
        renderer.starts_with("renderer "),
        "the page failed: {result}\n{}",
        log()
    );
    let mut values = Vec::new();
    for job in jobs {
        let line = lines
            .next()
            .unwrap_or_else(|| panic!("no result for {}: {result}", job.name));
        let rest = line
            .strip_prefix(job.name.as_str())
            .and_then(|r| r.strip_prefix(' '))
            .unwrap_or_else(|| panic!("expected {}, found {line}", job.name));
        assert!(!rest.starts_with("ERROR"), "{}: {rest}", job.name);
        let got: Vec<f32> = rest
            .split(' ')
            .map(|w| {
                u32::from_str_radix(w, 16)
                    .map(f32::from_bits)
                    .unwrap_or_else(|e| panic!("{}: `{w}`: {e}", job.name))
            })
            .collect();
        assert_eq!(
            got.len(),
            job.points.len(),
            "{}: values read back",
            job.name
        );
        values.push(got);
    }
    assert_eq!(
        lines.next(),
        Some("done"),
        "the page did not finish: {result}"
    );
    Some((renderer, values))
}

/// A xorshift generator of numbers in `[0, 1)`: the same points on every run.
fn uniform() -> impl FnMut() -> f64 {
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 40) as f64 / (1u64 << 24) as f64
    }
}

/// Error 0 for a match, infinite for a mismatch.
fn exactly(same: bool) -> f64 {
    if same { 0.0 } else { f64::INFINITY }
}

/// The GLSL of every library shape, run by Chromium's WebGL2, agrees with the interpreter at
/// a 7 x 7 x 7 grid over the shape's bounds and 300 random points in them, within the JIT's
/// `f32` tolerance (`shapes.rs`): 1e-3 m everywhere, and 1e-5 m (plus 1e-6 relative) at 95 %
/// of the points. Both differ from the `f64` interpreter by `f32` rounding; the GPU's
/// built-ins (`sqrt`, division, `sin`, ...) are not correctly rounded, so the GLSL is not bit
/// for bit the JIT's, and the test prints how far apart the two are.
#[test]
fn glsl_distances_in_chromium_match_the_interpreter_on_the_library() {
    use flock_compiler::interval::{Bounds, shape_bounds};
    let mut next = uniform();
    let library = library_tapes();
    let mut jobs = Vec::new();
    for (name, tape) in &library {
        let Bounds::Finite { min, max } =
            shape_bounds(tape, [-40.0, -40.0, -10.0], [40.0, 40.0, 40.0])
        else {
            panic!("{name}: not bounded");
        };
        let side = 7;
        let mut points = Vec::new();
        for i in 0..side {
            for j in 0..side {
                for k in 0..side {
                    let t = |v: usize, a: usize| {
                        min[a] + (max[a] - min[a]) * v as f64 / (side - 1) as f64
                    };
                    points.push([t(i, 0), t(j, 1), t(k, 2)].map(|c| c as f32));
                }
            }
        }
        for _ in 0..300 {
            points.push([0, 1, 2].map(|a| (min[a] + (max[a] - min[a]) * next()) as f32));
        }
        let glsl = flock_compiler::glsl::emit(tape).unwrap_or_else(|e| panic!("{name}: {e}"));
        jobs.push(Job {
            name: name.clone(),
            glsl,
            points,
        });
    }
    let Some((renderer, values)) = run_in_chromium("library", &jobs) else {
        return;
    };
    let mut problems = Vec::new();
    let (mut worst, mut worst_at) = (0.0f64, String::new());
    let (mut total, mut same_as_jit, mut worst_vs_jit) = (0usize, 0usize, 0.0f64);
    for ((name, tape), (job, got)) in library.iter().zip(jobs.iter().zip(&values)) {
        let jit =
            flock_compiler::jit::JitFunction::new(tape).unwrap_or_else(|e| panic!("{name}: {e}"));
        let mut loose = 0;
        for (p, &g) in job.points.iter().zip(got) {
            let want = tape.eval(p.map(f64::from));
            let native = jit.eval(p[0], p[1], p[2]);
            let diff = (f64::from(g) - want).abs();
            total += 1;
            same_as_jit += usize::from(g == native);
            worst_vs_jit = worst_vs_jit.max(f64::from((g - native).abs()));
            if diff.is_nan() || diff > 1e-3 {
                problems.push(format!("{name} at {p:?}: GLSL {g}, interpreter {want}"));
            }
            if diff > 1e-5 + 1e-6 * want.abs() {
                loose += 1;
            }
            if diff > worst {
                (worst, worst_at) = (diff, format!("{name} at {p:?}"));
            }
        }
        if loose * 20 > job.points.len() {
            problems.push(format!(
                "{name}: {loose} of {} values differ from the interpreter's by more than 1e-5",
                job.points.len()
            ));
        }
    }
    assert!(problems.is_empty(), "{renderer}:\n{}", problems.join("\n"));
    eprintln!(
        "{renderer}: {total} distances of {} shapes; largest difference from the interpreter \
         {worst:.3e} m ({worst_at}); {same_as_jit} bit for bit the JIT's f32, largest \
         difference from it {worst_vs_jit:.3e} m",
        library.len()
    );
}

/// Every operation of the tape, run by Chromium's WebGL2 on values that exercise its rules
/// (halves for `roundEven`, signs for the floored `mod` and for `atan2` of zeros, negative
/// bases of `pow`, signed zeros, infinities and NaN), against the interpreter rounded to
/// `f32`. The operations GLSL computes exactly (arithmetic but division, `min`/`max`,
/// rounding, comparisons, `select`, ...) must agree bit for bit, signed zeros included; the
/// others within the accuracy stated in `flock_compiler::glsl` (relative error, absolute
/// below one) of the interpreter or of the JIT's `f32` kernel, whichever is nearer, and every
/// NaN and infinity must be one on both sides. Measured on SwiftShader: the largest relative error is
/// `3.6e-7` (`pow`), so the bound is `1e-6`.
#[test]
fn every_tape_operation_in_chromium_follows_the_interpreter() {
    use flock_compiler::ir::{Axis, BinaryOp, Graph, UnaryOp};
    let values: Vec<f32> = vec![
        -3.0,
        -2.5,
        -2.0,
        -1.5,
        -1.0,
        -0.75,
        -0.5,
        -0.0,
        0.0,
        0.3,
        0.5,
        1.0,
        1.5,
        2.0,
        2.5,
        3.0,
        7.25,
        100.0,
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::NAN,
    ];
    // (name, tape, points, tolerance: None for exact)
    let mut cases = Vec::new();
    let unary = [
        (UnaryOp::Neg, None),
        (UnaryOp::Abs, None),
        (UnaryOp::Sqrt, Some(1e-6)),
        (UnaryOp::Square, None),
        (UnaryOp::Sin, Some(1e-6)),
        (UnaryOp::Cos, Some(1e-6)),
        (UnaryOp::Tan, Some(1e-6)),
        (UnaryOp::Asin, Some(1e-6)),
        (UnaryOp::Acos, Some(1e-6)),
        (UnaryOp::Atan, Some(1e-6)),
        (UnaryOp::Exp, Some(1e-6)),
        (UnaryOp::Ln, Some(1e-6)),
        (UnaryOp::Floor, None),
        (UnaryOp::Ceil, None),
        (UnaryOp::Round, None),
        (UnaryOp::Sign, None),
        (UnaryOp::Not, None),
    ];
    for (op, tolerance) in unary {
        let mut g = Graph::new();
        let x = g.input(Axis::X);
        let root = g.unary(op, x);
        let points = values.iter().map(|&v| [v, 0.0, 0.0]).collect();
        cases.push((format!("{op:?}"), g.tape(root), points, tolerance));
    }
    let binary = [
        (BinaryOp::Add, None),
        (BinaryOp::Sub, None),
        (BinaryOp::Mul, None),
        (BinaryOp::Div, Some(1e-6)),
        (BinaryOp::Min, None),
        (BinaryOp::Max, None),
        (BinaryOp::Atan2, Some(1e-6)),
        (BinaryOp::Pow, Some(1e-6)),
        (BinaryOp::Mod, Some(1e-6)),
        (BinaryOp::Lt, None),
        (BinaryOp::Le, None),
        (BinaryOp::Eq, None),
        (BinaryOp::Ne, None),
        (BinaryOp::And, None),
        (BinaryOp::Or, None),
    ];
    let pairs: Vec<[f32; 3]> = values
        .iter()
        .flat_map(|&a| values.iter().map(move |&b| [a, b, 0.0]))
        .collect();
    for (op, tolerance) in binary {
        let mut g = Graph::new();
        let (x, y) = (g.input(Axis::X), g.input(Axis::Y));
        let root = g.binary(op, x, y);
        cases.push((format!("{op:?}"), g.tape(root), pairs.clone(), tolerance));
    }
    let mut g = Graph::new();
    let (x, y, z) = (g.input(Axis::X), g.input(Axis::Y), g.input(Axis::Z));
    let root = g.select(x, y, z);
    let triples = values.iter().map(|&c| [c, 1.5, -2.5]).collect();
    cases.push(("Select".to_string(), g.tape(root), triples, None));

    let jobs: Vec<Job> = cases
        .iter()
        .map(|(name, tape, points, _)| Job {
            name: name.clone(),
            glsl: flock_compiler::glsl::emit(tape).unwrap_or_else(|e| panic!("{name}: {e}")),
            points: points.clone(),
        })
        .collect();
    let Some((renderer, values)) = run_in_chromium("operations", &jobs) else {
        return;
    };
    let mut problems = Vec::new();
    let mut worst = Vec::new();
    for ((name, tape, points, tolerance), got) in cases.iter().zip(&values) {
        let jit =
            flock_compiler::jit::JitFunction::new(tape).unwrap_or_else(|e| panic!("{name}: {e}"));
        let mut op_worst = 0.0f64;
        for (p, &g) in points.iter().zip(got) {
            // The interpreter rounded to f32, or the JIT's f32 kernel: where f32 arithmetic
            // itself decides differently (`1.5 % 0.3`: the f32 quotient rounds up to 5), the
            // GLSL may follow the JIT.
            let interpreted = tape.eval(p.map(f64::from)) as f32;
            let native = jit.eval(p[0], p[1], p[2]);
            // The error from one reference: 0 or infinite where exactness is required.
            let err_of = |want: f32| match tolerance {
                _ if want.is_nan() || g.is_nan() => exactly(want.is_nan() && g.is_nan()),
                _ if want.is_infinite() || g.is_infinite() => exactly(want == g),
                None => exactly(want.to_bits() == g.to_bits()),
                Some(_) => f64::from((g - want).abs()) / f64::from(want.abs()).max(1.0),
            };
            let err = err_of(interpreted).min(err_of(native));
            if tolerance.is_some() && err.is_finite() {
                op_worst = op_worst.max(err);
            }
            if err > tolerance.unwrap_or(0.0) {
                problems.push(format!(
                    "{name} at {p:?}: GLSL {g:?}, interpreter {interpreted:?}, JIT {native:?}"
                ));
            }
        }
        if tolerance.is_some() {
            worst.push(format!("{name} {op_worst:.1e}"));
        }
    }
    assert!(problems.is_empty(), "{renderer}:\n{}", problems.join("\n"));
    eprintln!(
        "{renderer}: every operation follows the interpreter; largest errors: {}",
        worst.join(", ")
    );
}
