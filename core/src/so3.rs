//! SO(3): the nearest proper rotation to any 3×3 matrix, in a fixed number of operations,
//! and the conversions to and from quaternions and roll/pitch/yaw.
//!
//! The network regresses the nine entries of R freely (paper §2.1, eq. 2–3: "free of SO(3)
//! constraints rotation matrices, at the testing stage"). [`nearest_rotation`] maps them to
//! the proper rotation closest in the Frobenius norm, i.e. the R ∈ SO(3) maximizing
//! tr(Rᵀ M). With R = R(q) that trace is the quadratic form qᵀ K q of a symmetric 4×4 matrix K
//! built from M (Horn 1987; Bar-Itzhack 2000), so the answer is the unit eigenvector of K's
//! largest eigenvalue. It is found with a **fixed** number of cyclic Jacobi sweeps (no
//! convergence loop), in `f64`. Because the answer is a unit quaternion, it is a proper
//! rotation by construction, also when det M < 0, where the polar factor would be a
//! reflection.
//!
//! # Conventions
//!
//! * Quaternions are Hamilton, `q = w + xi + yj + zk`, acting actively: `v' = q v q*`,
//!   the same rotation as the matrix `R(q)`; nalgebra's `UnitQuaternion` is used as is.
//! * Roll/pitch/yaw are **intrinsic Z-Y-X** (yaw ψ about z, then pitch θ about the new y,
//!   then roll φ about the newest x), that is `R = Rz(ψ) · Ry(θ) · Rx(φ)`. Pitch lies in
//!   [−π/2, π/2], roll and yaw in (−π, π]. At gimbal lock (|θ| = π/2) roll is reported as 0
//!   and the whole rotation about the vertical goes into yaw.

use crate::error::Error;
use nalgebra::{Matrix3, Quaternion, Rotation3, UnitQuaternion};

/// Cyclic Jacobi sweeps over the 6 off-diagonal pairs of K. Jacobi converges quadratically;
/// for a 4×4 matrix the off-diagonal mass is below f64 rounding after 4–5 sweeps, so 8 is a
/// fixed bound with margin (tested on 10,000 random and adversarial matrices).
pub const JACOBI_SWEEPS: usize = 8;

/// Relative determinant below which a matrix counts as rank deficient:
/// `|det M| < RANK_TOL · (‖M‖_F / √3)³` (equal to 1 for any orthogonal M).
pub const RANK_TOL: f64 = 1e-6;

/// (1/√3)³ = 1/(3√3): |det| of an orthogonal matrix scaled to ‖·‖_F = 1.
const UNIT_DET: f64 = 0.192_450_089_729_875_25;

/// The nearest proper rotation to `m` (f32 in, f32 out; computed in f64).
///
/// Errors: [`Error::NonFinite`] for NaN/∞ entries, [`Error::RankDeficient`] for (numerically)
/// singular matrices, the zero matrix included.
pub fn nearest_rotation(m: &Matrix3<f32>) -> Result<Rotation3<f32>, Error> {
    let q = nearest_rotation_f64(&m.cast::<f64>())?;
    Ok(q.to_rotation_matrix().cast::<f32>())
}

/// The nearest proper rotation to `m`, as a unit quaternion with `w ≥ 0`.
pub fn nearest_rotation_f64(m: &Matrix3<f64>) -> Result<UnitQuaternion<f64>, Error> {
    if !m.iter().all(|v| v.is_finite()) {
        return Err(Error::NonFinite);
    }
    let norm = m.norm();
    if !(norm > 0.0 && norm.is_finite()) {
        return Err(Error::RankDeficient);
    }
    let a = m / norm;
    if a.determinant().abs() < RANK_TOL * UNIT_DET {
        return Err(Error::RankDeficient);
    }
    let mut k = k_matrix(&a);
    let mut v = [[0.0f64; 4]; 4];
    for (i, row) in v.iter_mut().enumerate() {
        if let Some(d) = row.get_mut(i) {
            *d = 1.0;
        }
    }
    for _ in 0..JACOBI_SWEEPS {
        for (p, q) in [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)] {
            jacobi_rotate(&mut k, &mut v, p, q);
        }
    }
    // The column of V of the largest eigenvalue (diagonal of the rotated K).
    let mut best = 0;
    for i in 1..4 {
        if at(&k, i, i) > at(&k, best, best) {
            best = i;
        }
    }
    let (w, x, y, z) = (
        at(&v, 0, best),
        at(&v, 1, best),
        at(&v, 2, best),
        at(&v, 3, best),
    );
    let sign = if w < 0.0 { -1.0 } else { 1.0 };
    let q = Quaternion::new(sign * w, sign * x, sign * y, sign * z);
    Ok(UnitQuaternion::new_normalize(q))
}

/// ‖MᵀM − I‖_F: how far `m` is from orthonormal before correction (0 for a rotation).
pub fn orthonormality_residual(m: &Matrix3<f32>) -> f32 {
    let m = m.cast::<f64>();
    (m.transpose() * m - Matrix3::identity()).norm() as f32
}

/// The rotation matrix of a unit quaternion.
pub fn rotation_from_quaternion(q: &UnitQuaternion<f32>) -> Rotation3<f32> {
    q.to_rotation_matrix()
}

/// The unit quaternion (w ≥ 0) of a rotation matrix (closed form, no iteration).
pub fn quaternion_from_rotation(r: &Rotation3<f32>) -> UnitQuaternion<f32> {
    let q = UnitQuaternion::from_rotation_matrix(r);
    if q.w < 0.0 {
        UnitQuaternion::new_unchecked(-q.into_inner())
    } else {
        q
    }
}

