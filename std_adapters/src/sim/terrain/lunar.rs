//! The procedural lunar terrain: nested DEMs around the landing site at the origin, each
//! with craters (power-law sizes, fresh to degraded), fBm roughness and, on the finest
//! levels, boulders. Seeded: the same seed gives the same bytes.
//!
//! Each finer level starts as a resampling of the level above it, on a grid aligned with
//! the coarser one: bicubic inside (smooth, no slope breaks at coarse cell edges), blended
//! over the outer tenth of its footprint into the coarser bilinear surface, which it equals
//! exactly on its border. It then adds the detail too small for the coarser level, faded
//! out over the same band, so the surface is continuous where the levels meet.

use super::craters::CraterField;
use super::roughness::{Boulders, Roughness};
use super::{Dem, Terrain};
use crate::sim::raycast::Surface;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// One level of the terrain.
#[derive(Clone, Debug, PartialEq)]
pub struct LevelConfig {
    /// Side of the square footprint, metres (centred on the site).
    pub size: f64,
    /// Sample spacing, metres.
    pub spacing: f64,
    /// Craters added on this level.
    pub craters: CraterField,
    /// Roughness added on this level.
    pub roughness: Roughness,
    /// Boulders added on this level, if any.
    pub boulders: Option<Boulders>,
}

/// The lunar terrain: levels coarsest first.
#[derive(Clone, Debug, PartialEq)]
pub struct LunarConfig {
    /// The levels, coarsest first; each footprint inside the previous one.
    pub levels: Vec<LevelConfig>,
}

impl Default for LunarConfig {
    /// A 6 km base at 2 m (the descent from 1200 m, 1–2 km downrange), a 600 m patch at
    /// 25 cm (below ~300 m altitude) and a 64 m patch at 3.125 cm (the last ~30 m).
    fn default() -> Self {
        LunarConfig {
            levels: vec![
                LevelConfig {
                    size: 6000.0,
                    spacing: 2.0,
                    craters: CraterField {
                        d_min: 8.0,
                        d_max: 800.0,
                        exponent: 2.0,
                        per_km2: 900.0,
                    },
                    roughness: Roughness {
                        amplitude: 6.0,
                        wavelength: 1500.0,
                        octaves: 8,
                        hurst: 0.85,
                    },
                    boulders: None,
                },
                LevelConfig {
                    size: 600.0,
                    spacing: 0.25,
                    craters: CraterField {
                        d_min: 1.0,
                        d_max: 8.0,
                        exponent: 2.0,
                        per_km2: 4.0e4,
                    },
                    roughness: Roughness {
                        amplitude: 0.25,
                        wavelength: 12.0,
                        octaves: 5,
                        hurst: 0.85,
                    },
                    boulders: Some(Boulders {
                        d_min: 0.5,
                        d_max: 4.0,
                        exponent: 2.5,
                        per_km2: 400.0,
                    }),
                },
                LevelConfig {
                    size: 64.0,
                    spacing: 0.03125,
                    craters: CraterField {
                        d_min: 0.15,
                        d_max: 1.0,
                        exponent: 2.0,
                        per_km2: 1.0e6,
                    },
                    roughness: Roughness {
                        amplitude: 0.03,
                        wavelength: 1.5,
                        octaves: 4,
                        hurst: 0.85,
                    },
                    boulders: Some(Boulders {
                        d_min: 0.1,
                        d_max: 0.5,
                        exponent: 2.5,
                        per_km2: 2.0e4,
                    }),
                },
            ],
        }
    }
}

impl LunarConfig {
    /// Generates the terrain of `seed`.
    pub fn generate(&self, seed: u64) -> Option<Terrain> {
        let mut surfaces: Vec<Surface> = Vec::with_capacity(self.levels.len());
        for (k, level) in self.levels.iter().enumerate() {
            let mut rng = ChaCha8Rng::seed_from_u64(
                seed ^ (0x9e37_79b9_7f4a_7c15u64.wrapping_mul(k as u64 + 1)),
            );
            let n = (level.size / level.spacing).round() as usize + 1;
            let half = level.size / 2.0;
            // Align with the coarser grid, so the resampled surface is the coarser one exactly.
            let origin = match surfaces.last() {
                Some(coarse) => {
                    let c = coarse.dem();
                    let snap = |o: f64, a: f64| a + ((o - a) / c.spacing()).round() * c.spacing();
                    [snap(-half, c.origin()[0]), snap(-half, c.origin()[1])]
                }
                None => [-half, -half],
            };
            let bounds = [
                origin[0],
                origin[0] + level.size,
                origin[1],
                origin[1] + level.size,
            ];
            let fade = edge_fade(bounds, if k == 0 { 0.0 } else { 0.1 * level.size });
            // Inside, the coarser surface is resampled bicubically (no slope breaks at its
            // cell edges); towards the border it blends into the coarser bilinear surface,
            // which it equals exactly on the border.
            let mut dem = match surfaces.last() {
                Some(coarse) => Dem::from_fn(n, n, level.spacing, origin, |x, y| {
                    let c = coarse.dem();
                    let (lin, cubic) = (
                        c.height(x, y).unwrap_or(0.0),
                        c.height_smooth(x, y).unwrap_or(0.0),
                    );
                    let w = fade(x, y);
                    w * cubic + (1.0 - w) * lin
                }),
                None => Dem::new(n, n, level.spacing, origin, vec![0.0; n * n]),
            }
            .ok()?;
            let mut detail = Dem::new(n, n, level.spacing, origin, vec![0.0; n * n]).ok()?;
            for crater in level.craters.sample(dem.bounds(), &mut rng) {
                crater.stamp(&mut detail);
            }
            level
                .roughness
                .apply(&mut detail, rng_u32(&mut rng), |_, _| 1.0);
            if let Some(b) = level.boulders {
                b.apply(&mut detail, &mut rng, |_, _| 1.0);
            }
            let nx = dem.nx();
            let spacing = dem.spacing();
            for (idx, (z, d)) in dem
                .heights_mut()
                .iter_mut()
                .zip(detail.heights())
                .enumerate()
            {
                let (x, y) = (
                    origin[0] + (idx % nx) as f64 * spacing,
                    origin[1] + (idx / nx) as f64 * spacing,
                );
                *z += (fade(x, y) * *d as f64) as f32;
            }
            surfaces.push(Surface::new(dem));
        }
        Terrain::new(surfaces)
    }
}

fn rng_u32(rng: &mut ChaCha8Rng) -> u32 {
    rand::RngExt::random(rng)
}

/// 1 inside, falling smoothly to 0 over `width` at the edges of `bounds` (1 everywhere if
/// `width` is 0).
pub(crate) fn edge_fade([x0, x1, y0, y1]: [f64; 4], width: f64) -> impl Fn(f64, f64) -> f64 {
    move |x, y| {
        if width <= 0.0 {
            return 1.0;
        }
        let d = (x - x0).min(x1 - x).min(y - y0).min(y1 - y).max(0.0);
        let t = (d / width).min(1.0);
        t * t * (3.0 - 2.0 * t)
    }
}
