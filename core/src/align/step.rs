//! One Gauss–Newton step of the alignment at one level: warp the older map by the current
//! shift, linearize the depth difference over the interior pixels, solve the 6 × 6 normal
//! equations, and measure the fit's residual.
//!
//! Per interior pixel (row i, column k) with the warped older map `a`, the newer `n`:
//! the gradient is the mean of both maps' central differences (efficient second-order
//! minimization, Benhimane & Malis 2004), `d = n − a`, and the Jacobian row is
//! `[−g_x, −g_y, 1, X/(h·p), Y/(w·p), g_x·Y − g_y·X]` with `X, Y` the centred pixel
//! coordinates in full-resolution pixels. A pixel's weight is the product of the warped
//! mask weights of it and its four neighbours, times the newer map's returns at the same
//! five pixels.

use libm::sqrtf;

use super::solve::solve;
use super::warp::{warp, Scratch};
use super::UNKNOWNS;
use crate::error::Error;

/// A level's map and the mask of its returns, `rows × cols`.
pub struct Map<'a> {
    /// Depth (0 where the mask is 0).
    pub value: &'a [f32],
    /// 1 where the map has a return, else 0.
    pub mask: &'a [f32],
    /// Rows.
    pub rows: usize,
    /// Columns.
    pub cols: usize,
}

/// The result of one step.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Fit {
    /// The shift after the step, full-resolution pixels (the update clipped to ±2 cells).
    pub shift: [f32; 2],
    /// δ_r, δ_c, c, α, β, γ (unclipped).
    pub solution: [f32; UNKNOWNS],
    /// The rms residual of the linearized fit over the weighted pixels.
    pub rms: f32,
    /// The summed pixel weight over the interior's pixel count.
    pub fraction: f32,
}

/// The Jacobian row, the difference and the weight of interior pixel `(i, k)`; `None`
/// where the weight is zero (such a pixel adds exactly nothing to any sum).
#[inline]
fn pixel(
    warped: &Scratch<'_>,
    newer: &Map<'_>,
    i: usize,
    k: usize,
    p: f32,
) -> Option<([f32; UNKNOWNS], f32, f32)> {
    let cols = newer.cols;
    let at = |s: &[f32], r: usize, c: usize| s.get(r * cols + c).copied().unwrap_or(0.0);
    let (up, down, left, right) = ((i - 1, k), (i + 1, k), (i, k - 1), (i, k + 1));
    let mw = &*warped.weight;
    let mn = newer.mask;
    let ok = at(mw, i, k)
        * at(mw, down.0, down.1)
        * at(mw, up.0, up.1)
        * at(mw, right.0, right.1)
        * at(mw, left.0, left.1);
    let ok = ok * at(mn, i, k);
    let ok = ok
        * at(mn, down.0, down.1)
        * at(mn, up.0, up.1)
        * at(mn, right.0, right.1)
        * at(mn, left.0, left.1);
    if ok == 0.0 {
        return None;
    }
    let (a, n) = (&*warped.value, newer.value);
    let gx = (at(a, down.0, down.1) - at(a, up.0, up.1) + at(n, down.0, down.1)
        - at(n, up.0, up.1))
        * 0.25
        / p;
    let gy = (at(a, right.0, right.1) - at(a, left.0, left.1) + at(n, right.0, right.1)
        - at(n, left.0, left.1))
        * 0.25
        / p;
    let d = at(n, i, k) - at(a, i, k);
    let (h, w) = (newer.rows as f32, newer.cols as f32);
    let x = (i as f32 + 0.5 - h / 2.0) * p;
    let y = (k as f32 + 0.5 - w / 2.0) * p;
    let j = [-gx, -gy, 1.0, x / (h * p), y / (w * p), gx * y - gy * x];
    Some((j, d, ok))
}

/// One step at the level with cells of `cell` pixels from the shift `u` (full-resolution
/// pixels), using `scratch` for the warp.
pub fn gauss_newton(
    older: &Map<'_>,
    newer: &Map<'_>,
    u: [f32; 2],
    cell: usize,
    scratch: &mut Scratch<'_>,
) -> Result<Fit, Error> {
    let (rows, cols) = (newer.rows, newer.cols);
    if rows < 3 || cols < 3 || older.rows != rows || older.cols != cols {
        return Err(Error::BufferSize);
    }
    let p = cell as f32;
    warp(
        older.value,
        older.mask,
        rows,
        cols,
        [u[0] / p, u[1] / p],
        scratch,
    )?;
    let warped = &*scratch;
    // The normal equations, summed in f64 (the least determined unknown, the boresight turn,
    // needs it; the weighted row is rounded to f32 first, as in the graph).
    let mut a = [[0.0f64; UNKNOWNS]; UNKNOWNS];
    let mut b = [0.0f64; UNKNOWNS];
    let mut count = 0.0f64;
    for i in 1..rows - 1 {
        for k in 1..cols - 1 {
            let Some((j, d, ok)) = pixel(warped, newer, i, k, p) else {
                continue;
            };
            count += f64::from(ok);
            for (row, (ja, rhs)) in a.iter_mut().zip(j.iter().zip(b.iter_mut())) {
                let jm = f64::from(ja * ok);
                for (entry, jb) in row.iter_mut().zip(&j) {
                    *entry += jm * f64::from(*jb);
                }
                *rhs += jm * f64::from(d);
            }
        }
    }
    let sol64 = solve(&a, &b);
    let mut solution = [0.0f32; UNKNOWNS];
    for (s, v) in solution.iter_mut().zip(&sol64) {
        *s = *v as f32;
    }
    let mut resid = 0.0f64;
    for i in 1..rows - 1 {
        for k in 1..cols - 1 {
            let Some((j, d, ok)) = pixel(warped, newer, i, k, p) else {
                continue;
            };
            let mut model = 0.0f32;
            for (ja, s) in j.iter().zip(&solution) {
                model += ja * s;
            }
            let e = d - model;
            resid += f64::from(e * e * ok);
        }
    }
    let count = count as f32;
    let rms = sqrtf(resid as f32 / count.max(1.0) + 1.0e-12);
    let limit = 2.0 * p;
    let shift = [
        u[0] + solution[0].clamp(-limit, limit),
        u[1] + solution[1].clamp(-limit, limit),
    ];
    let fraction = count / ((rows - 2) * (cols - 2)) as f32;
    Ok(Fit {
        shift,
        solution,
        rms,
        fraction,
    })
}
