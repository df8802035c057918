//! The paper's PANGU modality (§3.1–3.2, Table 4): a flash LiDAR frame as its **range,
//! slope and elevation** images instead of depth projections. The images are made here from
//! the points, so the modality runs on any flash point cloud, recorded or simulated, and the
//! dataset exports them through this code (one implementation for training and flight).
//!
//! Each scan is first organized on the sensor's own pinhole grid by the refinement's
//! [`grid::build_counted`] (each cell keeps its nearest return; its unit normal comes from
//! the grid neighbours, central differences, one-sided at an edge or a hole). Then, per cell
//! with a return `p` at range `r = |p|`, as §3.1 defines them:
//!
//! * **range**: `r`, the distance from the emitter to the point;
//! * **slope**: the angle between the surface normal `n` and the pulse direction
//!   `p / r`: `atan2(|n × p|, |n · p|)`; none where the cell has no normal;
//! * **elevation**: "identical to the slope except that [it] is of the LiDAR beam inside the
//!   emitter": the beam's angle off the boresight (optical z), `atan2(√(p_x² + p_y²), p_z)`.
//!
//! # Grey levels
//!
//! The paper converts its colour-coded images to grey levels. Here every value is positive
//! (at least `f32::MIN_POSITIVE`; slope and elevation in `(0, 1]`, the range about 1 when
//! range-scaled), and an empty pixel holds exactly 0 as in the depth modality:
//!
//! * range: `r / s`, with `s` the pair's scale of the normalization (1 in `Metric`), so that
//!   a range-scaled model sees the boresight translation as `t_z / s`;
//! * slope: `1 − slope / 90°` (1 where the beam meets the surface head-on);
//! * elevation: `1 − elevation / e_max`, with `e_max` the elevation of the grid's corner
//!   (1 on the boresight).
//!
//! # Size and stacking
//!
//! The sensor's `rows × cols` cells are binned to the planes' `H × W` by the mean of each
//! block of `(rows / H) × (cols / W)` cells, per image over the cells that have a value
//! ("resized", §3.1). The frame image stacks range in rows `0..H`, slope in `H..2H` and
//! elevation in `2H..3H`, where the depth modality has XY, XZ and YZ, and the pair is
//! I_{k-1} above I_k: the `paper-rse` preset's 768 × 64 input is H = 128, W = 64.
//!
//! Cost: two passes over the points (the second counts them) and two over the sensor's
//! cells (the organized scan), then one over the cells per image made, whatever the data.
//! No allocation: the organized scan lives in the projector's storage
//! ([`ProjectionConfig::scratch_len`]), where the engine's refiner copies it from instead of
//! organizing the same points again (`Projector::organized`).

use super::config::{Modality, ProjectionConfig};
use super::kernel::FrameStats;
use crate::error::Error;
use crate::refine::grid::{self, Planes, SensorGrid};

/// Degrees per radian.
const DEG: f32 = 180.0 / core::f32::consts::PI;

/// The flash LiDAR's grid of an `rse` configuration.
pub(crate) fn sensor_of(cfg: &ProjectionConfig) -> Result<SensorGrid, Error> {
    match cfg.modality {
        Modality::Rse { sensor } => Ok(sensor),
        Modality::Depth => Err(Error::InvalidConfig),
    }
}

/// Organizes `points` (already cut to capacity) on the sensor grid into `scratch`
/// ([`ProjectionConfig::scratch_len`] floats). The stats count the points: `used` landed
/// on the grid, `outside_window` were finite and fell off it (or lay behind the sensor);
/// `plane_hits` are left for [`images`].
pub(crate) fn organize(
    cfg: &ProjectionConfig,
    points: &[[f32; 3]],
    scratch: &mut [f32],
) -> Result<FrameStats, Error> {
    let sensor = sensor_of(cfg)?;
    if scratch.len() != cfg.scratch_len() {
        return Err(Error::BufferSize);
    }
    let counts = grid::build_counted(&sensor, points, scratch, None);
    let sat = |v: usize| u32::try_from(v).unwrap_or(u32::MAX);
    Ok(FrameStats {
        used: sat(counts.landed),
        non_finite: sat(counts.non_finite),
        outside_window: sat(points
            .len()
            .saturating_sub(counts.landed + counts.non_finite)),
        ..FrameStats::default()
    })
}

