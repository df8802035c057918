//! A digital elevation model: heights on a regular grid, the surface between samples
//! bilinear. The terrain frame T is x east, y north, z up, metres.

use thiserror::Error;

/// Why a DEM could not be made.
#[derive(Debug, Error, PartialEq)]
pub enum DemError {
    /// Fewer than 2 × 2 samples, or a spacing that is not finite and positive.
    #[error("a DEM needs at least 2 x 2 samples and a finite positive spacing (got {nx} x {ny}, spacing {spacing})")]
    Shape {
        /// Samples along x.
        nx: usize,
        /// Samples along y.
        ny: usize,
        /// Metres between samples.
        spacing: f64,
    },
    /// The height buffer does not hold nx · ny values.
    #[error("expected {expected} heights, got {got}")]
    Length {
        /// nx · ny.
        expected: usize,
        /// What was given.
        got: usize,
    },
    /// A height is NaN or infinite.
    #[error("height {index} is not finite")]
    NonFinite {
        /// Index of the first bad height.
        index: usize,
    },
}

/// Heights `z[j · nx + i]` at `(origin.x + i · spacing, origin.y + j · spacing)`.
#[derive(Clone, Debug, PartialEq)]
pub struct Dem {
    nx: usize,
    ny: usize,
    spacing: f64,
    origin: [f64; 2],
    heights: Vec<f32>,
}

impl Dem {
    /// A DEM from its samples (row-major, x fastest).
    pub fn new(
        nx: usize,
        ny: usize,
        spacing: f64,
        origin: [f64; 2],
        heights: Vec<f32>,
    ) -> Result<Self, DemError> {
        if nx < 2 || ny < 2 || !(spacing.is_finite() && spacing > 0.0) {
            return Err(DemError::Shape { nx, ny, spacing });
        }
        if heights.len() != nx * ny {
            return Err(DemError::Length {
                expected: nx * ny,
                got: heights.len(),
            });
        }
        if let Some(index) = heights.iter().position(|h| !h.is_finite()) {
            return Err(DemError::NonFinite { index });
        }
        Ok(Dem {
            nx,
            ny,
            spacing,
            origin,
            heights,
        })
    }

    /// A DEM whose height at each sample `(x, y)` is `f(x, y)`.
    pub fn from_fn(
        nx: usize,
        ny: usize,
        spacing: f64,
        origin: [f64; 2],
        f: impl Fn(f64, f64) -> f64,
    ) -> Result<Self, DemError> {
        let mut heights = Vec::with_capacity(nx * ny);
        for j in 0..ny {
            for i in 0..nx {
                let (x, y) = (
                    origin[0] + i as f64 * spacing,
                    origin[1] + j as f64 * spacing,
                );
                heights.push(f(x, y) as f32);
            }
        }
        Dem::new(nx, ny, spacing, origin, heights)
    }

    /// Samples along x.
    pub fn nx(&self) -> usize {
        self.nx
    }

    /// Samples along y.
    pub fn ny(&self) -> usize {
        self.ny
    }

    /// Metres between samples.
    pub fn spacing(&self) -> f64 {
        self.spacing
    }

    /// Terrain-frame position of sample (0, 0).
    pub fn origin(&self) -> [f64; 2] {
        self.origin
    }

    /// The samples, row-major.
    pub fn heights(&self) -> &[f32] {
        &self.heights
    }

    /// Mutable samples, for generators that stamp features in place.
    pub fn heights_mut(&mut self) -> &mut [f32] {
        &mut self.heights
    }

    /// `[x_min, x_max, y_min, y_max]`.
    pub fn bounds(&self) -> [f64; 4] {
        let [ox, oy] = self.origin;
        [
            ox,
            ox + (self.nx - 1) as f64 * self.spacing,
            oy,
            oy + (self.ny - 1) as f64 * self.spacing,
        ]
    }

