//! The GLSL target (`flock_compiler::glsl`, `flockc compile --emit glsl`) against GLSL
//! implementations Flock did not write.
//!
//! - Khronos' reference compiler, `glslangValidator` (Debian `glslang-tools`), accepts the GLSL
//!   of every library shape and of every FlockGPT corpus program that compiles, wrapped in a
//!   GLSL ES 3.00 fragment shader.
//!
//! A tool that is missing makes its test print a loud skip, unless `FLOCK_REQUIRE_GLSL=1`
//! (`.ci/run` sets it), when the test fails.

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
