//! The frame path under callgrind (issue #5, must-show 5): `frame` runs one engine step and
//! is the only function callgrind collects, dumping its count after each call, so each
//! dump is one frame's instruction count. `capi/scripts/frame_instructions.sh` runs it and
//! reports the spread. Inputs: distinct scans of a lunar test-split descent, all cut to the
//! same point count (the smallest), so the frames differ in content, not in size.

extern crate lidarpose; // the frame arena, as in the C library

use lidarpose_core::profile::Sensor;
use lidarpose_core::{Engine, Estimate};
use lidarpose_std::sim::{Descent, Scenario};
use std::path::PathBuf;

#[inline(never)]
fn frame(engine: &mut Engine, points: &[[f32; 3]], t_ns: u64) -> Estimate {
    match engine.step(points, t_ns) {
        Ok(e) => e,
        Err(e) => {
            eprintln!("step failed: {e}");
            std::process::exit(1);
        }
    }
}

fn main() {
    let frames: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(12);
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let descent = Descent::new(Scenario::LunarDescent, 2, 200).expect("terrain");
    let mut scans: Vec<Vec<[f32; 3]>> = descent
        .iter()
        .skip(20)
        .take(frames)
        .map(|f| f.xyz())
        .collect();
    let n = scans.iter().map(Vec::len).min().unwrap_or(0);
    for s in &mut scans {
        s.truncate(n);
    }
    let profile = Sensor::FlashLunar;
    let cfg = profile.engine_config();
    let model = root.join("models").join(profile.model_file());
    let mut engine = Engine::from_path(model, cfg).expect("model");
    let mut t = 0;
    for s in &scans {
        t += cfg.frame_period_ns;
        let e = frame(&mut engine, s, t);
        println!(
            "points {n} used {} flags {}",
            e.health.points_used, e.health.flags
        );
    }
}
