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

/// The constants of one plane's grid, in the plane's own float units.
#[derive(Copy, Clone)]
struct Grid {
    h: f32,
    w: f32,
    d: f32,
    w_cells: usize,
    inv_d: f32,
    quantize: bool,
}

impl Grid {
    /// Bins one point into one plane: `r`, `c` are the row and column coordinates and `d`
    /// the depth coordinate, all in cells from the window's corner. Returns whether the
    /// point was inside this plane's window. Z-buffer: the largest value (nearest to the
    /// near face) wins; empty pixels are 0 and every point value is > 0.
    #[inline(always)]
    fn splat(&self, plane: &mut [f32], r: f32, c: f32, d: f32) -> bool {
        // `as usize` truncates, which is ⌊·⌋ here because all three are ≥ 0.
        let inside = r >= 0.0 && r < self.h && c >= 0.0 && c < self.w && d >= 0.0 && d < self.d;
        if !inside {
            return false;
        }
        let idx = (r as usize) * self.w_cells + c as usize;
        let depth = if self.quantize {
            (d as usize) as f32
        } else {
            d
        };
        let value = (self.d - depth) * self.inv_d;
        match plane.get_mut(idx) {
            Some(px) => {
                if value > *px {
                    *px = value;
                }
                true
            }
            None => false,
        }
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

    let grid = Grid {
        h: cfg.plane_h as f32,
        w: cfg.plane_w as f32,
        d: cfg.depth_cells as f32,
        w_cells: cfg.plane_w,
        inv_d: 1.0 / cfg.depth_cells as f32,
        quantize: cfg.quantize_depth,
    };
    // g_a = q_f · (p_a / s − c_a) = p_a · k − q_f · c_a   (eq. 4 with the normalization)
    let k = cfg.q_f / scale;
    let [ox, oy, oz] = cfg.centre.map(|c| c * cfg.q_f);
    let (half_h, half_w, half_d) = (grid.h * 0.5, grid.w * 0.5, grid.d * 0.5);

    let mut stats = FrameStats::default();
    for &[x, y, z] in points {
        if !(x.is_finite() && y.is_finite() && z.is_finite()) {
            stats.non_finite += 1;
            continue;
        }
        let (gx, gy, gz) = (x * k - ox, y * k - oy, z * k - oz);
        // eq. 5: rows/columns/depth per plane, see the table in `config`.
        let in_xy = grid.splat(xy, gx + half_h, gy + half_w, gz + half_d);
        let in_xz = grid.splat(xz, gx + half_h, gz + half_w, gy + half_d);
        let in_yz = grid.splat(yz, gy + half_h, gz + half_w, gx + half_d);
        stats.plane_hits[0] += u32::from(in_xy);
        stats.plane_hits[1] += u32::from(in_xz);
        stats.plane_hits[2] += u32::from(in_yz);
        if in_xy || in_xz || in_yz {
            stats.used += 1;
        } else {
            stats.outside_window += 1;
        }
    }
    Ok(stats)
}
