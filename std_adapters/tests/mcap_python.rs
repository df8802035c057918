//! Issue #6, must-show 3: an MCAP written by the replay recorder is read back by an
//! independent reader, the official Python `mcap` packages (with `mcap-protobuf-support`),
//! which decode every message with the schemas we wrote and see the schema names Foxglove
//! expects. The test runs with `$LIDARPOSE_MCAP_PYTHON` where it is set, else the first of
//! `out/peer-venv/bin/python` and `python3` that has them (see tests/python/requirements.txt); without
//! one it says so and skips, and where `LIDARPOSE_REQUIRE_MCAP_PYTHON` is set (`.ci/run`
//! installs the readers and sets it) it fails.

use lidarpose_std::replay::Recorder;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use std::path::{Path, PathBuf};
use std::process::Command;

#[path = "../../tests/support/prerequisites.rs"]
mod prerequisites;

/// The Python to read with: `$LIDARPOSE_MCAP_PYTHON` alone where it is set (a named peer
/// that lacks the packages is missing, not replaced), else the first of
/// `out/peer-venv/bin/python` and `python3` that has them.
fn python() -> Option<String> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let candidates = match std::env::var("LIDARPOSE_MCAP_PYTHON") {
        Ok(named) => vec![named],
        Err(_) => vec![
            root.join("out/peer-venv/bin/python").display().to_string(),
            "python3".to_string(),
        ],
    };
    candidates.into_iter().find(|py| {
        Command::new(py)
            .args(["-c", "import mcap, mcap_protobuf"])
            .output()
            .is_ok_and(|o| o.status.success())
    })
}

#[test]
fn the_official_python_reader_decodes_a_replay_mcap() {
    let Some(py) = python() else {
        prerequisites::unavailable(
            prerequisites::REQUIRE_MCAP_PYTHON,
            "no Python with the official `mcap` and `mcap-protobuf-support` packages \
             (pip install -r std_adapters/tests/python/requirements.txt)",
        );
        return;
    };
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("mcap_python");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let mcap = dir.join("estimates.mcap");
    let mut rec = Recorder::create(&dir.join("poses_tum.txt"), &mcap, true).unwrap();
    let poses: Vec<Isometry3<f64>> = (0..13)
        .map(|k| {
            Isometry3::from_parts(
                Translation3::new(0.5 * k as f64, -1.0, 100.0 - k as f64),
                UnitQuaternion::from_scaled_axis(Vector3::new(0.0, 0.01 * k as f64, 0.02)),
            )
        })
        .collect();
    let points = vec![[1.0f32, 2.0, 3.0], [f32::NAN, 0.0, 0.0], [-4.0, 5.5, 6.25]];
    for (k, p) in poses.iter().enumerate() {
        let t_ns = 1_000_000_000 + k as u64 * 100_000_000;
        rec.record(t_ns, t_ns as f64 * 1e-9, p, Some(p), &points)
            .unwrap();
    }
    rec.finish().unwrap();

    let out = Command::new(&py)
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/python/read_estimates.py"))
        .arg(&mcap)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "the Python reader failed:\n{stderr}");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    println!("{py}: {v}");

    let want = [
        ("/estimate/pose", "foxglove.PoseInFrame", 13),
        ("/ground_truth/pose", "foxglove.PoseInFrame", 13),
        ("/tf", "foxglove.FrameTransform", 13),
        ("/lidar/points", "foxglove.PointCloud", 13),
        // Every 10 frames and at the end.
        ("/estimate/path", "foxglove.PosesInFrame", 2),
        ("/ground_truth/path", "foxglove.PosesInFrame", 2),
    ];
    for (topic, schema, count) in want {
        let c = &v["channels"][topic];
        assert_eq!(c["schema"], schema, "{topic}");
        assert_eq!(c["schema_encoding"], "protobuf", "{topic}");
        assert_eq!(c["message_encoding"], "protobuf", "{topic}");
        assert_eq!(v["counts"][topic], count, "{topic}");
    }
    let got = v["poses"].as_array().unwrap();
    for (k, (row, p)) in got.iter().zip(&poses).enumerate() {
        let r: Vec<f64> = (2..9).map(|i| row[i].as_f64().unwrap()).collect();
        let t = p.translation.vector;
        let q = p.rotation;
        let want = [t.x, t.y, t.z, q.i, q.j, q.k, q.w];
        assert_eq!(row[0], 1_000_000_000u64 + k as u64 * 100_000_000);
        assert_eq!(row[1], "world");
        // serde_json's default float parsing may be 1 ulp off the exact decimal.
        for (g, w) in r.iter().zip(want) {
            assert!(
                (g - w).abs() <= 4.0 * f64::EPSILON * w.abs().max(1.0),
                "pose {k}: {r:?} vs {want:?}"
            );
        }
    }
    let cloud = &v["clouds"][0];
    assert_eq!(cloud[0], 12);
    assert_eq!(cloud[1], serde_json::json!(["x", "y", "z"]));
    assert_eq!(cloud[2], 36);
}
