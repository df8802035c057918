//! so3 against an SVD reference (nalgebra's SVD, tests only) and the angle conventions.

use lidarpose_core::so3::{
    nearest_rotation, orthonormality_residual, quaternion_from_rotation, rotation_from_quaternion,
    rotation_from_rpy, rpy_from_rotation,
};
use lidarpose_core::Error;
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use proptest::prelude::*;
use proptest::strategy::ValueTree;
use proptest::test_runner::{RngAlgorithm, TestRng, TestRunner};
use std::cell::Cell;

/// The nearest proper rotation by SVD: U diag(1, 1, det(U Vᵀ)) Vᵀ, the sign on the
/// smallest singular value. Also returns the relative gap that decides its uniqueness.
fn svd_reference(m: &Matrix3<f64>) -> (Matrix3<f64>, f64) {
    let svd = m.svd(true, true);
    let (u, vt) = (svd.u.unwrap(), svd.v_t.unwrap());
    let s = svd.singular_values;
    let i_min = s.imin();
    let det = (u * vt).determinant().signum();
    let mut d = Vector3::repeat(1.0);
    d[i_min] = det;
    let r = u * Matrix3::from_diagonal(&d) * vt;
    let mut sorted = [s[0], s[1], s[2]];
    sorted.sort_by(|a, b| b.total_cmp(a));
    // For det < 0 the answer is unique only if σ2 > σ3; for det > 0 if σ2 + σ3 > 0.
    let gap = if det < 0.0 {
        sorted[1] - sorted[2]
    } else {
        sorted[1] + sorted[2]
    };
    (r, gap / sorted[0])
}

fn perturbed_matrix() -> impl Strategy<Value = Matrix3<f32>> {
    (
        prop::array::uniform3(-1.0f64..1.0),
        0.0f64..std::f64::consts::PI,
        prop_oneof![Just(0.0f64), 1e-6f64..1e-3, 1e-3f64..0.3, 0.3f64..1.0],
        prop::array::uniform9(-1.0f64..1.0),
        0..3u8,
        0.05f64..20.0,
    )
        .prop_map(|(axis, angle, eps, noise, reflect, scale)| {
            let axis = Vector3::from(axis);
            let axis = if axis.norm() > 1e-3 {
                axis.normalize()
            } else {
                Vector3::z()
            };
            let r = Rotation3::from_axis_angle(&nalgebra::Unit::new_unchecked(axis), angle);
            let flip = match reflect {
                0 => Matrix3::identity(),
                1 => Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, -1.0)),
                _ => -Matrix3::identity(),
            };
            let m = (r.matrix() * flip + Matrix3::from_row_slice(&noise) * eps) * scale;
            m.cast::<f32>()
        })
}

/// 10,000 perturbed rotations, about two thirds of them reflections (det < 0), from a fixed
/// seed: agreement with the SVD nearest rotation to 1e-5, orthonormal to 1e-6, det = +1.
#[test]
fn agrees_with_svd_reference_on_10000_matrices() {
    let config = ProptestConfig {
        cases: 10_000,
        failure_persistence: None,
        ..ProptestConfig::default()
    };
    let rng = TestRng::deterministic_rng(RngAlgorithm::ChaCha);
    let mut runner = TestRunner::new_with_rng(config, rng);
    let compared = Cell::new(0usize);
    let non_unique = Cell::new(0usize);
    let rank_deficient = Cell::new(0usize);
    let reflections = Cell::new(0usize);
    let worst = Cell::new(0.0f64);
    let result = runner.run(&perturbed_matrix(), |m| {
        let m64 = m.cast::<f64>();
        if m64.determinant() < 0.0 {
            reflections.set(reflections.get() + 1);
        }
        let r = match nearest_rotation(&m) {
            Ok(r) => r,
            Err(e) => {
                prop_assert_eq!(e, Error::RankDeficient);
                prop_assert!(m64.determinant().abs() < 1e-4 * m64.norm().powi(3));
                rank_deficient.set(rank_deficient.get() + 1);
                return Ok(());
            }
        };
        let r = r.matrix();
        let ortho = (r.transpose() * r - Matrix3::identity()).abs().max();
        prop_assert!(ortho <= 1e-6, "RtR - I = {}", ortho);
        prop_assert!((r.determinant() - 1.0).abs() <= 1e-6);
        let (reference, gap) = svd_reference(&m64);
        if gap < 1e-6 {
            // The nearest rotation is not unique there: any proper one at the same
            // distance is right.
            non_unique.set(non_unique.get() + 1);
            let d = |x: &Matrix3<f64>| (x - m64).norm();
            prop_assert!((d(&r.cast::<f64>()) - d(&reference)).abs() < 1e-5 * m64.norm());
            return Ok(());
        }
        let err = (r.cast::<f64>() - reference).abs().max();
        worst.set(worst.get().max(err));
        compared.set(compared.get() + 1);
        prop_assert!(err <= 1e-5, "max |R - R_svd| = {} (gap {})", err, gap);
        Ok(())
    });
    result.unwrap();
    println!(
        "compared {}, non-unique {}, rank-deficient {}, reflections {}, worst |R - R_svd| {:.3e}",
        compared.get(),
        non_unique.get(),
        rank_deficient.get(),
        reflections.get(),
        worst.get()
    );
    // Exact reflections (no noise, a sixth of the cases) have no unique nearest rotation;
    // every other case is compared element by element.
    assert!(
        compared.get() >= 8_000,
        "the reference must decide the noisy cases"
    );
    assert!(non_unique.get() <= 2_000);
    assert!(
        reflections.get() >= 3_000,
        "reflections must be well represented"
    );
}

