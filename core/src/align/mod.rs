//! The direct alignment of the boresight plane pair (issue #4, moved out of the ONNX graph in
//! issue #18): the flight networks' geometric front end, a Lucas–Kanade fit of the newer
//! boresight depth map against the older one (Baker & Matthews 2004):
//!
//! ```text
//! n(p) ≈ a(p − u − δ) + c + α·X + β·Y        (+ the boresight turn γ, linearized)
//! ```
//!
//! with `u` the accumulated shift of the older map in pixels, `(c, α, β)` the depth offset and
//! ramps, `X, Y` the centred pixel coordinates. It runs coarse to fine from `u = 0` over the
//! model's levels (cell size, Gauss–Newton steps). Its nine features ([`FEATURES`]) are the
//! network's `align` input (model contract 2, `DESIGN.md`); training reads the same features,
//! exported through this code by the dataset tool, so training and flight cannot drift apart.
//!
//! The graph it replaces warped by dense banded matrix products, W_r(u_r)·a·W_c(u_c)ᵀ with
//! W(u)[i, j] = max(0, 1 − |i − j − u|). Only two entries of each row of W are not zero, so
//! here the warp is two exact sparse passes ([`warp`]) with the same weights, computed the
//! same way in f32. The normal equations are summed and solved in f64 ([`solve`]).
//!
//! * [`pyramid`]: the masked cell means of each level;
//! * [`warp`]: the bilinear warp of the older map and of its mask;
//! * [`step`]: one Gauss–Newton step (gradient, Jacobian, normal equations, residual);
//! * [`solve`]: the 6 × 6 solve (Jacobi scaling, ridge, Gauss–Jordan).
//!
//! Fixed memory: the caller's storage of [`AlignConfig::storage_len`] floats, nothing
//! allocated, a fixed cost per pair (every level's steps always run).

pub mod pyramid;
pub mod solve;
pub mod step;
pub mod warp;

use crate::error::Error;
use crate::refine::grid::SensorGrid;

/// Features per pair: u_r, u_c (full-resolution pixels), c, α, β, γ, the rms residual of the
/// last fit, the fraction of pixels used, the rms residual of the first (coarsest) fit.
pub const FEATURES: usize = 9;

/// Unknowns of one fit: δ_r, δ_c, c, α, β, γ.
pub const UNKNOWNS: usize = 6;

/// The most pyramid levels a model may ask for.
pub const MAX_LEVELS: usize = 4;

/// The largest cell a level may use, pixels.
pub const MAX_CELL: usize = 16;

/// Float buffers of one plane's size that the alignment keeps.
const BUFFERS: usize = 8;

/// One pyramid level: cells of `cell × cell` pixels, `steps` Gauss–Newton steps.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct Level {
    /// Cell size, pixels (1: full resolution).
    pub cell: usize,
    /// Gauss–Newton steps at this level.
    pub steps: usize,
}

/// What the alignment makes of its plane before the fit (`lidarpose.align_input`).
#[derive(Copy, Clone, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum AlignInput {
    /// `plane`: the plane's values as they are (a depth projection's boresight plane).
    Plane,
    /// `boresight_depth`: the plane is the `rse` modality's range image on this flash
    /// LiDAR's pinhole grid (binned to the plane), and each pixel is first turned into the
    /// boresight depth `z = r · cos e`, with `e` the elevation of the pixel's centre
    /// (issue #21). That map behaves as the depth projection's XY plane, which the model of
    /// the fit assumes: a lateral move shifts it and keeps its values, a boresight move
    /// offsets it, a tilt adds a ramp. The range image does not: its `1 / cos e` bowl stays
    /// with the sensor while the ground moves under it (on the lunar training split the
    /// alignment's linear readout of t_x then failed: normalized MSE 0.67 against the depth
    /// plane's 0.07).
    BoresightDepth {
        /// The flash LiDAR's grid (a pinhole grid whose sides are multiples of the plane's).
        sensor: SensorGrid,
    },
}

/// Which plane is aligned, its size, and the pyramid.
#[derive(Clone, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct AlignConfig {
    /// The boresight plane: 0 XY, 1 XZ, 2 YZ (the order of the stacked frame image; the
    /// range image is plane 0 of the `rse` modality).
    pub plane: usize,
    /// Plane rows, as the projection's `plane_h`.
    pub plane_h: usize,
    /// Plane columns, as the projection's `plane_w`.
    pub plane_w: usize,
    /// Coarse to fine.
    pub levels: heapless::Vec<Level, MAX_LEVELS>,
    /// What is made of the plane before the fit.
    pub input: AlignInput,
}

