//! Issue #5, must-show 4: per-frame latency of the shipped flight model through the engine
//! (projection, network, so3 and accumulation), over 1,000 frames after warm-up, with the
//! frame arena installed as in the C library. One thread; pin it to one core with
//! `taskset -c 1 cargo bench -p lidarpose-capi --bench engine_latency`.
//!
//! With `LIDARPOSE_PEER_PYTHON` set to a Python that has onnxruntime and numpy (see
//! `verification/peer/README.md`), the same pair images go through onnxruntime (one thread)
//! in the same run, as the peer's figure.
//!
//! Environment: `LIDARPOSE_MODEL` (default models/flight.onnx), `LIDARPOSE_SENSOR`
//! (`flash`, default, or `vlp16`), `LIDARPOSE_FRAMES` (default 1000).

use lidarpose::system_allocator_calls;
use lidarpose_core::engine::arena;
use lidarpose_core::{Engine, ProjectionConfig, Projector};
use lidarpose_std::sim::{Descent, Scenario};
use lidarpose_std::stats::percentile;
use std::path::PathBuf;
use std::time::Instant;

/// 0, 1, …, n−1, n−2, …, 1, 0, 1, …: consecutive frames stay neighbours in the descent.
fn ping_pong(k: usize, n: usize) -> usize {
    let period = 2 * n.max(2) - 2;
    let i = k % period;
    if i < n {
        i
    } else {
        period - i
    }
}

fn summary(name: &str, mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(|a, b| a.total_cmp(b));
    let (p50, p99) = (percentile(&v, 0.5), percentile(&v, 0.99));
    println!(
        "{name:<22} min {:7.3}  p50 {p50:7.3}  p99 {p99:7.3}  max {:7.3}  p99/p50 {:5.3}   (ms, {} frames)",
        v[0],
        v[v.len() - 1],
        p99 / p50,
        v.len()
    );
    (p50, p99)
}

fn main() {
    if std::env::args().any(|a| a == "--list") {
        return; // `cargo bench --no-run` style probes
    }
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let vlp16 = std::env::var("LIDARPOSE_SENSOR").is_ok_and(|s| s == "vlp16");
    let frames: usize = std::env::var("LIDARPOSE_FRAMES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1000);
    let (scenario, terrain, trajectory) = if vlp16 {
        (Scenario::DroneMockup, 1005, 100_500)
    } else {
        (Scenario::LunarDescent, 2, 200)
    };
    let profile = scenario.profile();
    let cfg = profile.engine_config();
    let model = std::env::var("LIDARPOSE_MODEL")
        .map(PathBuf::from)
        .unwrap_or_else(|_| root.join("models").join(profile.model_file()));
    // Distinct scans of a test-split descent, cycled: different inputs of the same kind.
    let descent = Descent::new(scenario, terrain, trajectory).expect("terrain");
    let scans: Vec<Vec<[f32; 3]>> = descent.iter().skip(20).take(50).map(|f| f.xyz()).collect();
    let period = cfg.frame_period_ns;
    let mut engine = Engine::from_path(&model, cfg).expect("model loads");
    println!(
        "model {} ({}), {} points per scan (mean), tract 0.23.10",
        model.display(),
        engine.model_info().preset,
        scans.iter().map(Vec::len).sum::<usize>() / scans.len()
    );
    let mut t = 0u64;
    let warm = 20;
    let cap = || Vec::with_capacity(frames);
    let (mut total, mut proj, mut net, mut so3) = (cap(), cap(), cap(), cap());
    let (mut network, mut refine) = (cap(), cap());
    let mut calls_before = 0;
    let mut worst_residual = 0.0f32;
    let mut flagged = 0usize;
    for k in 0..warm + frames {
        t += period;
        let scan = &scans[ping_pong(k, scans.len())];
        let start = Instant::now();
        let est = engine.step(scan, t).expect("step");
        let ms = start.elapsed().as_secs_f64() * 1e3;
        if k + 1 == warm {
            calls_before = system_allocator_calls();
        }
        if k >= warm {
            worst_residual = worst_residual.max(est.health.orthonormality_residual);
            flagged += usize::from(!est.health.trusted());
            total.push(ms);
            proj.push(est.times.projection_ns as f64 * 1e-6);
            net.push((est.times.align_ns + est.times.inference_ns) as f64 * 1e-6);
            so3.push(est.times.so3_ns as f64 * 1e-6);
            let t = est.times;
            network.push((t.projection_ns + t.align_ns + t.inference_ns + t.so3_ns) as f64 * 1e-6);
            refine.push(t.refine_ns as f64 * 1e-6);
        }
    }
    let calls = system_allocator_calls() - calls_before;
    summary("engine step (total)", total);
    let (p50, p99) = summary("  network step", network);
    summary("    projection", proj);
    summary("    alignment + inference (tract)", net);
    summary("    so3 + accumulation", so3);
    let (refine_p50, _) = summary("  refinement", refine);
    let a = arena::stats();
    println!(
        "arena: capacity {} B, high-water {} B, overflows {}; system allocator calls in the timed frames: {calls}",
        a.capacity, a.high_water, a.overflows
    );
    println!(
        "health: worst orthonormality residual {worst_residual:.4} (flag above {}), frames flagged untrusted {flagged}",
        lidarpose_core::health::HEALTH_RESIDUAL_LIMIT
    );
    // The budgets: the network step (issue #5) and the refinement (issue #8), separately.
    println!(
        "budget: network step median {p50:.3} ms (≤ 4 ms: {}), p99/median {:.3} (≤ 1.3: {}); refinement median {refine_p50:.3} ms (≤ 2 ms: {})",
        if p50 <= 4.0 { "pass" } else { "FAIL" },
        p99 / p50,
        if p99 / p50 <= 1.3 { "pass" } else { "FAIL" },
        if refine_p50 <= 2.0 { "pass" } else { "FAIL" }
    );

    if let Ok(python) = std::env::var("LIDARPOSE_PEER_PYTHON") {
        peer(
            &python,
            &root,
            &model,
            engine.config().projection,
            &scans,
            frames,
        );
    } else {
        println!("onnxruntime peer: skipped (set LIDARPOSE_PEER_PYTHON, see verification/peer/README.md)");
    }
}

/// The same pairs through onnxruntime: the images are written once, timed in Python.
fn peer(
    python: &str,
    root: &std::path::Path,
    model: &std::path::Path,
    p: ProjectionConfig,
    scans: &[Vec<[f32; 3]>],
    frames: usize,
) {
    let mut projector = Projector::with_owned_storage(p).expect("projector");
    let mut images = Vec::new();
    for scan in scans {
        if projector.push(scan).expect("projects").pair_ready {
            let mut img = vec![0.0f32; p.pair_len()];
            projector
                .pair()
                .expect("pair")
                .copy_to(&mut img)
                .expect("copy");
            images.extend_from_slice(&img);
        }
    }
    let dir = std::env::temp_dir().join(format!("lidarpose-peer-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let raw = dir.join("pairs.f32");
    let bytes: Vec<u8> = images.iter().flat_map(|v| v.to_le_bytes()).collect();
    std::fs::write(&raw, bytes).expect("pairs written");
    let status = std::process::Command::new(python)
        .arg(root.join("verification/peer/ort_latency.py"))
        .arg(model)
        .arg(&raw)
        .arg(format!("{}", 6 * p.plane_h))
        .arg(format!("{}", p.plane_w))
        .arg(format!("{frames}"))
        .status();
    let _ = std::fs::remove_dir_all(&dir);
    match status {
        Ok(s) if s.success() => {}
        other => println!("onnxruntime peer failed: {other:?}"),
    }
}
