//! The system prompt, generated from the standard library's own sources so that it cannot drift
//! from the implementation: every public `def` with its signature and the comment above it.

use std::fmt::Write as _;

/// One builtin as the prompt lists it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Builtin {
    /// The module it comes from (`d3`, `d2`, `dn`, `ease`).
    pub module: &'static str,
    /// The call syntax: `sphere(radius: float = 1, center: vec3 = ORIGIN)`, prefixed with the
    /// namespace when the module has one (`ease.linear(t: float)`).
    pub signature: String,
    /// The bare name.
    pub name: String,
    /// The comment block above the definition, joined into one paragraph (may be empty).
    pub doc: String,
    /// The decorators: `sdf3` (a primitive), `op3` (an operator, also a method), ...
    pub kinds: Vec<String>,
}

/// The builtins written in Flock itself, parsed from [`flock_stdlib::MODULES`]: lines starting
/// with `def ` and the `#` comment block (and decorators) above them; names starting with `_`
/// are private and skipped.
pub fn builtins() -> Vec<Builtin> {
    let mut out = Vec::new();
    for (module, namespace, source) in flock_stdlib::MODULES {
        let mut comments: Vec<&str> = Vec::new();
        let mut kinds: Vec<String> = Vec::new();
        for line in source.lines() {
            if let Some(c) = line.strip_prefix('#') {
                comments.push(c.trim());
                continue;
            }
            if let Some(d) = line.strip_prefix('@') {
                kinds.push(d.trim().to_string());
                continue;
            }
            if let Some(rest) = line.strip_prefix("def ") {
                let sig = rest.trim_end().trim_end_matches(':').trim();
                let name: String = sig
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect();
                if !name.starts_with('_') && !name.is_empty() {
                    let signature = match namespace {
                        Some(ns) => format!("{ns}.{sig}"),
                        None => sig.to_string(),
                    };
                    out.push(Builtin {
                        module,
                        signature,
                        name,
                        doc: comments.join(" "),
                        kinds: std::mem::take(&mut kinds),
                    });
                }
            }
            comments.clear();
            kinds.clear();
        }
    }
    out
}

/// The builtins implemented natively (in Rust), with their documented signatures.
const NATIVE: &[(&str, &str)] = &[
    (
        "text(font_name, text, width=None, height=None)",
        "A 2D shape of the text in Flock's single-stroke font (use the font name 'Flock'); give \
         `height` (or `width`) in metres, then `.extrude(depth)` and stand it up with \
         `.rotate(pi / 2, X)`. It draws printable ASCII (space to `~`; `'\\n'` starts a new \
         line); any other character is drawn as `?`. Font names are file names only: a path is \
         an error.",
    ),
    (
        "measure_text(font_name, text, width=None, height=None)",
        "The `(width, height)` that `text` with the same arguments would have.",
    ),
];

/// The few-shot examples: library shapes with a request that would produce them.
const EXAMPLES: &[(&str, &str)] = &[
    ("a chess pawn", "pawn"),
    ("the planet Saturn with its ring", "saturn"),
    ("write HELLO in the sky", "hello"),
];

/// The system prompt for `drones` drones.
#[cfg(test)]
pub fn system_prompt(drones: usize) -> String {
    system_prompt_in(drones, &flock_runtime::backend::open::OUTDOOR_VOLUME)
}

