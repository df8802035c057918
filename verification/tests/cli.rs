//! The `lidarpose-verify` binary: its exit statuses (0 pass, 1 a check failed, 2 it could
//! not run) and its figures on inputs whose answers are known.

use lidarpose_std::io::tum::TumWriter;
use nalgebra::Isometry3;
use std::path::{Path, PathBuf};
use std::process::Command;

fn verify(args: &[&str]) -> (Option<i32>, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_lidarpose-verify"))
        .args(args)
        .output()
        .expect("lidarpose-verify runs");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn dir(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("dir");
    d
}

/// 101 poses 1 m apart along x, every one `offset` m off sideways, stamps from `t0`.
fn write_line(path: &Path, offset: f64, t0: f64) {
    let mut w = TumWriter::create(path).expect("create");
    for k in 0..101 {
        w.push(
            t0 + k as f64 * 0.1,
            &Isometry3::translation(k as f64, offset, 0.0),
        )
        .expect("push");
    }
    w.finish().expect("finish");
}

#[test]
fn accuracy_reports_the_known_figures_and_refuses_what_it_cannot_score() {
    let d = dir("verify_accuracy");
    let (est, gt, far) = (d.join("est.txt"), d.join("gt.txt"), d.join("far.txt"));
    write_line(&est, 0.5, 0.0);
    write_line(&gt, 0.0, 0.0);
    write_line(&far, 0.0, 1000.0);
    let json = d.join("m.json");
    let (code, stdout, stderr) = verify(&[
        "accuracy",
        "--est",
        est.to_str().unwrap(),
        "--gt",
        gt.to_str().unwrap(),
        "--json",
        json.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(
        stdout.contains("| T_error (end-point drift / path length) | 0.500 % |"),
        "{stdout}"
    );
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert!((m["e_t_m"].as_f64().unwrap() - 0.5).abs() < 1e-12);
    // A constant offset is removed by the SE(3) alignment.
    assert!(m["e_t_se3_m"].as_f64().unwrap() < 1e-9);

    // No stamp within evo's 0.01 s: nothing to score, exit 2 and why.
    let (code, _, stderr) = verify(&[
        "accuracy",
        "--est",
        est.to_str().unwrap(),
        "--gt",
        far.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(2));
    assert!(stderr.contains("associated"), "{stderr}");

    // A truncated file: exit 2, naming the file.
    let bad = d.join("bad.txt");
    std::fs::write(&bad, "0.0 1 2 3 0 0\n").unwrap();
    let (code, _, stderr) = verify(&[
        "accuracy",
        "--est",
        bad.to_str().unwrap(),
        "--gt",
        gt.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(2));
    assert!(stderr.contains("bad.txt"), "{stderr}");
}

#[test]
fn timing_passes_a_loose_budget_and_fails_a_tight_one() {
    let d = dir("verify_timing");
    let json = d.join("t.json");
    let (code, stdout, stderr) = verify(&[
        "timing",
        "--frames",
        "4",
        "--budget-ms",
        "10000",
        "--json",
        json.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(0), "{stdout}{stderr}");
    let t: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(t["frames"], 4);
    for stage in ["total", "projection", "inference", "so3"] {
        assert!(t[stage]["p50"].as_f64().unwrap() > 0.0, "{stage}: {t}");
    }
    let (code, stdout, _) = verify(&["timing", "--frames", "4", "--budget-ms", "0.001"]);
    assert_eq!(code, Some(1), "{stdout}");
    assert!(stdout.contains("FAIL"));
}

#[test]
fn a_wrong_model_is_an_error_not_a_skip() {
    let d = dir("verify_wrong_model");
    let model = d.join("garbage.onnx");
    std::fs::write(&model, b"not a model").unwrap();
    let (code, _, stderr) = verify(&[
        "timing",
        "--frames",
        "2",
        "--model",
        model.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(2));
    assert!(stderr.contains("garbage.onnx"), "{stderr}");
    // The drone model on the lunar sensor: refused at init by the model contract.
    let drone = lidarpose_verify::shipped::models_dir().join("flight_drone.onnx");
    let (code, _, stderr) = verify(&[
        "timing",
        "--frames",
        "2",
        "--model",
        drone.to_str().unwrap(),
    ]);
    assert_eq!(code, Some(2), "{stderr}");
}

#[test]
fn a_campaign_shard_reports_every_run_and_its_verdict_matches_its_requirements() {
    let d = dir("verify_campaign");
    let (code, stdout, stderr) = verify(&[
        "campaign",
        "--scenario",
        "drone-mockup",
        "--runs",
        "2",
        "--seed",
        "5",
        "--out",
        d.to_str().unwrap(),
    ]);
    let c: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(d.join("campaign_drone-mockup_5.json")).expect("the JSON"),
    )
    .unwrap();
    let seeds: Vec<u64> = c["records"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["terrain_seed"].as_u64().unwrap())
        .collect();
    assert_eq!(seeds, [1_000_005, 1_000_006]);
    for r in c["records"].as_array().unwrap() {
        let rows = r["rows"].as_array().unwrap();
        // CNN-only, CNN-LSTM, CNN-LSTM + refinement, refinement alone.
        assert_eq!(rows.len(), 4);
        assert!(rows
            .iter()
            .all(|x| x["metrics"]["t_error_pct"].as_f64().unwrap() > 0.0));
    }
    let all_pass = c["requirements"]
        .as_array()
        .unwrap()
        .iter()
        .all(|r| r["pass"].as_bool().unwrap());
    assert_eq!(code, Some(if all_pass { 0 } else { 1 }), "{stdout}{stderr}");
    assert!(d.join("campaign_drone-mockup_5.md").exists());
}
