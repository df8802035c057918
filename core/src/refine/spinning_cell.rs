//! The spinning grid's cell (ring, column) without libm's `atan2f` and `roundf` on the
//! common path (issue #18: two of each per point were a sixth of the drone's refinement).
//!
//! The result is always the exact path's ([`exact`], the formula of [`super::grid`]): a
//! cheap arctangent with a proven error bound gives the bin coordinate, and where that
//! coordinate lies within a margin of a rounding boundary (a half-integer), so that the bound
//! cannot decide the bin, the exact path decides it. The margins are over ten times the worst
//! error of both paths together (the column's f32 round-off near 1,800 columns dominates;
//! hundreds of times for the ring), and at most a few per cent of the points fall back.

use core::f32::consts::{FRAC_PI_2, PI, TAU};
use libm::{atan2f, roundf, sqrtf};

/// The bin margin, bins: the fast path decides only where the coordinate is at least this
/// far from a half-integer, plus [`RELATIVE_MARGIN`] of the coordinate's largest magnitude.
const BIN_MARGIN: f32 = 1.0 / 128.0;

/// f32 round-off grows with the coordinate's magnitude (the column index reaches the column
/// count): 4e-6 is about 34 units in the last place, against the few that either path makes.
const RELATIVE_MARGIN: f32 = 4e-6;

/// `atan t / t` for `t ∈ [0, 1]` as a polynomial in `t²`: Abramowitz and Stegun 4.4.49, whose
/// error on `atan t` is at most 2e-8 (1.4e-8 measured; 1.0e-7 with f32 round-off), written as
/// the nearest f32.
const ATAN_COEFFS: [f32; 9] = [
    1.0,
    -0.333_331_44,
    0.199_935_51,
    -0.142_089,
    0.106_562_64,
    -0.075_289_64,
    0.042_909_615,
    -0.016_165_737,
    0.002_866_225_8,
];

/// `atan t` for `t ∈ [0, 1]` ([`ATAN_COEFFS`]), evaluated by Estrin's scheme (four levels
/// of independent products instead of Horner's chain of nine: the cell is latency-bound),
/// with no branch, so no misprediction on the octant of a point.
#[inline(always)]
fn atan_unit(t: f32) -> f32 {
    let [c0, c1, c2, c3, c4, c5, c6, c7, c8] = ATAN_COEFFS;
    let u = t * t;
    let u2 = u * u;
    let u4 = u2 * u2;
    let low = (c0 + c1 * u) + u2 * (c2 + c3 * u);
    let high = (c4 + c5 * u) + u2 * (c6 + c7 * u);
    t * (low + u4 * (high + u4 * c8))
}

/// `atan2(y, x)` in `[−π, π]` within 1e-6 rad, for finite `x`, `y` not both zero. The
/// octant's corrections are selects.
#[inline(always)]
pub(super) fn atan2_approx(y: f32, x: f32) -> f32 {
    let (ax, ay) = (x.abs(), y.abs());
    let r = atan_unit(ax.min(ay) / ax.max(ay));
    let r = if ay > ax { FRAC_PI_2 - r } else { r };
    let r = if x < 0.0 { PI - r } else { r };
    if y < 0.0 {
        -r
    } else {
        r
    }
}

/// The fast path's decision on coordinate `t` (bin `k` is `[k − ½, k + ½)`): below bin 0
/// (`off`), or `decided` with bin `k` when `t` is clear of a bin boundary by `margin`; neither
/// where the fast path cannot decide. Written without a branch, so that it also serves a
/// vectorized chunk of points ([`super::chunk_cells`]); `k` is meaningless unless `decided`,
/// and the caller range-checks it.
#[derive(Copy, Clone)]
pub(super) struct BinLane {
    pub(super) off: bool,
    pub(super) decided: bool,
    pub(super) k: u32,
}

