//! The FlockGPT corpus: the 49 distinct programs GPT-3.5 wrote for FlockGPT's users
//! (`tests/corpus/flockgpt/*.py`, extracted by `tests/corpus/extract.py`). Flock must compile
//! every one that is a valid fogleman/sdf program, and reject the others with a precise error.

/// Programs that are broken in fogleman/sdf itself, with the error Flock gives.
const BROKEN_IN_FOGLEMAN: &[(&str, &str, &str)] = &[
    (
        "006.py",
        "E0203",
        "sphere((1, 1, 0)): a tuple where the radius goes",
    ),
    (
        "007.py",
        "E0203",
        "sphere((2, 0, 0)): a tuple where the radius goes",
    ),
    (
        "042.py",
        "E0203",
        "rounded_box((1, 1, 1, 1), 0.1): a 4-tuple for a 3-vector",
    ),
    (
        "043.py",
        "E0201",
        "cylinder(r, h): cylinder takes only a radius",
    ),
    (
        "044.py",
        "E0201",
        "cylinder(r, h): cylinder takes only a radius",
    ),
    (
        "046.py",
        "E0201",
        "capped_cone(Z, Z * 0.5, 0.1): a missing argument",
    ),
];

#[test]
fn flockgpt_corpus_compiles() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/corpus/flockgpt");
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .expect("corpus dir")
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "py"))
        .collect();
    files.sort();
    assert_eq!(files.len(), 49, "the corpus has 49 distinct programs");
    let mut compiled = 0;
    let mut problems = Vec::new();
    for path in &files {
        let name = path
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or_default();
        let source = std::fs::read_to_string(path).expect("read");
        let result = flock_stdlib::compile(&source, name);
        match (
            result,
            BROKEN_IN_FOGLEMAN.iter().find(|(f, _, _)| *f == name),
        ) {
            (Ok(shape), None) => {
                compiled += 1;
                // Every compiled program must give finite distances around the origin.
                for p in [[0.0, 0.0, 0.0], [0.5, -0.3, 0.2], [3.0, 3.0, 3.0]] {
                    let d = shape.tape.eval(p);
                    if !d.is_finite() {
                        problems.push(format!("{name}: non-finite distance {d} at {p:?}"));
                    }
                }
            }
            (Ok(_), Some((_, _, why))) => problems.push(format!(
                "{name}: compiled, but it is broken in fogleman/sdf ({why})"
            )),
            (Err(diags), None) => problems.push(format!(
                "{name}: {}",
                diags
                    .iter()
                    .map(|d| format!("{} {}", d.code, d.message))
                    .collect::<Vec<_>>()
                    .join("; ")
            )),
            (Err(diags), Some((_, code, why))) => {
                if diags.first().map(|d| d.code) != Some(*code) {
                    problems.push(format!(
                        "{name}: expected {code} ({why}), got {:?}",
                        diags.first().map(|d| (d.code, d.message.clone()))
                    ));
                }
            }
        }
    }
    eprintln!(
        "corpus: {compiled} of {} programs compile; {} are broken in fogleman/sdf and rejected with a precise error",
        files.len(),
        BROKEN_IN_FOGLEMAN.len()
    );
    assert!(problems.is_empty(), "{}", problems.join("\n"));
    assert_eq!(compiled, files.len() - BROKEN_IN_FOGLEMAN.len());
}
