//! Shared fixtures: temporary model libraries and scenarios.
#![allow(dead_code, clippy::unwrap_used)]

use scanner_driver::scenario::Scenario;
use std::path::{Path, PathBuf};

pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// A temporary directory with `models/*.yaml` and `scenario.yaml`; returns the loaded scenario.
pub fn scene(tag: &str, models: &[(&str, &str)], scenario: &str) -> Scenario {
    let d = std::env::temp_dir().join(format!("scanner_driver_{tag}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(d.join("models")).unwrap();
    for (name, text) in models {
        std::fs::write(d.join("models").join(format!("{name}.yaml")), text).unwrap();
    }
    std::fs::write(d.join("scenario.yaml"), scenario).unwrap();
    Scenario::load(d.join("scenario.yaml")).unwrap()
}

/// A 40 m × 40 m wall (box face at body +x = 0.5 m) of reflectivity `rho`.
pub fn wall_model(rho: f64) -> String {
    format!(
        "id: wall\nparts:\n  - {{name: wall, reflectivity: {rho}, box: {{size: [1.0, 40.0, 40.0]}}}}\n"
    )
}

/// A scenario with the wall's +x face at `x_m` in front of the scanner, facing it.
pub fn wall_scenario(x_m: f64, platform: &str) -> String {
    format!(
        "duration_s: 1000\nmodels_dir: models\nsun_direction_odom: [1, 0, 0]\n{platform}objects:\n  - name: wall\n    model: wall\n    translation: {{linear: {{position_m: [{}, 0, 0.45]}}}}\n    attitude: {{rpy_rad: [0, 0, 3.141592653589793]}}\n",
        x_m + 0.5 + 0.6
    )
}
