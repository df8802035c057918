//! The sensor grid: where on the sensor's own image a point in its frame falls, from the
//! sensor model alone (so association works on files that dropped invalid returns or lost the
//! point order), and the organized scan built on it, one point and one normal per cell.
//!
//! * Flash LiDAR, camera optical frame (z along the boresight, x right, y down): pixel
//!   `(u, v) = (⌊f_x x/z + W/2⌋, ⌊f_y y/z + H/2⌋)`, the inverse of the simulator's
//!   `((u + ½ − W/2)/f_x, (v + ½ − H/2)/f_y, 1)`.
//! * Spinning LiDAR (VLP-16), Velodyne's frame (x at azimuth 0, z along the spin axis): ring
//!   `round((e − e_0)/Δe)` of the elevation `e = atan2(z, √(x² + y²))`, column
//!   `round(a/Δa) mod columns` of the azimuth `a = atan2(y, x)`; columns wrap around
//!   (computed without `atan2f` where the bins are clear: [`super::spinning_cell`]).

use libm::sqrtf;

use super::chunk_cells;

/// Floats per cell: the point (x, y, z) and its unit normal (nx, ny, nz); NaN x: empty.
/// They are stored as planes ([`Planes`]), not interleaved.
pub const CELL_FLOATS: usize = 6;

/// How a sensor's returns lie on a grid.
#[derive(Copy, Clone, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum SensorGrid {
    /// A flash LiDAR (pinhole), principal point at the image centre.
    Pinhole {
        /// Columns.
        width: u16,
        /// Rows.
        height: u16,
        /// Focal lengths (f_x, f_y), pixels.
        focal: [f32; 2],
    },
    /// A spinning LiDAR with uniformly spaced rings and columns.
    Spinning {
        /// Rings (rows).
        rings: u16,
        /// Columns per revolution.
        columns: u16,
        /// Elevation of ring 0, degrees.
        first_elevation_deg: f32,
        /// Elevation step between rings, degrees.
        elevation_step_deg: f32,
    },
}

impl SensorGrid {
    /// (rows, columns).
    pub fn dims(&self) -> (usize, usize) {
        match *self {
            SensorGrid::Pinhole { width, height, .. } => (height as usize, width as usize),
            SensorGrid::Spinning { rings, columns, .. } => (rings as usize, columns as usize),
        }
    }

    /// Cells.
    pub fn cells(&self) -> usize {
        let (r, c) = self.dims();
        r * c
    }

    /// Whether the parameters describe a usable grid.
    pub fn is_valid(&self) -> bool {
        let (r, c) = self.dims();
        let sized = r >= 3 && c >= 3;
        match *self {
            SensorGrid::Pinhole { focal, .. } => {
                sized && focal.iter().all(|f| f.is_finite() && *f > 0.0)
            }
            SensorGrid::Spinning {
                first_elevation_deg,
                elevation_step_deg,
                ..
            } => sized && first_elevation_deg.is_finite() && elevation_step_deg > 0.0,
        }
    }

    /// Whether columns wrap around (a full revolution).
    pub fn wraps(&self) -> bool {
        matches!(self, SensorGrid::Spinning { .. })
    }

    /// The coarser of the two angular steps between neighbouring cells, radians: a cell's
    /// footprint at range ρ is about `ρ ·` this.
    pub fn angular_step(&self) -> f32 {
        match *self {
            SensorGrid::Pinhole { focal, .. } => 1.0 / focal[0].min(focal[1]),
            SensorGrid::Spinning {
                columns,
                elevation_step_deg,
                ..
            } => (core::f32::consts::TAU / columns as f32).max(elevation_step_deg.to_radians()),
        }
    }

    /// The (row, column) of a point in the sensor frame, if it falls on the grid.
    // Always inlined: `build_counted` (the `rse` images' frame path) calls it once per point.
    #[inline(always)]
    pub fn cell(&self, p: [f32; 3]) -> Option<(usize, usize)> {
        let (rows, cols) = self.dims();
        match *self {
            SensorGrid::Pinhole { focal, .. } => pinhole_cell(focal, (rows, cols), p),
            SensorGrid::Spinning {
                first_elevation_deg,
                elevation_step_deg,
                ..
            } => super::spinning_cell::cell(p, rows, cols, first_elevation_deg, elevation_step_deg),
        }
    }