impl AlignConfig {
    /// A plane in 0..3, planes of at least 3 × 3 cells at every level that divide into
    /// them, between 1 and [`MAX_LEVELS`] levels with 1 to 8 steps, cells up to [`MAX_CELL`].
    pub fn validate(&self) -> Result<(), Error> {
        let levels_ok = !self.levels.is_empty()
            && self.levels.iter().all(|l| {
                (1..=MAX_CELL).contains(&l.cell)
                    && (1..=8).contains(&l.steps)
                    && self.plane_h % l.cell == 0
                    && self.plane_w % l.cell == 0
                    && self.plane_h / l.cell >= 3
                    && self.plane_w / l.cell >= 3
            });
        let input_ok = match self.input {
            AlignInput::Plane => true,
            AlignInput::BoresightDepth { sensor } => {
                let (rows, cols) = sensor.dims();
                matches!(sensor, SensorGrid::Pinhole { .. })
                    && sensor.is_valid()
                    && self.plane_h > 0
                    && self.plane_w > 0
                    && rows % self.plane_h == 0
                    && cols % self.plane_w == 0
            }
        };
        if self.plane < 3 && levels_ok && input_ok && self.plane_h <= 4096 && self.plane_w <= 4096 {
            Ok(())
        } else {
            Err(Error::InvalidConfig)
        }
    }

    /// Floats of storage [`Aligner::new`] needs (two planes more for the boresight depth
    /// maps of [`AlignInput::BoresightDepth`]).
    pub fn storage_len(&self) -> usize {
        let extra = match self.input {
            AlignInput::Plane => 0,
            AlignInput::BoresightDepth { .. } => 2,
        };
        (BUFFERS + extra) * self.plane_h * self.plane_w
    }

    /// The metadata name of the input: `plane` or `boresight_depth`.
    pub const fn input_name(&self) -> &'static str {
        match self.input {
            AlignInput::Plane => "plane",
            AlignInput::BoresightDepth { .. } => "boresight_depth",
        }
    }

    /// Parses the model's `lidarpose.align_levels`, `cell x steps` per level, coarse to
    /// fine, comma-separated (`"4x1,2x1,1x2"`).
    pub fn parse_levels(text: &str) -> Result<heapless::Vec<Level, MAX_LEVELS>, Error> {
        let mut levels = heapless::Vec::new();
        for item in text.split(',') {
            let (cell, steps) = item.trim().split_once('x').ok_or(Error::InvalidConfig)?;
            let cell = cell.trim().parse().map_err(|_| Error::InvalidConfig)?;
            let steps = steps.trim().parse().map_err(|_| Error::InvalidConfig)?;
            levels
                .push(Level { cell, steps })
                .map_err(|_| Error::InvalidConfig)?;
        }
        Ok(levels)
    }
}

/// The alignment over caller storage ([`AlignConfig::storage_len`] floats).
pub struct Aligner<B> {
    cfg: AlignConfig,
    storage: B,
}

impl<B: AsMut<[f32]>> Aligner<B> {
    /// Checks the configuration and the storage's length.
    pub fn new(cfg: AlignConfig, mut storage: B) -> Result<Self, Error> {
        cfg.validate()?;
        if storage.as_mut().len() != cfg.storage_len() {
            return Err(Error::BufferSize);
        }
        Ok(Self { cfg, storage })
    }

    /// The configuration.
    pub fn config(&self) -> &AlignConfig {
        &self.cfg
    }

