//! The 6 × 6 solve of the alignment's normal equations, in f64: Jacobi scaling, then a small
//! ridge relative to the scaled unit diagonal (an unobservable unknown stays at 0 instead of
//! dividing by zero), then Gauss–Jordan elimination without pivoting (the scaled system is
//! symmetric positive definite).

use libm::sqrt;

use super::UNKNOWNS;

/// The ridge added to the Jacobi-scaled diagonal.
pub const RIDGE: f64 = 1.0e-4;

/// Solves `a x = b` for a symmetric positive semi-definite `a`.
pub fn solve(a: &[[f64; UNKNOWNS]; UNKNOWNS], b: &[f64; UNKNOWNS]) -> [f64; UNKNOWNS] {
    let mut s = [0.0f64; UNKNOWNS];
    for (k, (sk, row)) in s.iter_mut().zip(a).enumerate() {
        *sk = 1.0 / sqrt(row.get(k).copied().unwrap_or(0.0) + 1.0e-20);
    }
    // aug = [S a S + ridge·I | S b].
    let mut aug = [[0.0f64; UNKNOWNS + 1]; UNKNOWNS];
    for (r, (dst, src)) in aug.iter_mut().zip(a).enumerate() {
        let sr = s.get(r).copied().unwrap_or(0.0);
        for (c, (d, v)) in dst.iter_mut().zip(src).enumerate() {
            *d = v * sr * s.get(c).copied().unwrap_or(0.0) + if r == c { RIDGE } else { 0.0 };
        }
        if let Some(last) = dst.last_mut() {
            *last = b.get(r).copied().unwrap_or(0.0) * sr;
        }
    }
    for j in 0..UNKNOWNS {
        let Some(pivot_row) = aug.get(j).copied() else {
            break;
        };
        let pivot = pivot_row.get(j).copied().unwrap_or(1.0);
        let mut row = pivot_row;
        for v in row.iter_mut() {
            *v /= pivot;
        }
        for (r, target) in aug.iter_mut().enumerate() {
            if r == j {
                *target = row;
                continue;
            }
            let factor = target.get(j).copied().unwrap_or(0.0);
            for (t, rv) in target.iter_mut().zip(&row) {
                *t -= factor * rv;
            }
        }
    }
    let mut x = [0.0f64; UNKNOWNS];
    for ((xk, row), sk) in x.iter_mut().zip(&aug).zip(&s) {
        *xk = row.last().copied().unwrap_or(0.0) * sk;
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_well_posed_system_is_solved_to_the_ridges_bias() {
        // a = diag(1..6) plus a coupling; x = [1, -2, 3, 0.5, -1, 2].
        let mut a = [[0.0f64; 6]; 6];
        for (i, row) in a.iter_mut().enumerate() {
            row[i] = 10.0 + i as f64;
            if i > 0 {
                row[i - 1] = 1.0;
            }
            if i < 5 {
                row[i + 1] = 1.0;
            }
        }
        let want = [1.0, -2.0, 3.0, 0.5, -1.0, 2.0];
        let mut b = [0.0f64; 6];
        for (bi, row) in b.iter_mut().zip(&a) {
            *bi = row.iter().zip(&want).map(|(x, y)| x * y).sum();
        }
        let x = solve(&a, &b);
        for (got, want) in x.iter().zip(&want) {
            assert!((got - want).abs() < 1e-3 * want.abs().max(1.0), "{x:?}");
        }
    }

    #[test]
    fn an_unobservable_unknown_stays_at_zero() {
        let mut a = [[0.0f64; 6]; 6];
        for (i, row) in a.iter_mut().enumerate().take(5) {
            row[i] = 4.0;
        }
        let b = [4.0, 8.0, 0.0, 0.0, -4.0, 0.0];
        let x = solve(&a, &b);
        assert!(x.iter().all(|v| v.is_finite()));
        assert_eq!(x[5], 0.0);
        assert!((x[1] - 2.0).abs() < 1e-3);
    }
}