    /// [`SensorGrid::cell`] of a chunk of points at once (the row [`chunk_cells::NO_CELL`]
    /// off the grid), computed in vectorized loops ([`chunk_cells`]).
    #[inline(always)]
    pub(super) fn cells_of_chunk(
        &self,
        points: &[[f32; 3]; chunk_cells::CHUNK],
        out: &mut chunk_cells::Cells,
    ) {
        let dims = self.dims();
        match *self {
            SensorGrid::Pinhole { focal, .. } => chunk_cells::pinhole(focal, dims, points, out),
            SensorGrid::Spinning {
                first_elevation_deg,
                elevation_step_deg,
                ..
            } => chunk_cells::spinning(points, dims, first_elevation_deg, elevation_step_deg, out),
        }
    }
}

/// The pinhole cell `(⌊f_y y/z + H/2⌋, ⌊f_x x/z + W/2⌋)` of `p` on a grid of
/// `(rows, cols)`, if it falls on the grid.
#[inline(always)]
pub(super) fn pinhole_cell(
    focal: [f32; 2],
    (rows, cols): (usize, usize),
    p: [f32; 3],
) -> Option<(usize, usize)> {
    let [x, y, z] = p;
    if z.is_nan() || z <= 0.0 {
        return None;
    }
    // ⌊t⌋ ∈ [0, n) exactly when t ∈ [0, n), and then ⌊t⌋ is t truncated: no floor call
    // (NaN fails the comparisons). Through i32, whose conversion is cheaper than usize's;
    // the value is in range.
    let u = focal[0] * x / z + 0.5 * cols as f32;
    let v = focal[1] * y / z + 0.5 * rows as f32;
    (u >= 0.0 && u < cols as f32 && v >= 0.0 && v < rows as f32)
        .then_some((v as i32 as usize, u as i32 as usize))
}

