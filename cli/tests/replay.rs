//! `lidarpose replay` end to end: a simulated lunar descent replayed from its KITTI folder and
//! from its MCAP recording gives the same poses and metrics (to the text precision of the
//! KITTI ground truth); a truncated MCAP fails with the
//! byte offset after writing valid, finished outputs for the scans before the damage.

use lidarpose_std::io::mcap_in::{McapItem, McapReader};
use lidarpose_std::io::read_tum;
use std::path::{Path, PathBuf};
use std::process::Command;

fn lidarpose(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_lidarpose"))
        .args(args)
        .output()
        .expect("the binary runs");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    (out.status.success(), text)
}

fn metrics(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("metrics.json")).expect("metrics.json");
    serde_json::from_str(&text).expect("JSON")
}

#[test]
fn replay_of_kitti_and_mcap_agree_and_a_truncated_mcap_keeps_its_outputs() {
    let root = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("cli_replay");
    let _ = std::fs::remove_dir_all(&root);
    let sim = root.join("sim");
    let s = |p: &Path| p.display().to_string();
    // Terrain 8 is in the lunar test split.
    let (ok, text) = lidarpose(&[
        "simulate",
        "--scenario",
        "lunar-descent",
        "--terrain-seed",
        "8",
        "--seed",
        "800",
        "--out",
        &s(&sim),
    ]);
    assert!(ok, "{text}");

    let (kitti, mcap) = (root.join("kitti"), root.join("mcap"));
    let (ok, text) = lidarpose(&["replay", "--input", &s(&sim), "--out", &s(&kitti)]);
    assert!(ok, "{text}");
    let (ok, text) = lidarpose(&[
        "replay",
        "--input",
        &s(&sim.join("sequence.mcap")),
        "--out",
        &s(&mcap),
    ]);
    assert!(ok, "{text}");
    let (a, b) = (metrics(&kitti), metrics(&mcap));
    // The same scans; the ground truth differs only by the text round trip of poses.txt
    // (KITTI) against the f64 of PoseStamped (MCAP), so the metrics agree to 1e-9.
    let close = |x: &serde_json::Value, y: &serde_json::Value| {
        let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
        (x - y).abs() <= 1e-9 * x.abs().max(1.0)
    };
    for key in ["t_error_pct", "e_t_m", "path_length_m"] {
        assert!(
            close(&a["accuracy"][key], &b["accuracy"][key]),
            "{key}: {a} vs {b}"
        );
    }
    for i in 0..3 {
        assert!(close(
            &a["accuracy"]["rpy_mae_deg"][i],
            &b["accuracy"]["rpy_mae_deg"][i]
        ));
    }
    let scans = a["scans"].as_u64().unwrap();
    assert!(scans > 100 && a["associated"] == scans);
    assert!(a["accuracy"]["t_error_pct"].as_f64().unwrap() < 50.0);
    let pa = read_tum(&kitti.join("poses_tum.txt")).unwrap();
    let pb = read_tum(&mcap.join("poses_tum.txt")).unwrap();
    assert_eq!(pa.len(), pb.len());
    for ((ta, a), (tb, b)) in pa.iter().zip(&pb) {
        assert_eq!(ta, tb);
        assert!((a.translation.vector - b.translation.vector).norm() < 1e-6);
        assert!(a.rotation.angle_to(&b.rotation) < 1e-9);
    }

    // The range, slope and elevation model through the same command (issue #21): it declares
    // its modality, and the replay makes its images; refined, as close to the truth as the
    // depth model (the model card's Table 4 section has the test-split figures).
    let rse_model = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/flight_rse.onnx");
    let rse = root.join("rse");
    let (ok, text) = lidarpose(&[
        "replay",
        "--input",
        &s(&sim),
        "--model",
        &s(&rse_model),
        "--out",
        &s(&rse),
    ]);
    assert!(ok, "{text}");
    let r = metrics(&rse);
    assert_eq!(r["scans"], a["scans"]);
    let (t_rse, t_depth) = (
        r["accuracy"]["t_error_pct"].as_f64().unwrap(),
        a["accuracy"]["t_error_pct"].as_f64().unwrap(),
    );
    assert!(
        t_rse < 2.0 * t_depth.max(0.05),
        "rse {t_rse} %, depth {t_depth} %"
    );
    // On a spinning sensor's profile the rse model is refused, naming the modality.
    let (ok, text) = lidarpose(&[
        "replay",
        "--input",
        &s(&sim),
        "--sensor",
        "vlp16",
        "--model",
        &s(&rse_model),
        "--out",
        &s(&root.join("rse_vlp16")),
    ]);
    assert!(!ok && text.contains("modality"), "{text}");

    // The recording cut at 60 %: an error naming the byte, and finished outputs before it.
    let bytes = std::fs::read(sim.join("sequence.mcap")).unwrap();
    let cut = root.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 6 / 10]).unwrap();
    let part = root.join("part");
    let (ok, text) = lidarpose(&["replay", "--input", &s(&cut), "--out", &s(&part)]);
    assert!(!ok, "a truncated input must fail:\n{text}");
    assert!(text.contains("at byte"), "{text}");
    let written = read_tum(&part.join("poses_tum.txt")).unwrap();
    assert!(
        written.len() > 10 && (written.len() as u64) < scans,
        "{} poses",
        written.len()
    );
    // The estimates MCAP is finished (summary and footer) and holds one pose per scan.
    let poses = McapReader::open(&part.join("estimates.mcap"))
        .unwrap()
        .filter(|i| matches!(i, Ok(McapItem::Pose { topic, .. }) if topic == "/estimate/pose"))
        .count();
    assert_eq!(poses, written.len());
    let mut reader = McapReader::open(&part.join("estimates.mcap")).unwrap();
    assert!(reader.by_ref().all(|i| i.is_ok()));
    assert!(reader.summary().complete, "the MCAP was not finished");
}

