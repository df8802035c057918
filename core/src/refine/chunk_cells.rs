//! The grid cells of a chunk of points at once (issue #18): the sensor's cell formula in
//! plain loops over fixed-size arrays, with selects for its branches, so that the compiler
//! vectorizes it; a point whose cell the fast arithmetic cannot decide takes the scalar
//! formula. The cells are [`super::grid::SensorGrid::cell`]'s, point for point (a proptest
//! holds them to it): a row and a column per point, the row [`NO_CELL`] off the grid.
//!
//! The chain of one point's cell is long (two divisions on a pinhole; a square root, two
//! divisions and two polynomials on a spinning sensor), and one point at a time the core
//! barely overlaps the next; four lanes of a vector register compute four at once.

use libm::sqrtf;

use super::spinning_cell::{atan2_approx, bin_margins, clear_bin_lane, exact};

/// Points per chunk.
pub(super) const CHUNK: usize = 16;

/// The row of "no cell": the point falls off the grid (or is not finite). Grids have at
/// most 65,535 rows.
pub(super) const NO_CELL: u32 = u32::MAX;

/// The cells of one chunk: rows ([`NO_CELL`] where none) and columns.
pub(super) struct Cells {
    pub(super) row: [u32; CHUNK],
    pub(super) col: [u32; CHUNK],
}

impl Cells {
    pub(super) fn new() -> Cells {
        Cells {
            row: [NO_CELL; CHUNK],
            col: [0; CHUNK],
        }
    }
}

/// The pinhole cells of `points` ([`super::grid::pinhole_cell`]: its arithmetic in its order).
#[inline(always)]
pub(super) fn pinhole(
    focal: [f32; 2],
    (rows, cols): (usize, usize),
    points: &[[f32; 3]; CHUNK],
    out: &mut Cells,
) {
    let (rows_f, cols_f) = (rows as f32, cols as f32);
    let (half_w, half_h) = (0.5 * cols_f, 0.5 * rows_f);
    for ((row, col), &[x, y, z]) in out.row.iter_mut().zip(out.col.iter_mut()).zip(points) {
        let u = focal[0] * x / z + half_w;
        let v = focal[1] * y / z + half_h;
        // NaN fails every comparison, z's as u's and v's.
        let on = (z > 0.0) & (u >= 0.0) & (u < cols_f) & (v >= 0.0) & (v < rows_f);
        *row = if on { v as i32 as u32 } else { NO_CELL };
        *col = u as i32 as u32;
    }
}

/// What the fast arithmetic decided for one point of a spinning grid.
const DECIDED: u32 = 0;
const OFF_GRID: u32 = 1;
const UNDECIDED: u32 = 2;

/// The spinning cells of `points` ([`super::spinning_cell::cell`]: the same arithmetic, the
/// same decisions in the same order, and [`exact`] where it falls back).
#[inline(always)]
pub(super) fn spinning(
    points: &[[f32; 3]; CHUNK],
    (rows, cols): (usize, usize),
    first_elevation_deg: f32,
    elevation_step_deg: f32,
    out: &mut Cells,
) {
    // libm's square root does not vectorize: its own loop, between the two vectorized ones.
    let mut rxy = [0.0f32; CHUNK];
    for (r, &[x, y, _]) in rxy.iter_mut().zip(points) {
        *r = x * x + y * y;
    }
    for r in rxy.iter_mut() {
        *r = sqrtf(*r);
    }
    let (rows_f, cols_f) = (rows as f32, cols as f32);
    let m = bin_margins(cols_f, first_elevation_deg, elevation_step_deg);
    let (rows_u, width) = (rows as u32, cols as u32);
    let mut state = [UNDECIDED; CHUNK];
    for (((row, col), s), (&[x, y, z], &rxy)) in out
        .row
        .iter_mut()
        .zip(out.col.iter_mut())
        .zip(state.iter_mut())
        .zip(points.iter().zip(&rxy))
    {
        let usable = (rxy > 0.0) & rxy.is_finite() & z.is_finite();
        let ring_t = atan2_approx(z, rxy) * m.rings_per_rad - m.ring_offset;
        let ring_margin = m.ring_base + m.relative * (ring_t.abs() + rows_f);
        let ring = clear_bin_lane(ring_t, ring_margin);
        let a = atan2_approx(y, x);
        let col_t = a * m.cols_per_rad;
        let col_t = if col_t < 0.0 { col_t + cols_f } else { col_t };
        let c = clear_bin_lane(col_t, m.col_margin);
        // Column `cols` is column 0 (the bin around a full turn).
        let col_k = if c.k >= width {
            c.k.wrapping_sub(width)
        } else {
            c.k
        };
        // A NaN coordinate has no cell on the exact path either (its angles are NaN).
        let nan = x.is_nan() | y.is_nan() | z.is_nan();
        // The scalar cell's decisions, in its order: a point it cannot use, then the ring
        // (off the grid, or undecided), then the column.
        *s = if nan {
            OFF_GRID
        } else if !usable {
            UNDECIDED
        } else if ring.off || (ring.decided && ring.k >= rows_u) {
            OFF_GRID
        } else if !ring.decided {
            UNDECIDED
        } else if c.decided {
            if col_k < width {
                DECIDED
            } else {
                OFF_GRID
            }
        } else if c.off {
            OFF_GRID
        } else {
            UNDECIDED
        };
        (*row, *col) = (ring.k, col_k);
    }
    let elevations = (first_elevation_deg, elevation_step_deg);
    settle(points, &state, (rows, cols), elevations, out);
}

