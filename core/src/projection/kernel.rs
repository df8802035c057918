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

/// Points per chunk of [`project_points`]: the per-point arithmetic runs over a chunk in
/// plain loops over fixed-size arrays, which the compiler vectorizes; the z-buffer writes,
/// which scatter, follow one by one.
const CHUNK: usize = 16;

/// One chunk's per-point results for the three planes (XY, XZ, YZ): the pixel index, its
/// value and whether the point landed there.
struct Splats {
    index: [[u32; CHUNK]; 3],
    value: [[f32; CHUNK]; 3],
    hit: [[bool; CHUNK]; 3],
}

/// The constants of one pass, from the configuration and the scale.
#[derive(Copy, Clone)]
struct Window {
    /// `q_f / s`.
    k: f32,
    /// `q_f · c`.
    offset: [f32; 3],
    /// H/2, W/2, D/2.
    half: [f32; 3],
    /// D.
    depth: f32,
    /// 1/D.
    inv_depth: f32,
    /// D − 1.
    last_depth: i32,
    /// H − 1 as f32 (exact).
    last_row: f32,
    /// W − 1 as f32 (exact).
    last_col: f32,
    /// W.
    width: u32,
}

impl Window {
    fn new(cfg: &ProjectionConfig, scale: f32) -> Window {
        let (h, w, d) = (
            cfg.plane_h as f32,
            cfg.plane_w as f32,
            cfg.depth_cells as f32,
        );
        Window {
            // g_a = q_f · (p_a / s − c_a) = p_a · k − q_f · c_a   (eq. 4 with the normalization)
            k: cfg.q_f / scale,
            offset: cfg.centre.map(|c| c * cfg.q_f),
            half: [h * 0.5, w * 0.5, d * 0.5],
            depth: d,
            inv_depth: 1.0 / d,
            last_depth: cfg.depth_cells as i32 - 1,
            last_row: cfg.plane_h.saturating_sub(1) as f32,
            last_col: cfg.plane_w.saturating_sub(1) as f32,
            // Validated: W ≤ MAX_PLANE_SIDE.
            width: u32::try_from(cfg.plane_w).unwrap_or(u32::MAX),
        }
    }

    /// The splats of up to [`CHUNK`] points (lanes past `points.len()` do not land).
    /// Every lane computes every plane's index and value; out of the window they are
    /// meaningless and masked by `hit`. Indices are below `H · W ≤ 4096²`, so the
    /// wrapping arithmetic never wraps where a lane landed.
    #[inline(always)]
    fn splats<const QUANTIZE: bool>(&self, points: &[[f32; 3]], out: &mut Splats) {
        let (mut gxs, mut gys, mut gzs) = ([f32::NAN; CHUNK], [f32::NAN; CHUNK], [f32::NAN; CHUNK]);
        let [ox, oy, oz] = self.offset;
        for (((&[x, y, z], gx), gy), gz) in points
            .iter()
            .zip(gxs.iter_mut())
            .zip(gys.iter_mut())
            .zip(gzs.iter_mut())
        {
            (*gx, *gy, *gz) = (x * self.k - ox, y * self.k - oy, z * self.k - oz);
        }
        let [half_h, half_w, half_d] = self.half;
        let [ixy, ixz, iyz] = &mut out.index;
        let [vxy, vxz, vyz] = &mut out.value;
        let [hxy, hxz, hyz] = &mut out.hit;
        let lanes = gxs
            .iter()
            .zip(&gys)
            .zip(&gzs)
            .zip(ixy.iter_mut().zip(ixz.iter_mut()).zip(iyz.iter_mut()))
            .zip(vxy.iter_mut().zip(vxz.iter_mut()).zip(vyz.iter_mut()))
            .zip(hxy.iter_mut().zip(hxz.iter_mut()).zip(hyz.iter_mut()));
        for (((((gx, gy), gz), ((ixy, ixz), iyz)), ((vxy, vxz), vyz)), ((hxy, hxz), hyz)) in lanes {
            let (gx, gy, gz) = (*gx, *gy, *gz);
            // Window test on the centred coordinates, |g| < N/2: one compare per axis and
            // role. NaN and ±∞ fail every test (and so do the lanes past the chunk's end).
            let (ax, ay, az) = (gx.abs(), gy.abs(), gz.abs());
            let (row_x, row_y) = (ax < half_h, ay < half_h);
            let (col_y, col_z) = (ay < half_w, az < half_w);
            // eq. 5, the roles of the table in `config`: rows x, x, y; columns y, z, z;
            // depth z, y, x for the planes XY, XZ, YZ.
            *hxy = row_x & col_y & (az < half_d);
            *hxz = row_x & col_z & (ay < half_d);
            *hyz = row_y & col_z & (ax < half_d);
            let rx = cell(gx + half_h, self.last_row).wrapping_mul(self.width);
            let ry = cell(gy + half_h, self.last_row).wrapping_mul(self.width);
            let cy = cell(gy + half_w, self.last_col);
            let cz = cell(gz + half_w, self.last_col);
            *ixy = rx.wrapping_add(cy);
            *ixz = rx.wrapping_add(cz);
            *iyz = ry.wrapping_add(cz);
            *vxy = self.value::<QUANTIZE>(gz + half_d);
            *vxz = self.value::<QUANTIZE>(gy + half_d);
            *vyz = self.value::<QUANTIZE>(gx + half_d);
        }
    }