#[inline(always)]
pub(super) fn clear_bin_lane(t: f32, margin: f32) -> BinLane {
    let u = t + 0.5;
    let off = u < -margin;
    let undecidable = u.is_nan() | (u < margin) | (u >= 16_777_216.0);
    // Where decided, u > 0 and below 2^24: the truncation is the floor, exact through i32.
    let k = u as i32;
    let frac = u - k as f32;
    BinLane {
        off,
        decided: !off & !undecidable & (frac >= margin) & (frac <= 1.0 - margin),
        k: k as u32,
    }
}

/// The constants of the fast path on one grid: bins per radian (divisions off the data's
/// dependency chain, hoisted out of the loops), the ring's offset, and the margins.
pub(super) struct Margins {
    pub(super) rings_per_rad: f32,
    pub(super) ring_offset: f32,
    pub(super) cols_per_rad: f32,
    /// The ring's margin is `ring_base + relative · (|ring_t| + rows)`.
    pub(super) ring_base: f32,
    pub(super) relative: f32,
    pub(super) col_margin: f32,
}

#[inline(always)]
pub(super) fn bin_margins(
    cols_f: f32,
    first_elevation_deg: f32,
    elevation_step_deg: f32,
) -> Margins {
    Margins {
        rings_per_rad: (180.0 / PI) / elevation_step_deg,
        ring_offset: first_elevation_deg / elevation_step_deg,
        cols_per_rad: cols_f / TAU,
        ring_base: BIN_MARGIN,
        relative: RELATIVE_MARGIN,
        col_margin: BIN_MARGIN + RELATIVE_MARGIN * cols_f,
    }
}

/// The (ring, column) of `p` on a spinning grid: the exact formula's result, computed
/// without `atan2f` where the bins are clear (see the module).
#[inline(always)]
pub(super) fn cell(
    p: [f32; 3],
    rows: usize,
    cols: usize,
    first_elevation_deg: f32,
    elevation_step_deg: f32,
) -> Option<(usize, usize)> {
    let [x, y, z] = p;
    let rxy = sqrtf(x * x + y * y);
    if !(rxy > 0.0 && rxy.is_finite() && z.is_finite()) {
        return exact(p, rows, cols, first_elevation_deg, elevation_step_deg);
    }
    let (rows_f, cols_f) = (rows as f32, cols as f32);
    let m = bin_margins(cols_f, first_elevation_deg, elevation_step_deg);
    let ring_t = atan2_approx(z, rxy) * m.rings_per_rad - m.ring_offset;
    let ring_margin = m.ring_base + m.relative * (ring_t.abs() + rows_f);
    let ring = clear_bin_lane(ring_t, ring_margin);
    if ring.off || (ring.decided && ring.k as usize >= rows) {
        return None;
    }
    if !ring.decided {
        return exact(p, rows, cols, first_elevation_deg, elevation_step_deg);
    }
    let a = atan2_approx(y, x);
    let mut col_t = a * m.cols_per_rad;
    if col_t < 0.0 {
        col_t += cols_f;
    }
    let col = clear_bin_lane(col_t, m.col_margin);
    if col.decided {
        // Column `cols` is column 0 (the bin around a full turn).
        let k = col.k as usize;
        let c = if k >= cols { k - cols } else { k };
        return (c < cols).then_some((ring.k as usize, c));
    }
    if col.off {
        return None;
    }
    exact(p, rows, cols, first_elevation_deg, elevation_step_deg)
}

