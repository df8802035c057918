//! What the C library's test binaries share: the repository root, the shipped models, a
//! short lunar descent and a command runner. Each binary uses a part (hence `dead_code`).
#![allow(dead_code)]

use lidarpose_std::sim::{Descent, Scenario};
use std::path::PathBuf;
use std::process::Command;
use std::sync::OnceLock;

/// The repository root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A shipped model's path (models/NAME).
pub fn model(name: &str) -> PathBuf {
    root().join("models").join(name)
}

/// A shipped model's bytes.
pub fn model_bytes(name: &str) -> Vec<u8> {
    std::fs::read(model(name)).expect("shipped model")
}

/// The first `n` (at most 40) scans from the 21st of the first lunar test-split descent,
/// with their stamps.
pub fn lunar_scans(n: usize) -> &'static [(u64, Vec<[f32; 3]>)] {
    static SCANS: OnceLock<Vec<(u64, Vec<[f32; 3]>)>> = OnceLock::new();
    let all = SCANS.get_or_init(|| {
        Descent::new(Scenario::LunarDescent, 2, 200)
            .expect("terrain")
            .iter()
            .skip(20)
            .take(40)
            .map(|f| (f.t_ns, f.xyz()))
            .collect()
    });
    all.get(..n).unwrap_or(all)
}

/// Runs `cmd`: whether it succeeded, and its stdout then stderr.
pub fn run(cmd: &mut Command) -> (bool, String) {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("{cmd:?} does not run: {e}"));
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    (out.status.success(), text)
}