    /// Whether (x, y) lies on the DEM.
    pub fn contains(&self, x: f64, y: f64) -> bool {
        let [x0, x1, y0, y1] = self.bounds();
        x >= x0 && x <= x1 && y >= y0 && y <= y1
    }

    /// Sample (i, j), clamped to the grid.
    pub fn sample(&self, i: usize, j: usize) -> f32 {
        let (i, j) = (i.min(self.nx - 1), j.min(self.ny - 1));
        self.heights[j * self.nx + i]
    }

    /// The four corner heights of cell (i, j): z00, z10, z01, z11.
    pub fn cell(&self, i: usize, j: usize) -> [f64; 4] {
        [
            self.sample(i, j) as f64,
            self.sample(i + 1, j) as f64,
            self.sample(i, j + 1) as f64,
            self.sample(i + 1, j + 1) as f64,
        ]
    }

    /// Cell and the position inside it (u, v ∈ [0, 1]) of (x, y), clamped to the grid.
    fn locate(&self, x: f64, y: f64) -> (usize, usize, f64, f64) {
        let fx = ((x - self.origin[0]) / self.spacing).clamp(0.0, (self.nx - 1) as f64);
        let fy = ((y - self.origin[1]) / self.spacing).clamp(0.0, (self.ny - 1) as f64);
        let i = (fx.floor() as usize).min(self.nx - 2);
        let j = (fy.floor() as usize).min(self.ny - 2);
        (i, j, fx - i as f64, fy - j as f64)
    }

    /// Bilinear height at (x, y), or `None` off the DEM.
    pub fn height(&self, x: f64, y: f64) -> Option<f64> {
        if !self.contains(x, y) {
            return None;
        }
        let (i, j, u, v) = self.locate(x, y);
        let [z00, z10, z01, z11] = self.cell(i, j);
        Some(z00 + (z10 - z00) * u + (z01 - z00) * v + (z00 - z10 - z01 + z11) * u * v)
    }

    /// Catmull–Rom bicubic height at (x, y), or `None` off the DEM: a C¹ interpolant, for
    /// resampling a coarse DEM onto a finer grid without the slope breaks of the bilinear
    /// surface at every coarse cell edge.
    pub fn height_smooth(&self, x: f64, y: f64) -> Option<f64> {
        if !self.contains(x, y) {
            return None;
        }
        let (i, j, u, v) = self.locate(x, y);
        let weights = |t: f64| {
            let (t2, t3) = (t * t, t * t * t);
            [
                0.5 * (-t3 + 2.0 * t2 - t),
                0.5 * (3.0 * t3 - 5.0 * t2 + 2.0),
                0.5 * (-3.0 * t3 + 4.0 * t2 + t),
                0.5 * (t3 - t2),
            ]
        };
        let (wu, wv) = (weights(u), weights(v));
        let at = |di: usize, dj: usize| {
            let ii = (i + di).saturating_sub(1).min(self.nx - 1);
            let jj = (j + dj).saturating_sub(1).min(self.ny - 1);
            self.heights[jj * self.nx + ii] as f64
        };
        let mut z = 0.0;
        for (dj, wy) in wv.iter().enumerate() {
            for (di, wx) in wu.iter().enumerate() {
                z += wx * wy * at(di, dj);
            }
        }
        Some(z)
    }

    /// Upward unit normal of the bilinear surface at (x, y), or `None` off the DEM.
    pub fn normal(&self, x: f64, y: f64) -> Option<[f64; 3]> {
        if !self.contains(x, y) {
            return None;
        }
        let (i, j, u, v) = self.locate(x, y);
        let [z00, z10, z01, z11] = self.cell(i, j);
        let e = z00 - z10 - z01 + z11;
        let dzdx = ((z10 - z00) + e * v) / self.spacing;
        let dzdy = ((z01 - z00) + e * u) / self.spacing;
        let n = (dzdx * dzdx + dzdy * dzdy + 1.0).sqrt();
        Some([-dzdx / n, -dzdy / n, 1.0 / n])
    }
}