/// The formula of [`super::grid`]: ring `round((e − e_0)/Δe)` of the elevation
/// `e = atan2(z, √(x² + y²))` in degrees, column `round(a/2π · columns) mod columns` of the
/// azimuth `a = atan2(y, x)` taken into `[0, 2π)`. Never inlined: it is the rare path, and
/// inlined at its call sites (the scalar cell's three, the chunk's one) it would swell the
/// refinement's inner loops.
#[inline(never)]
pub(super) fn exact(
    p: [f32; 3],
    rows: usize,
    cols: usize,
    first_elevation_deg: f32,
    elevation_step_deg: f32,
) -> Option<(usize, usize)> {
    let [x, y, z] = p;
    let e = atan2f(z, sqrtf(x * x + y * y)).to_degrees();
    let r = roundf((e - first_elevation_deg) / elevation_step_deg);
    let a = atan2f(y, x);
    let a = if a < 0.0 { a + TAU } else { a };
    let c = roundf(a / TAU * cols as f32);
    let c = if c >= cols as f32 { c - cols as f32 } else { c };
    // NaN and out-of-range coordinates fail these comparisons.
    if r >= 0.0 && r < rows as f32 && c >= 0.0 && c < cols as f32 {
        Some((r as i32 as usize, c as i32 as usize))
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The VLP-16's grid and the HDL-32E's (−30.67° to +10.67°, 1.33° steps).
    const GRIDS: [(usize, usize, f32, f32); 2] =
        [(16, 1800, -15.0, 2.0), (32, 2048, -30.67, 1.333)];

    fn both(p: [f32; 3], g: (usize, usize, f32, f32)) -> [Option<(usize, usize)>; 2] {
        [cell(p, g.0, g.1, g.2, g.3), exact(p, g.0, g.1, g.2, g.3)]
    }

    #[test]
    fn atan2_is_within_its_bound() {
        let mut worst = 0.0f64;
        for i in 0..20_000 {
            let a = -PI + TAU * (i as f32 + 0.37) / 20_000.0;
            let (y, x) = (libm::sinf(a), libm::cosf(a));
            let want = libm::atan2(f64::from(y), f64::from(x));
            worst = worst.max((f64::from(atan2_approx(y, x)) - want).abs());
        }
        assert!(worst < 1e-6, "worst error {worst} rad");
    }

    #[test]
    fn points_on_the_bin_boundaries_fall_back_and_agree() {
        // Azimuths and elevations on every boundary, and a few float steps either side.
        for &g in &GRIDS {
            let (rows, cols, e0, de) = g;
            for k in 0..=cols {
                let a = (k as f32 - 0.5) / cols as f32 * TAU;
                for ring in 0..=rows {
                    let e = (e0 + (ring as f32 - 0.5) * de).to_radians();
                    for nudge in [-2.0e-6f32, -1.0e-7, 0.0, 1.0e-7, 2.0e-6] {
                        let (ae, ee) = (a + nudge, e + nudge);
                        let p = [
                            20.0 * libm::cosf(ee) * libm::cosf(ae),
                            20.0 * libm::cosf(ee) * libm::sinf(ae),
                            20.0 * libm::sinf(ee),
                        ];
                        let [fast, want] = both(p, g);
                        assert_eq!(fast, want, "{p:?} on grid {g:?}");
                    }
                }
            }
        }
    }

    #[test]
    fn special_points_agree() {
        let g = GRIDS[0];
        for p in [
            [0.0, 0.0, 0.0],
            [0.0, 0.0, 5.0],
            [-0.0, 0.0, -5.0],
            [1.0, -0.0, 0.0],
            [-1.0, 0.0, 0.0],
            [-1.0, -0.0, 0.0],
            [f32::NAN, 1.0, 1.0],
            [f32::INFINITY, 1.0, 1.0],
            [1.0, 1.0, f32::NEG_INFINITY],
            [3.0e38, 3.0e38, 1.0],
            [1.0e-30, 1.0e-30, 1.0e-31],
        ] {
            let [fast, want] = both(p, g);
            assert_eq!(fast, want, "{p:?}");
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(20_000))]
        #[test]
        fn the_fast_cell_is_the_exact_cell(
            x in -80.0f32..80.0,
            y in -80.0f32..80.0,
            z in -40.0f32..40.0,
            g in 0usize..2,
        ) {
            let [fast, want] = both([x, y, z], GRIDS[g]);
            prop_assert_eq!(fast, want);
        }
    }
}
