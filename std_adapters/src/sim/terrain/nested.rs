//! Multi-resolution terrain: nested DEMs, each finer one covering part of the one before.
//! Inside a finer level's footprint the surface is that level's; outside, the coarser one's.

use crate::sim::raycast::{Ray, Surface};

/// Nested surfaces, coarsest first; each level lies inside the one before it.
#[derive(Clone, Debug)]
pub struct Terrain {
    levels: Vec<Surface>,
}

impl Terrain {
    /// A terrain from nested surfaces, coarsest first (at least one).
    pub fn new(levels: Vec<Surface>) -> Option<Self> {
        (!levels.is_empty()).then_some(Terrain { levels })
    }

    /// The levels, coarsest first.
    pub fn levels(&self) -> &[Surface] {
        &self.levels
    }

    /// The finest level containing (x, y).
    fn level_at(&self, x: f64, y: f64) -> Option<&Surface> {
        self.levels.iter().rev().find(|s| s.dem().contains(x, y))
    }

    /// Surface height at (x, y), from the finest level there.
    pub fn height(&self, x: f64, y: f64) -> Option<f64> {
        self.level_at(x, y)?.dem().height(x, y)
    }

    /// Upward unit normal at (x, y), from the finest level there.
    pub fn normal(&self, x: f64, y: f64) -> Option<[f64; 3]> {
        self.level_at(x, y)?.dem().normal(x, y)
    }

    /// The first hit of `ray` for t in `[t_min, t_max]`.
    pub fn cast(&self, ray: &Ray, t_min: f64, t_max: f64) -> Option<f64> {
        self.cast_level(0, ray, t_min, t_max)
    }

    /// Casts on level `k` outside level k+1's footprint and recurses inside it, in ray order.
    fn cast_level(&self, k: usize, ray: &Ray, t_min: f64, t_max: f64) -> Option<f64> {
        let here = self.levels.get(k)?;
        let Some(finer) = self.levels.get(k + 1) else {
            return here.cast(ray, t_min, t_max);
        };
        let Some((ta, tb)) = xy_interval(ray, finer.dem().bounds(), t_min, t_max) else {
            return here.cast(ray, t_min, t_max);
        };
        here.cast(ray, t_min, ta)
            .or_else(|| self.cast_level(k + 1, ray, ta, tb))
            .or_else(|| here.cast(ray, tb, t_max))
    }
}

/// The ray's parameter interval over the box `[x0, x1] × [y0, y1]`, within `[t_min, t_max]`.
fn xy_interval(
    ray: &Ray,
    [x0, x1, y0, y1]: [f64; 4],
    t_min: f64,
    t_max: f64,
) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (t_min, t_max);
    for (a, (b0, b1)) in [(x0, x1), (y0, y1)].into_iter().enumerate() {
        let (o, d) = (ray.origin[a], ray.dir[a]);
        if d == 0.0 {
            if o < b0 || o > b1 {
                return None;
            }
        } else {
            let (ta, tb) = ((b0 - o) / d, (b1 - o) / d);
            lo = lo.max(ta.min(tb));
            hi = hi.min(ta.max(tb));
        }
    }
    (lo <= hi).then_some((lo, hi))
}
