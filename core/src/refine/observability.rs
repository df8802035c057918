//! What the terrain constrains (issue #19, "the monitor names the weak direction"): from the
//! normalized Gauss–Newton Hessian of the newer scan registered against itself
//! ([`super::gauss_newton::self_hessian`], [`super::gauss_newton::normalized_hessian`]), the
//! motion it constrains least and how well each axis of the estimate is constrained.
//!
//! The six axes are the rotations about x, y, z (radians times the scan's mean range, so
//! metres at that range, like the translations) and the translations along x, y, z, in the
//! frame the estimate is reported in. With `H = V Λ Vᵀ`:
//!
//! * the **weak direction** is the unit eigenvector of the smallest eigenvalue;
//! * the **information of axis i** is `1 / (H⁻¹)_ii = 1 / Σ_k V_ik² / λ_k`: the axis's
//!   constraint once the other five are free to absorb what they can (the marginal
//!   information), 0 for an axis the scan cannot see. A flat plane gives 0 for the two
//!   in-plane translations and the rotation about its normal, and about 1/3 or more for the
//!   others; a long corridor gives 0 along its axis. Eigenvalues are floored at
//!   [`EIGENVALUE_FLOOR`], so that a null direction does not leak into the axes it
//!   does not involve.
//!
//! A host gives an axis whose information is under the limit to its filter with that
//! axis's measurement noise inflated (or the axis dropped from the update), and keeps the
//! other axes of the estimate: the health word's `refine_weak_axes` says which.

use nalgebra::{Matrix3, Matrix6, Rotation3, SymmetricEigen, U6};

/// The axes: rotation x, y, z, then translation x, y, z.
pub const AXES: usize = 6;

/// Eigenvalues below this count as this much (the normalized Hessian's scale is 1).
pub const EIGENVALUE_FLOOR: f64 = 1e-9;

/// The observability figures of one scan.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Observability {
    /// The smallest eigenvalue of the normalized Hessian (frame-independent).
    pub min_eigenvalue: f32,
    /// Its unit eigenvector, signed so that its largest component is positive.
    pub weak_direction: [f32; AXES],
    /// The information of each axis, `1 / (H⁻¹)_ii` (0 to about 1).
    pub information: [f32; AXES],
}

/// The newer scan's normalized self-Hessian, decomposed once (model frame): the refiner's
/// degeneracy test reads its smallest eigenvalue, the health word its per-axis figures
/// ([`observability`]), with the terms and mean range that [`axis_sigma`] needs.
#[derive(Copy, Clone, Debug)]
pub struct SelfHessian {
    /// `H = V Λ Vᵀ`.
    pub eigen: SymmetricEigen<f64, U6>,
    /// Its terms (sampled points with a normal).
    pub terms: u32,
    /// Their mean range, metres (the normalization of the rotation block).
    pub mean_range_m: f32,
}

impl SelfHessian {
    /// Decomposes the normalized Hessian `h` of `terms` points at `mean_range_m`.
    pub fn new(h: Matrix6<f64>, terms: u32, mean_range_m: f32) -> SelfHessian {
        SelfHessian {
            eigen: SymmetricEigen::new(h),
            terms,
            mean_range_m,
        }
    }

    /// The smallest eigenvalue.
    pub fn min_eigenvalue(&self) -> f64 {
        self.eigen
            .eigenvalues
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min)
    }
}

impl PartialEq for SelfHessian {
    fn eq(&self, other: &Self) -> bool {
        self.eigen.eigenvalues == other.eigen.eigenvalues
            && self.eigen.eigenvectors == other.eigen.eigenvectors
            && self.terms == other.terms
            && self.mean_range_m == other.mean_range_m
    }
}

/// The figures of the self-Hessian `h` (model frame), reported in the frame that
/// `to_report` rotates model-frame vectors into (`None`: the model frame itself).
pub fn observability(h: &SelfHessian, to_report: Option<&Rotation3<f32>>) -> Observability {
    // δ_report = B δ_model with B = diag(R, R) for the two 3-blocks, so the report frame's
    // Hessian B H Bᵀ has the same eigenvalues and the eigenvectors B V.
    let eig = &h.eigen;
    let vectors = match to_report {
        Some(r) => {
            let r: Matrix3<f64> = r.matrix().cast();
            let mut b = Matrix6::zeros();
            b.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
            b.fixed_view_mut::<3, 3>(3, 3).copy_from(&r);
            b * eig.eigenvectors
        }
        None => eig.eigenvectors,
    };
    let (mut weakest, mut min) = (0, f64::INFINITY);
    for (k, &l) in eig.eigenvalues.iter().enumerate() {
        if l < min {
            (weakest, min) = (k, l);
        }
    }
    let mut direction = [0.0f32; AXES];
    let column = vectors.column(weakest);
    let largest = column
        .iter()
        .copied()
        .fold(0.0f64, |a, v| if v.abs() > a.abs() { v } else { a });
    let sign = if largest < 0.0 { -1.0 } else { 1.0 };
    for (d, v) in direction.iter_mut().zip(column.iter()) {
        *d = (sign * v) as f32;
    }
    let mut information = [0.0f32; AXES];
    for (i, info) in information.iter_mut().enumerate() {
        let variance: f64 = eig
            .eigenvalues
            .iter()
            .zip(vectors.column_iter())
            .map(|(&l, v)| {
                let vi = v.get(i).copied().unwrap_or(0.0);
                vi * vi / l.max(EIGENVALUE_FLOOR)
            })
            .sum();
        *info = if variance.is_finite() && variance > 0.0 {
            (1.0 / variance) as f32
        } else {
            0.0
        };
    }
    Observability {
        min_eigenvalue: if min.is_finite() {
            min as f32
        } else {
            f32::NAN
        },
        weak_direction: direction,
        information,
    }
}

