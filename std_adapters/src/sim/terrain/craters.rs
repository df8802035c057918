//! Impact craters: a power-law size-frequency distribution and a fresh-to-degraded profile.
//!
//! Size-frequency: the cumulative density above diameter D is `N(>D) = N(>D_min) · (D / D_min)^−b`
//! (lunar small craters: b ≈ 2, near equilibrium), sampled as a Pareto law truncated to
//! `[D_min, D_max]`.
//!
//! Profile, with `r` the distance from the centre over the radius R:
//! * bowl (r < 1): `z = h_rim − (d + h_rim)(1 − r²)`, from `−d` at the centre to the rim height;
//! * ejecta (1 ≤ r < 3): `z = h_rim (r⁻³ − 3⁻³) / (1 − 3⁻³)`, the r⁻³ thickness law, brought
//!   to 0 at 3 R;
//! * fresh craters have `d = 0.2 D`, `h_rim = 0.04 D`; degradation s ∈ [0, 1] (0 fresh)
//!   shallows the bowl to `0.2 D (1 − 0.85 s)`, lowers the rim to `0.04 D (1 − 0.9 s)` and
//!   widens the rim's crest, so old craters are shallow, soft depressions.

use super::Dem;
use rand::{Rng, RngExt};

/// How craters are drawn.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct CraterField {
    /// Smallest diameter, metres.
    pub d_min: f64,
    /// Largest diameter, metres.
    pub d_max: f64,
    /// Cumulative power-law exponent b in `N(>D) ∝ D^−b`.
    pub exponent: f64,
    /// Craters with D ≥ D_min per square kilometre.
    pub per_km2: f64,
}

/// One crater.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Crater {
    /// Centre, terrain frame.
    pub centre: [f64; 2],
    /// Rim-to-rim diameter, metres.
    pub diameter: f64,
    /// 0 fresh … 1 degraded.
    pub degradation: f64,
}

impl CraterField {
    /// Draws the craters of a `[x0, x1] × [y0, y1]` area (centres up to 1.5 D outside it, so
    /// that ejecta reaches in from the edges).
    pub fn sample(&self, bounds: [f64; 4], rng: &mut impl Rng) -> Vec<Crater> {
        let [x0, x1, y0, y1] = bounds;
        let margin = 1.5 * self.d_max.min((x1 - x0).max(y1 - y0));
        let area_km2 = (x1 - x0 + 2.0 * margin) * (y1 - y0 + 2.0 * margin) / 1e6;
        let n = poisson(self.per_km2 * area_km2, rng);
        let tail = (self.d_min / self.d_max).powf(self.exponent);
        (0..n)
            .map(|_| {
                let u: f64 = rng.random();
                let diameter = self.d_min * (1.0 - u * (1.0 - tail)).powf(-1.0 / self.exponent);
                Crater {
                    centre: [
                        rng.random_range(x0 - margin..x1 + margin),
                        rng.random_range(y0 - margin..y1 + margin),
                    ],
                    diameter,
                    // Larger craters are older on average, so more of them are degraded.
                    degradation: rng
                        .random::<f64>()
                        .powf(0.5 + 1.0 / (1.0 + diameter / 50.0)),
                }
            })
            .collect()
    }
}

impl Crater {
    /// Height change at distance `dist` (metres) from the centre.
    pub fn profile(&self, dist: f64) -> f64 {
        let radius = 0.5 * self.diameter;
        let r = dist / radius;
        let s = self.degradation;
        let depth = 0.2 * self.diameter * (1.0 - 0.85 * s);
        let rim = 0.04 * self.diameter * (1.0 - 0.9 * s);
        const TAIL: f64 = 1.0 / 27.0;
        let bowl = |r: f64| rim - (depth + rim) * (1.0 - r * r);
        let ejecta = |r: f64| rim * (r.powi(-3) - TAIL) / (1.0 - TAIL);
        // The crest is rounded over a width growing with degradation.
        let w = 0.05 + 0.3 * s;
        if r >= 3.0 {
            0.0
        } else if (r - 1.0).abs() < w {
            let t = (r - (1.0 - w)) / (2.0 * w);
            let smooth = t * t * (3.0 - 2.0 * t);
            bowl(r.min(1.0)) * (1.0 - smooth) + ejecta(r.max(1.0)) * smooth
        } else if r < 1.0 {
            bowl(r)
        } else {
            ejecta(r)
        }
    }

    /// Adds the crater to `dem`.
    pub fn stamp(&self, dem: &mut Dem) {
        let reach = 1.5 * self.diameter;
        let (h, [ox, oy]) = (dem.spacing(), dem.origin());
        let (nx, ny) = (dem.nx(), dem.ny());
        let range = |c: f64, o: f64, n: usize| {
            let lo = (((c - reach - o) / h).floor().max(0.0) as usize).min(n);
            let hi = (((c + reach - o) / h).ceil().max(0.0) as usize + 1).min(n);
            lo..hi
        };
        let (ri, rj) = (range(self.centre[0], ox, nx), range(self.centre[1], oy, ny));
        let heights = dem.heights_mut();
        for j in rj {
            let dy = oy + j as f64 * h - self.centre[1];
            for i in ri.clone() {
                let dx = ox + i as f64 * h - self.centre[0];
                let dist = (dx * dx + dy * dy).sqrt();
                if dist < reach {
                    heights[j * nx + i] += self.profile(dist) as f32;
                }
            }
        }
    }
}

/// Maximum-likelihood estimate of the cumulative exponent b of a Pareto law truncated at
/// `[d_min, d_max]`, by bisection on the score equation (Aban et al. 2006).
pub fn fit_exponent(diameters: &[f64], d_min: f64, d_max: f64) -> Option<f64> {
    if diameters.len() < 2 {
        return None;
    }
    let n = diameters.len() as f64;
    let mean_log = diameters.iter().map(|d| (d / d_min).ln()).sum::<f64>() / n;
    let ratio = d_min / d_max;
    let lr = ratio.ln();
    // Score: 1/b + ln(ratio)·ratio^b / (1 − ratio^b) − mean ln(D/D_min) = 0, decreasing in b.
    let score = |b: f64| 1.0 / b + lr * ratio.powf(b) / (1.0 - ratio.powf(b)) - mean_log;
    let (mut lo, mut hi) = (1e-3, 20.0);
    if score(lo) < 0.0 || score(hi) > 0.0 {
        return None;
    }
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if score(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(0.5 * (lo + hi))
}

/// A Poisson draw (inversion for small means, normal approximation above 500).
pub(crate) fn poisson(mean: f64, rng: &mut impl Rng) -> usize {
    if mean <= 0.0 {
        return 0;
    }
    if mean > 500.0 {
        let n: f64 = rand_distr::Distribution::sample(&rand_distr::StandardNormal, rng);
        return (mean + n * mean.sqrt()).round().max(0.0) as usize;
    }
    let (mut k, mut p, limit) = (0usize, 1.0f64, (-mean).exp());
    loop {
        p *= rng.random::<f64>();
        if p <= limit {
            return k;
        }
        k += 1;
    }
}