#[test]
fn rank_deficient_and_non_finite_inputs_are_errors() {
    let rank2 = Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 1.0, 0.0);
    assert_eq!(nearest_rotation(&rank2), Err(Error::RankDeficient));
    let rank1 = Vector3::new(1.0f32, 2.0, 3.0) * Vector3::new(0.5f32, -1.0, 2.0).transpose();
    assert_eq!(nearest_rotation(&rank1), Err(Error::RankDeficient));
    assert_eq!(
        nearest_rotation(&Matrix3::zeros()),
        Err(Error::RankDeficient)
    );
    for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY] {
        let mut m = Matrix3::identity();
        m[(1, 2)] = bad;
        assert_eq!(nearest_rotation(&m), Err(Error::NonFinite));
    }
    // Huge but finite entries are fine.
    let big = Matrix3::<f32>::identity() * 1e30;
    assert!(nearest_rotation(&big).is_ok());
}

#[test]
fn residual_measures_distance_from_orthonormal() {
    assert!(orthonormality_residual(&Matrix3::identity()) < 1e-7);
    let m = Matrix3::from_diagonal(&Vector3::new(1.1f32, 1.0, 1.0));
    assert!((orthonormality_residual(&m) - 0.21).abs() < 1e-5);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2_000))]

    /// rotation_from_rpy(φ, θ, ψ) is Rz(ψ) · Ry(θ) · Rx(φ) (intrinsic Z-Y-X), built here from
    /// axis-angle quaternions, and rpy_from_rotation inverts it.
    #[test]
    fn rpy_is_intrinsic_zyx(roll in -3.1f32..3.1, pitch in -1.55f32..1.55, yaw in -3.1f32..3.1) {
        let qz = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw);
        let qy = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), pitch);
        let qx = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), roll);
        let q = qz * qy * qx;
        let r = rotation_from_rpy(roll, pitch, yaw);
        prop_assert!((r.matrix() - rotation_from_quaternion(&q).matrix()).abs().max() < 1e-6);
        let [r2, p2, y2] = rpy_from_rotation(&r);
        prop_assert!((r2 - roll).abs() < 2e-4 && (p2 - pitch).abs() < 2e-4 && (y2 - yaw).abs() < 2e-4,
            "{:?} vs {:?}", [r2, p2, y2], [roll, pitch, yaw]);
        let q2 = quaternion_from_rotation(&r);
        prop_assert!(q2.w >= 0.0);
        prop_assert!(q2.angle_to(&q) < 1e-3);
    }

    /// At and near gimbal lock the angles still rebuild the same rotation.
    #[test]
    fn rpy_round_trips_at_gimbal_lock(roll in -3.1f32..3.1, yaw in -3.1f32..3.1, sign in prop::bool::ANY) {
        let pitch = if sign { std::f32::consts::FRAC_PI_2 } else { -std::f32::consts::FRAC_PI_2 };
        let r = rotation_from_rpy(roll, pitch, yaw);
        let [a, b, c] = rpy_from_rotation(&r);
        let back = rotation_from_rpy(a, b, c);
        prop_assert!((back.matrix() - r.matrix()).abs().max() < 1e-3);
    }
}

/// The same matrix gives the same bits whatever was computed before it and on whichever thread:
/// no warm start, cache or other state carried between calls (what a fixed-iteration,
/// deterministic flight routine promises). 500 matrices once in order on this thread, then in
/// reverse on another, bit for bit.
#[test]
fn nearest_rotation_carries_no_state_between_calls() {
    let mut runner = TestRunner::new_with_rng(
        ProptestConfig::default(),
        TestRng::deterministic_rng(RngAlgorithm::ChaCha),
    );
    let strategy = perturbed_matrix();
    let inputs: Vec<Matrix3<f32>> = (0..500)
        .map(|_| strategy.new_tree(&mut runner).unwrap().current())
        .collect();
    let bits = |m: &Matrix3<f32>| -> Option<[u32; 9]> {
        let r = nearest_rotation(m).ok()?;
        Some(core::array::from_fn(|i| r.matrix()[i].to_bits()))
    };
    let forward: Vec<_> = inputs.iter().map(bits).collect();
    assert!(forward.iter().filter(|b| b.is_some()).count() > 450);
    let backward: Vec<_> = std::thread::scope(|s| {
        s.spawn(|| inputs.iter().rev().map(bits).collect::<Vec<_>>())
            .join()
            .unwrap()
    });
    for (i, (f, b)) in forward.iter().zip(backward.iter().rev()).enumerate() {
        assert_eq!(f, b, "matrix {i}: {:?}", inputs[i]);
    }
}

/// The input is normalized by its Frobenius norm first, so a power-of-two scale, exact in
/// floating point, changes no bit of the answer (a scale the normalization missed would).
#[test]
fn nearest_rotation_is_exactly_scale_free_under_powers_of_two() {
    let m = Matrix3::new(0.9f32, -0.2, 0.1, 0.25, 1.1, -0.05, -0.1, 0.02, -0.95);
    let want = nearest_rotation(&m).unwrap();
    for k in [-20, -3, -1, 1, 4, 30] {
        let scaled = m * 2f32.powi(k);
        let got = nearest_rotation(&scaled).unwrap();
        assert_eq!(
            got.matrix().as_slice(),
            want.matrix().as_slice(),
            "scale 2^{k}"
        );
    }
    // A scale that is not a power of two moves the answer by rounding only.
    let got = nearest_rotation(&(m * 3.7)).unwrap();
    assert!((got.matrix() - want.matrix()).abs().max() < 1e-6);
}