/// Roll, pitch, yaw (radians) of `r`, intrinsic Z-Y-X: `r = Rz(yaw) · Ry(pitch) · Rx(roll)`.
pub fn rpy_from_rotation(r: &Rotation3<f32>) -> [f32; 3] {
    let m = r.matrix();
    let (r11, r21, r31) = (m.m11, m.m21, m.m31);
    let (r32, r33) = (m.m32, m.m33);
    let pitch = libm::atan2f(-r31, libm::hypotf(r32, r33));
    let cp = libm::hypotf(r11, r21);
    if cp > 1e-6 {
        [libm::atan2f(r32, r33), pitch, libm::atan2f(r21, r11)]
    } else {
        // Gimbal lock: only yaw ∓ roll is defined; put it all into yaw.
        let (r12, r22) = (m.m12, m.m22);
        [0.0, pitch, libm::atan2f(-r12, r22)]
    }
}

/// The rotation `Rz(yaw) · Ry(pitch) · Rx(roll)` (intrinsic Z-Y-X).
pub fn rotation_from_rpy(roll: f32, pitch: f32, yaw: f32) -> Rotation3<f32> {
    Rotation3::from_euler_angles(roll, pitch, yaw)
}

/// The angle of the rotation between `a` and `b` (of `aᵀ b`), degrees.
pub fn angle_between_deg(a: &Rotation3<f32>, b: &Rotation3<f32>) -> f32 {
    (a.inverse() * b).angle().to_degrees()
}

/// K with tr(R(q)ᵀ M) = qᵀ K q for q = (w, x, y, z).
fn k_matrix(m: &Matrix3<f64>) -> [[f64; 4]; 4] {
    let (m11, m12, m13) = (m.m11, m.m12, m.m13);
    let (m21, m22, m23) = (m.m21, m.m22, m.m23);
    let (m31, m32, m33) = (m.m31, m.m32, m.m33);
    [
        [m11 + m22 + m33, m32 - m23, m13 - m31, m21 - m12],
        [m32 - m23, m11 - m22 - m33, m12 + m21, m13 + m31],
        [m13 - m31, m12 + m21, -m11 + m22 - m33, m23 + m32],
        [m21 - m12, m13 + m31, m23 + m32, -m11 - m22 + m33],
    ]
}

fn at(a: &[[f64; 4]; 4], i: usize, j: usize) -> f64 {
    a.get(i).and_then(|r| r.get(j)).copied().unwrap_or(0.0)
}

fn set(a: &mut [[f64; 4]; 4], i: usize, j: usize, v: f64) {
    if let Some(x) = a.get_mut(i).and_then(|r| r.get_mut(j)) {
        *x = v;
    }
}

/// One Jacobi rotation zeroing K[p][q] (Golub & Van Loan, Alg. 8.4.1), accumulated into V.
fn jacobi_rotate(k: &mut [[f64; 4]; 4], v: &mut [[f64; 4]; 4], p: usize, q: usize) {
    let apq = at(k, p, q);
    if apq == 0.0 {
        return;
    }
    let tau = (at(k, q, q) - at(k, p, p)) / (2.0 * apq);
    let t = if tau.abs() > 1e150 {
        0.5 / tau
    } else {
        let t = 1.0 / (tau.abs() + libm::sqrt(1.0 + tau * tau));
        if tau < 0.0 {
            -t
        } else {
            t
        }
    };
    let c = 1.0 / libm::sqrt(1.0 + t * t);
    let s = t * c;
    // K ← Jᵀ K J: columns, then rows.
    for i in 0..4 {
        let (kip, kiq) = (at(k, i, p), at(k, i, q));
        set(k, i, p, c * kip - s * kiq);
        set(k, i, q, s * kip + c * kiq);
    }
    for j in 0..4 {
        let (kpj, kqj) = (at(k, p, j), at(k, q, j));
        set(k, p, j, c * kpj - s * kqj);
        set(k, q, j, s * kpj + c * kqj);
    }
    for i in 0..4 {
        let (vip, viq) = (at(v, i, p), at(v, i, q));
        set(v, i, p, c * vip - s * viq);
        set(v, i, q, s * vip + c * viq);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identity_and_reflection() {
        let r = nearest_rotation(&Matrix3::identity()).unwrap();
        assert!((r.matrix() - Matrix3::identity()).norm() < 1e-7);
        // diag(1, 1, -1) is a reflection; nearest rotations are the π-turns about x or y,
        // e.g. diag(1, -1, -1) (both at distance 2). Any of them must be proper.
        let r = nearest_rotation(&Matrix3::from_diagonal(&nalgebra::Vector3::new(
            1.0, 1.0, -1.0,
        )))
        .unwrap();
        assert!((r.matrix().determinant() - 1.0).abs() < 1e-6);
    }

    #[test]
    fn errors() {
        assert_eq!(
            nearest_rotation(&Matrix3::zeros()),
            Err(Error::RankDeficient)
        );
        let mut m = Matrix3::<f32>::identity();
        m.m22 = 0.0;
        assert_eq!(nearest_rotation(&m), Err(Error::RankDeficient));
        m.m22 = f32::NAN;
        assert_eq!(nearest_rotation(&m), Err(Error::NonFinite));
        m.m22 = f32::INFINITY;
        assert_eq!(nearest_rotation(&m), Err(Error::NonFinite));
    }
}
