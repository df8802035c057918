//! The 21 products of a symmetric 6 × 6 rank-one term `m jᵀ` (with `m = w j`) that the
//! normal equations keep: `m_c j_r` for `r ≥ c`, column by column (the lower triangle read
//! down its columns, which is also the upper triangle read along its rows). The refinement's
//! and the alignment's Gauss–Newton sums both add them, written out, so that the 21 adds are
//! independent of each other.

/// `[m0 j0, m0 j1, …, m0 j5, m1 j1, …, m5 j5]`.
#[inline(always)]
pub(crate) fn triangle_products(m: [f64; 6], j: [f64; 6]) -> [f64; 21] {
    let [m0, m1, m2, m3, m4, m5] = m;
    let [j0, j1, j2, j3, j4, j5] = j;
    [
        m0 * j0,
        m0 * j1,
        m0 * j2,
        m0 * j3,
        m0 * j4,
        m0 * j5,
        m1 * j1,
        m1 * j2,
        m1 * j3,
        m1 * j4,
        m1 * j5,
        m2 * j2,
        m2 * j3,
        m2 * j4,
        m2 * j5,
        m3 * j3,
        m3 * j4,
        m3 * j5,
        m4 * j4,
        m4 * j5,
        m5 * j5,
    ]
}
