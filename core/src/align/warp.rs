//! The bilinear warp of the older map and of its mask by the shift `u`, normalized by the
//! warped mask: `out(p) = in(p − u)`. Each axis is one sparse pass with the graph's weights
//! `W(u)[i, j] = max(0, 1 − |(i − j) − u|)`, computed the same way in f32, rows first (the
//! graph's W_r · a · W_c ᵀ, left to right). A source index outside the map contributes zero.

use libm::floorf;

use crate::error::Error;

/// The four plane-sized buffers of one warp: the row pass of the map and of its mask, then
/// the warped, normalized map and the pixel weights.
pub struct Scratch<'a> {
    rows_value: &'a mut [f32],
    rows_mask: &'a mut [f32],
    /// The warped older map, normalized by the warped mask.
    pub value: &'a mut [f32],
    /// The pixel weights: 1 where the warped mask is ≥ 1, falling to 0 at 0.9 (continuous
    /// in the shift, so rounding cannot flip a pixel in or out of the fit).
    pub weight: &'a mut [f32],
}

impl<'a> Scratch<'a> {
    /// The warped map and weights (read), and the two row-pass buffers (free once the warp
    /// is done: a Gauss–Newton step keeps its per-row terms there).
    pub fn split(&mut self) -> (&[f32], &[f32], &mut [f32], &mut [f32]) {
        (self.value, self.weight, self.rows_value, self.rows_mask)
    }

    /// Splits `storage` (at least four planes of `plane` floats) into the four buffers.
    pub fn new(storage: &'a mut [f32], plane: usize) -> Result<Self, Error> {
        let storage = storage.get_mut(..4 * plane).ok_or(Error::BufferSize)?;
        let (rows_value, rest) = storage.split_at_mut(plane);
        let (rows_mask, rest) = rest.split_at_mut(plane);
        let (value, weight) = rest.split_at_mut(plane);
        Ok(Self {
            rows_value,
            rows_mask,
            value,
            weight,
        })
    }
}

/// The taps of one axis under shift `u`: source `j = i − offset` with its weight, for the
/// (at most two, three candidates kept so that a rounding cannot miss one) offsets with a
/// weight, in ascending `j` (the graph's summation order).
#[derive(Copy, Clone, Debug, PartialEq)]
struct Taps {
    /// (offset `i − j`, weight), ascending `j`; unused entries have weight 0.
    taps: [(i64, f32); 3],
}

impl Taps {
    fn new(u: f32) -> Taps {
        let base = floorf(u);
        // Shifts are clipped per step, so `base` is small; a huge or NaN one has no tap.
        let base = if base.is_finite() && base.abs() < 1.0e7 {
            base as i64
        } else {
            i64::MIN / 4
        };
        let mut taps = [(0i64, 0.0f32); 3];
        // i − j ∈ (u − 1, u + 1): offsets base + 1, base, base − 1 in ascending j.
        for (t, off) in taps.iter_mut().zip([base + 1, base, base - 1]) {
            let w = if off.abs() < (1 << 24) {
                (1.0 - (off as f32 - u).abs()).max(0.0)
            } else {
                0.0
            };
            *t = (off, w);
        }
        Taps { taps }
    }

    /// The taps with a weight as runs over a whole axis of `n`, in [`Taps::of`]'s order:
    /// the outputs `k` whose source `j = k − offset` lies on the axis, and those sources
    /// with the tap's weight. Output `k` gets the same (source, weight) pairs, in the same
    /// order, as [`Taps::of`] gives it.
    fn runs(&self, n: usize) -> impl Iterator<Item = (core::ops::Range<usize>, Run)> + '_ {
        self.taps.iter().filter_map(move |&(off, w)| {
            let n = i64::try_from(n).ok()?;
            // Outputs k in [max(off, 0), min(n + off, n)), sources k − off.
            let (lo, hi) = (off.max(0), (n + off).min(n));
            let (from, to) = (
                usize::try_from(lo - off).ok()?,
                usize::try_from(hi - off).ok()?,
            );
            let (lo, hi) = (usize::try_from(lo).ok()?, usize::try_from(hi).ok()?);
            (w > 0.0 && lo < hi).then_some((
                lo..hi,
                Run {
                    from,
                    to,
                    weight: w,
                },
            ))
        })
    }

    /// The (source, weight) pairs of output `i` on an axis of `n`.
    #[inline]
    fn of(&self, i: usize, n: usize) -> impl Iterator<Item = (usize, f32)> + '_ {
        self.taps.iter().filter_map(move |&(off, w)| {
            let j = usize::try_from(i as i64 - off).ok().filter(|&j| j < n)?;
            (w > 0.0).then_some((j, w))
        })
    }
}

