//! The pose conventions (paper eq. 1) and the accumulator with W = L(0).

use lidarpose_core::{PoseAccumulator, RelativePose};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

/// A smooth synthetic descent: sensor poses in a ground frame G, `steps + 1` of them.
fn descent(steps: usize, start_alt: f64, downrange: f64) -> Vec<Isometry3<f64>> {
    (0..=steps)
        .map(|k| {
            let s = k as f64 / steps as f64;
            let t = k as f64 * 0.1;
            let pos = Vector3::new(
                downrange * (1.0 - s) + 0.02 * downrange * (0.7 * t).sin(),
                0.05 * downrange * (0.3 * t).sin(),
                start_alt * (1.0 - 0.98 * s),
            );
            let att = UnitQuaternion::from_euler_angles(
                0.15 * (0.5 * t).sin() + std::f64::consts::PI, // looking down
                0.1 * (0.37 * t).cos(),
                0.4 * s + 0.02 * (1.3 * t).sin(),
            );
            Isometry3::from_parts(Translation3::from(pos), att)
        })
        .collect()
}

/// Accumulates the f32 relative poses of `truth` and returns the worst position error (m)
/// and the worst rotation error (rad) against the truth expressed in W = L(0).
fn replay(truth: &[Isometry3<f64>]) -> (f64, f64) {
    let g_t_l0 = truth[0];
    let mut acc = PoseAccumulator::new();
    let (mut worst_t, mut worst_r) = (0.0f64, 0.0f64);
    for k in 1..truth.len() {
        let rel = RelativePose::between(&truth[k - 1], &truth[k]);
        let est = acc.push(&rel);
        let expected = g_t_l0.inverse() * truth[k];
        worst_t = worst_t.max((est.translation.vector - expected.translation.vector).norm());
        worst_r = worst_r.max(est.rotation.angle_to(&expected.rotation));
    }
    assert_eq!(acc.steps() as usize, truth.len() - 1);
    (worst_t, worst_r)
}

#[test]
fn composing_relative_poses_reproduces_a_drone_descent() {
    // 1,000 steps at 10 Hz from 30 m, about 60 m of path: the paper's drone scale.
    let truth = descent(1000, 30.0, 40.0);
    let (dt, dr) = replay(&truth);
    println!("drone: worst position error {dt:.3e} m, rotation {dr:.3e} rad");
    assert!(dt <= 1e-4, "worst position error {dt} m");
    assert!(dr <= 1e-5, "worst rotation error {dr} rad");
}

#[test]
fn composing_relative_poses_reproduces_a_lunar_descent() {
    // 1,000 steps from 1200 m altitude and 1.5 km downrange, 2.7 km of path: the same
    // 1e-4 m bound holds because the accumulator composes in f64.
    let truth = descent(1000, 1200.0, 1500.0);
    let path: f64 = truth
        .windows(2)
        .map(|w| (w[1].translation.vector - w[0].translation.vector).norm())
        .sum();
    let (dt, dr) = replay(&truth);
    println!("lunar: worst position error {dt:.3e} m over {path:.0} m, rotation {dr:.3e} rad");
    assert!(dt <= 1e-4, "worst position error {dt} m over {path} m");
    assert!(dr <= 1e-5);
}

#[test]
fn relative_pose_maps_points_as_eq_1_says() {
    let truth = descent(10, 30.0, 40.0);
    let (w_t_k, w_t_k1) = (truth[3], truth[4]);
    let rel = RelativePose::between(&w_t_k, &w_t_k1);
    // A fixed ground point seen from both frames: S_{k+1} = R S_k + T.
    let ground = Point3::new(3.0, -2.0, 0.5);
    let s_k = (w_t_k.inverse() * ground).cast::<f32>();
    let s_k1 = (w_t_k1.inverse() * ground).cast::<f32>();
    assert!((rel.transform_point(&s_k) - s_k1).norm() < 1e-5);
    // The sensor motion is the inverse: the pose of L(k+1) in L(k).
    let motion = rel.sensor_motion();
    let expected = w_t_k.inverse() * w_t_k1;
    assert!((motion.translation.vector - expected.translation.vector).norm() < 1e-5);
    assert!(motion.rotation.angle_to(&expected.rotation) < 1e-6);
}

#[test]
fn eq3_layout_is_column_major_rotation_then_translation() {
    let truth = descent(10, 30.0, 40.0);
    let rel = RelativePose::between(&truth[0], &truth[1]);
    let v = rel.to_eq3();
    let r = rel.rotation.matrix();
    assert_eq!(
        &v[..9],
        r.as_slice(),
        "nalgebra stores column-major, as eq. 3"
    );
    assert_eq!([v[1], v[3]], [r[(1, 0)], r[(0, 1)]]);
    let back = RelativePose::from_eq3(&v).unwrap();
    assert!((back.rotation.matrix() - r).abs().max() < 1e-6);
    assert_eq!(back.translation, rel.translation);
    let mut bad = v;
    bad[10] = f32::NAN;
    assert!(RelativePose::from_eq3(&bad).is_err());
}

#[test]
fn reset_returns_to_the_identity() {
    let truth = descent(3, 30.0, 40.0);
    let mut acc = PoseAccumulator::new();
    acc.push(&RelativePose::between(&truth[0], &truth[1]));
    assert!(acc.pose().translation.vector.norm() > 0.01);
    acc.reset();
    assert_eq!(acc.pose(), Isometry3::identity());
    assert_eq!(acc.steps(), 0);
}
