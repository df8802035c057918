//! Exact ray–heightfield intersection over a max-mipmap.
//!
//! The surface is the DEM's bilinear interpolant. A ray is walked down a max-mip (each node
//! holds the highest sample under it, Tevs et al. 2008): a node the ray passes entirely above
//! is skipped whole; at the finest level, the ray is intersected with the cell's bilinear
//! patch in closed form (a quadratic in the ray parameter, solved stably), and the root is
//! polished with a Newton step. The hit is bracketed by the cell's entry and exit, so it is
//! the first crossing of the surface along the ray.

use super::terrain::dem::Dem;

/// A ray: origin and unit direction, terrain frame.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Ray {
    /// Origin, metres.
    pub origin: [f64; 3],
    /// Unit direction.
    pub dir: [f64; 3],
}

impl Ray {
    /// The point at parameter `t` (metres along the ray).
    pub fn at(&self, t: f64) -> [f64; 3] {
        [
            self.origin[0] + t * self.dir[0],
            self.origin[1] + t * self.dir[1],
            self.origin[2] + t * self.dir[2],
        ]
    }
}

/// One level of the max-mip: `n[0] × n[1]` nodes of `size` metres.
#[derive(Clone, Debug)]
struct Level {
    n: [usize; 2],
    size: f64,
    max: Vec<f32>,
}

/// A DEM with its max-mip, ready for ray casting.
#[derive(Clone, Debug)]
pub struct Surface {
    dem: Dem,
    levels: Vec<Level>,
    z_min: f64,
}

impl Surface {
    /// Builds the max-mip of `dem` (about a third more memory than the DEM).
    pub fn new(dem: Dem) -> Self {
        let (cx, cy) = (dem.nx() - 1, dem.ny() - 1);
        let mut max = Vec::with_capacity(cx * cy);
        for j in 0..cy {
            for i in 0..cx {
                let c = dem.cell(i, j);
                max.push(c.iter().copied().fold(f64::MIN, f64::max) as f32);
            }
        }
        let mut levels = vec![Level {
            n: [cx, cy],
            size: dem.spacing(),
            max,
        }];
        while let Some(prev) = levels.last() {
            if prev.n == [1, 1] {
                break;
            }
            let n = [prev.n[0].div_ceil(2), prev.n[1].div_ceil(2)];
            let mut max = vec![f32::MIN; n[0] * n[1]];
            for j in 0..prev.n[1] {
                for i in 0..prev.n[0] {
                    let m = &mut max[(j / 2) * n[0] + i / 2];
                    *m = m.max(prev.max[j * prev.n[0] + i]);
                }
            }
            let size = prev.size * 2.0;
            levels.push(Level { n, size, max });
        }
        let z_min = dem.heights().iter().copied().fold(f32::MAX, f32::min) as f64;
        Surface { dem, levels, z_min }
    }

    /// The DEM.
    pub fn dem(&self) -> &Dem {
        &self.dem
    }

    /// Highest sample of the DEM.
    pub fn z_max(&self) -> f64 {
        self.levels.last().map_or(0.0, |l| l.max[0] as f64)
    }

    /// The first intersection of `ray` with the surface for `t` in `[t_min, t_max]`, as the
    /// ray parameter, or `None`: no hit, the ray leaves the DEM first, or it starts (or
    /// enters the DEM's box) below the surface.
    pub fn cast(&self, ray: &Ray, t_min: f64, t_max: f64) -> Option<f64> {
        let (mut t, t_end) = self.clip(ray, t_min, t_max)?;
        // A ray that meets the DEM's box already below the surface came in through its side
        // (from under the terrain): the heightfield has no side walls, so that is no hit.
        let entry = ray.at(t);
        if self
            .dem
            .height(entry[0], entry[1])
            .is_some_and(|z| entry[2] < z)
        {
            return None;
        }
        let top = self.levels.len() - 1;
        let mut level = top;
        let nudge = self.dem.spacing() * 1e-7;
        let origin = self.dem.origin();
        // Each step either descends, or moves t past a node; the cap only guards against
        // a floating-point stall and is never reached by a well-formed ray.
        let cap = 16 * (self.dem.nx() + self.dem.ny()) * (top + 1);
        for _ in 0..cap {
            if t > t_end {
                return None;
            }
            let lv = &self.levels[level];
            let p = ray.at(t);
            let node = |a: usize| {
                let f = ((p[a] - origin[a]) / lv.size).floor();
                (f.max(0.0) as usize).min(lv.n[a] - 1)
            };
            let (ci, cj) = (node(0), node(1));
            let lo = [
                origin[0] + ci as f64 * lv.size,
                origin[1] + cj as f64 * lv.size,
            ];
            let exit = (0..2)
                .map(|a| {
                    let d = ray.dir[a];
                    if d > 0.0 {
                        (lo[a] + lv.size - ray.origin[a]) / d
                    } else if d < 0.0 {
                        (lo[a] - ray.origin[a]) / d
                    } else {
                        f64::INFINITY
                    }
                })
                .fold(t_end, f64::min)
                .max(t);
            let z_ray = (ray.at(t)[2]).min(ray.at(exit)[2]);
            if z_ray > lv.max[cj * lv.n[0] + ci] as f64 {
                t = exit + nudge;
                level = (level + 1).min(top);
                continue;
            }
            if level > 0 {
                level -= 1;
                continue;
            }
            if let Some(hit) = self.cell_hit(ray, ci, cj, t, exit) {
                return Some(hit);
            }
            t = exit + nudge;
        }
        None
    }