/// One grid's storage (`cells · CELL_FLOATS` floats) read as six planes of `cells` floats
/// each, x, y, z, nx, ny, nz: structure of arrays, so that the passes over it read
/// contiguous rows. An empty cell has a NaN x; a cell without a normal a NaN nx.
#[derive(Copy, Clone)]
pub struct Planes<'a> {
    xyz: [&'a [f32]; 3],
    normal: [&'a [f32]; 3],
}

/// `n` floats at plane `k` of `grid`, or none where the storage is short.
fn plane(grid: &[f32], k: usize, n: usize) -> &[f32] {
    grid.get(k * n..(k + 1) * n).unwrap_or(&[])
}

impl<'a> Planes<'a> {
    /// The planes of a grid of `cells` cells (short storage reads as empty cells).
    pub fn new(grid: &'a [f32], cells: usize) -> Planes<'a> {
        let p = |k| plane(grid, k, cells);
        Planes {
            xyz: [p(0), p(1), p(2)],
            normal: [p(3), p(4), p(5)],
        }
    }

    /// The point of cell `i` (None: empty or out of range).
    #[inline(always)]
    pub fn point(&self, i: usize) -> Option<[f32; 3]> {
        let p = read(&self.xyz, i);
        (!p[0].is_nan()).then_some(p)
    }

    /// The point of cell `i` where it also has a normal (None: empty, no normal, or out of
    /// range): the match candidates, whose normal is read only for the one kept.
    #[inline(always)]
    pub fn point_with_normal(&self, i: usize) -> Option<[f32; 3]> {
        let p = read(&self.xyz, i);
        let nx = self.normal[0].get(i).copied().unwrap_or(f32::NAN);
        (!p[0].is_nan() && !nx.is_nan()).then_some(p)
    }

    /// Three consecutive cells from `i`: their x, y and z, and their normals' x (a cell
    /// is a match candidate where neither its x nor its normal's x is NaN). None where the
    /// run leaves the grid: one bounds test per plane for the three cells.
    #[inline(always)]
    pub fn run3(&self, i: usize) -> Option<[[f32; 3]; 4]> {
        let three = |p: &[f32]| -> Option<[f32; 3]> { p.get(i..i + 3)?.try_into().ok() };
        Some([
            three(self.xyz[0])?,
            three(self.xyz[1])?,
            three(self.xyz[2])?,
            three(self.normal[0])?,
        ])
    }

    /// The normal of cell `i`; NaN where it has none.
    #[inline(always)]
    pub fn normal(&self, i: usize) -> [f32; 3] {
        read(&self.normal, i)
    }

    /// The point and normal of cell `i` (None: empty, no normal, or out of range).
    #[inline(always)]
    pub fn point_normal(&self, i: usize) -> Option<([f32; 3], [f32; 3])> {
        let (p, n) = (read(&self.xyz, i), read(&self.normal, i));
        (!p[0].is_nan() && !n[0].is_nan()).then_some((p, n))
    }
}

/// Cell `i` of three planes; NaN where out of range (which reads as empty).
#[inline(always)]
fn read(planes: &[&[f32]; 3], i: usize) -> [f32; 3] {
    planes.map(|p| p.get(i).copied().unwrap_or(f32::NAN))
}

fn sub(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn cross(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn norm2(a: [f32; 3]) -> f32 {
    a[0] * a[0] + a[1] * a[1] + a[2] * a[2]
}

/// The tangent through a cell from its two neighbours along one grid direction (NaN x:
/// missing): central difference `b − a`, one-sided `centre − a` or `b − centre` at an edge or
/// a hole, and `None` with both missing. Written as selects, not branches: the pass over the
/// cells has no data-dependent branch besides the empty-cell test.
#[inline(always)]
fn tangent(centre: [f32; 3], a: [f32; 3], b: [f32; 3]) -> ([f32; 3], bool) {
    let (has_a, has_b) = (!a[0].is_nan(), !b[0].is_nan());
    let from = if has_a { a } else { centre };
    let to = if has_b { b } else { centre };
    (sub(to, from), has_a | has_b)
}

/// The unit normal of the surface through `centre` and its grid neighbours (left, right,
/// up, down; NaN x: missing), or NaN where two independent directions are missing.
#[inline(always)]
pub(super) fn normal(
    centre: [f32; 3],
    left: [f32; 3],
    right: [f32; 3],
    up: [f32; 3],
    down: [f32; 3],
) -> [f32; 3] {
    let (tu, has_u) = tangent(centre, left, right);
    let (tv, has_v) = tangent(centre, up, down);
    let n = cross(tu, tv);
    let len2 = norm2(n);
    // Parallel tangents (a ridge seen edge-on) give no plane: |a × b| must exceed
    // 1e-3 |a| |b| (an angle of 0.06°).
    let scale2 = norm2(tu) * norm2(tv);
    if has_u && has_v && len2 > 1e-6 * scale2 && len2.is_finite() {
        let inv = 1.0 / sqrtf(len2);
        n.map(|v| v * inv)
    } else {
        [f32::NAN; 3]
    }
}

/// Builds the organized scan of `points` on `sensor` into `grid` (`cells · CELL_FLOATS`
/// floats, laid out as [`Planes`]): each cell keeps its nearest return, then each filled cell
/// gets the unit normal of the surface through its grid neighbours (central differences,
/// one-sided at an edge or a hole; none where two independent directions are missing).
/// With `sweep`, each point is first deskewed ([`super::deskew`]). Returns the filled cells.
/// Cost: one pass over the points and two over the cells (the normals' pass skips a chunk of
/// 64 columns without a filled cell, so a full scan is the worst case).
pub fn build(
    sensor: &SensorGrid,
    points: &[[f32; 3]],
    grid: &mut [f32],
    sweep: Option<&super::deskew::SweepMotion>,
) -> usize {
    grid.fill(f32::NAN);
    let (rows, cols) = sensor.dims();
    let cells = rows * cols;
    let (xyz, normals) = grid.split_at_mut(grid.len().min(3 * cells));
    let (xs, rest) = xyz.split_at_mut(xyz.len().min(cells));
    let (ys, zs) = rest.split_at_mut(rest.len().min(cells));
    let filled = bin_points(sensor, points, [&mut *xs, &mut *ys, &mut *zs], sweep);
    let planes: [&[f32]; 3] = [xs, ys, zs];
    let (nx, rest) = normals.split_at_mut(normals.len().min(cells));
    let (ny, nz) = rest.split_at_mut(rest.len().min(cells));
    let wraps = sensor.wraps();
    // One row of the three coordinate planes; an empty slice above the first row and below
    // the last, so that those neighbours read as missing.
    let row_of = |r: usize| -> [&[f32]; 3] {
        planes.map(|p| p.get(r * cols..(r + 1) * cols).unwrap_or(&[]))
    };
    for r in 0..rows {
        let (mid, up, down) = (
            row_of(r),
            r.checked_sub(1).map_or([&[][..]; 3], row_of),
            row_of(r + 1),
        );
        let base = r * cols;
        let mut out =
            [&mut *nx, &mut *ny, &mut *nz].map(|p| p.get_mut(base..base + cols).unwrap_or(&mut []));
        // The interior columns in vectorized passes; the edge columns here. A neighbouring
        // row exists unless it is empty (above the first row, below the last).
        super::row_normals::interior(
            &mid,
            (up[0].len() == cols).then_some(&up),
            (down[0].len() == cols).then_some(&down),
            &mut out,
        );
        edge_normals([&mid, &up, &down], wraps, &mut out);
    }
    filled
}

/// The points into the coordinate planes `xyz` (`rows · cols` floats each) of `sensor`'s
/// grid, each cell keeping its nearest return, deskewed first with `sweep`. Returns the
/// filled cells.
///
/// A chunk of points at a time: their cells in vectorized loops, then the writes point by
/// point, in the points' order (the nearest return per cell, the first of equals). A point
/// that is not finite is never written (a cell formula may place one: z = ∞ on the
/// boresight).
#[inline(always)]
fn bin_points(
    sensor: &SensorGrid,
    points: &[[f32; 3]],
    xyz: [&mut [f32]; 3],
    sweep: Option<&super::deskew::SweepMotion>,
) -> usize {
    let cols = sensor.dims().1;
    let [xs, ys, zs] = xyz;
    let mut filled = 0;
    let mut lanes = chunk_cells::Cells::new();
    let mut bin = |chunk: &[[f32; 3]; chunk_cells::CHUNK], len: usize| {
        sensor.cells_of_chunk(chunk, &mut lanes);
        for ((&p, &r), &c) in chunk.iter().zip(&lanes.row).zip(&lanes.col).take(len) {
            if r == chunk_cells::NO_CELL || !p.iter().all(|v| v.is_finite()) {
                continue;
            }
            let i = r as usize * cols + c as usize;
            let (Some(x), Some(y), Some(z)) = (xs.get_mut(i), ys.get_mut(i), zs.get_mut(i)) else {
                continue;
            };
            let empty = x.is_nan();
            if empty || norm2(p) < *x * *x + *y * *y + *z * *z {
                filled += usize::from(empty);
                (*x, *y, *z) = (p[0], p[1], p[2]);
            }
        }
    };
    let mut moved = [[f32::NAN; 3]; chunk_cells::CHUNK];
    for chunk in points.chunks(chunk_cells::CHUNK) {
        match (sweep, <&[[f32; 3]; chunk_cells::CHUNK]>::try_from(chunk)) {
            (None, Ok(whole)) => bin(whole, chunk_cells::CHUNK),
            _ => {
                // Deskewed (a non-finite point moved is still not finite), or the short last
                // chunk, whose lanes past its end are never written.
                for (m, &p) in moved.iter_mut().zip(chunk) {
                    *m = sweep.map_or(p, |s| s.apply(p));
                }
                bin(&moved, chunk.len());
            }
        }
    }
    filled
}

/// The normals of a row's edge columns 0 and cols − 1 (every column of a grid too narrow
/// for an interior) into `out`: `rows` are the row, the row above and the row below (empty
/// where there is none). Past either end the neighbour is missing (an index beyond the
/// row), except on a spinning sensor (`wraps`), whose columns wrap around.
#[inline(always)]
fn edge_normals(rows: [&[&[f32]; 3]; 3], wraps: bool, out: &mut [&mut [f32]; 3]) {
    let [mid, up, down] = rows;
    let cols = mid[0].len();
    let edge_step = if cols < 3 { 1 } else { cols - 1 };
    for c in (0..cols).step_by(edge_step) {
        let centre = read(mid, c);
        if centre[0].is_nan() {
            continue;
        }
        let (left, right) = match (wraps, c.checked_sub(1)) {
            (true, Some(l)) if c + 1 == cols => (l, 0),
            (_, Some(l)) => (l, c + 1),
            (true, None) => (cols - 1, c + 1),
            (false, None) => (usize::MAX, c + 1),
        };
        let n = normal(
            centre,
            read(mid, left),
            read(mid, right),
            read(up, c),
            read(down, c),
        );
        for (o, v) in out.iter_mut().zip(n) {
            if let Some(o) = o.get_mut(c) {
                *o = v;
            }
        }
    }
}

/// What [`build_counted`] did with the points.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub struct BuildCounts {
    /// Cells that hold a point.
    pub filled: usize,
    /// Finite points that fell on the grid (a cell keeps the nearest of those that share it).
    pub landed: usize,
    /// Points with a NaN or infinite coordinate.
    pub non_finite: usize,
}

/// [`build`], with the counts of the points: those that landed and those that were not
/// finite (the rest were finite and fell off the grid). The counts take one more pass over
/// the points, so that [`build`] itself, the refinement's frame path, stays as it was.
pub fn build_counted(
    sensor: &SensorGrid,
    points: &[[f32; 3]],
    grid: &mut [f32],
    sweep: Option<&super::deskew::SweepMotion>,
) -> BuildCounts {
    let filled = build(sensor, points, grid, sweep);
    let mut counts = BuildCounts {
        filled,
        ..BuildCounts::default()
    };
    for &p in points {
        if !p.iter().all(|v| v.is_finite()) {
            counts.non_finite += 1;
        } else if sensor.cell(sweep.map_or(p, |m| m.apply(p))).is_some() {
            counts.landed += 1;
        }
    }
    counts
}

#[cfg(test)]
mod tests {
    //! [`build`]'s organized scan against the points binned one by one with
    //! [`SensorGrid::cell`] (the nearest return per cell, the first of equals), bit for bit:
    //! on both sensor kinds, with points that are not finite or fall off the grid, scans that
    //! end inside a chunk, and with and without deskew.
    use super::super::deskew::SweepMotion;
    use super::*;
    use crate::pose::RelativePose;
    use nalgebra::{Rotation3, Vector3};
    use proptest::prelude::*;

    fn point() -> impl Strategy<Value = [f32; 3]> {
        prop_oneof![
            8 => [-30.0f32..30.0, -30.0f32..30.0, -10.0f32..60.0],
            1 => Just([f32::NAN, 1.0, 5.0]),
            1 => Just([1.0, 1.0, f32::INFINITY]),
            1 => Just([0.0, 0.0, 0.0]),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(128))]
        #[test]
        fn build_bins_the_points_one_by_one(
            spinning in any::<bool>(),
            points in proptest::collection::vec(point(), 0..200),
            deskew in any::<bool>(),
        ) {
            let sensor = if spinning {
                SensorGrid::Spinning {
                    rings: 8,
                    columns: 36,
                    first_elevation_deg: -30.0,
                    elevation_step_deg: 8.0,
                }
            } else {
                SensorGrid::Pinhole { width: 9, height: 7, focal: [6.0, 5.0] }
            };
            let frame = RelativePose {
                rotation: Rotation3::from_euler_angles(0.01, -0.02, 0.03),
                translation: Vector3::new(0.2, -0.1, 0.3),
            };
            let sweep = deskew.then(|| SweepMotion::from_frame(&frame)).flatten();
            let cells = sensor.cells();
            let mut grid = std::vec![0.0f32; cells * CELL_FLOATS];
            let filled = build(&sensor, &points, &mut grid, sweep.as_ref());
            let mut want = std::vec![f32::NAN; 3 * cells];
            let mut want_filled = 0;
            for &p in &points {
                if !p.iter().all(|v| v.is_finite()) {
                    continue;
                }
                let p = sweep.as_ref().map_or(p, |m| m.apply(p));
                let Some((r, c)) = sensor.cell(p) else {
                    continue;
                };
                let i = r * sensor.dims().1 + c;
                let old = [want[i], want[cells + i], want[2 * cells + i]];
                if old[0].is_nan() || norm2(p) < norm2(old) {
                    want_filled += usize::from(old[0].is_nan());
                    (want[i], want[cells + i], want[2 * cells + i]) = (p[0], p[1], p[2]);
                }
            }
            prop_assert_eq!(filled, want_filled);
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<std::vec::Vec<_>>();
            prop_assert_eq!(bits(&grid[..3 * cells]), bits(&want));
        }
    }
}