/// The fast path's decisions `state` applied to `out`: a decided cell stays, a point off
/// the grid gets [`NO_CELL`], an undecided one its [`exact`] cell.
#[inline(always)]
fn settle(
    points: &[[f32; 3]; CHUNK],
    state: &[u32; CHUNK],
    (rows, cols): (usize, usize),
    (first_elevation_deg, elevation_step_deg): (f32, f32),
    out: &mut Cells,
) {
    for (((row, col), s), &p) in out
        .row
        .iter_mut()
        .zip(out.col.iter_mut())
        .zip(state)
        .zip(points)
    {
        match *s {
            DECIDED => {}
            OFF_GRID => *row = NO_CELL,
            _ => {
                let cell = exact(p, rows, cols, first_elevation_deg, elevation_step_deg);
                let (r, c) = cell.map_or((NO_CELL, 0), |(r, c)| (r as u32, c as u32));
                (*row, *col) = (r, c);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    //! Both chunked formulas against [`SensorGrid::cell`] point for point: random points, the
    //! spinning grids' bin boundaries (where the fast path falls back) and points that are
    //! not finite or sit on the sensor's axis.
    use super::super::grid::SensorGrid;
    use super::*;
    use proptest::prelude::*;

    fn grids() -> [SensorGrid; 4] {
        [
            SensorGrid::Spinning {
                rings: 16,
                columns: 1800,
                first_elevation_deg: -15.0,
                elevation_step_deg: 2.0,
            },
            SensorGrid::Spinning {
                rings: 32,
                columns: 2048,
                first_elevation_deg: -30.67,
                elevation_step_deg: 1.333,
            },
            SensorGrid::Pinhole {
                width: 128,
                height: 128,
                focal: [363.0, 363.0],
            },
            SensorGrid::Pinhole {
                width: 7,
                height: 5,
                focal: [3.0, 2.5],
            },
        ]
    }

    fn check(grid: &SensorGrid, points: &[[f32; 3]]) -> Result<(), TestCaseError> {
        for chunk in points.chunks(CHUNK) {
            let mut lanes = [[0.0f32, 0.0, 1.0]; CHUNK];
            for (l, p) in lanes.iter_mut().zip(chunk) {
                *l = *p;
            }
            let mut got = Cells::new();
            grid.cells_of_chunk(&lanes, &mut got);
            for ((p, &r), &c) in lanes.iter().zip(&got.row).zip(&got.col) {
                let got = (r != NO_CELL).then_some((r as usize, c as usize));
                prop_assert_eq!(got, grid.cell(*p), "{:?} on {:?}", p, grid);
            }
        }
        Ok(())
    }

    /// A point at range 20 m on the spinning bin boundaries of `grid` (azimuth bin `k`,
    /// ring `ring`), nudged by `nudge` radians.
    fn boundary(grid: &SensorGrid, k: usize, ring: usize, nudge: f32) -> [f32; 3] {
        let SensorGrid::Spinning {
            columns,
            first_elevation_deg: e0,
            elevation_step_deg: de,
            ..
        } = *grid
        else {
            return [1.0, 1.0, 10.0];
        };
        let a = (k as f32 - 0.5) / f32::from(columns) * core::f32::consts::TAU + nudge;
        let e = (e0 + (ring as f32 - 0.5) * de).to_radians() + nudge;
        [
            20.0 * libm::cosf(e) * libm::cosf(a),
            20.0 * libm::cosf(e) * libm::sinf(a),
            20.0 * libm::sinf(e),
        ]
    }

    #[test]
    fn special_points_agree() {
        let special = [
            [0.0, 0.0, 0.0],
            [0.0, 0.0, 5.0],
            [-0.0, 0.0, -5.0],
            [1.0, -0.0, 0.0],
            [-1.0, 0.0, 0.0],
            [f32::NAN, 1.0, 1.0],
            [1.0, f32::NAN, 1.0],
            [1.0, 1.0, f32::NAN],
            [f32::INFINITY, 1.0, 1.0],
            [1.0, 1.0, f32::NEG_INFINITY],
            [3.0e38, 3.0e38, 1.0],
            [1.0e-30, 1.0e-30, 1.0e-31],
            [0.5, 0.5, 1.0e-30],
            // On the small pinhole grid's edges exactly: u = 7 = W (off), u = 0 (on), v = 5 = H
            // (off).
            [3.5, 0.0, 3.0],
            [-3.5, 0.0, 3.0],
            [0.0, 3.0, 3.0],
        ];
        for grid in grids() {
            check(&grid, &special).unwrap();
        }
    }

    #[test]
    fn spinning_bin_boundaries_agree() {
        for grid in &grids()[..2] {
            let (rows, cols) = grid.dims();
            let mut points = std::vec::Vec::new();
            let bin = core::f32::consts::TAU / cols as f32;
            for k in (0..=cols).step_by(7).chain([0, 1, cols - 1, cols]) {
                for ring in 0..=rows {
                    for nudge in [-2.0e-6f32, -1.0e-7, 0.0, 1.0e-7, 2.0e-6] {
                        points.push(boundary(grid, k, ring, nudge));
                    }
                    // Clear of the boundaries, a quarter bin from them: the fast path
                    // decides, also in the half bin below azimuth 0, which is column 0.
                    for quarter in [0.25f32, 0.75] {
                        points.push(boundary(grid, k, ring, quarter * bin));
                    }
                }
            }
            check(grid, &points).unwrap();
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2_000))]
        #[test]
        fn the_chunk_cells_are_the_cells(
            points in proptest::collection::vec(
                [-80.0f32..80.0, -80.0f32..80.0, -40.0f32..120.0], 1..40),
            g in 0usize..4,
        ) {
            check(&grids()[g], &points)?;
        }
    }
}
