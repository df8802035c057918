//! Whether the uncertainty an estimate reports is the uncertainty it has (issue #32): every
//! frame's error, axis by axis, over the standard deviation the health word gave with it,
//! `z = error / σ`. A calibrated σ gives |z| < 1 on about 68 % of frames, |z| < 3 on about
//! 99.7 %, and a mean z² near 1; the six-axis NEES (`Σ z²` over the axes, the reported axes
//! taken as independent: the health word carries no cross terms) then follows χ²(6), mean 6,
//! under its 95 % quantile on 95 % of frames.
//!
//! The error is in the estimate's output frame L(k+1) (eq. 1's R and T map a point of L(k)
//! into it), over the rotation vector and the translation, as `refine_axis_sigma` is:
//! `R_est = Exp(δ) R_true` (δ in radians) and `T_est − T_true` (metres).
//!
//! Only trusted estimates with six finite, positive sigmas are scored (what a navigation
//! filter would take); the others are counted.

use lidarpose_core::health::{Health, HEALTH_UNTRUSTED};
use nalgebra::{Isometry3, Rotation3, UnitQuaternion};

/// The axes of the error and of `refine_axis_sigma`, in order.
pub const AXES: [&str; 6] = ["rx", "ry", "rz", "tx", "ty", "tz"];

/// The 95 % quantile of χ²(6).
pub const CHI2_6_95: f64 = 12.591_587;

/// The error of the relative pose from `est_k` to `est_k1` (`W_T_L` of two consecutive
/// scans) against the true one from `gt_k` to `gt_k1`: `[δ, T_est − T_true]` in L(k+1), with
/// `R_est = Exp(δ) R_true`.
pub fn frame_error(
    est_k: &Isometry3<f64>,
    est_k1: &Isometry3<f64>,
    gt_k: &Isometry3<f64>,
    gt_k1: &Isometry3<f64>,
) -> [f64; 6] {
    // [R | T] = W_T_L(k+1)⁻¹ · W_T_L(k), in f64 (`RelativePose::between` is f32).
    let est = est_k1.inverse() * est_k;
    let gt = gt_k1.inverse() * gt_k;
    let delta: UnitQuaternion<f64> = est.rotation * gt.rotation.inverse();
    let d = Rotation3::from(delta).scaled_axis();
    let t = est.translation.vector - gt.translation.vector;
    [d.x, d.y, d.z, t.x, t.y, t.z]
}

/// The six sigmas of `health` when its estimate is scored: trusted, with six finite,
/// positive sigmas.
pub fn scored_sigma(health: &Health) -> Option<[f64; 6]> {
    let sigma = health.refine_axis_sigma.map(f64::from);
    let scored =
        health.flags & HEALTH_UNTRUSTED == 0 && sigma.iter().all(|s| s.is_finite() && *s > 0.0);
    scored.then_some(sigma)
}

/// Additive counts of the z scores of one estimator's frames, so that runs merge by adding
/// ([`CalibrationCounts::merge`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CalibrationCounts {
    /// Estimates with a true relative pose to compare with (every frame after the first
    /// whose predecessor was estimated too).
    pub estimates: usize,
    /// Of them, flagged untrusted.
    pub untrusted: usize,
    /// Of the trusted ones, those without six finite, positive sigmas (not scored).
    pub no_sigma: usize,
    /// The trusted estimates scored.
    pub scored: usize,
    /// Per axis, scored frames with |z| < 1.
    pub within_1: [usize; 6],
    /// Per axis, scored frames with |z| < 3.
    pub within_3: [usize; 6],
    /// Per axis, the sum of z².
    pub sum_z2: [f64; 6],
    /// Per axis, the sum of the squared error (rad², m²).
    pub sum_error2: [f64; 6],
    /// Per axis, the sum of σ².
    pub sum_sigma2: [f64; 6],
    /// The sum of the six-axis NEES.
    pub sum_nees: f64,
    /// Scored frames whose NEES is under χ²(6)'s 95 % quantile.
    pub nees_within_95: usize,
}

