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
    /// `orthographic_depth`: the plane is the `rse` modality's range image on this flash
    /// LiDAR's pinhole grid (binned to the plane), and it is first re-projected as the depth
    /// projection's XY plane is made (issue #21): each pixel's return, `r` along its
    /// centre's direction `(x, y, 1) / √(1 + x² + y²)`, is the point `(X, Y, z)`, and the
    /// orthographic map holds `z` at the cell `(Y, X) · q + (H, W) / 2`, with `q = f / z̄`
    /// the plane's focal length over the older frame's mean `z`, so that the frame fills the
    /// plane at its mean depth (each cell looked up in the range image, see
    /// `orthographic_depth`). The fit's model (a lateral move
    /// shifts the map and keeps its values, a boresight move offsets it, a tilt adds a
    /// ramp) holds on that map. It does not on the range image itself: a descent zooms it
    /// (a 7.5 m step at 450 m moves its edge pixels by half a pixel, with no term in the
    /// fit for it), and its `1 / cos e` bowl stays with the sensor while the ground moves.
    /// On the lunar training split the linear readout of the alignment's features (the
    /// normalized MSE `train.py` prints) was 0.66–0.67 for t_x and 0.70–0.76 for the
    /// boresight turn on the range image or on `r · cos e` per pixel, 0.26 and 0.57 on this
    /// map splatted one return per cell, and 0.011 and 0.024 on it looked up (the depth
    /// projection's XY plane: 0.073 and 0.235); models/train/results/rse-modality.md.
    OrthographicDepth {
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
            AlignInput::OrthographicDepth { sensor } => {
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

    /// Floats of storage [`Aligner::new`] needs (three planes more for the orthographic
    /// depth maps of [`AlignInput::OrthographicDepth`] and their per-pixel depth).
    pub fn storage_len(&self) -> usize {
        let extra = match self.input {
            AlignInput::Plane => 0,
            AlignInput::OrthographicDepth { .. } => 3,
        };
        (BUFFERS + extra) * self.plane_h * self.plane_w
    }

    /// The metadata name of the input: `plane` or `orthographic_depth`.
    pub const fn input_name(&self) -> &'static str {
        match self.input {
            AlignInput::Plane => "plane",
            AlignInput::OrthographicDepth { .. } => "orthographic_depth",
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
            AlignInput::OrthographicDepth { sensor } => {
                let (depth, rest) = storage
                    .split_at_mut_checked(3 * plane)
                    .ok_or(Error::BufferSize)?;
                let (da, rest_d) = depth.split_at_mut(plane);
                let (dn, dz) = rest_d.split_at_mut(plane);
                orthographic_depth(&sensor, (h, w), [a, n], [&mut *da, &mut *dn], dz)?;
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

/// The orthographic depth map ([`AlignInput::OrthographicDepth`]) of the range images
/// `older` and `newer` (`h × w`, binned from the pinhole grid `sensor`) into `out_older` and
/// `out_newer`, both at the scale `q = f / z̄` of the older frame's mean boresight depth
/// `z̄`; `scratch` holds the per-pixel depth `z = r cos e` of one frame (`h · w` floats).
///
/// Each orthographic cell `c` (centred coordinates, pixels) is looked up, not splatted (a
/// splat at one return per cell leaves a moiré of holes): the return seen there lies at the
/// image pixel `c · z̄ / z` for its own depth `z`, so `z` is sampled bilinearly at `c`, then
/// at `c · z̄ / z` twice more (a fixed-point iteration: the depth changes slowly across the
/// image). A cell whose sample has no return around it, or falls off the image, is empty (0).
fn orthographic_depth(
    sensor: &SensorGrid,
    (h, w): (usize, usize),
    [older, newer]: [&[f32]; 2],
    [out_older, out_newer]: [&mut [f32]; 2],
    scratch: &mut [f32],
) -> Result<(), Error> {
    let SensorGrid::Pinhole {
        width,
        height,
        focal,
    } = *sensor
    else {
        return Err(Error::InvalidConfig);
    };
    let n = h * w;
    if older.len() != n
        || newer.len() != n
        || out_older.len() != n
        || out_newer.len() != n
        || scratch.len() != n
    {
        return Err(Error::BufferSize);
    }
    // A plane pixel spans `width / w` sensor columns and `height / h` rows.
    let (cu, cv) = (f32::from(width) / w as f32, f32::from(height) / h as f32);
    let (half_w, half_h) = (0.5 * w as f32, 0.5 * h as f32);
    let mut mean_z = None;
    for (src, dst) in [(older, out_older), (newer, out_newer)] {
        // z = r cos e per pixel, cos e = 1 / √(1 + x² + y²) at the pixel's centre.
        let (mut sum, mut count) = (0.0f32, 0u32);
        for (i, (&range, z)) in src.iter().zip(scratch.iter_mut()).enumerate() {
            let x = (((i % w) as f32 + 0.5) * cu - 0.5 * f32::from(width)) / focal[0];
            let y = (((i / w) as f32 + 0.5) * cv - 0.5 * f32::from(height)) / focal[1];
            *z = if range > 0.0 {
                range / libm::sqrtf(1.0 + x * x + y * y)
            } else {
                0.0
            };
            if range > 0.0 {
                sum += *z;
                count += 1;
            }
        }
        // The older frame's mean depth sets the scale of both maps.
        let z_ref = *mean_z.get_or_insert(if count > 0 { sum / count as f32 } else { 0.0 });
        dst.fill(0.0);
        if z_ref <= 0.0 {
            continue;
        }
        for (k, cell) in dst.iter_mut().enumerate() {
            let (cx, cy) = ((k % w) as f32 + 0.5 - half_w, (k / w) as f32 + 0.5 - half_h);
            let mut z = z_ref;
            let mut found = None;
            for _ in 0..3 {
                let ratio = z_ref / z;
                found = bilinear(scratch, (h, w), cy * ratio + half_h, cx * ratio + half_w);
                match found {
                    Some(v) => z = v,
                    None => break,
                }
            }
            *cell = found.unwrap_or(0.0);
        }
    }
    Ok(())
}

/// The bilinear sample of `map` (`h × w`, 0 where empty) at the continuous pixel position
/// (`row`, `col`) (pixel centres at `i + 0.5`), over the neighbours that hold a value, their
/// weights renormalized; `None` where none does or the position is off the map.
fn bilinear(map: &[f32], (h, w): (usize, usize), row: f32, col: f32) -> Option<f32> {
    let (r, c) = (row - 0.5, col - 0.5);
    if !(r > -0.5 && c > -0.5 && r < h as f32 - 0.5 && c < w as f32 - 0.5) {
        return None;
    }
    // ⌊v⌋ for v > −1 (both are over −0.5 here) by truncation, without a floor call.
    let floor = |v: f32| ((v + 1.0) as i32 - 1) as f32;
    let (r0, c0) = (floor(r), floor(c));
    let (fr, fc) = (r - r0, c - c0);
    // The common case: all four neighbours on the map and holding a value.
    if r0 >= 0.0 && c0 >= 0.0 && (r0 as usize) + 1 < h && (c0 as usize) + 1 < w {
        let i = r0 as usize * w + c0 as usize;
        if let (Some(&[v00, v01]), Some(&[v10, v11])) = (
            map.get(i..i + 2)
                .and_then(|p| <&[f32; 2]>::try_from(p).ok()),
            map.get(i + w..i + w + 2)
                .and_then(|p| <&[f32; 2]>::try_from(p).ok()),
        ) {
            if v00 > 0.0 && v01 > 0.0 && v10 > 0.0 && v11 > 0.0 {
                // The sums of the general path below, term by term in its order (the same
                // bits).
                let w = [
                    (1.0 - fr) * (1.0 - fc),
                    (1.0 - fr) * fc,
                    fr * (1.0 - fc),
                    fr * fc,
                ];
                let mut sum = 0.0f32;
                let mut weight = 0.0f32;
                for (wk, v) in w.iter().zip([v00, v01, v10, v11]) {
                    sum += wk * v;
                    weight += wk;
                }
                return (weight > 1e-6).then(|| sum / weight);
            }
        }
    }
    let (mut sum, mut weight) = (0.0f32, 0.0f32);
    for (dr, wr) in [(0i32, 1.0 - fr), (1, fr)] {
        for (dc, wc) in [(0i32, 1.0 - fc), (1, fc)] {
            let (rr, cc) = (r0 as i32 + dr, c0 as i32 + dc);
            if rr < 0 || cc < 0 || rr as usize >= h || cc as usize >= w {
                continue;
            }
            let v = map
                .get(rr as usize * w + cc as usize)
                .copied()
                .unwrap_or(0.0);
            if v > 0.0 {
                sum += wr * wc * v;
                weight += wr * wc;
            }
        }
    }
    (weight > 1e-6).then(|| sum / weight)
}