/// The standard deviation of each axis of the estimate that the registration's noise gives
/// (a Cramér–Rao bound of the Gauss–Newton fit): `σ_i = σ_r · √((H_raw⁻¹)_ii)` with the
/// unnormalized Hessian `H_raw` of `terms` unit-weight points, that is
/// `σ_r / √(terms · information_i)`, divided by `mean_range_m` for the three rotations.
/// Radians for the rotations, metres for the translations; infinite for an axis of no
/// information, NaN without terms.
pub fn axis_sigma(
    information: &[f32; AXES],
    residual_m: f32,
    terms: u32,
    mean_range_m: f32,
) -> [f32; AXES] {
    let mut sigma = [f32::NAN; AXES];
    if terms == 0 || mean_range_m.is_nan() || mean_range_m <= 0.0 {
        return sigma;
    }
    for (i, (s, &info)) in sigma.iter_mut().zip(information.iter()).enumerate() {
        let metres = f64::from(residual_m) / libm::sqrt(f64::from(terms) * f64::from(info));
        let v = if i < 3 {
            metres / f64::from(mean_range_m)
        } else {
            metres
        };
        *s = v as f32;
    }
    sigma
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    /// The normalized Hessian of unit-weight point-to-plane terms (points `p`, normals `n`).
    fn hessian(terms: &[([f64; 3], [f64; 3])]) -> SelfHessian {
        let mut h = Matrix6::zeros();
        for (p, n) in terms {
            let (p, n) = (Vector3::from(*p), Vector3::from(*n));
            let c = p.cross(&n);
            let j = nalgebra::Vector6::new(c.x, c.y, c.z, n.x, n.y, n.z);
            h += j * j.transpose();
        }
        SelfHessian::new(h / terms.len() as f64, terms.len() as u32, 1.0)
    }

    fn flat_ground() -> Vec<([f64; 3], [f64; 3])> {
        let mut t = Vec::new();
        for i in -5..=5 {
            for k in -5..=5 {
                t.push(([i as f64 * 0.1, k as f64 * 0.1, 1.0], [0.0, 0.0, 1.0]));
            }
        }
        t
    }

    #[test]
    fn a_flat_plane_hides_its_in_plane_translations_and_the_turn_about_its_normal() {
        let o = observability(&hessian(&flat_ground()), None);
        assert!(o.min_eigenvalue.abs() < 1e-9);
        // rx, ry: seen (tilting the plane moves it); rz, tx, ty: not; tz: seen.
        for (i, want_seen) in [true, true, false, false, false, true]
            .into_iter()
            .enumerate()
        {
            assert_eq!(
                o.information[i] > 1e-3,
                want_seen,
                "axis {i}: {:?}",
                o.information
            );
        }
        // The weak direction lies in the null space: rz, tx, ty only.
        let d = o.weak_direction;
        assert!(
            d[0].abs() < 1e-4 && d[1].abs() < 1e-4 && d[5].abs() < 1e-4,
            "{d:?}"
        );
        let norm: f32 = d.iter().map(|v| v * v).sum();
        assert!((norm - 1.0).abs() < 1e-5);
    }

    #[test]
    fn the_axis_sigma_is_the_residual_over_the_root_of_the_information() {
        let info = [0.01, 0.04, 0.0, 0.25, 1.0, 0.0];
        let s = axis_sigma(&info, 0.2, 100, 50.0);
        // 0.2 / √(100 · 0.01) = 0.2 m at 50 m: 4 mrad.
        assert!((s[0] - 0.004).abs() < 1e-7, "{s:?}");
        assert!((s[1] - 0.002).abs() < 1e-7, "{s:?}");
        assert!(s[2].is_infinite() && s[5].is_infinite(), "{s:?}");
        assert!(
            (s[3] - 0.04).abs() < 1e-7 && (s[4] - 0.02).abs() < 1e-7,
            "{s:?}"
        );
        assert!(axis_sigma(&info, 0.2, 0, 50.0).iter().all(|v| v.is_nan()));
    }

    #[test]
    fn the_report_frame_rotates_the_axes() {
        // A plane normal to z seen in a frame turned 90° about x: the model's z is the
        // report frame's -y, so the report's y translation is the one seen.
        let to_report =
            Rotation3::from_axis_angle(&Vector3::x_axis(), core::f32::consts::FRAC_PI_2);
        let o = observability(&hessian(&flat_ground()), Some(&to_report));
        assert!(o.information[4] > 0.5, "{:?}", o.information);
        assert!(
            o.information[3] < 1e-3 && o.information[5] < 1e-3,
            "{:?}",
            o.information
        );
    }

    #[test]
    fn a_box_corner_constrains_every_axis() {
        let mut t = flat_ground();
        for (i, k) in [(-1, -1), (0, 1), (1, 0), (2, 2), (-2, 1)] {
            t.push(([1.0, i as f64 * 0.1, 1.0 + k as f64 * 0.1], [1.0, 0.0, 0.0]));
            t.push(([i as f64 * 0.1, 1.0, 1.0 + k as f64 * 0.1], [0.0, 1.0, 0.0]));
        }
        let o = observability(&hessian(&t), None);
        assert!(o.min_eigenvalue > 1e-4, "{}", o.min_eigenvalue);
        assert!(
            o.information.iter().all(|&v| v > 1e-4),
            "{:?}",
            o.information
        );
    }
}