    /// The features of the pair whose frame images (three stacked planes each, as
    /// [`crate::projection::PairView`] gives them) are `older` and `newer`. A non-finite fit
    /// (which finite images cannot give) is `NonFinite`.
    pub fn features(&mut self, older: &[f32], newer: &[f32]) -> Result<[f32; FEATURES], Error> {
        let (h, w) = (self.cfg.plane_h, self.cfg.plane_w);
        let plane = h * w;
        let range = self.cfg.plane * plane..(self.cfg.plane + 1) * plane;
        let a = older.get(range.clone()).ok_or(Error::BufferSize)?;
        let n = newer.get(range).ok_or(Error::BufferSize)?;
        let storage = self.storage.as_mut();
        let (a, n, storage) = match self.cfg.input {
            AlignInput::Plane => (a, n, storage),
            AlignInput::BoresightDepth { sensor } => {
                let (depth, rest) = storage
                    .split_at_mut_checked(2 * plane)
                    .ok_or(Error::BufferSize)?;
                let (da, dn) = depth.split_at_mut(plane);
                boresight_depth(&sensor, h, w, a, da)?;
                boresight_depth(&sensor, h, w, n, dn)?;
                (&*da, &*dn, rest)
            }
        };
        if storage.len() < BUFFERS * plane {
            return Err(Error::BufferSize);
        }
        let (pooled, rest) = storage.split_at_mut(4 * plane);
        let (pa, rest_p) = pooled.split_at_mut(plane);
        let (pma, rest_p) = rest_p.split_at_mut(plane);
        let (pn, pmn) = rest_p.split_at_mut(plane);
        let mut scratch = warp::Scratch::new(rest, plane)?;
        let mut u = [0.0f32; 2];
        let mut first_rms = None;
        let mut last = None;
        for level in &self.cfg.levels {
            let p = level.cell;
            let (lh, lw) = (h / p, w / p);
            let len = lh * lw;
            let (pa, pma, pn, pmn) = (
                pa.get_mut(..len).ok_or(Error::BufferSize)?,
                pma.get_mut(..len).ok_or(Error::BufferSize)?,
                pn.get_mut(..len).ok_or(Error::BufferSize)?,
                pmn.get_mut(..len).ok_or(Error::BufferSize)?,
            );
            pyramid::masked_pool(a, w, p, pa, pma)?;
            pyramid::masked_pool(n, w, p, pn, pmn)?;
            let older = step::Map {
                value: pa,
                mask: pma,
                rows: lh,
                cols: lw,
            };
            let newer = step::Map {
                value: pn,
                mask: pmn,
                rows: lh,
                cols: lw,
            };
            for _ in 0..level.steps {
                let fit = step::gauss_newton(&older, &newer, u, p, &mut scratch)?;
                first_rms.get_or_insert(fit.rms);
                u = fit.shift;
                last = Some(fit);
            }
        }
        let fit = last.ok_or(Error::InvalidConfig)?;
        let s = fit.solution;
        let out = [
            u[0],
            u[1],
            s[2],
            s[3],
            s[4],
            s[5],
            fit.rms,
            fit.fraction,
            first_rms.unwrap_or(fit.rms),
        ];
        if out.iter().all(|v| v.is_finite()) {
            Ok(out)
        } else {
            Err(Error::NonFinite)
        }
    }
}

/// The boresight depth `z = r · cos e` of a range image `range` (`h × w`, binned from the
/// pinhole grid `sensor`) into `out`: `cos e = 1 / √(1 + x² + y²)` at each pixel's centre,
/// `(x, y)` its direction's tangents. Empty pixels (0) stay 0.
fn boresight_depth(
    sensor: &SensorGrid,
    h: usize,
    w: usize,
    range: &[f32],
    out: &mut [f32],
) -> Result<(), Error> {
    let SensorGrid::Pinhole {
        width,
        height,
        focal,
    } = *sensor
    else {
        return Err(Error::InvalidConfig);
    };
    if range.len() != h * w || out.len() != h * w || h == 0 || w == 0 {
        return Err(Error::BufferSize);
    }
    // A plane pixel spans `width / w` sensor columns and `height / h` rows.
    let (cu, cv) = (f32::from(width) / w as f32, f32::from(height) / h as f32);
    let (half_u, half_v) = (0.5 * f32::from(width), 0.5 * f32::from(height));
    for (r, (src, dst)) in range
        .chunks_exact(w)
        .zip(out.chunks_exact_mut(w))
        .enumerate()
    {
        let y = ((r as f32 + 0.5) * cv - half_v) / focal[1];
        for (c, (s, d)) in src.iter().zip(dst.iter_mut()).enumerate() {
            let x = ((c as f32 + 0.5) * cu - half_u) / focal[0];
            *d = *s / libm::sqrtf(1.0 + x * x + y * y);
        }
    }
    Ok(())
}