    /// The ray's parameter range over the DEM's box (xy bounds, z from the lowest to the
    /// highest sample), within `[t_min, t_max]`.
    fn clip(&self, ray: &Ray, t_min: f64, t_max: f64) -> Option<(f64, f64)> {
        let [x0, x1, y0, y1] = self.dem.bounds();
        let bounds = [[x0, x1], [y0, y1], [self.z_min, self.z_max()]];
        let (mut lo, mut hi) = (t_min, t_max);
        for (a, [b0, b1]) in bounds.iter().enumerate() {
            let (o, d) = (ray.origin[a], ray.dir[a]);
            if d == 0.0 {
                if o < *b0 || o > *b1 {
                    return None;
                }
                continue;
            }
            let (ta, tb) = ((b0 - o) / d, (b1 - o) / d);
            lo = lo.max(ta.min(tb));
            hi = hi.min(ta.max(tb));
        }
        (lo <= hi).then_some((lo, hi))
    }

    /// The first crossing of the bilinear patch of cell (i, j) for t in [ta, tb].
    fn cell_hit(&self, ray: &Ray, i: usize, j: usize, ta: f64, tb: f64) -> Option<f64> {
        let [z00, z10, z01, z11] = self.dem.cell(i, j);
        let h = self.dem.spacing();
        let origin = self.dem.origin();
        let p = ray.at(ta);
        // Local cell coordinates at s = t − ta: u = u0 + s·du, v = v0 + s·dv.
        let (u0, v0) = (
            (p[0] - origin[0]) / h - i as f64,
            (p[1] - origin[1]) / h - j as f64,
        );
        let (du, dv) = (ray.dir[0] / h, ray.dir[1] / h);
        let (b, c, e) = (z10 - z00, z01 - z00, z00 - z10 - z01 + z11);
        // f(s) = ray z − surface z = C + B s + A s²
        let c0 = p[2] - (z00 + b * u0 + c * v0 + e * u0 * v0);
        let b1 = ray.dir[2] - (b * du + c * dv + e * (u0 * dv + v0 * du));
        let a2 = -e * du * dv;
        let len = tb - ta;
        if c0 <= 0.0 {
            // Already at or below the surface on entry: the crossing is at the entry (it
            // lay in the sliver skipped between cells).
            return Some(ta);
        }
        let f = |s: f64| c0 + b1 * s + a2 * s * s;
        let root = if a2.abs() <= 1e-12 * (b1.abs() + c0.abs()) {
            (b1 < 0.0).then(|| -c0 / b1)
        } else {
            let disc = b1 * b1 - 4.0 * a2 * c0;
            if disc < 0.0 {
                None
            } else {
                let q = -0.5 * (b1 + b1.signum() * disc.sqrt());
                let (r1, r2) = (q / a2, if q != 0.0 { c0 / q } else { f64::INFINITY });
                [r1.min(r2), r1.max(r2)]
                    .into_iter()
                    .find(|r| *r >= 0.0 && *r <= len)
            }
        }?;
        if !(0.0..=len).contains(&root) {
            return None;
        }
        // One Newton step on f polishes the root; keep it inside the bracket.
        let df = b1 + 2.0 * a2 * root;
        let polished = if df != 0.0 { root - f(root) / df } else { root };
        Some(ta + polished.clamp(0.0, len))
    }
}
