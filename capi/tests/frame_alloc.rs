//! Issue #5, must-show 1: after warm-up, 1,000 frames of the shipped flight model make zero
//! calls to the system allocator. This crate's global allocator is the frame arena over a
//! counting system allocator, as in the C library; this file holds a single test so that no
//! other test thread allocates while it counts.

use lidarpose::system_allocator_calls;
use lidarpose_core::engine::arena;
use lidarpose_core::profile::Sensor;
use lidarpose_core::Engine;
use lidarpose_std::sim::{Descent, Scenario};
use std::path::PathBuf;

fn model(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../models")
        .join(name)
}

#[test]
fn thousand_frames_after_warm_up_make_no_system_allocation() {
    // The first test-split sequence of the lunar scenario (the goldens' sequence).
    let descent = Descent::new(Scenario::LunarDescent, 2, 200).expect("terrain");
    let scans: Vec<(u64, Vec<[f32; 3]>)> = descent
        .iter()
        .skip(20)
        .take(24)
        .map(|f| (f.t_ns, f.xyz()))
        .collect();
    let period = scans[1].0 - scans[0].0;
    let mut engine = Engine::from_path(model("flight.onnx"), Sensor::FlashLunar.engine_config())
        .expect("the shipped flight model loads");
    let mut poses = Vec::with_capacity(1_100);
    let mut t = scans[0].0;
    let mut run = |engine: &mut Engine, k: usize, poses: &mut Vec<[f64; 3]>| {
        let (_, points) = &scans[k % scans.len()];
        t += period;
        let est = engine.step(points, t).expect("a good scan steps");
        assert_eq!(
            est.health.flags & lidarpose_core::health::HEALTH_ARENA_OFF,
            0
        );
        let p = est.pose.translation.vector;
        poses.push([p.x, p.y, p.z]); // within capacity: no allocation
    };
    for k in 0..10 {
        run(&mut engine, k, &mut poses);
    }
    let before = system_allocator_calls();
    let arena_before = arena::stats();
    for k in 10..1_010 {
        run(&mut engine, k, &mut poses);
    }
    let calls = system_allocator_calls() - before;
    let stats = arena::stats();
    println!(
        "system allocator calls over 1000 frames: {calls}; arena: capacity {} B, high-water {} B, \
         in use now {} B, overflows {}",
        stats.capacity, stats.high_water, stats.in_use, stats.overflows
    );
    assert_eq!(calls, 0, "the frame path called the system allocator");
    assert_eq!(
        stats.system_calls_in_frame,
        arena_before.system_calls_in_frame
    );
    assert_eq!(stats.overflows, 0);
    assert!(stats.installed && stats.high_water > 0 && stats.high_water <= stats.capacity);
    // The frames really ran: the descent moved.
    let last = poses[poses.len() - 1];
    assert!(last.iter().all(|v| v.is_finite()));
    assert!(last.iter().map(|v| v * v).sum::<f64>() > 1.0);
}