    /// Pixel value of a point `d` cells behind the near face (`0 ≤ d ≤ D`): `(D − d_q) / D`,
    /// with `d_q = ⌊d⌋` when `QUANTIZE` (eq. 4 applied to the depth too) and `d_q = d`
    /// otherwise. Always > 0, also where f32 rounding puts `d` exactly on the far face, so
    /// that a point that landed can never look like an empty pixel.
    #[inline(always)]
    fn value<const QUANTIZE: bool>(&self, d: f32) -> f32 {
        if QUANTIZE {
            let dq = (d as i32).clamp(0, self.last_depth) as f32;
            (self.depth - dq) * self.inv_depth
        } else {
            // A select, not `f32::max` (whose NaN handling costs; `d` is finite where it
            // is used).
            let v = (self.depth - d) * self.inv_depth;
            if v > f32::MIN_POSITIVE {
                v
            } else {
                f32::MIN_POSITIVE
            }
        }
    }
}

/// ⌊v⌋ as an index for `0 ≤ v ≤ n`, clamped to `[0, n − 1]`: `N/2 + g` can round up to
/// exactly `n` when `|g|` is just below `N/2`. `v` is never negative where the point landed
/// (the window test passed: `g > −N/2`, and rounding keeps the sum at or above 0), so the
/// clamp is `min(v, n − 1)`, a select (`last` is `n − 1` as f32, exact), and the floor is
/// the truncating conversion. Elsewhere (NaN, negative) the result is meaningless and
/// masked. (A conversion-free floor, `(v + 2²³) − 2²³` corrected by one, took fewer
/// instructions but more time here: it was tried in issue #18 and dropped.)
#[inline(always)]
fn cell(v: f32, last: f32) -> u32 {
    let v = if v < last { v } else { last };
    v as i32 as u32
}

/// Z-buffer: the largest value (nearest to the near face) wins. Empty pixels are 0 and
/// every point value is > 0.
#[inline(always)]
fn splat(plane: &mut [f32], index: u32, value: f32) {
    if let Some(px) = plane.get_mut(index as usize) {
        // A select, not `f32::max` (whose NaN handling costs; both values are finite here).
        *px = if value > *px { value } else { *px };
    }
}

/// The loop of [`project_frame`], specialized on depth quantization: per chunk of
/// [`CHUNK`] points, the splats ([`Window::splats`]), then the z-buffer writes point by
/// point, so the image is the same as the formula's one point at a time.
fn project_points<const QUANTIZE: bool>(
    cfg: &ProjectionConfig,
    points: &[[f32; 3]],
    scale: f32,
    mut planes: [&mut [f32]; 3],
) -> FrameStats {
    let window = Window::new(cfg, scale);
    let mut stats = FrameStats::default();
    let mut splats = Splats {
        index: [[0; CHUNK]; 3],
        value: [[0.0; CHUNK]; 3],
        hit: [[false; CHUNK]; 3],
    };
    for chunk in points.chunks(CHUNK) {
        window.splats::<QUANTIZE>(chunk, &mut splats);
        // Point by point, the three planes' writes together: three independent z-buffer
        // chains in flight (a plane alone makes one chain of read-modify-writes, as
        // neighbouring points often share a pixel).
        let [xy, xz, yz] = &mut planes;
        let [hxy, hxz, hyz] = &splats.hit;
        let [ixy, ixz, iyz] = &splats.index;
        let [vxy, vxz, vyz] = &splats.value;
        let lanes = hxy
            .iter()
            .zip(hxz)
            .zip(hyz)
            .zip(ixy.iter().zip(ixz).zip(iyz))
            .zip(vxy.iter().zip(vxz).zip(vyz))
            .take(chunk.len());
        for ((((&h0, &h1), &h2), ((&i0, &i1), &i2)), ((&v0, &v1), &v2)) in lanes {
            if h0 {
                splat(xy, i0, v0);
            }
            if h1 {
                splat(xz, i1, v1);
            }
            if h2 {
                splat(yz, i2, v2);
            }
        }
        // At most CHUNK per plane: the lanes' sums cannot overflow.
        for (hits, count) in splats.hit.iter().zip(stats.plane_hits.iter_mut()) {
            let landed = hits.iter().fold(0u8, |n, &h| n.wrapping_add(u8::from(h)));
            *count += u32::from(landed);
        }
        // The points that landed in no plane: not finite, or outside every window.
        let [hxy, hxz, hyz] = &splats.hit;
        for (&[x, y, z], ((a, b), c)) in chunk.iter().zip(hxy.iter().zip(hxz).zip(hyz)) {
            if *a | *b | *c {
                stats.used += 1;
            } else if x.is_finite() & y.is_finite() & z.is_finite() {
                stats.outside_window += 1;
            } else {
                stats.non_finite += 1;
            }
        }
    }
    stats
}