impl CalibrationCounts {
    /// Adds one estimate: its `error` ([`frame_error`]) and the health word it came with.
    pub fn add(&mut self, error: &[f64; 6], health: &Health) {
        self.estimates += 1;
        if health.flags & HEALTH_UNTRUSTED != 0 {
            self.untrusted += 1;
            return;
        }
        let Some(sigma) = scored_sigma(health) else {
            self.no_sigma += 1;
            return;
        };
        self.scored += 1;
        let mut nees = 0.0;
        for i in 0..6 {
            let z = error[i] / sigma[i];
            self.within_1[i] += usize::from(z.abs() < 1.0);
            self.within_3[i] += usize::from(z.abs() < 3.0);
            self.sum_z2[i] += z * z;
            self.sum_error2[i] += error[i] * error[i];
            self.sum_sigma2[i] += sigma[i] * sigma[i];
            nees += z * z;
        }
        self.sum_nees += nees;
        self.nees_within_95 += usize::from(nees < CHI2_6_95);
    }

    /// `self` and `other` together.
    pub fn merge(&mut self, other: &CalibrationCounts) {
        self.estimates += other.estimates;
        self.untrusted += other.untrusted;
        self.no_sigma += other.no_sigma;
        self.scored += other.scored;
        self.sum_nees += other.sum_nees;
        self.nees_within_95 += other.nees_within_95;
        for i in 0..6 {
            self.within_1[i] += other.within_1[i];
            self.within_3[i] += other.within_3[i];
            self.sum_z2[i] += other.sum_z2[i];
            self.sum_error2[i] += other.sum_error2[i];
            self.sum_sigma2[i] += other.sum_sigma2[i];
        }
    }

    /// The shares and means (NaN where nothing was scored).
    pub fn summary(&self) -> Calibration {
        let n = self.scored as f64;
        let share = |c: usize| c as f64 / n;
        Calibration {
            estimates: self.estimates,
            trusted_share: (self.estimates - self.untrusted) as f64 / self.estimates as f64,
            no_sigma: self.no_sigma,
            scored: self.scored,
            within_1: self.within_1.map(share),
            within_3: self.within_3.map(share),
            mean_z2: self.sum_z2.map(|s| s / n),
            rms_error: self.sum_error2.map(|s| (s / n).sqrt()),
            rms_sigma: self.sum_sigma2.map(|s| (s / n).sqrt()),
            mean_nees: self.sum_nees / n,
            nees_within_95: share(self.nees_within_95),
        }
    }
}

/// The calibration of one estimator over some frames ([`CalibrationCounts::summary`]).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Calibration {
    /// Estimates compared.
    pub estimates: usize,
    /// Share of them not flagged untrusted.
    pub trusted_share: f64,
    /// Trusted estimates without six finite, positive sigmas (not scored).
    pub no_sigma: usize,
    /// Trusted estimates with six sigmas, scored.
    pub scored: usize,
    /// Per axis, the share with |z| < 1 (calibrated: 0.683).
    pub within_1: [f64; 6],
    /// Per axis, the share with |z| < 3 (calibrated: 0.997).
    pub within_3: [f64; 6],
    /// Per axis, the mean z² (calibrated: 1).
    pub mean_z2: [f64; 6],
    /// Per axis, the RMS error (rad, m).
    pub rms_error: [f64; 6],
    /// Per axis, the RMS of the reported σ (rad, m).
    pub rms_sigma: [f64; 6],
    /// The mean six-axis NEES (calibrated: 6).
    pub mean_nees: f64,
    /// The share under χ²(6)'s 95 % quantile (calibrated: 0.95).
    pub nees_within_95: f64,
}

/// The scored frames of one estimator's track `est` (with the health word of each pose,
/// `None` where it has none) against ground truth `gt`: each pose is matched to the truth
/// at its frame index, and compared with the pose before it when that is the previous frame.
/// Returns each such estimate's error ([`frame_error`]) and health word.
pub fn track_errors(
    est: &[Isometry3<f64>],
    frames: &[(usize, Option<Health>)],
    gt: &[Isometry3<f64>],
) -> Vec<([f64; 6], Health)> {
    let mut out = Vec::new();
    for (i, (&(k1, health), pose)) in frames.iter().zip(est).enumerate().skip(1) {
        let (Some(health), Some(&(k, _))) = (health, frames.get(i - 1)) else {
            continue;
        };
        if k + 1 != k1 {
            continue;
        }
        let (Some(gt_k), Some(gt_k1), Some(est_k)) = (gt.get(k), gt.get(k1), est.get(i - 1)) else {
            continue;
        };
        out.push((frame_error(est_k, pose, gt_k, gt_k1), health));
    }
    out
}

