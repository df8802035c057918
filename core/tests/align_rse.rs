//! The direct alignment on the `rse` modality's range image (issue #21): turned into the
//! boresight depth first (`AlignInput::OrthographicDepth`), a sideways move of the flash LiDAR
//! over rolling ground is a shift of the map and no change of its values, as on the depth
//! projection's XY plane; on the raw range image the sensor-fixed `1 / cos e` bowl gets in
//! the way. And the refiner registers from the images' organized scan as from its own grid.

use lidarpose_core::align::{AlignConfig, AlignInput, Aligner, Level};
use lidarpose_core::profile::Sensor;
use lidarpose_core::refine::grid::SensorGrid;
use lidarpose_core::{Modality, Normalization, ProjectionConfig, Projector};

/// Rolling ground 100 m below the sensor: z = 100 + 1.5 sin(x / 4) cos(y / 6) + 0.8 sin(y / 3).
fn ground(x: f32, y: f32) -> f32 {
    100.0 + 1.5 * (x / 4.0).sin() * (y / 6.0).cos() + 0.8 * (y / 3.0).sin()
}

/// One return per pixel of the flash grid, the sensor at (`dx`, 0, 0) over the ground.
fn scan(dx: f32) -> Vec<[f32; 3]> {
    let SensorGrid::Pinhole {
        width,
        height,
        focal,
    } = Sensor::FlashLunar.grid()
    else {
        return Vec::new();
    };
    let mut pts = Vec::new();
    for v in 0..height {
        for u in 0..width {
            let x = (f32::from(u) + 0.5 - 0.5 * f32::from(width)) / focal[0];
            let y = (f32::from(v) + 0.5 - 0.5 * f32::from(height)) / focal[1];
            // The ray (x, y, 1)·z meets the ground where z = ground(dx + x z, y z).
            let mut z = 100.0;
            for _ in 0..50 {
                z = ground(dx + x * z, y * z);
            }
            pts.push([x * z, y * z, z]);
        }
    }
    pts
}

fn features(input: AlignInput, projection: ProjectionConfig) -> [f32; 9] {
    let mut projector = Projector::with_owned_storage(projection).unwrap();
    projector.push(&scan(0.0)).unwrap();
    projector.push(&scan(1.0)).unwrap();
    let pair = projector.pair().unwrap();
    let cfg = AlignConfig {
        plane: 0,
        plane_h: projection.plane_h,
        plane_w: projection.plane_w,
        levels: [(4, 1), (2, 1), (1, 2)]
            .iter()
            .map(|&(cell, steps)| Level { cell, steps })
            .collect(),
        input,
    };
    let storage = vec![0.0f32; cfg.storage_len()];
    Aligner::new(cfg, storage)
        .unwrap()
        .features(pair.older(), pair.newer())
        .unwrap()
}

#[test]
fn a_sideways_move_is_a_shift_of_the_orthographic_depth_and_not_of_its_values() {
    let sensor = Sensor::FlashLunar.grid();
    let projection = ProjectionConfig {
        normalization: Normalization::Metric,
        modality: Modality::Rse { sensor },
        ..Sensor::FlashLunar.rse_projection().unwrap()
    };
    // 1 m at about 100 m: f/2 · 1/100 = 1.81 pixels of the 64 × 64 planes, along the columns.
    let SensorGrid::Pinhole { focal, .. } = sensor else {
        panic!("a flash grid");
    };
    let want = 0.5 * focal[0] / 100.0;
    // Features: u_r, u_c, c, α, β, γ, rms, fraction, first rms.
    let depth = features(AlignInput::OrthographicDepth { sensor }, projection);
    let range = features(AlignInput::Plane, projection);
    eprintln!("want ±{want}; boresight depth {depth:?}; range {range:?}");
    let [u_r, u_c, c, alpha, beta, ..] = depth;
    assert!(
        (u_c.abs() - want).abs() < 0.01 * want,
        "u_c {u_c}, want ±{want}"
    );
    assert!(u_r.abs() < 0.01, "u_r {u_r}");
    assert!(c.abs() < 1e-3, "depth offset {c} m");
    // No tilt: the ramps stay at zero (measured 6e-4 and 5e-4 m per pixel).
    assert!(
        alpha.abs() < 0.01 && beta.abs() < 0.01,
        "ramps {alpha} {beta}"
    );
    // On the raw range image the same move finds the shift too, but reads the bowl that
    // stayed with the sensor as a tilt about the column axis (measured -0.35 m per pixel):
    // what a rotation looks like on a depth plane.
    assert!(range[4].abs() > 0.1, "range {range:?}");
    // The configuration is checked: a grid that does not bin into the planes is refused.
    let bad = AlignConfig {
        plane: 0,
        plane_h: 48,
        plane_w: 48,
        levels: [(4, 1)]
            .iter()
            .map(|&(cell, steps)| Level { cell, steps })
            .collect(),
        input: AlignInput::OrthographicDepth { sensor },
    };
    assert!(bad.validate().is_err());
}

/// The refiner takes the `rse` images' organized scan (`Projector::organized`) instead of
/// building its own grid of the same points: the same registration, bit for bit; and there is
/// none to take after a failed push or for the depth modality.
#[test]
fn the_refiner_copies_the_rse_organized_scan_and_registers_as_from_its_own() {
    use lidarpose_core::refine::Refiner;
    use lidarpose_core::RelativePose;
    let cfg = Sensor::FlashLunar.rse_projection().unwrap();
    let mut projector = Projector::with_owned_storage(cfg).unwrap();
    let (mut own, mut copied) = (
        Refiner::with_owned_storage(Sensor::FlashLunar.refine()).unwrap(),
        Refiner::with_owned_storage(Sensor::FlashLunar.refine()).unwrap(),
    );
    for (k, dx) in [0.0f32, 0.5].into_iter().enumerate() {
        let pts = scan(dx);
        projector.push(&pts).unwrap();
        own.prepare(&pts);
        assert!(copied.prepare_organized(projector.organized().unwrap()));
        if k == 1 {
            let seed = RelativePose {
                translation: nalgebra::Vector3::new(-0.45, 0.0, 0.0),
                ..RelativePose::identity()
            };
            let (a, b) = (own.refine(&seed), copied.refine(&seed));
            assert!(a.applied(), "{a:?}");
            assert_eq!(a, b);
        }
        own.commit();
        copied.commit();
    }
    // A failed push leaves nothing to copy; the depth modality has none.
    assert!(projector.push(&[[f32::NAN; 3]]).is_err());
    assert!(projector.organized().is_none());
    let mut depth = Projector::with_owned_storage(Sensor::FlashLunar.projection()).unwrap();
    depth.push(&scan(0.0)).unwrap();
    assert!(depth.organized().is_none());
}
