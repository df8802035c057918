//! What the C library's test binaries share: the repository root, the shipped models, a
//! short lunar descent and a command runner. Each binary uses a part (hence `dead_code`).
#![allow(dead_code)]

use lidarpose_std::io::kitti::write_velodyne_bin;
use lidarpose_std::sim::{Descent, Frame, Scenario};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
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

/// Writes `n` scans from the 21st of the first lunar test-split descent into `dir` in the
/// KITTI layout (velodyne/NNNNNN.bin, times.txt in seconds), as the C programs read it, and
/// calls `each` with every frame and the stamp in ns that a reader of times.txt gets.
pub fn write_lunar_kitti(dir: &Path, n: usize, each: impl FnMut(&Frame, u64)) {
    write_kitti(dir, (Scenario::LunarDescent, 2, 200), n, each);
}

/// [`write_lunar_kitti`] for any descent `(scenario, terrain seed, trajectory seed)`.
pub fn write_kitti(
    dir: &Path,
    (scenario, terrain, trajectory): (Scenario, u64, u64),
    n: usize,
    mut each: impl FnMut(&Frame, u64),
) {
    std::fs::create_dir_all(dir.join("velodyne")).expect("sequence dir");
    let descent = Descent::new(scenario, terrain, trajectory).expect("terrain");
    let mut times = String::new();
    for (k, frame) in descent.iter().skip(20).take(n).enumerate() {
        let xyzi: Vec<[f32; 4]> = frame
            .scan
            .points
            .iter()
            .map(|p| [p.xyz[0], p.xyz[1], p.xyz[2], p.intensity])
            .collect();
        write_velodyne_bin(&dir.join(format!("velodyne/{k:06}.bin")), &xyzi).expect("scan");
        writeln!(times, "{:.9e}", frame.stamp).expect("fmt");
        each(&frame, (frame.stamp * 1e9).round() as u64);
    }
    std::fs::write(dir.join("times.txt"), times).expect("times");
}
