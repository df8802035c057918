//! Accuracy of an estimated trajectory against ground truth, with the paper's metrics:
//! T_error (end-point drift over the ground-truth path length, %), e^T (position RMSE, m)
//! and the per-frame roll/pitch/yaw errors of Table 7 (MAE and std, degrees).
//!
//! Poses are `W_T_L(k)` (`lidarpose_core::pose`). Estimate and ground truth are associated
//! by timestamp as evo does (`evo.core.sync.associate_trajectories`): the stamps of the
//! shorter trajectory are matched to the nearest stamp of the longer one, and a match
//! farther than `max_diff` (evo's default 0.01 s) is dropped.

use nalgebra::{Isometry3, Rotation3};

/// A stamped trajectory, seconds and `W_T_L`: what an estimator wrote or ground truth
/// recorded, one pose per scan (the simulator's `Trajectory` is a smooth function of time).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PoseTrack {
    /// Stamps, seconds, increasing.
    pub stamps: Vec<f64>,
    /// Poses, one per stamp.
    pub poses: Vec<Isometry3<f64>>,
}

impl PoseTrack {
    /// Appends one pose.
    pub fn push(&mut self, stamp: f64, pose: Isometry3<f64>) {
        self.stamps.push(stamp);
        self.poses.push(pose);
    }

    /// Poses held.
    pub fn len(&self) -> usize {
        self.poses.len()
    }

    /// Whether it holds no pose.
    pub fn is_empty(&self) -> bool {
        self.poses.is_empty()
    }

    /// Length of the path through the positions, metres.
    pub fn path_length(&self) -> f64 {
        self.poses
            .windows(2)
            .map(|w| (w[1].translation.vector - w[0].translation.vector).norm())
            .sum()
    }
}

impl FromIterator<(f64, Isometry3<f64>)> for PoseTrack {
    /// The track of `(stamp, pose)` pairs, in order (as `read_tum` returns them).
    fn from_iter<I: IntoIterator<Item = (f64, Isometry3<f64>)>>(poses: I) -> Self {
        let mut t = PoseTrack::default();
        for (s, p) in poses {
            t.push(s, p);
        }
        t
    }
}

/// evo's `matching_time_indices`: for each stamp of `a`, the nearest stamp of `b` (the
/// first on ties), kept when within `max_diff`.
pub fn matching_time_indices(a: &[f64], b: &[f64], max_diff: f64) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    for (i, &t) in a.iter().enumerate() {
        let nearest = b.iter().enumerate().map(|(j, &s)| (j, (s - t).abs())).fold(
            None,
            |best: Option<(usize, f64)>, (j, d)| match best {
                Some((_, bd)) if bd <= d => best,
                _ => Some((j, d)),
            },
        );
        if let Some((j, d)) = nearest {
            if d <= max_diff {
                out.push((i, j));
            }
        }
    }
    out
}

/// evo's `associate_trajectories(ref, est)`: the two trajectories cut to their matched
/// poses, in the order of the shorter one (the estimate when they are equally long).
pub fn associate(est: &PoseTrack, gt: &PoseTrack, max_diff: f64) -> (PoseTrack, PoseTrack) {
    // evo: `traj_1` is the reference; the estimate's stamps are matched into it unless the
    // estimate is strictly longer, when the reference's are matched into the estimate.
    let est_longer = est.len() > gt.len();
    let pairs = if est_longer {
        matching_time_indices(&gt.stamps, &est.stamps, max_diff)
            .into_iter()
            .map(|(g, e)| (e, g))
            .collect()
    } else {
        matching_time_indices(&est.stamps, &gt.stamps, max_diff)
    };
    let mut a = PoseTrack::default();
    let mut b = PoseTrack::default();
    for (e, g) in pairs {
        a.push(est.stamps[e], est.poses[e]);
        b.push(gt.stamps[g], gt.poses[g]);
    }
    (a, b)
}

