//! A per-profile calibration of the reported sigmas, fitted on the validation split only
//! (issue #32, "a final per-profile calibration fitted on validation"): per axis,
//! `σ² = a · σ_H² + b`, where σ_H is the refinement's `refine_axis_sigma` and `b` a floor of
//! what the registration's noise does not see (the network's error on the axes the
//! refinement left alone, the neighbouring samples' correlation). `a` and `b` maximize the
//! Gaussian likelihood of the validation errors; the test split is then scored with them, as
//! measured.

use crate::calibration::{scored_sigma, CalibrationCounts};
use lidarpose_core::health::Health;

/// One axis's calibration: `σ² = a · σ_H² + b` (b in rad² or m²).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AxisFit {
    /// The variance scale of the registration's sigma.
    pub a: f64,
    /// The variance floor.
    pub b: f64,
}

impl AxisFit {
    /// The calibrated sigma for the registration's `sigma_h`.
    pub fn sigma(&self, sigma_h: f64) -> f64 {
        (self.a * sigma_h * sigma_h + self.b).sqrt()
    }
}

/// The negative log-likelihood (up to constants and a factor 2) of errors `e` with sigmas
/// `s` under `fit`.
fn nll(samples: &[(f64, f64)], fit: AxisFit) -> f64 {
    samples
        .iter()
        .map(|&(e, s)| {
            let v = fit.a * s * s + fit.b;
            v.ln() + e * e / v
        })
        .sum()
}

/// The maximum-likelihood `(a, b)` of `samples` (error, registration sigma): a grid over
/// `ln a` and `ln b` (b relative to the mean squared error), refined twice around the best
/// point.
pub fn fit_axis(samples: &[(f64, f64)]) -> Option<AxisFit> {
    if samples.len() < 10 {
        return None;
    }
    let mse = samples.iter().map(|(e, _)| e * e).sum::<f64>() / samples.len() as f64;
    if !(mse.is_finite() && mse > 0.0) {
        return None;
    }
    // ln a in [-6, 10], ln(b / mse) in [-16, 2] (b → 0 is a pure scale).
    let (mut la, mut lb) = (2.0, -7.0);
    let (mut wa, mut wb) = (8.0, 9.0);
    let mut best = f64::INFINITY;
    for _ in 0..4 {
        let (ca, cb) = (la, lb);
        for i in 0..=40 {
            for j in 0..=40 {
                let ta = ca + wa * (f64::from(i) / 20.0 - 1.0);
                let tb = cb + wb * (f64::from(j) / 20.0 - 1.0);
                let f = nll(
                    samples,
                    AxisFit {
                        a: ta.exp(),
                        b: mse * tb.exp(),
                    },
                );
                if f < best {
                    (best, la, lb) = (f, ta, tb);
                }
            }
        }
        wa /= 8.0;
        wb /= 8.0;
    }
    Some(AxisFit {
        a: la.exp(),
        b: mse * lb.exp(),
    })
}

/// The samples of one axis: the trusted frames with six finite, positive sigmas.
pub fn axis_samples(frames: &[([f64; 6], Health)], axis: usize) -> Vec<(f64, f64)> {
    frames
        .iter()
        .filter_map(|(e, h)| Some((*e.get(axis)?, *scored_sigma(h)?.get(axis)?)))
        .collect()
}

/// The six axes' fits of `frames` (`None` for an axis with too few samples).
pub fn fit(frames: &[([f64; 6], Health)]) -> [Option<AxisFit>; 6] {
    core::array::from_fn(|i| fit_axis(&axis_samples(frames, i)))
}

/// The calibration counts of `frames` with every sigma replaced by its calibrated value
/// (an axis without a fit keeps the registration's).
pub fn counts_with(
    frames: &[([f64; 6], Health)],
    fits: &[Option<AxisFit>; 6],
) -> CalibrationCounts {
    let mut c = CalibrationCounts::default();
    for (e, h) in frames {
        let mut h = *h;
        for (s, f) in h.refine_axis_sigma.iter_mut().zip(fits) {
            if let Some(f) = f {
                *s = f.sigma(f64::from(*s)) as f32;
            }
        }
        c.add(e, &h);
    }
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Errors drawn with `σ² = a σ_H² + b` for sigmas spread over two decades.
    fn draws(a: f64, b: f64, n: usize) -> Vec<(f64, f64)> {
        let mut seed = 99u64;
        let mut u = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        (0..n)
            .map(|_| {
                let s = 1e-3 * 100f64.powf(u());
                let g = (-2.0 * u().ln()).sqrt() * (std::f64::consts::TAU * u()).cos();
                (g * (a * s * s + b).sqrt(), s)
            })
            .collect()
    }

    #[test]
    fn the_fit_recovers_the_scale_and_the_floor_that_drew_the_errors() {
        let got = fit_axis(&draws(4.0, 1e-4, 20_000)).expect("fit");
        assert!((got.a / 4.0 - 1.0).abs() < 0.1, "{got:?}");
        assert!((got.b / 1e-4 - 1.0).abs() < 0.15, "{got:?}");
        // A pure scale: the floor is small against the smallest sample's variance
        // (9 · (1e-3)²), where the likelihood hardly tells it from zero.
        let got = fit_axis(&draws(9.0, 0.0, 20_000)).expect("fit");
        assert!(
            (got.a / 9.0 - 1.0).abs() < 0.1 && got.b < 0.2 * 9e-6,
            "{got:?}"
        );
        assert!(fit_axis(&draws(1.0, 0.0, 5)).is_none());
    }
}
