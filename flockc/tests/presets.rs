//! The parameter presets written out in docs/params/ are exactly the built-in ones, so a lab
//! can copy a file and change one number. `FLOCK_UPDATE_PRESETS=1` rewrites the files.

use flock_runtime::engine::mission::FlyOptions;
use std::path::PathBuf;

fn check(name: &str, preset: FlyOptions, what: &str) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../docs/params")
        .join(format!("{name}.toml"));
    if std::env::var_os("FLOCK_UPDATE_PRESETS").is_some() {
        let body = toml::to_string(&preset).unwrap();
        let text = format!(
            "# {what}\n# `flockc fly --params {name}` uses these values; copy this file, change what you\n# need and pass `--params your.toml` (fields left out take the Crazyflie defaults).\n\n{body}"
        );
        std::fs::write(&path, text).unwrap();
    }
    let text = std::fs::read_to_string(&path).unwrap();
    let parsed: FlyOptions = toml::from_str(&text).unwrap();
    assert_eq!(parsed, preset, "{} is out of date", path.display());
}

#[test]
fn crazyflie_preset_matches_its_file() {
    check(
        "crazyflie",
        FlyOptions::default(),
        "Crazyflie 2.1 indoors: 0.3 m safety distance, 0.8 m/s, 2 m/s² (the defaults).",
    );
}

#[test]
fn show_preset_matches_its_file() {
    check(
        "show",
        FlyOptions::show_scale(),
        "Outdoor show drones: 2 m safety distance, 4 m/s, 3 m/s²; shapes show-sized (`--fit`).",
    );
}