/// The system prompt for `drones` drones flying in `volume` (the flight volume): the bounds
/// it states are the part of the volume a shape may fill ([`flock_runtime::plan::usable_volume`]:
/// inside the walls and ceiling by a margin, above the floor by the floor clearance).
pub fn system_prompt_in(drones: usize, volume: &flock_runtime::field::Aabb) -> String {
    let u = flock_runtime::plan::usable_volume(volume);
    let mut p = String::new();
    let _ = writeln!(
        p,
        "You write Flock programs: the Python subset used with the fogleman/sdf library \
         (`from sdf import *`), describing a solid shape as a signed distance function. A swarm \
         of {drones} drones flies to the surface of the shape you describe, so write one program \
         for the shape the user asks for.\n"
    );
    p.push_str(
        "Rules:\n\
         - Reply with the whole program in one ```python fenced code block. Assign the final \
         shape to `f`.\n\
         - Only the builtins listed below exist. No `import` other than `from sdf import *`, no \
         files, no network, no `print`, no numpy.\n\
         - Units are metres, z is up, the floor is z = 0. Shapes stand 0.5 m above the floor \
         (their lowest point at z = 0.5).\n",
    );
    let _ = writeln!(
        p,
        "- Size: about 3-5 m across for 64 drones (drones keep 0.3 m apart; scale the size with \
         the square root of the drone count). There are {drones} drones now.\n\
         - Keep the shape bounded and inside the flight volume: x within {:.1}..{:.1} m, y \
         within {:.1}..{:.1} m, z within {:.1}..{:.1} m.\n\
         - Prefer smooth unions (`a | b.k(0.1)`) and simple primitives; thin details below \
         0.3 m cannot be shown by drones.\n\
         - If the answer is text rather than an object (a word, a number, a greeting), write it \
         in the sky: `f = text('Flock', 'HI', height=1).extrude(0.2).rotate(pi / 2, X).translate((0, 0, 1.5))`.\n\
         - When the user asks for a change (\"make it taller\", \"add a hat\"), reply with the \
         whole changed program.\n\
         - If you are told about compile errors, fix them and reply with the whole corrected \
         program.\n",
        u.min[0], u.max[0], u.min[1], u.max[1], u.min[2], u.max[2]
    );
    p.push_str(
        "Operators: `a | b` union, `a & b` intersection, `a - b` difference; `.k(r)` on the \
         right operand makes the operation smooth. Constants: `X`, `Y`, `Z` (unit axes), \
         `ORIGIN`, `pi`. Math: `radians`, `sin`, `cos`, `sqrt`, `abs`, `min`, `max`, ... as in \
         Python. Operators marked (method) are also methods on the shape given as their first argument \
         (`other`): `translate(s, (0, 0, 1))` is `s.translate((0, 0, 1))`.\n\n",
    );
    let all = builtins();
    for (module, title) in [
        ("d3", "3D primitives and operators"),
        (
            "d2",
            "2D primitives and operators (make them 3D with extrude, extrude_to or revolve)",
        ),
        ("dn", "Boolean and blending operators (2D and 3D)"),
        ("ease", "Easing functions (for tween, twist and the like)"),
    ] {
        let _ = writeln!(p, "## {title}");
        for b in all.iter().filter(|b| b.module == module) {
            let method = b.kinds.iter().any(|k| k.starts_with("op"));
            let tag = if method { " (method)" } else { "" };
            if b.doc.is_empty() {
                let _ = writeln!(p, "- {}{tag}", b.signature);
            } else {
                let _ = writeln!(p, "- {}{tag}: {}", b.signature, b.doc);
            }
        }
        p.push('\n');
    }
    let _ = writeln!(p, "## Text");
    for (sig, doc) in NATIVE {
        let _ = writeln!(p, "- {sig}: {doc}");
    }
    p.push_str("\n## Examples\n");
    for (request, shape) in EXAMPLES {
        if let Some(src) = flock_stdlib::shape_source(shape) {
            let _ = writeln!(
                p,
                "Request: {request}\n```python\n{}\n```\n",
                src.trim_end()
            );
        }
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_public_stdlib_name_is_in_the_prompt() {
        let prompt = system_prompt(64);
        let mut count = 0;
        for (_, namespace, source) in flock_stdlib::MODULES {
            for line in source.lines() {
                let Some(rest) = line.strip_prefix("def ") else {
                    continue;
                };
                let name: String = rest
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect();
                if name.starts_with('_') {
                    continue;
                }
                let shown = match namespace {
                    Some(ns) => format!("- {ns}.{name}("),
                    None => format!("- {name}("),
                };
                assert!(prompt.contains(&shown), "`{shown}` missing from the prompt");
                count += 1;
            }
        }
        assert!(count > 50, "only {count} builtins found");
        for name in ["- text(", "- measure_text(", "- sphere(", "- translate("] {
            assert!(prompt.contains(name), "{name} missing");
        }
    }

    #[test]
    fn prompt_states_volume_drones_and_text_rule_and_examples() {
        let prompt = system_prompt(100);
        assert!(prompt.contains("100 drones"));
        assert!(prompt.contains("0.5 m above the floor"));
        assert!(prompt.contains("3-5 m across for 64 drones"));
        assert!(prompt.contains("text('Flock'"));
        assert!(prompt.contains("Saturn"));
        assert!(prompt.contains("capped_cone"));
    }

    #[test]
    fn the_prompt_states_the_volume_the_flight_uses() {
        // #18: the prompt spoke of a 40 x 40 x 30 m volume whatever the flight's.
        let room = flock_runtime::backend::open::INDOOR_VOLUME;
        let prompt = system_prompt_in(8, &room);
        assert!(
            prompt.contains("x within -1.7..1.7 m, y within -1.7..1.7 m, z within 0.3..2.2 m"),
            "{}",
            prompt
                .lines()
                .find(|l| l.contains("flight volume"))
                .unwrap_or("")
        );
        assert!(!prompt.contains("-20..20"));
        let outdoor = system_prompt(64);
        assert!(
            outdoor.contains("x within -99.7..99.7 m"),
            "the simulator's volume"
        );
    }

    #[test]
    fn comments_are_attached_to_their_defs() {
        let b = builtins();
        let line = b.iter().find(|b| b.name == "line").expect("line");
        assert!(line.doc.contains("half-plane"), "{}", line.doc);
        let sphere = b.iter().find(|b| b.name == "sphere").expect("sphere");
        assert!(sphere.signature.starts_with("sphere(radius"));
        assert!(sphere.kinds.contains(&"sdf3".to_string()));
        assert!(b.iter().all(|b| !b.name.starts_with('_')));
        assert!(b.iter().any(|b| b.signature.starts_with("ease.")));
    }
}
