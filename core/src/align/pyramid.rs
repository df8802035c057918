//! The levels of the pyramid: the masked mean of each `p × p` cell of a depth map, and the
//! cell's mask (it has a return if any of its pixels has). At `p = 1`, the map itself and
//! the mask of its returns (depth > 0).

use crate::error::Error;

/// Pools the plane `src` (`cols` columns) into `value` and `mask`, each of the level's
/// `(rows / p) × (cols / p)` cells, as `avg_pool(v·m) / max(avg_pool(m), 1/p²)` (the
/// average pools divide the cell's sum by p², as ONNX's AveragePool does).
pub fn masked_pool(
    src: &[f32],
    cols: usize,
    p: usize,
    value: &mut [f32],
    mask: &mut [f32],
) -> Result<(), Error> {
    if p == 0 || cols == 0 || cols % p != 0 || value.len() != mask.len() {
        return Err(Error::BufferSize);
    }
    let lw = cols / p;
    if value.len() * p * p != src.len() {
        return Err(Error::BufferSize);
    }
    if p == 1 {
        for ((v, m), s) in value.iter_mut().zip(mask.iter_mut()).zip(src) {
            let present = if *s > 0.0 { 1.0 } else { 0.0 };
            *m = present;
            *v = *s;
        }
        return Ok(());
    }
    let cell = (p * p) as f32;
    let floor = 1.0 / cell;
    for (row_ix, (vrow, mrow)) in value
        .chunks_exact_mut(lw)
        .zip(mask.chunks_exact_mut(lw))
        .enumerate()
    {
        let block = src
            .get(row_ix * p * cols..(row_ix + 1) * p * cols)
            .ok_or(Error::BufferSize)?;
        // The cells' sums build in the output row (`vrow` the masked values', `mrow` the
        // returns'), a cell's pixels added row by row and left to right as one cell at a
        // time would: the pixel at offset `j` of every cell of the row in one loop, which
        // vectorizes.
        vrow.fill(0.0);
        mrow.fill(0.0);
        for line in block.chunks_exact(cols) {
            for j in 0..p {
                let pixels = line.iter().skip(j).step_by(p);
                for ((sum_vm, sum_m), s) in vrow.iter_mut().zip(mrow.iter_mut()).zip(pixels) {
                    let present = if *s > 0.0 { 1.0 } else { 0.0 };
                    *sum_vm += *s * present;
                    *sum_m += present;
                }
            }
        }
        for (v, m) in vrow.iter_mut().zip(mrow.iter_mut()) {
            let cm = *m / cell;
            *v = (*v / cell) / cm.max(floor);
            *m = if cm > 0.0 { 1.0 } else { 0.0 };
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// One cell at a time: its pixels row by row, left to right.
    fn cell_by_cell(
        src: &[f32],
        cols: usize,
        p: usize,
    ) -> (std::vec::Vec<f32>, std::vec::Vec<f32>) {
        let (lh, lw) = (src.len() / cols / p, cols / p);
        let cell = (p * p) as f32;
        let (mut v, mut m) = (std::vec::Vec::new(), std::vec::Vec::new());
        for r in 0..lh {
            for k in 0..lw {
                let (mut sum_vm, mut sum_m) = (0.0f32, 0.0f32);
                for line in 0..p {
                    for j in 0..p {
                        let s = src[(r * p + line) * cols + k * p + j];
                        let present = if s > 0.0 { 1.0 } else { 0.0 };
                        sum_vm += s * present;
                        sum_m += present;
                    }
                }
                let cm = sum_m / cell;
                v.push((sum_vm / cell) / cm.max(1.0 / cell));
                m.push(if cm > 0.0 { 1.0 } else { 0.0 });
            }
        }
        (v, m)
    }

    proptest::proptest! {
        #[test]
        fn the_pool_is_the_cell_by_cell_pool(
            p in 2usize..5,
            (lh, lw) in (1usize..6, 1usize..6),
            pixels in proptest::collection::vec(prop_oneof![3 => 0.0f32..30.0, 1 => proptest::strategy::Just(0.0f32)], 900),
        ) {
            let cols = lw * p;
            let src = &pixels[..lh * p * cols];
            let (mut v, mut m) = (std::vec![0.0f32; lh * lw], std::vec![0.0f32; lh * lw]);
            masked_pool(src, cols, p, &mut v, &mut m).unwrap();
            let (want_v, want_m) = cell_by_cell(src, cols, p);
            let bits = |x: &[f32]| x.iter().map(|v| v.to_bits()).collect::<std::vec::Vec<_>>();
            proptest::prop_assert_eq!(bits(&v), bits(&want_v));
            proptest::prop_assert_eq!(bits(&m), bits(&want_m));
        }
    }

    #[test]
    fn a_cell_is_the_mean_of_its_returns_and_the_mask_marks_any_return() {
        // 4 × 4 plane, cells of 2: the top-left cell has returns 2 and 4 (two empty pixels).
        let src = [
            2.0, 0.0, 1.0, 1.0, //
            0.0, 4.0, 1.0, 3.0, //
            0.0, 0.0, 5.0, 5.0, //
            0.0, 0.0, 5.0, 5.0,
        ];
        let (mut v, mut m) = ([0.0f32; 4], [0.0f32; 4]);
        masked_pool(&src, 4, 2, &mut v, &mut m).unwrap();
        assert_eq!(v, [3.0, 1.5, 0.0, 5.0]);
        assert_eq!(m, [1.0, 1.0, 0.0, 1.0]);
    }

    #[test]
    fn full_resolution_is_the_map_and_its_returns() {
        let src = [0.0, 2.5, -1.0, 3.0];
        let (mut v, mut m) = ([9.0f32; 4], [9.0f32; 4]);
        masked_pool(&src, 2, 1, &mut v, &mut m).unwrap();
        assert_eq!(v, src);
        assert_eq!(m, [0.0, 1.0, 0.0, 1.0]);
    }

    #[test]
    fn sizes_that_do_not_fit_are_refused() {
        let (mut v, mut m) = ([0.0f32; 4], [0.0f32; 4]);
        assert_eq!(
            masked_pool(&[0.0; 15], 4, 2, &mut v, &mut m),
            Err(Error::BufferSize)
        );
        assert_eq!(
            masked_pool(&[0.0; 16], 3, 2, &mut v, &mut m),
            Err(Error::BufferSize)
        );
    }
}