/// The second scan's position in the first one's frame, from a replay of the real HDL-32E
/// recording with the given `--refine`.
fn hdl32_motion(refine: &str, out: &Path) -> nalgebra::Vector3<f64> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let mcap = root.join("shared/data/mcap/hdl32_two_scans_uncompressed.mcap");
    assert!(
        mcap.exists(),
        "{} is missing: the real fixture is required",
        mcap.display()
    );
    let s = |p: &Path| p.display().to_string();
    let (ok, text) = lidarpose(&[
        "replay",
        "--input",
        &s(&mcap),
        "--sensor",
        "vlp16",
        "--refine",
        refine,
        "--out",
        &s(out),
    ]);
    assert!(ok, "{text}");
    let poses = read_tum(&out.join("poses_tum.txt")).expect("poses");
    assert_eq!(poses.len(), 2, "{text}");
    poses[1].1.translation.vector
}

#[test]
fn a_real_hdl32e_pair_is_registered_by_the_refinement_on_its_own_grid() {
    let tmp = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("replay_hdl32");
    let _ = std::fs::remove_dir_all(&tmp);
    // fast_gicp's estimate of the motion (../shared/data/scans/relative.txt), 0.50 m.
    let reference = nalgebra::Vector3::new(0.485657, 0.10642, -0.0131581);
    // The drone network was not trained on this sensor: alone, it is far off.
    let off = hdl32_motion("off", &tmp.join("off"));
    // Its pose seeds 16 iterations on the HDL-32E grid, which close the gap.
    let on = hdl32_motion("hdl32e", &tmp.join("on"));
    println!(
        "network alone {:.3} m from the reference, refined {:.3} m",
        (off - reference).norm(),
        (on - reference).norm()
    );
    assert!((off - reference).norm() > 0.3);
    assert!((on - reference).norm() < 0.04);
}