/// The paper's metrics on associated trajectories.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Accuracy {
    /// Poses compared.
    pub poses: usize,
    /// Ground-truth path length, m.
    pub path_length_m: f64,
    /// |p_est(end) − p_gt(end)| / path length, % (the paper's T_error).
    pub t_error_pct: f64,
    /// Position RMSE over all poses, no alignment, m (the paper's e^T; evo's APE
    /// translation RMSE without alignment).
    pub e_t_m: f64,
    /// Mean absolute per-frame roll, pitch, yaw error, degrees (Table 7): the RPY of the
    /// estimated relative rotation minus that of the ground truth's, wrapped to ±180°.
    pub rpy_mae_deg: [f64; 3],
    /// Standard deviation of the same errors, degrees.
    pub rpy_std_deg: [f64; 3],
}

/// Roll, pitch, yaw (intrinsic Z-Y-X, `R = Rz(yaw)·Ry(pitch)·Rx(roll)`, as
/// `lidarpose_core::so3`) of R of eq. 1 between two poses: `[R | T] = W_T_L(k+1)⁻¹ · W_T_L(k)`.
fn relative_rpy(a: &Isometry3<f64>, b: &Isometry3<f64>) -> [f64; 3] {
    let r: Rotation3<f64> = (b.inverse() * a).rotation.to_rotation_matrix();
    let m = r.matrix();
    [
        m[(2, 1)].atan2(m[(2, 2)]),
        (-m[(2, 0)]).atan2(m[(2, 1)].hypot(m[(2, 2)])),
        m[(1, 0)].atan2(m[(0, 0)]),
    ]
}

fn wrap_deg(d: f64) -> f64 {
    (d + 180.0).rem_euclid(360.0) - 180.0
}

/// The per-frame roll, pitch, yaw errors of Table 7, degrees: for each k ≥ 1, the RPY of
/// the estimate's relative rotation from k−1 to k minus the ground truth's, wrapped to ±180°.
/// The trajectories must be associated (the shorter length is used).
pub fn rpy_errors_deg(est: &PoseTrack, gt: &PoseTrack) -> Vec<[f64; 3]> {
    let n = est.len().min(gt.len());
    (1..n)
        .map(|k| {
            let e = relative_rpy(&est.poses[k - 1], &est.poses[k]);
            let g = relative_rpy(&gt.poses[k - 1], &gt.poses[k]);
            [0, 1, 2].map(|i| wrap_deg((e[i] - g[i]).to_degrees()))
        })
        .collect()
}

/// The metrics of `est` against `gt`, which must be associated already (same length, the
/// same frames). `None` when fewer than two poses are given.
pub fn accuracy(est: &PoseTrack, gt: &PoseTrack) -> Option<Accuracy> {
    let n = est.len().min(gt.len());
    if n < 2 || est.len() != gt.len() {
        return None;
    }
    let path = gt.path_length();
    let end = (est.poses[n - 1].translation.vector - gt.poses[n - 1].translation.vector).norm();
    let sq: f64 = est
        .poses
        .iter()
        .zip(&gt.poses)
        .map(|(e, g)| (e.translation.vector - g.translation.vector).norm_squared())
        .sum();
    let errs = rpy_errors_deg(est, gt);
    let m = errs.len() as f64;
    let mae = [0, 1, 2].map(|i| errs.iter().map(|e| e[i].abs()).sum::<f64>() / m);
    let mean = [0, 1, 2].map(|i| errs.iter().map(|e| e[i]).sum::<f64>() / m);
    let std =
        [0, 1, 2].map(|i| (errs.iter().map(|e| (e[i] - mean[i]).powi(2)).sum::<f64>() / m).sqrt());
    Some(Accuracy {
        poses: n,
        path_length_m: path,
        t_error_pct: if path > 0.0 {
            100.0 * end / path
        } else {
            f64::NAN
        },
        e_t_m: (sq / n as f64).sqrt(),
        rpy_mae_deg: mae,
        rpy_std_deg: std,
    })
}