/// The elevation of the grid's corner off the boresight, radians (`e_max` of the grey
/// levels).
fn corner_elevation(sensor: &SensorGrid) -> f32 {
    match *sensor {
        SensorGrid::Pinhole {
            width,
            height,
            focal,
        } => {
            let x = 0.5 * f32::from(width) / focal[0];
            let y = 0.5 * f32::from(height) / focal[1];
            libm::atanf(libm::sqrtf(x * x + y * y))
        }
        // Not an `rse` grid (the configuration refuses it); any positive value.
        SensorGrid::Spinning { .. } => core::f32::consts::FRAC_PI_2,
    }
}

/// A grey level: `v`, at least the smallest positive float (an image value is never 0).
#[inline(always)]
fn grey(v: f32) -> f32 {
    if v > f32::MIN_POSITIVE {
        v
    } else {
        f32::MIN_POSITIVE
    }
}

/// The distance of `p` from the boresight and its range (the one computation of the range
/// image, shared by [`cell_rse`] and [`rescaled`]); `None` at the origin.
#[inline(always)]
fn lateral_and_range(p: [f32; 3]) -> Option<(f32, f32)> {
    let lateral = libm::sqrtf(p[0] * p[0] + p[1] * p[1]);
    let r = libm::sqrtf(lateral * lateral + p[2] * p[2]);
    (r > 0.0).then_some((lateral, r))
}

/// The range (m), slope (°) and elevation (°) of the cell `i` of an organized scan: `None`
/// where it is empty; a NaN slope where it has no normal.
#[inline(always)]
pub fn cell_rse(planes: &Planes<'_>, i: usize) -> Option<[f32; 3]> {
    let p = planes.point(i)?;
    let (lateral, r) = lateral_and_range(p)?;
    // Both angles through atan2 of their sine and cosine parts, which keeps them exact near
    // 0 (acos loses half the digits there). A NaN normal (none) gives a NaN slope.
    let n = planes.normal(i);
    let along = libm::fabsf(n[0] * p[0] + n[1] * p[1] + n[2] * p[2]);
    let across = [
        n[1] * p[2] - n[2] * p[1],
        n[2] * p[0] - n[0] * p[2],
        n[0] * p[1] - n[1] * p[0],
    ];
    let across = libm::sqrtf(across[0] * across[0] + across[1] * across[1] + across[2] * across[2]);
    let slope = libm::atan2f(across, along) * DEG;
    Some([r, slope, libm::atan2f(lateral, p[2]) * DEG])
}

/// Writes the frame image (`3·H·W` floats: range, slope, elevation) of the organized scan in
/// `scratch`, normalized by `scale`, into `image`, and sets `stats.plane_hits` to the pixels
/// of each image that hold a value. The image is cleared first.
pub(crate) fn images(
    cfg: &ProjectionConfig,
    scratch: &[f32],
    scale: f32,
    image: &mut [f32],
    stats: &mut FrameStats,
) -> Result<(), Error> {
    let sensor = sensor_of(cfg)?;
    if image.len() != cfg.frame_len() || scratch.len() != cfg.scratch_len() {
        return Err(Error::BufferSize);
    }
    image.fill(0.0);
    let (rows, cols) = sensor.dims();
    let (h, w) = (cfg.plane_h, cfg.plane_w);
    let (bin_r, bin_c) = (rows / h, cols / w);
    let planes = Planes::new(scratch, sensor.cells());
    let (range_img, rest) = image
        .split_at_mut_checked(cfg.plane_len())
        .ok_or(Error::BufferSize)?;
    let (slope_img, elevation_img) = rest
        .split_at_mut_checked(cfg.plane_len())
        .ok_or(Error::BufferSize)?;
    let inv_scale = 1.0 / scale;
    let inv_e_max = 1.0 / (corner_elevation(&sensor) * DEG);
    let mut hits = [0u32; 3];
    for br in 0..h {
        for bc in 0..w {
            // Sums and counts of the block's values: range, slope, elevation.
            let (mut sum, mut count) = ([0.0f32; 3], [0u32; 3]);
            for r in br * bin_r..(br + 1) * bin_r {
                for c in bc * bin_c..(bc + 1) * bin_c {
                    let Some([range, slope, elevation]) = cell_rse(&planes, r * cols + c) else {
                        continue;
                    };
                    sum[0] += range * inv_scale;
                    count[0] += 1;
                    if !slope.is_nan() {
                        sum[1] += 1.0 - slope * (1.0 / 90.0);
                        count[1] += 1;
                    }
                    sum[2] += 1.0 - elevation * inv_e_max;
                    count[2] += 1;
                }
            }
            let o = br * w + bc;
            for (k, img) in [&mut *range_img, &mut *slope_img, &mut *elevation_img]
                .into_iter()
                .enumerate()
            {
                let (Some(&s), Some(&n), Some(px), Some(hit)) =
                    (sum.get(k), count.get(k), img.get_mut(o), hits.get_mut(k))
                else {
                    continue;
                };
                if n > 0 {
                    *px = grey(s / n as f32);
                    *hit += 1;
                }
            }
        }
    }
    stats.plane_hits = hits;
    Ok(())
}