/// The sources of one tap's run: `from..to` on the axis, and the tap's weight.
struct Run {
    from: usize,
    to: usize,
    weight: f32,
}

/// Warps `value` and `mask` (`rows × cols`) by `(u_r, u_c)` pixels of this level into
/// `out.value` and `out.weight`.
pub fn warp(
    value: &[f32],
    mask: &[f32],
    rows: usize,
    cols: usize,
    u: [f32; 2],
    out: &mut Scratch<'_>,
) -> Result<(), Error> {
    let len = rows * cols;
    if value.len() != len || mask.len() != len || out.value.len() < len || cols == 0 {
        return Err(Error::BufferSize);
    }
    let rv = out.rows_value.get_mut(..len).ok_or(Error::BufferSize)?;
    let rm = out.rows_mask.get_mut(..len).ok_or(Error::BufferSize)?;
    // Rows: rv[i, :] = Σ_j W_r[i, j] · value[j, :].
    let row_taps = Taps::new(u[0]);
    for (i, (dst_v, dst_m)) in rv
        .chunks_exact_mut(cols)
        .zip(rm.chunks_exact_mut(cols))
        .enumerate()
    {
        dst_v.fill(0.0);
        dst_m.fill(0.0);
        for (j, wt) in row_taps.of(i, rows) {
            let src_v = value
                .get(j * cols..(j + 1) * cols)
                .ok_or(Error::BufferSize)?;
            let src_m = mask
                .get(j * cols..(j + 1) * cols)
                .ok_or(Error::BufferSize)?;
            for ((dv, dm), (sv, sm)) in dst_v
                .iter_mut()
                .zip(dst_m.iter_mut())
                .zip(src_v.iter().zip(src_m))
            {
                *dv += wt * sv;
                *dm += wt * sm;
            }
        }
    }
    // Columns: out[i, k] = Σ_l rv[i, l] · W_c[k, l]; then normalized and weighted. Tap by
    // tap over the whole row (a shifted row times the tap's weight, which vectorizes), in
    // the taps' order, so that every pixel adds the same products in the same order as
    // one pixel at a time; the sums build in the output rows.
    let col_taps = Taps::new(u[1]);
    let ov = out.value.get_mut(..len).ok_or(Error::BufferSize)?;
    let ow = out.weight.get_mut(..len).ok_or(Error::BufferSize)?;
    for ((src_v, src_m), (dst_v, dst_w)) in rv
        .chunks_exact(cols)
        .zip(rm.chunks_exact(cols))
        .zip(ov.chunks_exact_mut(cols).zip(ow.chunks_exact_mut(cols)))
    {
        dst_v.fill(0.0);
        dst_w.fill(0.0);
        for (dst, src) in col_taps.runs(cols) {
            let wt = src.weight;
            let (Some(sv), Some(sm), Some(dv), Some(dm)) = (
                src_v.get(src.from..src.to),
                src_m.get(src.from..src.to),
                dst_v.get_mut(dst.clone()),
                dst_w.get_mut(dst),
            ) else {
                return Err(Error::BufferSize);
            };
            for ((dv, dm), (sv, sm)) in dv.iter_mut().zip(dm.iter_mut()).zip(sv.iter().zip(sm)) {
                *dv += *sv * wt;
                *dm += *sm * wt;
            }
        }
        for (dv, dw) in dst_v.iter_mut().zip(dst_w.iter_mut()) {
            let (v, m) = (*dv, *dw);
            *dv = v / m.max(1.0e-3);
            *dw = ((m - 0.9) * 10.0).clamp(0.0, 1.0);
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The weight of source index `j` for output index `i` under shift `u` (a graph entry). It
    /// depends on `i − j` only, which is exact in f32.
    #[inline]
    fn weight(i: usize, j: usize, u: f32) -> f32 {
        let diff = (i as f32 - j as f32) - u;
        (1.0 - diff.abs()).max(0.0)
    }

    #[test]
    fn the_taps_are_the_dense_matrix_rows_nonzero_entries() {
        for &u in &[
            0.0f32, 0.25, -0.75, 1.5, -3.999, 2.0, 7.3, 1e-8, -1e-8, 0.99999994,
        ] {
            for i in 0..8 {
                let sparse: std::vec::Vec<(usize, f32)> = Taps::new(u).of(i, 8).collect();
                let full: std::vec::Vec<(usize, f32)> = (0..8)
                    .map(|j| (j, weight(i, j, u)))
                    .filter(|(_, w)| *w > 0.0)
                    .collect();
                assert_eq!(sparse, full, "u {u} row {i}");
            }
        }
    }

    /// The warp written pixel by pixel with [`Taps::of`] on both axes (the graph's
    /// W_r · a · W_c ᵀ, each output adding its taps' products in order).
    fn pixel_by_pixel(
        value: &[f32],
        mask: &[f32],
        (rows, cols): (usize, usize),
        u: [f32; 2],
    ) -> (std::vec::Vec<f32>, std::vec::Vec<f32>) {
        let (rt, ct) = (Taps::new(u[0]), Taps::new(u[1]));
        let row_pass = |src: &[f32]| -> std::vec::Vec<f32> {
            let mut out = std::vec![0.0f32; rows * cols];
            for i in 0..rows {
                for c in 0..cols {
                    for (j, w) in rt.of(i, rows) {
                        out[i * cols + c] += w * src[j * cols + c];
                    }
                }
            }
            out
        };
        let (rv, rm) = (row_pass(value), row_pass(mask));
        let (mut v, mut wt) = (
            std::vec![0.0f32; rows * cols],
            std::vec![0.0f32; rows * cols],
        );
        for i in 0..rows {
            for k in 0..cols {
                let (mut a, mut m) = (0.0f32, 0.0f32);
                for (l, w) in ct.of(k, cols) {
                    a += rv[i * cols + l] * w;
                    m += rm[i * cols + l] * w;
                }
                v[i * cols + k] = a / m.max(1.0e-3);
                wt[i * cols + k] = ((m - 0.9) * 10.0).clamp(0.0, 1.0);
            }
        }
        (v, wt)
    }

    proptest::proptest! {
        #[test]
        fn the_warp_is_the_pixel_by_pixel_warp(
            rows in 3usize..12,
            cols in 3usize..12,
            cells in proptest::collection::vec((0.0f32..3.0, proptest::bool::weighted(0.8)), 144),
            u in [-4.0f32..4.0, -4.0f32..4.0],
        ) {
            let n = rows * cols;
            let mask: std::vec::Vec<f32> = cells[..n].iter().map(|c| if c.1 { 1.0 } else { 0.0 }).collect();
            let value: std::vec::Vec<f32> = cells[..n].iter().zip(&mask).map(|(c, m)| c.0 * m).collect();
            let mut storage = std::vec![0.0f32; 4 * n];
            let mut s = Scratch::new(&mut storage, n).unwrap();
            warp(&value, &mask, rows, cols, u, &mut s).unwrap();
            let (v, w) = pixel_by_pixel(&value, &mask, (rows, cols), u);
            let bits = |x: &[f32]| x.iter().map(|v| v.to_bits()).collect::<std::vec::Vec<_>>();
            proptest::prop_assert_eq!(bits(&s.value[..n]), bits(&v));
            proptest::prop_assert_eq!(bits(&s.weight[..n]), bits(&w));
        }
    }

    #[test]
    fn a_whole_pixel_shift_moves_the_map_and_marks_the_uncovered_edge() {
        let (rows, cols) = (4, 3);
        let value: std::vec::Vec<f32> = (0..12).map(|v| v as f32 + 1.0).collect();
        let mask = [1.0f32; 12];
        let mut storage = [0.0f32; 48];
        let mut s = Scratch::new(&mut storage, 12).unwrap();
        warp(&value, &mask, rows, cols, [1.0, 0.0], &mut s).unwrap();
        // out(i) = in(i − 1): row 0 has no source.
        assert_eq!(&s.value[3..12], &value[0..9]);
        assert_eq!(&s.weight[0..3], &[0.0; 3]);
        assert_eq!(&s.weight[3..12], &[1.0; 9]);
    }

    #[test]
    fn a_half_pixel_shift_interpolates_and_is_normalized_by_the_mask() {
        let value = [2.0f32, 4.0, 0.0, 8.0];
        let mask = [1.0f32, 1.0, 0.0, 1.0];
        let mut storage = [0.0f32; 16];
        let mut s = Scratch::new(&mut storage, 4).unwrap();
        warp(&value, &mask, 1, 4, [0.0, 0.5], &mut s).unwrap();
        // out(k) = ½ in(k − 1) + ½ in(k − ½ … ): k = 1 → (2 + 4)/2 = 3 over a full mask.
        assert!((s.value[1] - 3.0).abs() < 1e-6);
        assert_eq!(s.weight[1], 1.0);
        // k = 2 mixes 4 (mask 1) and the hole (mask 0): the value is 4, its weight 0.
        assert!((s.value[2] - 4.0).abs() < 1e-6);
        assert_eq!(s.weight[2], 0.0);
    }
}
