//! The sensor grid: where on the sensor's own image a point in its frame falls, from the
//! sensor model alone (so association works on files that dropped invalid returns or lost the
//! point order), and the organized scan built on it, one point and one normal per cell.
//!
//! * Flash LiDAR, camera optical frame (z along the boresight, x right, y down): pixel
//!   `(u, v) = (⌊f_x x/z + W/2⌋, ⌊f_y y/z + H/2⌋)`, the inverse of the simulator's
//!   `((u + ½ − W/2)/f_x, (v + ½ − H/2)/f_y, 1)`.
//! * Spinning LiDAR (VLP-16), Velodyne's frame (x at azimuth 0, z along the spin axis): ring
//!   `round((e − e_0)/Δe)` of the elevation `e = atan2(z, √(x² + y²))`, column
//!   `round(a/Δa) mod columns` of the azimuth `a = atan2(y, x)`; columns wrap around.

use libm::{atan2f, roundf, sqrtf};

/// Floats per cell: the point (x, y, z) and its unit normal (nx, ny, nz); NaN x: empty.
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
    pub fn cell(&self, p: [f32; 3]) -> Option<(usize, usize)> {
        let [x, y, z] = p;
        let (rows, cols) = self.dims();
        let (r, c) = match *self {
            SensorGrid::Pinhole { focal, .. } => {
                if z.is_nan() || z <= 0.0 {
                    return None;
                }
                // ⌊t⌋ ∈ [0, n) exactly when t ∈ [0, n), and then ⌊t⌋ is t truncated: no
                // floor call (NaN fails the comparisons).
                let u = focal[0] * x / z + 0.5 * cols as f32;
                let v = focal[1] * y / z + 0.5 * rows as f32;
                return (u >= 0.0 && u < cols as f32 && v >= 0.0 && v < rows as f32)
                    .then_some((v as usize, u as usize));
            }
            SensorGrid::Spinning {
                first_elevation_deg,
                elevation_step_deg,
                ..
            } => {
                let e = atan2f(z, sqrtf(x * x + y * y)).to_degrees();
                let ring = roundf((e - first_elevation_deg) / elevation_step_deg);
                let a = atan2f(y, x);
                let a = if a < 0.0 {
                    a + core::f32::consts::TAU
                } else {
                    a
                };
                let col = roundf(a / core::f32::consts::TAU * cols as f32);
                let col = if col >= cols as f32 {
                    col - cols as f32
                } else {
                    col
                };
                (ring, col)
            }
        };
        // NaN and out-of-range coordinates fail these comparisons.
        if r >= 0.0 && r < rows as f32 && c >= 0.0 && c < cols as f32 {
            Some((r as usize, c as usize))
        } else {
            None
        }
    }
}

/// Reads the point of cell `i` (None: empty or out of range).
pub fn point(grid: &[f32], i: usize) -> Option<[f32; 3]> {
    let c = grid.get(i * CELL_FLOATS..i * CELL_FLOATS + 3)?;
    let p = [*c.first()?, *c.get(1)?, *c.get(2)?];
    (!p[0].is_nan()).then_some(p)
}

/// Reads the point and normal of cell `i` (None: empty, no normal, or out of range).
pub fn point_normal(grid: &[f32], i: usize) -> Option<([f32; 3], [f32; 3])> {
    let c = grid.get(i * CELL_FLOATS..(i + 1) * CELL_FLOATS)?;
    if let [x, y, z, nx, ny, nz] = *c {
        (!x.is_nan() && !nx.is_nan()).then_some(([x, y, z], [nx, ny, nz]))
    } else {
        None
    }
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

/// Builds the organized scan of `points` on `sensor` into `grid` (`cells · CELL_FLOATS`
/// floats): each cell keeps its nearest return, then each filled cell gets the unit normal
/// of the surface through its grid neighbours (central differences, one-sided at an edge or
/// a hole; none where two independent directions are missing). Returns the filled cells.
/// Cost: one pass over the points and two over the cells, whatever the data.
pub fn build(sensor: &SensorGrid, points: &[[f32; 3]], grid: &mut [f32]) -> usize {
    grid.fill(f32::NAN);
    let (rows, cols) = sensor.dims();
    let mut filled = 0;
    for &p in points {
        if !p.iter().all(|v| v.is_finite()) {
            continue;
        }
        let Some((r, c)) = sensor.cell(p) else {
            continue;
        };
        let i = r * cols + c;
        let Some(cell) = grid.get_mut(i * CELL_FLOATS..i * CELL_FLOATS + 3) else {
            continue;
        };
        let range2 = p[0] * p[0] + p[1] * p[1] + p[2] * p[2];
        if let [x, y, z] = cell {
            let empty = x.is_nan();
            if empty || range2 < *x * *x + *y * *y + *z * *z {
                filled += usize::from(empty);
                (*x, *y, *z) = (p[0], p[1], p[2]);
            }
        }
    }
    let wraps = sensor.wraps();
    for r in 0..rows {
        for c in 0..cols {
            let i = r * cols + c;
            let Some(centre) = point(grid, i) else {
                continue;
            };
            let at = |rr: Option<usize>, cc: Option<usize>| -> Option<[f32; 3]> {
                let (rr, cc) = (rr?, cc?);
                (rr < rows && cc < cols).then_some(())?;
                point(grid, rr * cols + cc)
            };
            let left = if c == 0 && wraps {
                Some(cols - 1)
            } else {
                c.checked_sub(1)
            };
            let right = if c + 1 == cols && wraps {
                Some(0)
            } else {
                Some(c + 1)
            };
            let tangent = |a: Option<[f32; 3]>, b: Option<[f32; 3]>| match (a, b) {
                (Some(a), Some(b)) => Some(sub(b, a)),
                (Some(a), None) => Some(sub(centre, a)),
                (None, Some(b)) => Some(sub(b, centre)),
                (None, None) => None,
            };
            let tu = tangent(at(Some(r), left), at(Some(r), right));
            let tv = tangent(at(r.checked_sub(1), Some(c)), at(Some(r + 1), Some(c)));
            let normal = match (tu, tv) {
                (Some(a), Some(b)) => {
                    let n = cross(a, b);
                    let len2 = n[0] * n[0] + n[1] * n[1] + n[2] * n[2];
                    // Parallel tangents (a ridge seen edge-on) give no plane: |a × b| must
                    // exceed 1e-3 |a| |b| (an angle of 0.06°).
                    let scale2 = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
                        * (b[0] * b[0] + b[1] * b[1] + b[2] * b[2]);
                    (len2 > 1e-6 * scale2 && len2.is_finite()).then(|| {
                        let inv = 1.0 / sqrtf(len2);
                        n.map(|v| v * inv)
                    })
                }
                _ => None,
            };
            if let (Some(n), Some(cell)) = (
                normal,
                grid.get_mut(i * CELL_FLOATS + 3..(i + 1) * CELL_FLOATS),
            ) {
                cell.copy_from_slice(&n);
            }
        }
    }
    filled
}
