//! Surface roughness: fractional Brownian motion (fBm) over Perlin noise, and boulders.

use super::craters::poisson;
use super::Dem;
use noise::{Fbm, MultiFractal, NoiseFn, Perlin};
use rand::{Rng, RngExt};

/// fBm roughness: `octaves` of Perlin noise from `wavelength` down, each octave's amplitude
/// `2^−H` of the previous (H the Hurst exponent; lunar surfaces: H ≈ 0.8–0.9).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Roughness {
    /// Standard height scale, metres (the first octave's amplitude).
    pub amplitude: f64,
    /// Longest wavelength, metres.
    pub wavelength: f64,
    /// Octaves.
    pub octaves: usize,
    /// Hurst exponent.
    pub hurst: f64,
}

impl Roughness {
    /// Adds the roughness to `dem`; `weight(x, y)` scales it in place (1 = full).
    pub fn apply(&self, dem: &mut Dem, seed: u32, weight: impl Fn(f64, f64) -> f64) {
        let fbm = Fbm::<Perlin>::new(seed)
            .set_octaves(self.octaves)
            .set_frequency(1.0 / self.wavelength)
            .set_persistence(2f64.powf(-self.hurst))
            .set_lacunarity(2.0);
        let (h, [ox, oy], nx) = (dem.spacing(), dem.origin(), dem.nx());
        for (k, z) in dem.heights_mut().iter_mut().enumerate() {
            let (x, y) = (ox + (k % nx) as f64 * h, oy + (k / nx) as f64 * h);
            let w = weight(x, y);
            if w > 0.0 {
                *z += (self.amplitude * w * fbm.get([x, y])) as f32;
            }
        }
    }
}

/// Boulders: half-ellipsoids with a power-law size distribution (`N(>d) ∝ d^−b`).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Boulders {
    /// Smallest diameter, metres.
    pub d_min: f64,
    /// Largest diameter, metres.
    pub d_max: f64,
    /// Cumulative exponent b.
    pub exponent: f64,
    /// Boulders with d ≥ d_min per square kilometre.
    pub per_km2: f64,
}

impl Boulders {
    /// Places boulders over `dem`, scaled by `weight(x, y)` (0 = none there).
    pub fn apply(&self, dem: &mut Dem, rng: &mut impl Rng, weight: impl Fn(f64, f64) -> f64) {
        let [x0, x1, y0, y1] = dem.bounds();
        let n = poisson(self.per_km2 * (x1 - x0) * (y1 - y0) / 1e6, rng);
        let tail = (self.d_min / self.d_max).powf(self.exponent);
        let (h, [ox, oy], nx, ny) = (dem.spacing(), dem.origin(), dem.nx(), dem.ny());
        for _ in 0..n {
            let u: f64 = rng.random();
            let d = self.d_min * (1.0 - u * (1.0 - tail)).powf(-1.0 / self.exponent);
            let (cx, cy) = (rng.random_range(x0..x1), rng.random_range(y0..y1));
            let w = weight(cx, cy);
            if w <= 0.0 {
                continue;
            }
            let height = d * rng.random_range(0.3..0.6) * w;
            let r = 0.5 * d;
            let i0 = (((cx - r - ox) / h).floor().max(0.0) as usize).min(nx);
            let i1 = (((cx + r - ox) / h).ceil().max(0.0) as usize + 1).min(nx);
            let j0 = (((cy - r - oy) / h).floor().max(0.0) as usize).min(ny);
            let j1 = (((cy + r - oy) / h).ceil().max(0.0) as usize + 1).min(ny);
            let heights = dem.heights_mut();
            for j in j0..j1 {
                for i in i0..i1 {
                    let (dx, dy) = (ox + i as f64 * h - cx, oy + j as f64 * h - cy);
                    let q = 1.0 - (dx * dx + dy * dy) / (r * r);
                    if q > 0.0 {
                        let z = &mut heights[j * nx + i];
                        // A boulder sits on the surface: it raises, never lowers, it.
                        *z += (height * q.sqrt()) as f32;
                    }
                }
            }
        }
    }
}
