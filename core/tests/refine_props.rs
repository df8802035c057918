//! The refinement on synthetic flash scans of an analytic surface: it recovers a known motion
//! from a seed metres off, and no input (NaN, infinities, huge or tiny values, any seed) makes
//! it panic or return a non-finite or improper pose.

use lidarpose_core::profile::Sensor;
use lidarpose_core::refine::{RefineConfig, Refiner};
use lidarpose_core::RelativePose;
use nalgebra::{Rotation3, Vector3};
use proptest::prelude::*;

/// Bumpy ground: 6 m and 2 m swells, in the frame of the first scan, 300 m below it along
/// the boresight (optical z).
fn depth(x: f32, y: f32) -> f32 {
    300.0 + 6.0 * (x / 23.0).sin() * (y / 17.0).cos() + 2.0 * (x / 7.0).cos()
}

/// The simulator's 128 × 128, 20° flash scan of that ground from a sensor at `pose` (frame 0
/// → the sensor: a point p of frame 0 is at R p + T in the sensor).
fn flash_scan(pose: &RelativePose) -> Vec<[f32; 3]> {
    let f = 64.0 / 10f32.to_radians().tan();
    let inv_r = pose.rotation.inverse();
    let origin = -(inv_r * pose.translation); // the sensor in frame 0
    let mut out = Vec::with_capacity(128 * 128);
    for v in 0..128 {
        for u in 0..128 {
            let d_s = Vector3::new(
                (u as f32 + 0.5 - 64.0) / f,
                (v as f32 + 0.5 - 64.0) / f,
                1.0,
            );
            let d = inv_r * d_s;
            // March t until the ray meets z = depth(x, y) (fixed point).
            let mut t = (depth(origin.x, origin.y) - origin.z) / d.z;
            for _ in 0..30 {
                let p = origin + d * t;
                t = (depth(p.x, p.y) - origin.z) / d.z;
            }
            let p = d_s * t;
            out.push([p.x, p.y, p.z]);
        }
    }
    out
}

fn refiner() -> Refiner<Vec<f32>> {
    Refiner::with_owned_storage(Sensor::FlashLunar.refine()).unwrap()
}

#[test]
fn recovers_a_known_motion_from_a_seed_metres_off() {
    let truth = RelativePose {
        rotation: Rotation3::from_euler_angles(0.002, -0.003, 0.004),
        translation: Vector3::new(1.5, -0.8, 4.0),
    };
    let mut r = refiner();
    r.prepare(&flash_scan(&RelativePose::identity()));
    r.commit();
    r.prepare(&flash_scan(&truth));
    let seed = RelativePose {
        rotation: Rotation3::from_euler_angles(0.0, 0.0, 0.003) * truth.rotation,
        translation: truth.translation + Vector3::new(0.8, 0.5, -1.0),
    };
    let out = r.refine(&seed);
    assert!(out.applied(), "{out:?}");
    let dt = (out.relative.translation - truth.translation).norm();
    let dr = (out.relative.rotation.inverse() * truth.rotation)
        .angle()
        .to_degrees();
    assert!(
        dt < 0.02 && dr < 0.005,
        "translation {dt} m, rotation {dr}° off; {out:?}"
    );
    assert!(
        out.inlier_fraction > 0.95 && out.residual_m < 0.05,
        "{out:?}"
    );
}

fn value() -> impl Strategy<Value = f32> {
    prop_oneof![
        4 => -500.0f32..500.0,
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => Just(f32::NEG_INFINITY),
        1 => Just(f32::MAX),
        1 => Just(f32::MIN_POSITIVE),
        1 => Just(0.0f32),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn no_input_panics_or_returns_an_improper_pose(
        a in prop::collection::vec([value(), value(), value()], 0..400),
        b in prop::collection::vec([value(), value(), value()], 0..400),
        axis in [-1.0f32..1.0, -1.0f32..1.0, -1.0f32..1.0],
        t in [value(), value(), value()],
        spinning in any::<bool>(),
    ) {
        let sensor = if spinning { Sensor::Vlp16Drone.grid() } else { Sensor::FlashLunar.grid() };
        let mut r = Refiner::with_owned_storage(RefineConfig::projective(sensor, 3, 1)).unwrap();
        // The first scan adds the real ground too, so that some frames do get matches.
        let ground = flash_scan(&RelativePose::identity());
        let first: Vec<[f32; 3]> = a.iter().copied().chain(ground.iter().copied().step_by(7)).collect();
        r.prepare(&first);
        r.commit();
        r.prepare(&b);
        let translation = Vector3::from(t);
        let seed = RelativePose {
            rotation: Rotation3::new(Vector3::from(axis)),
            translation: if translation.iter().all(|v| v.is_finite()) { translation } else { Vector3::zeros() },
        };
        let out = r.refine(&seed);
        prop_assert!((0.0..=1.0).contains(&out.inlier_fraction));
        prop_assert!(out.min_eigenvalue.is_finite() && out.min_eigenvalue >= -1e-6);
        if out.applied() {
            let m = out.relative.rotation.matrix();
            prop_assert!((m.transpose() * m - nalgebra::Matrix3::identity()).norm() < 1e-4);
            prop_assert!(m.determinant() > 0.0);
            prop_assert!(out.relative.translation.iter().all(|v| v.is_finite()));
        } else {
            prop_assert_eq!(out.relative, seed);
        }
    }
}

proptest! {
    /// The pinhole cell without a floor call is the documented
    /// `(⌊f_y y/z + H/2⌋, ⌊f_x x/z + W/2⌋)` on the grid, for any point.
    #[test]
    fn the_pinhole_cell_is_the_floor_of_the_projection(
        x in prop_oneof![-400.0f32..400.0, Just(f32::NAN), Just(-0.0f32), Just(f32::INFINITY)],
        y in -400.0f32..400.0,
        z in prop_oneof![-10.0f32..1500.0, Just(0.0f32), Just(f32::MIN_POSITIVE)],
    ) {
        use lidarpose_core::refine::grid::SensorGrid;
        let (width, height, focal) = (128u16, 96u16, [363.0f32, 350.5]);
        let grid = SensorGrid::Pinhole { width, height, focal };
        let want = if z.is_nan() || z <= 0.0 {
            None
        } else {
            let u = libm::floorf(focal[0] * x / z + 0.5 * f32::from(width));
            let v = libm::floorf(focal[1] * y / z + 0.5 * f32::from(height));
            (u >= 0.0 && u < f32::from(width) && v >= 0.0 && v < f32::from(height))
                .then_some((v as usize, u as usize))
        };
        prop_assert_eq!(grid.cell([x, y, z]), want);
    }
}

/// Deskew is for rolling sweeps: on a flash LiDAR's grid (a global shutter) it is refused.
#[test]
fn deskew_on_a_pinhole_grid_is_an_invalid_config() {
    use lidarpose_core::profile::Sensor;
    use lidarpose_core::refine::RefineConfig;
    let flash = RefineConfig {
        deskew: true,
        ..Sensor::FlashLunar.refine()
    };
    assert_eq!(flash.validate(), Err(lidarpose_core::Error::InvalidConfig));
    let vlp16 = RefineConfig {
        deskew: true,
        ..Sensor::Vlp16Drone.refine()
    };
    assert_eq!(vlp16.validate(), Ok(()));
}
