//! KITTI's segment error on trajectories whose answers are known by construction.

use lidarpose_verify::accuracy::PoseTrack;
use lidarpose_verify::segments::{segment_error, segment_error_for, KITTI_LENGTHS_M};
use nalgebra::{Isometry3, UnitQuaternion, Vector3};

/// 1,000 poses 1 m apart along x; `scale` stretches the positions, `yaw_per_frame` turns
/// each pose about z by that much more than the last (radians), positions untouched.
fn line(scale: f64, yaw_per_frame: f64) -> PoseTrack {
    let mut t = PoseTrack::default();
    for k in 0..1000 {
        let r = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), k as f64 * yaw_per_frame);
        t.push(
            k as f64 * 0.1,
            Isometry3::from_parts(Vector3::new(scale * k as f64, 0.0, 0.0).into(), r),
        );
    }
    t
}

#[test]
fn the_ground_truth_scores_zero() {
    let gt = line(1.0, 0.0);
    let s = segment_error(&gt, &gt, &KITTI_LENGTHS_M).unwrap();
    assert_eq!((s.translation_pct, s.rotation_deg_per_m), (0.0, 0.0));
    // Starts every 10th frame; a length L fits while a frame lies beyond start + L.
    let want: usize = KITTI_LENGTHS_M
        .iter()
        .map(|l| {
            (0..1000)
                .step_by(10)
                .filter(|&f| (f as f64 + l) < 999.0)
                .count()
        })
        .sum();
    assert_eq!(s.segments, want);
}

#[test]
fn a_one_percent_scale_error_is_one_percent_of_each_segment() {
    let s = segment_error(&line(1.01, 0.0), &line(1.0, 0.0), &KITTI_LENGTHS_M).unwrap();
    // Each segment ends at the first frame past L, L + 1 m: an error of 1 % of L + 1 m over L.
    assert!(
        s.translation_pct > 1.0 && s.translation_pct < 1.011,
        "{}",
        s.translation_pct
    );
    assert!(s.rotation_deg_per_m.abs() < 1e-12);
}

#[test]
fn a_heading_drift_is_scored_per_metre() {
    let rate = 1e-4; // rad per frame, per metre here
    let s = segment_error(&line(1.0, rate), &line(1.0, 0.0), &KITTI_LENGTHS_M).unwrap();
    // The heading error over a segment of L + 1 frames, over L.
    let want = rate.to_degrees();
    assert!(
        (s.rotation_deg_per_m / want - 1.0).abs() < 0.011,
        "{} against {want}",
        s.rotation_deg_per_m
    );
    // The turned poses also move the far end sideways: a translation error too.
    assert!(s.translation_pct > 0.0);
}

#[test]
fn a_short_path_is_scored_on_lengths_scaled_to_it() {
    let mut gt = PoseTrack::default();
    for k in 0..200 {
        gt.push(
            k as f64 * 0.1,
            Isometry3::translation(0.25 * k as f64, 0.0, 0.0),
        );
    }
    assert!(gt.path_length() < KITTI_LENGTHS_M[0]);
    let s = segment_error_for(&gt, &gt).unwrap();
    assert!((s.lengths_m[0] - 0.1 * gt.path_length()).abs() < 1e-9);
    assert_eq!(s.lengths_m.len(), 8);
    assert!(segment_error(&gt, &gt, &KITTI_LENGTHS_M).is_none());
}
