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
use crate::triangle::triangle_products;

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

/// Three consecutive rows (i − 1, i, i + 1) of one level-sized map, cut to the interior
/// columns: centre, down, up, right, left, each `cols − 2` long.
struct Stencil<'a> {
    mid: &'a [f32],
    down: &'a [f32],
    up: &'a [f32],
    right: &'a [f32],
    left: &'a [f32],
}

/// One pixel of a [`Stencil`]: its value and its four neighbours'.
#[derive(Copy, Clone)]
struct Pixel {
    mid: f32,
    down: f32,
    up: f32,
    right: f32,
    left: f32,
}

impl<'a> Stencil<'a> {
    /// The stencil pixel by pixel, along the row.
    #[inline(always)]
    fn pixels(&self) -> impl Iterator<Item = Pixel> + 'a {
        let Stencil {
            mid,
            down,
            up,
            right,
            left,
        } = *self;
        mid.iter().zip(down).zip(up).zip(right).zip(left).map(
            |((((&mid, &down), &up), &right), &left)| Pixel {
                mid,
                down,
                up,
                right,
                left,
            },
        )
    }

    fn of(map: &'a [f32], i: usize, cols: usize) -> Option<Stencil<'a>> {
        let row = |r: usize, from: usize| map.get(r * cols + from..r * cols + from + cols - 2);
        Some(Stencil {
            mid: row(i, 1)?,
            down: row(i + 1, 1)?,
            up: row(i - 1, 1)?,
            right: row(i, 2)?,
            left: row(i, 0)?,
        })
    }
}

/// The sums of one step: the normal equations' upper triangle (21) and right-hand side (6),
/// `Σ w·d²` and `Σ w`, in that order.
const SUMS: usize = 21 + UNKNOWNS + 2;

/// One interior row's pixel weights, gradients and differences (`cols − 2` each), computed
/// in plain loops the compiler vectorizes: the graph's products, in its order (the five
/// warped weights, then the newer map's five returns).
struct RowTerms<'a> {
    ok: &'a mut [f32],
    gx: &'a mut [f32],
    gy: &'a mut [f32],
    d: &'a mut [f32],
}

fn row_terms(
    warped: (&[f32], &[f32]),
    newer: &Map<'_>,
    i: usize,
    p: f32,
    t: &mut RowTerms<'_>,
) -> Option<()> {
    let cols = newer.cols;
    let (warped_value, warped_weight) = warped;
    let mw = Stencil::of(warped_weight, i, cols)?;
    let mn = Stencil::of(newer.mask, i, cols)?;
    let a = Stencil::of(warped_value, i, cols)?;
    let n = Stencil::of(newer.value, i, cols)?;
    let len = cols - 2;
    let ok = t.ok.get_mut(..len)?;
    // Each stencil row is exactly `len` long: zipped, the loops have no bounds test and
    // vectorize.
    for (o, (w, n)) in ok.iter_mut().zip(mw.pixels().zip(mn.pixels())) {
        *o = w.mid * w.down * w.up * w.right * w.left * n.mid * n.down * n.up * n.right * n.left;
    }
    let (gx, gy, d) = (
        t.gx.get_mut(..len)?,
        t.gy.get_mut(..len)?,
        t.d.get_mut(..len)?,
    );
    for (((gx, gy), d), (a, n)) in gx
        .iter_mut()
        .zip(gy.iter_mut())
        .zip(d.iter_mut())
        .zip(a.pixels().zip(n.pixels()))
    {
        *gx = (a.down - a.up + n.down - n.up) * 0.25 / p;
        *gy = (a.right - a.left + n.right - n.left) * 0.25 / p;
        *d = n.mid - a.mid;
    }
    Some(())
}

