//! The accuracy metrics on trajectories whose answers are known by construction.

use lidarpose_verify::accuracy::{accuracy, associate, matching_time_indices, PoseTrack};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

fn straight(n: usize, step: f64) -> PoseTrack {
    let mut t = PoseTrack::default();
    for k in 0..n {
        t.push(
            k as f64 * 0.1,
            Isometry3::translation(k as f64 * step, 0.0, 0.0),
        );
    }
    t
}

#[test]
fn identical_trajectories_score_zero() {
    let gt = straight(11, 10.0);
    let a = accuracy(&gt, &gt).unwrap();
    assert_eq!((a.poses, a.path_length_m), (11, 100.0));
    assert_eq!((a.t_error_pct, a.e_t_m), (0.0, 0.0));
    assert_eq!(a.rpy_mae_deg, [0.0; 3]);
}

#[test]
fn an_end_offset_and_a_constant_offset_give_the_expected_errors() {
    let gt = straight(11, 10.0);
    let mut est = gt.clone();
    // Every pose 0.5 m off sideways, the last one 1 m: T_error 1 %, RMSE from the definition.
    for p in &mut est.poses {
        p.translation.vector.y += 0.5;
    }
    est.poses[10].translation.vector.y += 0.5;
    let a = accuracy(&est, &gt).unwrap();
    assert!((a.t_error_pct - 1.0).abs() < 1e-12);
    let want = ((10.0 * 0.25 + 1.0) / 11.0f64).sqrt();
    assert!((a.e_t_m - want).abs() < 1e-12);
}

#[test]
fn a_constant_yaw_error_per_frame_shows_in_yaw_only() {
    let gt = straight(21, 1.0);
    let mut est = PoseTrack::default();
    let mut pose = Isometry3::identity();
    let step = 0.1f64.to_radians();
    for (k, &t) in gt.stamps.iter().enumerate() {
        if k > 0 {
            // The sensor turns by an extra 0.1° about z each frame.
            let motion = Isometry3::from_parts(
                Translation3::new(1.0, 0.0, 0.0),
                UnitQuaternion::from_axis_angle(&Vector3::z_axis(), step),
            );
            pose *= motion;
        }
        est.push(t, pose);
    }
    let a = accuracy(&est, &gt).unwrap();
    // R of eq. 1 is the inverse of the motion: yaw error −0.1° each frame.
    assert!((a.rpy_mae_deg[2] - 0.1).abs() < 1e-9, "{:?}", a.rpy_mae_deg);
    assert!(a.rpy_std_deg[2] < 1e-9);
    assert!(a.rpy_mae_deg[0] < 1e-9 && a.rpy_mae_deg[1] < 1e-9);
}

#[test]
fn association_matches_nearest_stamps_within_max_diff_as_evo() {
    let gt: Vec<f64> = (0..100).map(|k| k as f64 * 0.01).collect();
    let est: Vec<f64> = (0..10).map(|k| k as f64 * 0.1 + 0.003).collect();
    let m = matching_time_indices(&est, &gt, 0.01);
    assert_eq!(m.len(), 10);
    assert!(m.iter().all(|&(i, j)| j == 10 * i));
    // 0.02 s away from every stamp: no match.
    assert!(matching_time_indices(&[5.0], &gt, 0.01).is_empty());
    let (mut a, mut b) = (PoseTrack::default(), PoseTrack::default());
    for &t in &gt {
        b.push(t, Isometry3::identity());
    }
    for &t in &est {
        a.push(t, Isometry3::identity());
    }
    let (ea, gb) = associate(&a, &b, 0.01);
    assert_eq!((ea.len(), gb.len()), (10, 10));
    assert!((gb.stamps[3] - 0.3).abs() < 1e-12 && (ea.stamps[3] - 0.303).abs() < 1e-12);
}
