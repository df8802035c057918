//! One projection pass: quantize (eq. 4), project onto XY/XZ/YZ (eq. 5) and stack (eq. 6)
//! one scan into one frame image. No allocation; the cost is linear in the point count.

use super::config::ProjectionConfig;
use crate::error::Error;

/// Counts of one call. For every call,
/// `used + non_finite + outside_window + over_capacity == input`.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub struct FrameStats {
    /// Points handed in (saturated at `u32::MAX`).
    pub input: u32,
    /// Finite points inside the window of at least one plane.
    pub used: u32,
    /// Points with a NaN or infinite coordinate, dropped.
    pub non_finite: u32,
    /// Finite points inside no plane's window.
    pub outside_window: u32,
    /// Points past the configured capacity (`max_points`), ignored.
    pub over_capacity: u32,
    /// Points that landed in the XY, XZ and YZ plane.
    pub plane_hits: [u32; 3],
}

impl FrameStats {
    /// Counts for a scan of `n` points before any is looked at: only the input and the
    /// capacity overflow are known.
    pub(crate) fn counted(n: usize, max_points: usize) -> FrameStats {
        let sat = |v: usize| u32::try_from(v).unwrap_or(u32::MAX);
        FrameStats {
            input: sat(n),
            over_capacity: sat(n.saturating_sub(max_points)),
            ..FrameStats::default()
        }
    }
}

/// Pixel value of a point `d` cells behind the near face (`0 ≤ d ≤ D`): `(D − d_q) / D`,
/// with `d_q = ⌊d⌋` when `QUANTIZE` (eq. 4 applied to the depth too) and `d_q = d` otherwise.
/// Always > 0, also where f32 rounding puts `d` exactly on the far face, so that a point
/// that landed can never look like an empty pixel.
#[inline(always)]
fn value<const QUANTIZE: bool>(d: f32, depth: f32, inv_depth: f32, last_depth: i32) -> f32 {
    if QUANTIZE {
        let dq = (d as i32).clamp(0, last_depth) as f32;
        (depth - dq) * inv_depth
    } else {
        // A select, not `f32::max` (whose NaN handling costs; `d` is finite here).
        let v = (depth - d) * inv_depth;
        if v > f32::MIN_POSITIVE {
            v
        } else {
            f32::MIN_POSITIVE
        }
    }
}

/// ⌊v⌋ as an index for `0 ≤ v ≤ n`, clamped to `[0, n − 1]`: `N/2 + g` can round up to
/// exactly `n` when `|g|` is just below `N/2`. `v` is never negative (the window test passed:
/// `g > −N/2`, and rounding keeps the sum at or above 0), so the clamp is `min(v, n − 1)`
/// taken before the conversion, as a select (`last` is `n − 1` as f32, exact).
#[inline(always)]
fn cell(v: f32, last: f32) -> usize {
    let v = if v < last { v } else { last };
    v as i32 as usize
}

/// Z-buffer: the largest value (nearest to the near face) wins. Empty pixels are 0 and
/// every point value is > 0.
#[inline(always)]
fn splat(plane: &mut [f32], index: usize, value: f32) {
    if let Some(px) = plane.get_mut(index) {
        // A select, not `f32::max` (whose NaN handling costs; both values are finite here).
        *px = if value > *px { value } else { *px };
    }
}

/// Projects `points` (already cut to capacity) into `image` (`3·H·W` floats), normalized by
/// `scale` (1 in `Metric`). The image is cleared first. `input`/`over_capacity` of the
/// returned stats are left at 0 for the caller to fill.
pub(crate) fn project_frame(
    cfg: &ProjectionConfig,
    points: &[[f32; 3]],
    scale: f32,
    image: &mut [f32],
) -> Result<FrameStats, Error> {
    if image.len() != cfg.frame_len() {
        return Err(Error::BufferSize);
    }
    image.fill(0.0);
    let (xy, rest) = image
        .split_at_mut_checked(cfg.plane_len())
        .ok_or(Error::BufferSize)?;
    let (xz, yz) = rest
        .split_at_mut_checked(cfg.plane_len())
        .ok_or(Error::BufferSize)?;

    let stats = if cfg.quantize_depth {
        project_points::<true>(cfg, points, scale, [xy, xz, yz])
    } else {
        project_points::<false>(cfg, points, scale, [xy, xz, yz])
    };
    Ok(stats)
}

/// The loop of [`project_frame`], specialized on depth quantization.
fn project_points<const QUANTIZE: bool>(
    cfg: &ProjectionConfig,
    points: &[[f32; 3]],
    scale: f32,
    [xy, xz, yz]: [&mut [f32]; 3],
) -> FrameStats {
    let (h, w, d) = (
        cfg.plane_h as f32,
        cfg.plane_w as f32,
        cfg.depth_cells as f32,
    );
    let inv_d = 1.0 / d;
    let (last_row, last_col) = (
        cfg.plane_h.saturating_sub(1) as f32,
        cfg.plane_w.saturating_sub(1) as f32,
    );
    let last_depth = cfg.depth_cells as i32 - 1;
    let w_cells = cfg.plane_w;
    let (half_h, half_w, half_d) = (h * 0.5, w * 0.5, d * 0.5);
    // g_a = q_f · (p_a / s − c_a) = p_a · k − q_f · c_a   (eq. 4 with the normalization)
    let k = cfg.q_f / scale;
    let [ox, oy, oz] = cfg.centre.map(|c| c * cfg.q_f);

    let mut stats = FrameStats::default();
    for &[x, y, z] in points {
        let (gx, gy, gz) = (x * k - ox, y * k - oy, z * k - oz);
        // Window test on the centred coordinates, |g| < N/2: one compare per axis and role.
        // NaN and ±∞ fail every test, so no finite check is needed on this path.
        let (ax, ay, az) = (gx.abs(), gy.abs(), gz.abs());
        let (row_x, row_y) = (ax < half_h, ay < half_h);
        let (col_y, col_z) = (ay < half_w, az < half_w);
        // eq. 5, the roles of the table in `config`: rows x, x, y; columns y, z, z;
        // depth z, y, x for the planes XY, XZ, YZ.
        let in_xy = row_x & col_y & (az < half_d);
        let in_xz = row_x & col_z & (ay < half_d);
        let in_yz = row_y & col_z & (ax < half_d);
        if !(in_xy | in_xz | in_yz) {
            let finite = x.is_finite() & y.is_finite() & z.is_finite();
            stats.non_finite += u32::from(!finite);
            stats.outside_window += u32::from(finite);
            continue;
        }
        stats.used += 1;
        // Rows and columns shared by two planes are converted once, and only where their
        // test passed (elsewhere the value is out of range).
        let rx = if row_x {
            cell(gx + half_h, last_row) * w_cells
        } else {
            0
        };
        let cz = if col_z {
            cell(gz + half_w, last_col)
        } else {
            0
        };
        if in_xy {
            stats.plane_hits[0] += 1;
            let cy = cell(gy + half_w, last_col);
            splat(
                xy,
                rx + cy,
                value::<QUANTIZE>(gz + half_d, d, inv_d, last_depth),
            );
        }
        if in_xz {
            stats.plane_hits[1] += 1;
            splat(
                xz,
                rx + cz,
                value::<QUANTIZE>(gy + half_d, d, inv_d, last_depth),
            );
        }
        if in_yz {
            stats.plane_hits[2] += 1;
            let ry = cell(gy + half_h, last_row) * w_cells;
            splat(
                yz,
                ry + cz,
                value::<QUANTIZE>(gx + half_d, d, inv_d, last_depth),
            );
        }
    }
    stats
}