/// Adds row `i`'s weighted pixels to `sums`.
fn sum_row(t: &RowTerms<'_>, rows: usize, cols: usize, i: usize, p: f32, sums: &mut [f64; SUMS]) {
    let (h, w) = (rows as f32, cols as f32);
    let x = (i as f32 + 0.5 - h / 2.0) * p;
    let xs = x / (h * p);
    for (k, (((ok, gx), gy), d)) in
        t.ok.iter()
            .zip(t.gx.iter())
            .zip(t.gy.iter())
            .zip(t.d.iter())
            .enumerate()
    {
        let (ok, gx, gy, d) = (*ok, *gx, *gy, *d);
        if ok == 0.0 {
            // Adds exactly nothing to any sum.
            continue;
        }
        let y = ((k + 1) as f32 + 0.5 - w / 2.0) * p;
        let j = [-gx, -gy, 1.0, xs, y / (w * p), gx * y - gy * x];
        // The weighted row is rounded to f32 first, as in the graph.
        let m = j.map(|v| f64::from(v * ok));
        let j = j.map(f64::from);
        let (wf, df) = (f64::from(ok), f64::from(d));
        let [m0, m1, m2, m3, m4, m5] = m;
        let rest = [
            m0 * df,
            m1 * df,
            m2 * df,
            m3 * df,
            m4 * df,
            m5 * df,
            wf * df * df,
            wf,
        ];
        if let Some((triangle, others)) = sums.split_first_chunk_mut::<21>() {
            for (s, t) in triangle.iter_mut().zip(triangle_products(m, j)) {
                *s += t;
            }
            for (s, t) in others.iter_mut().zip(rest) {
                *s += t;
            }
        }
    }
}

/// One step at the level with cells of `cell` pixels from the shift `u` (full-resolution
/// pixels), using `scratch` for the warp. The residual of the fit is
/// `Σ w (d − J·s)² = Σ w d² − 2 s·b + sᵀ A s` with the f32 solution `s`, in f64.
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
    let mut sums = [0.0f64; SUMS];
    let len = cols - 2;
    let (warped_value, warped_weight, rv, rm) = scratch.split();
    let (ok, gx) = rv.split_at_mut_checked(len).ok_or(Error::BufferSize)?;
    let (gy, d) = rm.split_at_mut_checked(len).ok_or(Error::BufferSize)?;
    let mut terms = RowTerms { ok, gx, gy, d };
    for i in 1..rows - 1 {
        row_terms((warped_value, warped_weight), newer, i, p, &mut terms)
            .ok_or(Error::BufferSize)?;
        sum_row(&terms, rows, cols, i, p, &mut sums);
    }
    // The normal equations: the upper triangle, mirrored.
    let mut a = [[0.0f64; UNKNOWNS]; UNKNOWNS];
    let mut it = sums.iter();
    for r in 0..UNKNOWNS {
        for c in r..UNKNOWNS {
            let v = it.next().copied().unwrap_or(0.0);
            if let Some(e) = a.get_mut(r).and_then(|row| row.get_mut(c)) {
                *e = v;
            }
            if let Some(e) = a.get_mut(c).and_then(|row| row.get_mut(r)) {
                *e = v;
            }
        }
    }
    let mut b = [0.0f64; UNKNOWNS];
    for v in b.iter_mut() {
        *v = it.next().copied().unwrap_or(0.0);
    }
    let dd = it.next().copied().unwrap_or(0.0);
    let count = it.next().copied().unwrap_or(0.0);
    let sol64 = solve(&a, &b);
    let mut solution = [0.0f32; UNKNOWNS];
    for (s, v) in solution.iter_mut().zip(&sol64) {
        *s = *v as f32;
    }
    let s: [f64; UNKNOWNS] = solution.map(f64::from);
    let mut quad = 0.0f64;
    for (row, si) in a.iter().zip(&s) {
        let row_dot: f64 = row.iter().zip(&s).map(|(x, y)| x * y).sum();
        quad += si * row_dot;
    }
    let linear: f64 = b.iter().zip(&s).map(|(x, y)| x * y).sum();
    let resid = (dd - 2.0 * linear + quad).max(0.0);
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
