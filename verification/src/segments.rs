//! The KITTI odometry benchmark's segment error (Geiger et al. 2012, the devkit's
//! `evaluate_odometry.cpp`): for every 10th frame as a start and each segment length L, the
//! first frame whose ground-truth path distance from the start exceeds L ends the segment;
//! the error is `E = (P_first⁻¹ P_last)⁻¹ (Q_first⁻¹ Q_last)` of the estimate P and ground
//! truth Q, scored as `|t(E)| / L` and `angle(E) / L`, then averaged over all segments.

use crate::accuracy::PoseTrack;
use nalgebra::Isometry3;

/// The devkit's segment lengths, metres.
pub const KITTI_LENGTHS_M: [f64; 8] = [100.0, 200.0, 300.0, 400.0, 500.0, 600.0, 700.0, 800.0];

/// The devkit's step between start frames.
pub const KITTI_STEP_FRAMES: usize = 10;

/// The mean segment error.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SegmentError {
    /// Segments scored.
    pub segments: usize,
    /// The lengths used, metres.
    pub lengths_m: Vec<f64>,
    /// Mean translation error, % of the segment length.
    pub translation_pct: f64,
    /// Mean rotation error, degrees per metre.
    pub rotation_deg_per_m: f64,
}

/// Path distance from the first pose at each pose (the devkit's `trajectoryDistances`).
fn distances(gt: &PoseTrack) -> Vec<f64> {
    let mut d = Vec::with_capacity(gt.len());
    let mut total = 0.0;
    for (k, p) in gt.poses.iter().enumerate() {
        if k > 0 {
            total += (p.translation.vector - gt.poses[k - 1].translation.vector).norm();
        }
        d.push(total);
    }
    d
}

/// The devkit's `rotationError`: the angle of E from its trace, clamped.
fn angle(e: &Isometry3<f64>) -> f64 {
    let m = e.rotation.to_rotation_matrix();
    let m = m.matrix();
    let d = 0.5 * (m[(0, 0)] + m[(1, 1)] + m[(2, 2)] - 1.0);
    d.clamp(-1.0, 1.0).acos()
}

/// The segment error of associated trajectories over `lengths` (KITTI's by default, see
/// [`segment_error_for`]). `None` when the trajectories differ in length or no segment fits.
pub fn segment_error(est: &PoseTrack, gt: &PoseTrack, lengths: &[f64]) -> Option<SegmentError> {
    if est.len() != gt.len() || est.len() < 2 {
        return None;
    }
    let dist = distances(gt);
    let (mut t_sum, mut r_sum, mut n) = (0.0, 0.0, 0usize);
    for first in (0..gt.len()).step_by(KITTI_STEP_FRAMES) {
        for &len in lengths {
            let Some(last) = (first..gt.len()).find(|&i| dist[i] > dist[first] + len) else {
                continue;
            };
            let dq = gt.poses[first].inverse() * gt.poses[last];
            let dp = est.poses[first].inverse() * est.poses[last];
            let e = dp.inverse() * dq;
            t_sum += e.translation.vector.norm() / len;
            r_sum += angle(&e) / len;
            n += 1;
        }
    }
    (n > 0).then(|| SegmentError {
        segments: n,
        lengths_m: lengths.to_vec(),
        translation_pct: 100.0 * t_sum / n as f64,
        rotation_deg_per_m: (r_sum / n as f64).to_degrees(),
    })
}

/// KITTI's lengths when the ground-truth path is long enough for the shortest (100 m);
/// otherwise the same eight lengths scaled to a path shorter than KITTI's (10 %, 20 %, …,
/// 80 % of its length), so that short drone flights are scored the same way.
pub fn segment_error_for(est: &PoseTrack, gt: &PoseTrack) -> Option<SegmentError> {
    let path = gt.path_length();
    if path > KITTI_LENGTHS_M[0] {
        segment_error(est, gt, &KITTI_LENGTHS_M)
    } else {
        let scaled: Vec<f64> = (1..=8).map(|i| path * i as f64 / 10.0).collect();
        segment_error(est, gt, &scaled)
    }
}