/// [`images`] at another `scale` of the same organized scan, from its image `from` at the
/// first scale: the slope and elevation images do not depend on the scale and are copied;
/// the range image is made again (the same sums in the same order, so the frame is the one
/// [`images`] would make). The projector's second image of a scan (a scale step, or the
/// engine's constant-cost pass) costs a third of the first this way.
pub(crate) fn rescaled(
    cfg: &ProjectionConfig,
    scratch: &[f32],
    scale: f32,
    from: &[f32],
    image: &mut [f32],
    stats: &mut FrameStats,
) -> Result<(), Error> {
    let sensor = sensor_of(cfg)?;
    if image.len() != cfg.frame_len()
        || from.len() != cfg.frame_len()
        || scratch.len() != cfg.scratch_len()
    {
        return Err(Error::BufferSize);
    }
    image.copy_from_slice(from);
    let (rows, cols) = sensor.dims();
    let w = cfg.plane_w;
    let (bin_r, bin_c) = (rows / cfg.plane_h, cols / w);
    let planes = Planes::new(scratch, sensor.cells());
    let range_img = image.get_mut(..cfg.plane_len()).ok_or(Error::BufferSize)?;
    let inv_scale = 1.0 / scale;
    let mut hits = 0u32;
    for (o, px) in range_img.iter_mut().enumerate() {
        let (br, bc) = (o / w, o % w);
        let (mut sum, mut count) = (0.0f32, 0u32);
        for r in br * bin_r..(br + 1) * bin_r {
            for c in bc * bin_c..(bc + 1) * bin_c {
                let Some((_, range)) = planes.point(r * cols + c).and_then(lateral_and_range)
                else {
                    continue;
                };
                sum += range * inv_scale;
                count += 1;
            }
        }
        *px = if count > 0 {
            hits += 1;
            grey(sum / count as f32)
        } else {
            0.0
        };
    }
    // The copied images' hits are their pixels that hold a value.
    let held = |k: usize| {
        image
            .get(k * cfg.plane_len()..(k + 1) * cfg.plane_len())
            .map_or(0, |p| p.iter().filter(|&&v| v > 0.0).count() as u32)
    };
    stats.plane_hits = [hits, held(1), held(2)];
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::profile::Sensor;
    use crate::projection::Normalization;

    fn cfg(h: usize, w: usize) -> ProjectionConfig {
        ProjectionConfig {
            plane_h: h,
            plane_w: w,
            normalization: Normalization::Metric,
            modality: Modality::Rse {
                sensor: Sensor::FlashLunar.grid(),
            },
            ..ProjectionConfig::default()
        }
    }

    /// A flat floor 100 m along the boresight, one point per pixel centre.
    fn floor(tilt: f32) -> std::vec::Vec<[f32; 3]> {
        let SensorGrid::Pinhole { focal, .. } = Sensor::FlashLunar.grid() else {
            return std::vec::Vec::new();
        };
        let mut pts = std::vec::Vec::new();
        for v in 0..128 {
            for u in 0..128 {
                let x = (u as f32 + 0.5 - 64.0) / focal[0];
                let y = (v as f32 + 0.5 - 64.0) / focal[1];
                // The plane z = 100 + tan(tilt) · x.
                let t = 100.0 / (1.0 - libm::tanf(tilt) * x);
                pts.push([x * t, y * t, t]);
            }
        }
        pts
    }

    fn run(cfg: &ProjectionConfig, pts: &[[f32; 3]]) -> (std::vec::Vec<f32>, FrameStats) {
        let mut scratch = std::vec![0.0; cfg.scratch_len()];
        let mut image = std::vec![0.0; cfg.frame_len()];
        let mut stats = organize(cfg, pts, &mut scratch).unwrap();
        images(cfg, &scratch, 1.0, &mut image, &mut stats).unwrap();
        (image, stats)
    }

    #[test]
    fn a_flat_floor_facing_the_sensor_has_the_beam_angle_as_its_slope() {
        let cfg = cfg(128, 128);
        let (image, stats) = run(&cfg, &floor(0.0));
        assert_eq!(stats.used, 128 * 128);
        assert_eq!(stats.plane_hits, [128 * 128; 3]);
        let n = cfg.plane_len();
        for i in 0..n {
            // Facing the boresight, the slope is the beam's own angle: the elevation.
            let slope = 90.0 * (1.0 - image[n + i]);
            let elevation =
                (1.0 - image[2 * n + i]) * corner_elevation(&Sensor::FlashLunar.grid()) * DEG;
            assert!(
                (slope - elevation).abs() < 0.02,
                "{i}: {slope} vs {elevation}"
            );
            assert!(
                image[i] >= 100.0 && image[i] < 103.2,
                "{i}: range {}",
                image[i]
            );
        }
        // The centre beam: elevation near 0 (half a pixel off the axis).
        let centre = 64 * 128 + 64;
        assert!(image[2 * n + centre] > 0.99);
    }

    #[test]
    fn a_tilted_floor_tilts_the_slope_and_not_the_elevation() {
        let cfg = cfg(128, 128);
        let (flat, _) = run(&cfg, &floor(0.0));
        let (tilted, _) = run(&cfg, &floor(0.3));
        let n = cfg.plane_len();
        let centre = 64 * 128 + 64;
        let slope = 90.0 * (1.0 - tilted[n + centre]);
        assert!((slope - 0.3 * DEG).abs() < 0.2, "{slope}");
        // The elevation is the beam's: the same to rounding whatever the surface.
        let worst = flat[2 * n..]
            .iter()
            .zip(&tilted[2 * n..])
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max);
        assert!(worst < 1e-5, "{worst}");
    }

    #[test]
    fn binning_averages_blocks_and_keeps_empty_pixels_zero() {
        let mut pts = floor(0.0);
        // Drop the top-left 2 × 2 block, and one point of the block to its right.
        pts.retain(|p| {
            let grid = Sensor::FlashLunar.grid();
            !matches!(grid.cell(*p), Some((0 | 1, 0 | 1)) | Some((0, 2)))
        });
        pts.push([f32::NAN, 0.0, 1.0]);
        let full = cfg(128, 128);
        let (fine, _) = run(&full, &pts);
        let half = cfg(64, 64);
        let (coarse, stats) = run(&half, &pts);
        assert_eq!(stats.non_finite, 1);
        assert_eq!(stats.used, 128 * 128 - 5);
        assert_eq!(stats.plane_hits, [64 * 64 - 1; 3]);
        for plane in 0..3 {
            let (nf, nc) = (full.plane_len(), half.plane_len());
            assert_eq!(coarse[plane * nc], 0.0);
            // Block (0, 1): fine cells (0, 3), (1, 2), (1, 3).
            let f = |r: usize, c: usize| fine[plane * nf + r * 128 + c];
            let want = (f(0, 3) + f(1, 2) + f(1, 3)) / 3.0;
            assert!(
                (coarse[plane * nc + 1] - want).abs() <= 1e-5 * want,
                "{plane}"
            );
        }
    }

    #[test]
    fn an_image_at_a_second_scale_is_the_one_made_directly() {
        let cfg = ProjectionConfig {
            normalization: Normalization::RangeScaled { hysteresis: 0.05 },
            ..cfg(64, 64)
        };
        let pts = floor(0.2);
        let mut scratch = std::vec![0.0; cfg.scratch_len()];
        let organized = organize(&cfg, &pts, &mut scratch).unwrap();
        let (mut first, mut direct, mut again) = (
            std::vec![0.0; cfg.frame_len()],
            std::vec![0.0; cfg.frame_len()],
            std::vec![0.0; cfg.frame_len()],
        );
        let (mut s1, mut s2, mut s3) = (organized, organized, organized);
        images(&cfg, &scratch, 100.0, &mut first, &mut s1).unwrap();
        images(&cfg, &scratch, 103.7, &mut direct, &mut s2).unwrap();
        rescaled(&cfg, &scratch, 103.7, &first, &mut again, &mut s3).unwrap();
        assert_eq!(direct, again);
        assert_eq!(s2, s3);
        assert_ne!(first[..cfg.plane_len()], direct[..cfg.plane_len()]);
    }

    #[test]
    fn only_a_flash_grid_that_bins_exactly_is_valid() {
        assert!(cfg(64, 64).validate().is_ok());
        assert!(cfg(128, 64).validate().is_ok());
        assert_eq!(cfg(48, 64).validate(), Err(Error::InvalidConfig));
        let spinning = ProjectionConfig {
            modality: Modality::Rse {
                sensor: Sensor::Vlp16Drone.grid(),
            },
            ..cfg(16, 16)
        };
        assert_eq!(spinning.validate(), Err(Error::InvalidConfig));
    }
}
