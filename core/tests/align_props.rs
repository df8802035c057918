//! The core's direct alignment (`lidarpose_core::align`, the contract-2 models' `align`
//! input): it recovers a known shift and depth offset of a smooth depth map, it reads a
//! pair of equal maps as no motion, and no input (NaN, infinities, empty maps, any values)
//! makes it panic or return a non-finite feature: the result is finite features or
//! `NonFinite`.

use lidarpose_core::align::{AlignConfig, AlignInput, Aligner, Level, FEATURES};
use lidarpose_core::Error;
use proptest::prelude::*;

const H: usize = 64;
const W: usize = 64;

fn config() -> AlignConfig {
    AlignConfig {
        plane: 0,
        plane_h: H,
        plane_w: W,
        levels: [(4, 1), (2, 1), (1, 2)]
            .iter()
            .map(|&(cell, steps)| Level { cell, steps })
            .collect(),
        input: AlignInput::Plane,
    }
}

/// A frame image (three planes; the first is aligned) whose XY plane is `f(row, col)`.
fn frame(f: impl Fn(f32, f32) -> f32) -> Vec<f32> {
    let mut v = vec![0.0f32; 3 * H * W];
    for r in 0..H {
        for c in 0..W {
            v[r * W + c] = f(r as f32, c as f32);
        }
    }
    v
}

fn ground(r: f32, c: f32) -> f32 {
    0.5 + 0.1 * (r / 5.0).sin() * (c / 7.0).cos() + 0.05 * (r / 11.0 + c / 13.0).cos()
}

fn features(older: &[f32], newer: &[f32]) -> Result<[f32; FEATURES], Error> {
    let cfg = config();
    let mut a = Aligner::new(cfg.clone(), vec![0.0; cfg.storage_len()])?;
    a.features(older, newer)
}

#[test]
fn a_known_shift_and_offset_are_recovered() {
    let (sr, sc, dc) = (1.3f32, -0.7f32, 0.01f32);
    let older = frame(ground);
    let newer = frame(|r, c| ground(r - sr, c - sc) + dc);
    let f = features(&older, &newer).unwrap();
    assert!((f[0] - sr).abs() < 0.05, "u_r {} for {sr}: {f:?}", f[0]);
    assert!((f[1] - sc).abs() < 0.05, "u_c {} for {sc}: {f:?}", f[1]);
    assert!((f[2] - dc).abs() < 2e-3, "c {} for {dc}: {f:?}", f[2]);
    assert!(f[7] > 0.9, "nearly every pixel is used: {f:?}");
}

#[test]
fn equal_maps_are_no_motion() {
    let older = frame(ground);
    let f = features(&older, &older).unwrap();
    for (k, v) in f.iter().enumerate().take(6) {
        assert!(v.abs() < 1e-4, "feature {k} is {v}: {f:?}");
    }
    assert!(f[6] < 1e-4, "residual {}", f[6]);
}

#[test]
fn the_storage_and_the_config_are_checked() {
    let cfg = config();
    assert!(matches!(
        Aligner::new(cfg.clone(), vec![0.0f32; cfg.storage_len() - 1]),
        Err(Error::BufferSize)
    ));
    let bad = AlignConfig {
        plane_h: 30,
        ..cfg.clone()
    };
    assert!(matches!(
        Aligner::new(bad.clone(), vec![0.0f32; bad.storage_len()]),
        Err(Error::InvalidConfig)
    ));
    let mut a = Aligner::new(cfg.clone(), vec![0.0; cfg.storage_len()]).unwrap();
    assert_eq!(a.features(&[0.0; 10], &[0.0; 10]), Err(Error::BufferSize));
    assert_eq!(
        AlignConfig::parse_levels("4x1, 2x1,1x2")
            .unwrap()
            .as_slice(),
        cfg.levels.as_slice()
    );
    assert!(AlignConfig::parse_levels("4x").is_err());
    assert!(AlignConfig::parse_levels("4x1,2x1,1x2,1x1,1x1").is_err());
}

fn value() -> impl Strategy<Value = f32> {
    prop_oneof![
        6 => 0.0f32..2.0,
        2 => Just(0.0f32),
        1 => Just(f32::NAN),
        1 => Just(f32::INFINITY),
        1 => -1.0e30f32..1.0e30,
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn no_input_panics_or_gives_a_non_finite_feature(
        older in proptest::collection::vec(value(), 3 * H * W),
        newer in proptest::collection::vec(value(), 3 * H * W),
    ) {
        match features(&older, &newer) {
            Ok(f) => {
                prop_assert!(f.iter().all(|v| v.is_finite()), "{:?}", f);
                prop_assert!((0.0..=1.0).contains(&f[7]), "fraction {}", f[7]);
            }
            Err(e) => prop_assert_eq!(e, Error::NonFinite),
        }
    }
}
