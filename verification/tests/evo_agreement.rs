//! Issue #7, must-show 1: our APE (no alignment, SE(3), Sim(3)) and RPE over 1 frame agree
//! with evo 1.38.1's own results (shared/data/trajectories/evo_results/STATS.json) to 1e-6
//! relative, on the same files, with the timestamps associated as evo does (max_diff 0.01 s).

use lidarpose_std::io::read_tum;
use lidarpose_verify::accuracy::{associate, PoseTrack};
use lidarpose_verify::ape::{ape_translation, rpe_translation_1frame, Alignment, Stats};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use std::path::PathBuf;

#[path = "../../tests/support/prerequisites.rs"]
mod prerequisites;

/// The trajectory `name` of shared/data/trajectories (the test has checked they are there).
fn trajectory(name: &str) -> PathBuf {
    prerequisites::shared_data().join("trajectories").join(name)
}

fn tum(name: &str) -> PoseTrack {
    let mut t = PoseTrack::default();
    for (s, p) in read_tum(&trajectory(name)).unwrap_or_else(|e| panic!("{e}")) {
        t.push(s, p);
    }
    t
}

/// EuRoC ground truth as evo reads it: ns stamps, p x y z, q w x y z (the rest ignored).
fn euroc(name: &str) -> PoseTrack {
    let text = std::fs::read_to_string(trajectory(name)).unwrap();
    let mut t = PoseTrack::default();
    for line in text
        .lines()
        .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
    {
        let v: Vec<f64> = line.split(',').map(|x| x.trim().parse().unwrap()).collect();
        let q = UnitQuaternion::from_quaternion(Quaternion::new(v[4], v[5], v[6], v[7]));
        t.push(
            v[0] / 1e9,
            Isometry3::from_parts(Translation3::new(v[1], v[2], v[3]), q),
        );
    }
    t
}

fn check(name: &str, got: Stats, want: &serde_json::Value) {
    let w = &want[name]["stats"];
    for (key, g) in [
        ("rmse", got.rmse),
        ("mean", got.mean),
        ("median", got.median),
        ("std", got.std),
        ("min", got.min),
        ("max", got.max),
        ("sse", got.sse),
    ] {
        let e = w[key].as_f64().unwrap();
        let rel = (g - e).abs() / e.abs().max(1e-300);
        println!("{name:<40} {key:<6} ours {g:.12e} evo {e:.12e} rel {rel:.1e}");
        assert!(rel <= 1e-6, "{name} {key}: {g} against evo's {e}");
    }
}

#[test]
fn ape_and_rpe_agree_with_evo() {
    let inputs = [
        "freiburg1_xyz-rgbdslam.txt",
        "freiburg1_xyz-groundtruth.txt",
        "fr2_desk_ORB.txt",
        "fr2_desk_groundtruth.txt",
        "V102.txt",
        "V102_groundtruth.csv",
    ];
    let Some(stats_path) = prerequisites::fixture("trajectories/evo_results/STATS.json") else {
        return;
    };
    if inputs
        .iter()
        .any(|f| prerequisites::fixture(&format!("trajectories/{f}")).is_none())
    {
        return;
    }
    let text = std::fs::read_to_string(&stats_path).unwrap();
    let want: serde_json::Value = serde_json::from_str(&text).unwrap();

    let (est, gt) = associate(
        &tum("freiburg1_xyz-rgbdslam.txt"),
        &tum("freiburg1_xyz-groundtruth.txt"),
        0.01,
    );
    check(
        "tum_fr1xyz_rgbdslam_ape_trans_noalign",
        ape_translation(&est, &gt, Alignment::None).unwrap(),
        &want,
    );
    check(
        "tum_fr1xyz_rgbdslam_ape_trans_se3",
        ape_translation(&est, &gt, Alignment::Se3).unwrap(),
        &want,
    );

    let (est, gt) = associate(
        &tum("fr2_desk_ORB.txt"),
        &tum("fr2_desk_groundtruth.txt"),
        0.01,
    );
    check(
        "tum_fr2desk_orb_ape_trans_sim3",
        ape_translation(&est, &gt, Alignment::Sim3).unwrap(),
        &want,
    );
    check(
        "tum_fr2desk_orb_rpe_trans_1frame",
        rpe_translation_1frame(&est, &gt).unwrap(),
        &want,
    );

    let (est, gt) = associate(&tum("V102.txt"), &euroc("V102_groundtruth.csv"), 0.01);
    check(
        "euroc_v102_ape_trans_se3",
        ape_translation(&est, &gt, Alignment::Se3).unwrap(),
        &want,
    );
}