#[cfg(test)]
mod tests {
    //! The chunked kernel against eq. 4–5 written point by point (the kernel before it was
    //! chunked): the same images bit for bit, and the same counts.
    use super::*;
    use crate::projection::config::Normalization;
    use proptest::prelude::*;

    /// eq. 4–5 point by point: window test, cell, value, z-buffer.
    fn reference(
        cfg: &ProjectionConfig,
        points: &[[f32; 3]],
        scale: f32,
    ) -> ([f32; 3 * 64], FrameStats) {
        let mut image = [0.0f32; 3 * 64];
        let mut stats = FrameStats::default();
        let (h, w, d) = (
            cfg.plane_h as f32,
            cfg.plane_w as f32,
            cfg.depth_cells as f32,
        );
        let k = cfg.q_f / scale;
        let o = cfg.centre.map(|c| c * cfg.q_f);
        let floor_cell = |v: f32, n: usize| (v.floor() as usize).min(n - 1);
        let value = |dd: f32| {
            let dq = if cfg.quantize_depth {
                (dd.floor() as usize).min(cfg.depth_cells - 1) as f32
            } else {
                dd
            };
            ((d - dq) * (1.0 / d)).max(f32::MIN_POSITIVE)
        };
        for &[x, y, z] in points {
            let g = [x * k - o[0], y * k - o[1], z * k - o[2]];
            // rows, columns, depth of XY, XZ, YZ.
            let roles = [(0, 1, 2), (0, 2, 1), (1, 2, 0)];
            let mut landed = false;
            for (plane, &(r, c, dd)) in roles.iter().enumerate() {
                let (gr, gc, gd) = (g[r], g[c], g[dd]);
                if gr.abs() < h / 2.0 && gc.abs() < w / 2.0 && gd.abs() < d / 2.0 {
                    landed = true;
                    stats.plane_hits[plane] += 1;
                    let i = floor_cell(gr + h / 2.0, cfg.plane_h) * cfg.plane_w
                        + floor_cell(gc + w / 2.0, cfg.plane_w);
                    let px = &mut image[plane * 64 + i];
                    *px = px.max(value(gd + d / 2.0));
                }
            }
            if landed {
                stats.used += 1;
            } else if [x, y, z].iter().all(|v| v.is_finite()) {
                stats.outside_window += 1;
            } else {
                stats.non_finite += 1;
            }
        }
        (image, stats)
    }

    fn coord() -> impl Strategy<Value = f32> {
        prop_oneof![
            8 => -5.0f32..5.0,
            1 => Just(f32::NAN),
            1 => Just(f32::INFINITY),
            // On cell boundaries and window faces (with q_f 2 and scale 1).
            4 => (-10i32..=10).prop_map(|v| v as f32 * 0.5),
        ]
    }

    proptest! {
        #[test]
        fn chunked_kernel_equals_the_formula(
            points in proptest::collection::vec([coord(), coord(), coord()], 0..70),
            quantize_depth in any::<bool>(),
            scale in prop_oneof![Just(1.0f32), 0.5f32..2.0],
            centre in prop_oneof![Just([0.0f32; 3]), [-1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0]],
        ) {
            let cfg = ProjectionConfig {
                plane_h: 8,
                plane_w: 8,
                depth_cells: 6,
                q_f: 2.0,
                centre,
                normalization: Normalization::Metric,
                quantize_depth,
                ..ProjectionConfig::default()
            };
            let mut image = [0.0f32; 3 * 64];
            let stats = project_frame(&cfg, &points, scale, &mut image).unwrap();
            let (want, want_stats) = reference(&cfg, &points, scale);
            prop_assert_eq!(stats, want_stats);
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<std::vec::Vec<_>>();
            prop_assert_eq!(bits(&image), bits(&want));
        }
    }
}
