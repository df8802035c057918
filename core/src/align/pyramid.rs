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
        for (k, (v, m)) in vrow.iter_mut().zip(mrow.iter_mut()).enumerate() {
            let (mut sum_vm, mut sum_m) = (0.0f32, 0.0f32);
            for line in block.chunks_exact(cols) {
                for s in line.get(k * p..(k + 1) * p).ok_or(Error::BufferSize)? {
                    let present = if *s > 0.0 { 1.0 } else { 0.0 };
                    sum_vm += *s * present;
                    sum_m += present;
                }
            }
            let cm = sum_m / cell;
            *v = (sum_vm / cell) / cm.max(floor);
            *m = if cm > 0.0 { 1.0 } else { 0.0 };
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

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