/// The calibration counts of [`track_errors`].
pub fn track_counts(
    est: &[Isometry3<f64>],
    frames: &[(usize, Option<Health>)],
    gt: &[Isometry3<f64>],
) -> CalibrationCounts {
    let mut c = CalibrationCounts::default();
    for (error, health) in track_errors(est, frames, gt) {
        c.add(&error, &health);
    }
    c
}

/// The Markdown of the calibration of `rows` (`(scenario, row label, calibration)`): one
/// line per row (trusted share, NEES), then one per row and axis (z shares, mean z², RMS
/// error and RMS σ; rotations in degrees, translations in millimetres).
pub fn markdown(rows: &[(&str, &str, &Calibration)]) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Each trusted estimate's error over the sigma its health word gave, axis by axis \
         (`z = error / refine_axis_sigma`, the error in the output frame: `R_est = Exp(δ) \
         R_true`, `T_est − T_true`). Calibrated: |z| < 1 on 68.3 %, |z| < 3 on 99.7 %, mean \
         z² 1; the NEES (Σ z², the axes taken as independent) mean 6, under χ²(6)'s 95 % \
         quantile on 95 %. Estimates without six sigmas (the network's rows: only the \
         refinement reports them) are counted, not scored.\n"
    );
    let _ = writeln!(
        s,
        "| scenario | model | estimates | trusted | trusted without sigmas | scored | mean NEES | NEES < 12.59 |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
    for (scenario, label, c) in rows {
        let nees = if c.scored > 0 {
            format!("{:.1} | {:.1} %", c.mean_nees, 100.0 * c.nees_within_95)
        } else {
            "– | –".into()
        };
        let _ = writeln!(
            s,
            "| {scenario} | {label} | {} | {:.1} % | {} | {} | {nees} |",
            c.estimates,
            100.0 * c.trusted_share,
            c.no_sigma,
            c.scored,
        );
    }
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "| scenario | model | axis | \\|z\\| < 1 | \\|z\\| < 3 | mean z² | RMS error | RMS σ |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
    for (scenario, label, c) in rows.iter().filter(|(_, _, c)| c.scored > 0) {
        for (i, axis) in AXES.iter().enumerate() {
            let (scale, unit) = if i < 3 {
                (180.0 / std::f64::consts::PI, "°")
            } else {
                (1e3, "mm")
            };
            let _ = writeln!(
                s,
                "| {scenario} | {label} | {axis} | {:.1} % | {:.1} % | {:.2} | {:.4} {unit} | {:.4} {unit} |",
                100.0 * c.within_1[i],
                100.0 * c.within_3[i],
                c.mean_z2[i],
                scale * c.rms_error[i],
                scale * c.rms_sigma[i]
            );
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Translation3, Vector3};

    fn pose(r: [f64; 3], t: [f64; 3]) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(t[0], t[1], t[2]),
            UnitQuaternion::from_scaled_axis(Vector3::from(r)),
        )
    }

    fn trusted(sigma: [f32; 6]) -> Health {
        Health {
            refine_axis_sigma: sigma,
            ..Health::default()
        }
    }

    #[test]
    fn the_error_is_the_left_perturbation_and_the_translation_difference_in_the_newer_frame() {
        let gt_k = pose([0.1, -0.2, 0.3], [1.0, 2.0, 3.0]);
        let gt_k1 = gt_k * pose([0.01, 0.02, -0.03], [0.5, -0.1, 0.2]);
        let truth = gt_k1.inverse() * gt_k;
        // An estimate whose relative pose is Exp(δ) R_true, T_true + e.
        let delta = [1e-3, -2e-3, 5e-4];
        let e = [0.01, -0.02, 0.03];
        let est_rel = Isometry3::from_parts(
            Translation3::from(truth.translation.vector + Vector3::from(e)),
            UnitQuaternion::from_scaled_axis(Vector3::from(delta)) * truth.rotation,
        );
        let est_k = pose([0.0, 0.0, 0.0], [0.0, 0.0, 0.0]);
        let est_k1 = est_k * est_rel.inverse();
        let got = frame_error(&est_k, &est_k1, &gt_k, &gt_k1);
        let want = [delta[0], delta[1], delta[2], e[0], e[1], e[2]];
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() < 1e-12, "{got:?} against {want:?}");
        }
    }

    #[test]
    fn counts_score_trusted_frames_with_sigmas_and_merge_by_adding() {
        let mut c = CalibrationCounts::default();
        let sigma = [0.1, 0.1, 0.1, 1.0, 1.0, 1.0];
        c.add(&[0.05, 0.2, 0.4, 0.5, 2.0, 4.0], &trusted(sigma));
        c.add(
            &[0.0; 6],
            &Health {
                flags: HEALTH_UNTRUSTED,
                ..trusted(sigma)
            },
        );
        c.add(&[0.0; 6], &trusted([f32::NAN; 6]));
        assert_eq!(
            (c.estimates, c.untrusted, c.no_sigma, c.scored),
            (3, 1, 1, 1)
        );
        assert_eq!(c.within_1, [1, 0, 0, 1, 0, 0]);
        assert_eq!(c.within_3, [1, 1, 0, 1, 1, 0]);
        let z2 = [0.25, 4.0, 16.0, 0.25, 4.0, 16.0];
        // The sigmas are f32: 0.1 is 0.1 to 1.5e-9 relative.
        for (s, w) in c.sum_z2.iter().zip(z2) {
            assert!((s - w).abs() < 1e-6 * w, "{s} against {w}");
        }
        assert!((c.sum_nees - 40.5).abs() < 1e-6);
        assert_eq!(c.nees_within_95, 0);
        let mut twice = c;
        twice.merge(&c);
        let s = twice.summary();
        assert_eq!((s.estimates, s.scored), (6, 2));
        assert!((s.mean_z2[2] - 16.0).abs() < 1e-6 && (s.mean_nees - 40.5).abs() < 1e-6);
        assert!((s.trusted_share - 4.0 / 6.0).abs() < 1e-12);
    }

    #[test]
    fn gaussian_errors_with_their_true_sigma_score_as_calibrated() {
        // Errors drawn with the sigma they report: the z shares land on the normal's.
        let sigma = [2e-4, 3e-4, 1e-3, 5e-3, 1e-2, 2e-3];
        let mut c = CalibrationCounts::default();
        let mut seed = 12345u64;
        let mut normal = || {
            // Box–Muller over a 64-bit LCG.
            let mut u = || {
                seed = seed
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                ((seed >> 11) as f64 + 0.5) / (1u64 << 53) as f64
            };
            let (a, b) = (u(), u());
            (-2.0 * a.ln()).sqrt() * (std::f64::consts::TAU * b).cos()
        };
        for _ in 0..20_000 {
            let e: [f64; 6] = core::array::from_fn(|i| normal() * sigma[i]);
            c.add(&e, &trusted(sigma.map(|s| s as f32)));
        }
        let s = c.summary();
        for i in 0..6 {
            assert!((s.within_1[i] - 0.683).abs() < 0.015, "{s:?}");
            assert!((s.within_3[i] - 0.997).abs() < 0.003, "{s:?}");
            assert!((s.mean_z2[i] - 1.0).abs() < 0.05, "{s:?}");
        }
        assert!((s.mean_nees - 6.0).abs() < 0.15 && (s.nees_within_95 - 0.95).abs() < 0.01);
    }

    #[test]
    fn a_track_is_scored_on_consecutive_frames_only() {
        let gt: Vec<Isometry3<f64>> = (0..5)
            .map(|k| pose([0.0, 0.0, 0.01 * k as f64], [k as f64, 0.0, 0.0]))
            .collect();
        // Frame 2 refused: frames 0, 1, 3, 4 estimated (exactly), so 1 and 4 are scored.
        let est = vec![gt[0], gt[1], gt[3], gt[4]];
        let h = Some(trusted([1e-3; 6]));
        let frames = vec![(0, h), (1, h), (3, h), (4, h)];
        let c = track_counts(&est, &frames, &gt);
        assert_eq!((c.estimates, c.scored), (2, 2));
        assert!(c.sum_z2.iter().all(|z| *z < 1e-12));
    }
}
