//! evo's absolute and relative pose errors on the translation part (`evo_ape … -r trans_part`
//! and `evo_rpe … -r trans_part --delta 1 --delta_unit f`), with evo's statistics, so that
//! our figures can be checked against the standard tool on the same files.
//!
//! * APE: `e_k = ‖t(S · P_k) − t(Q_k)‖` for the associated estimate P and reference Q, with
//!   S the identity (no alignment) or the Umeyama (1991) least-squares SE(3) or Sim(3)
//!   transform of the estimate's positions onto the reference's.
//! * RPE over 1 frame: `e_k = ‖t((Q_k⁻¹ Q_{k+1})⁻¹ (P_k⁻¹ P_{k+1}))‖` on consecutive pairs,
//!   not aligned.
//! * Statistics as evo computes them: RMSE, mean, median, population std, min, max, SSE.

use crate::accuracy::PoseTrack;
use lidarpose_std::stats::percentile;
use nalgebra::{Isometry3, Matrix3, Point3, Vector3};

/// Alignment of the estimate before APE.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum Alignment {
    /// None.
    None,
    /// Rotation and translation (Umeyama, no scale).
    Se3,
    /// Rotation, translation and scale (Umeyama).
    Sim3,
}

/// evo's statistics of an error series.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Stats {
    /// Root mean square.
    pub rmse: f64,
    /// Mean.
    pub mean: f64,
    /// Median (numpy's: the two middle values interpolated for an even count).
    pub median: f64,
    /// Population standard deviation.
    pub std: f64,
    /// Smallest.
    pub min: f64,
    /// Largest.
    pub max: f64,
    /// Sum of squares.
    pub sse: f64,
}

/// The statistics of `errors` (`None` when empty).
pub fn stats(errors: &[f64]) -> Option<Stats> {
    if errors.is_empty() {
        return None;
    }
    let n = errors.len() as f64;
    let sse: f64 = errors.iter().map(|e| e * e).sum();
    let mean = errors.iter().sum::<f64>() / n;
    let var = errors.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / n;
    let mut sorted = errors.to_vec();
    sorted.sort_by(f64::total_cmp);
    Some(Stats {
        rmse: (sse / n).sqrt(),
        mean,
        median: percentile(errors, 0.5),
        std: var.sqrt(),
        min: sorted[0],
        max: sorted[sorted.len() - 1],
        sse,
    })
}

/// Umeyama's least-squares `(c, R, t)` with `y ≈ c R x + t` (`c = 1` without scale).
pub fn umeyama(
    x: &[Vector3<f64>],
    y: &[Vector3<f64>],
    with_scale: bool,
) -> Option<(f64, Matrix3<f64>, Vector3<f64>)> {
    let n = x.len();
    if n < 3 || y.len() != n {
        return None;
    }
    let nf = n as f64;
    let mx = x.iter().sum::<Vector3<f64>>() / nf;
    let my = y.iter().sum::<Vector3<f64>>() / nf;
    let sigma_x = x.iter().map(|v| (v - mx).norm_squared()).sum::<f64>() / nf;
    let cov = x
        .iter()
        .zip(y)
        .map(|(a, b)| (b - my) * (a - mx).transpose())
        .sum::<Matrix3<f64>>()
        / nf;
    let svd = cov.svd(true, true);
    let (u, v_t) = (svd.u?, svd.v_t?);
    let mut s = Matrix3::identity();
    if u.determinant() * v_t.determinant() < 0.0 {
        s[(2, 2)] = -1.0;
    }
    let r = u * s * v_t;
    let c = if with_scale {
        (Matrix3::from_diagonal(&svd.singular_values) * s).trace() / sigma_x
    } else {
        1.0
    };
    Some((c, r, my - c * r * mx))
}

/// APE on the translation part of associated trajectories.
pub fn ape_translation(est: &PoseTrack, gt: &PoseTrack, alignment: Alignment) -> Option<Stats> {
    if est.len() != gt.len() {
        return None;
    }
    let p: Vec<Vector3<f64>> = est.poses.iter().map(|q| q.translation.vector).collect();
    let q: Vec<Vector3<f64>> = gt.poses.iter().map(|q| q.translation.vector).collect();
    let (c, r, t) = match alignment {
        Alignment::None => (1.0, Matrix3::identity(), Vector3::zeros()),
        Alignment::Se3 => umeyama(&p, &q, false)?,
        Alignment::Sim3 => umeyama(&p, &q, true)?,
    };
    let errors: Vec<f64> = p
        .iter()
        .zip(&q)
        .map(|(a, b)| (c * r * a + t - b).norm())
        .collect();
    stats(&errors)
}

/// RPE over one frame, translation part, consecutive pairs, not aligned.
pub fn rpe_translation_1frame(est: &PoseTrack, gt: &PoseTrack) -> Option<Stats> {
    if est.len() != gt.len() {
        return None;
    }
    let rel = |a: &Isometry3<f64>, b: &Isometry3<f64>| a.inverse() * b;
    let errors: Vec<f64> = (1..est.len())
        .map(|k| {
            let e = rel(&gt.poses[k - 1], &gt.poses[k]).inverse()
                * rel(&est.poses[k - 1], &est.poses[k]);
            (e * Point3::origin()).coords.norm()
        })
        .collect();
    stats(&errors)
}
