//! The engine on the shipped models (issue #5): init refuses every mismatch with a clear
//! error, bad frames get their status and change nothing, reset, the extrinsic, and the
//! CNN-only model. Runs with the frame arena installed (this crate's global allocator).

extern crate lidarpose;

use lidarpose_core::engine::MAX_SCAN_INTERVAL_NS;
use lidarpose_core::health::{
    HEALTH_ARENA_OFF, HEALTH_DEGENERATE, HEALTH_FEW_POINTS, HEALTH_FRAME_EARLY, HEALTH_FRAME_GAP,
    HEALTH_REFINED, HEALTH_REFINE_FAILED, HEALTH_RESET,
};
use lidarpose_core::profile::Sensor;
use lidarpose_core::refine::RefineConfig;
use lidarpose_core::{Engine, EngineConfig, Error, Normalization, ProjectionConfig};
use nalgebra::{Matrix3, Rotation3, Vector3};

mod common;
use common::{model, model_bytes};

/// Twelve consecutive scans of the first lunar test-split descent, with their stamps.
fn scans() -> &'static [(u64, Vec<[f32; 3]>)] {
    common::lunar_scans(12)
}

fn init_error(bytes: &[u8], cfg: EngineConfig) -> (Error, String) {
    match Engine::new(bytes, cfg) {
        Ok(_) => panic!("init accepted a bad model or configuration"),
        Err(e) => (e.code, e.detail),
    }
}

#[test]
fn init_refuses_a_projection_that_differs_from_the_models_metadata() {
    let bytes = model_bytes("flight.onnx");
    let base = Sensor::FlashLunar.engine_config();
    let with = |f: &dyn Fn(&mut ProjectionConfig)| {
        let mut cfg = base;
        f(&mut cfg.projection);
        cfg
    };
    let cases: [(&str, EngineConfig); 7] = [
        ("plane_h", with(&|p| p.plane_h = 32)),
        ("q_f", with(&|p| p.q_f = 181.0)),
        ("depth_cells", with(&|p| p.depth_cells = 32)),
        ("centre", with(&|p| p.centre = [0.0, 0.0, 1.1])),
        (
            "hysteresis",
            with(&|p| p.normalization = Normalization::RangeScaled { hysteresis: 0.1 }),
        ),
        (
            "normalization",
            with(&|p| p.normalization = Normalization::Metric),
        ),
        ("quantize_depth", with(&|p| p.quantize_depth = true)),
    ];
    for (field, cfg) in cases {
        let (code, detail) = init_error(&bytes, cfg);
        assert_eq!(code, Error::ModelMismatch, "{field}: {detail}");
        assert!(detail.contains(field), "{field} not named in: {detail}");
    }
    // The drone model is refused for the flash projection, the lunar one for the VLP-16's.
    let (code, _) = init_error(&model_bytes("flight_drone.onnx"), base);
    assert_eq!(code, Error::ModelMismatch);
    let (code, _) = init_error(&bytes, Sensor::Vlp16Drone.engine_config());
    assert_eq!(code, Error::ModelMismatch);
}

#[test]
fn a_depth_and_an_rse_model_load_through_one_call_and_a_modality_mismatch_is_refused() {
    let depth = model("flight.onnx");
    let rse = model("flight_rse.onnx");
    let profile = Sensor::FlashLunar;
    // The same call picks the projection each model declares.
    let depth_cfg = profile.engine_config_for(&depth).unwrap();
    let rse_cfg = profile.engine_config_for(&rse).unwrap();
    assert_eq!(depth_cfg, profile.engine_config());
    assert_eq!(Some(rse_cfg.projection), profile.rse_projection());
    assert_eq!(
        Engine::from_path(&rse, rse_cfg)
            .unwrap()
            .model_info()
            .preset,
        "flight-rse"
    );
    // Each model with the other's configuration: the status and a detail naming both.
    for (file, cfg, model_says, config_says) in [
        ("flight.onnx", rse_cfg, "depth", "rse"),
        ("flight_rse.onnx", depth_cfg, "rse", "depth"),
    ] {
        let (code, detail) = init_error(&model_bytes(file), cfg);
        assert_eq!(code, Error::ModalityMismatch, "{file}: {detail}");
        assert!(
            detail.contains(&format!("modality (lidarpose.modality) is {model_says}"))
                && detail.contains(&format!("the configuration's is {config_says}")),
            "{file}: {detail}"
        );
    }
    // An rse model on another flash grid: its metadata names the field.
    let mut other_grid = rse_cfg;
    other_grid.projection.modality = lidarpose_core::Modality::Rse {
        sensor: lidarpose_core::refine::grid::SensorGrid::Pinhole {
            width: 128,
            height: 128,
            focal: [300.0, 300.0],
        },
    };
    let (code, detail) = init_error(&model_bytes("flight_rse.onnx"), other_grid);
    assert_eq!(code, Error::ModelMismatch, "{detail}");
    assert!(detail.contains("rse_focal"), "{detail}");
    // The drone profile has no rse projection: the rse model is refused, naming the profile.
    let e = Sensor::Vlp16Drone.engine_config_for(&rse).unwrap_err();
    assert_eq!(e.code, Error::ModalityMismatch, "{}", e.detail);
    assert!(e.detail.contains("vlp16-drone"), "{}", e.detail);
}

#[test]
fn init_refuses_corrupt_bytes_and_a_wrong_contract_version() {
    let bytes = model_bytes("flight.onnx");
    let cfg = Sensor::FlashLunar.engine_config();
    assert_eq!(
        init_error(&bytes[..bytes.len() / 2], cfg).0,
        Error::ModelUnreadable
    );
    assert_eq!(
        init_error(b"not an onnx model at all", cfg).0,
        Error::ModelUnreadable
    );
    assert_eq!(init_error(&[], cfg).0, Error::ModelUnreadable);
    let missing = Engine::from_path(model("no-such.onnx"), cfg)
        .err()
        .expect("refused");
    assert_eq!(missing.code, Error::ModelUnreadable);
    assert!(missing.detail.contains("no-such.onnx"));

    // metadata_props entry: key "lidarpose.contract", then field 2 (value) of length 1, "2".
    let key = b"lidarpose.contract\x12\x012";
    let at = bytes
        .windows(key.len())
        .position(|w| w == key)
        .expect("the contract entry is in the file");
    let mut patched = bytes.clone();
    patched[at + key.len() - 1] = b'9';
    let (code, detail) = init_error(&patched, cfg);
    assert_eq!(code, Error::ModelMismatch);
    assert!(detail.contains("contract version 9"), "{detail}");
    // Contract 1 has no align input: the shipped (contract-2) graph labelled 1 is refused.
    patched[at + key.len() - 1] = b'1';
    let (code, detail) = init_error(&patched, cfg);
    assert_eq!(code, Error::ModelMismatch);
    assert!(
        detail.contains("align input in a contract-1 model"),
        "{detail}"
    );
    // The alignment's pyramid must fit the planes (64 × 64 do not divide into 3 × 3 cells).
    let levels = b"lidarpose.align_levels\x12\x0b4x1,2x1,1x2";
    let at = bytes
        .windows(levels.len())
        .position(|w| w == levels)
        .expect("the levels entry is in the file");
    let mut patched = bytes.clone();
    patched[at + levels.len() - 11] = b'3';
    let (code, detail) = init_error(&patched, cfg);
    assert_eq!(code, Error::ModelMismatch);
    assert!(
        detail.contains("does not fit planes of 64 x 64"),
        "{detail}"
    );

    let bad_gap = EngineConfig {
        max_frame_gap: 0.5,
        ..cfg
    };
    assert_eq!(init_error(&bytes, bad_gap).0, Error::InvalidConfig);
}

#[test]
fn bad_frames_get_their_status_and_change_nothing() {
    let cfg = EngineConfig {
        projection: ProjectionConfig {
            max_points: 20_000,
            ..Sensor::FlashLunar.projection()
        },
        ..Sensor::FlashLunar.engine_config()
    };
    let bytes = model_bytes("flight.onnx");
    let mut clean = Engine::new(&bytes, cfg).expect("loads");
    let mut noisy = Engine::new(&bytes, cfg).expect("loads");
    let nans = vec![[f32::NAN; 3]; 500];
    let far = vec![[1e30f32, -1e30, 1e30]; 500];
    let big = vec![[0.0f32, 0.0, 1.0]; 20_001];
    for (k, (t, scan)) in scans().iter().enumerate() {
        let want = clean.step(scan, *t).expect("good scan");
        if k > 0 {
            assert_eq!(noisy.step(&[], *t).err(), Some(Error::EmptyScan));
            assert_eq!(noisy.step(&big, *t).err(), Some(Error::ScanTooLarge));
            assert_eq!(noisy.step(&nans, *t).err(), Some(Error::NoValidPoints));
            assert!(noisy.step(&far, *t).is_err());
            let previous = scans()[k - 1].0;
            assert_eq!(noisy.step(scan, previous).err(), Some(Error::TimeBackwards));
            assert_eq!(
                noisy.step(scan, previous - 1).err(),
                Some(Error::TimeBackwards)
            );
        }
        let got = noisy.step(scan, *t).expect("good scan after bad ones");
        // Bit-equal: the failures left the LSTM state, the ring, the pose and the clock alone.
        assert_eq!(got.raw, want.raw, "frame {k}");
        assert_eq!(got.pose, want.pose, "frame {k}");
        assert_eq!(got.health.flags, want.health.flags, "frame {k}");
        assert_eq!(got.health.flags & HEALTH_ARENA_OFF, 0);
        assert_eq!(got.health.flags & HEALTH_RESET != 0, k == 0);
    }
}

#[test]
fn reset_starts_a_new_sequence_and_a_gap_is_flagged() {
    let mut engine =
        Engine::from_path(model("flight.onnx"), Sensor::FlashLunar.engine_config()).unwrap();
    let s = scans();
    let first: Vec<_> = s[..4]
        .iter()
        .map(|(t, p)| engine.step(p, *t).unwrap())
        .collect();
    engine.reset();
    let again: Vec<_> = s[..4]
        .iter()
        .map(|(t, p)| engine.step(p, *t).unwrap())
        .collect();
    for (a, b) in first.iter().zip(&again) {
        assert_eq!(a.raw, b.raw);
        assert_eq!(a.pose, b.pose);
    }
    assert!(again[0].health.has(HEALTH_RESET));
    assert_eq!(again[0].pose, nalgebra::Isometry3::identity());
    assert_eq!(again[3].health.frames, 4);
    // Skipping two scans (three periods) raises the gap flag, a normal step does not.
    let gap = engine.step(&s[6].1, s[6].0).unwrap();
    assert!(gap.health.has(HEALTH_FRAME_GAP));
    assert_eq!(gap.health.dt_ns, s[6].0 - s[3].0);
    let next = engine.step(&s[7].1, s[7].0).unwrap();
    assert!(!next.health.has(HEALTH_FRAME_GAP));
}

#[test]
fn the_extrinsic_is_applied_to_the_points_and_undone_on_the_output() {
    // The network's side of the extrinsic alone (refinement off); the refinement's side is
    // the next test's.
    let plain_cfg = EngineConfig {
        refine: RefineConfig::off(Sensor::FlashLunar.grid()),
        ..Sensor::FlashLunar.engine_config()
    };
    // E maps the input frame onto the model's; feed E⁻¹ p so the model sees p again.
    let e = Rotation3::from_axis_angle(&Vector3::x_axis(), std::f32::consts::FRAC_PI_2);
    let mounted_cfg = EngineConfig {
        extrinsic: Some(e),
        ..plain_cfg
    };
    let mut plain = Engine::from_path(model("flight.onnx"), plain_cfg).unwrap();
    let mut mounted = Engine::from_path(model("flight.onnx"), mounted_cfg).unwrap();
    for (t, scan) in &scans()[..6] {
        let moved: Vec<[f32; 3]> = scan
            .iter()
            .map(|p| {
                let v = e.inverse() * Vector3::new(p[0], p[1], p[2]);
                [v.x, v.y, v.z]
            })
            .collect();
        let a = plain.step(scan, *t).unwrap();
        let b = mounted.step(&moved, *t).unwrap();
        // In the input frame: R_S = Eᵀ R_M E, T_S = Eᵀ T_M.
        let want_r = e.inverse() * a.relative.rotation * e;
        let want_t = e.inverse() * a.relative.translation;
        let dr = (want_r.matrix() - b.relative.rotation.matrix()).amax();
        let dt = (want_t - b.relative.translation).amax();
        let scale = a.relative.translation.amax().max(1e-3);
        assert!(
            dr < 1e-3 && dt < 1e-2 * scale,
            "rotation {dr}, translation {dt} (of {scale})"
        );
        assert!((a.raw[9] - b.raw[9]).abs() <= 1e-2 * a.raw[9].abs().max(1e-3));
    }
}

/// `p` carried out of the model's frame into a sensor frame that E maps onto it: `Eᵀ p`.
fn unmounted(e: &Rotation3<f32>, scan: &[[f32; 3]]) -> Vec<[f32; 3]> {
    scan.iter()
        .map(|p| {
            let v = e.inverse() * Vector3::new(p[0], p[1], p[2]);
            [v.x, v.y, v.z]
        })
        .collect()
}

#[test]
fn the_refinement_runs_through_any_extrinsic_as_without_one() {
    // A sensor that delivers x along the boresight, y left, z up (E takes it to the optical
    // frame: x right = −y, y down = −z, z boresight = x), an arbitrary 70° rotation, and a
    // roll of 30° about the boresight. With the shipped refinement on, each must refine every
    // pair as the unrotated input does and give its pose, carried through E.
    let x_boresight = Rotation3::from_matrix_unchecked(Matrix3::new(
        0.0, -1.0, 0.0, //
        0.0, 0.0, -1.0, //
        1.0, 0.0, 0.0,
    ));
    let axis = nalgebra::Unit::new_normalize(Vector3::new(1.0, 2.0, 3.0));
    let arbitrary = Rotation3::from_axis_angle(&axis, 70f32.to_radians());
    let roll = Rotation3::from_axis_angle(&Vector3::z_axis(), 30f32.to_radians());
    let shipped = Sensor::FlashLunar.engine_config();
    let mut plain = Engine::from_path(model("flight.onnx"), shipped).unwrap();
    let reference: Vec<_> = scans()
        .iter()
        .map(|(t, p)| plain.step(p, *t).unwrap())
        .collect();
    assert!(reference[1..].iter().all(|a| a.health.has(HEALTH_REFINED)));
    for (name, e) in [
        ("x-boresight", x_boresight),
        ("70°", arbitrary),
        ("roll", roll),
    ] {
        let cfg = EngineConfig {
            extrinsic: Some(e),
            ..shipped
        };
        let mut mounted = Engine::from_path(model("flight.onnx"), cfg).unwrap();
        for ((t, scan), a) in scans().iter().zip(&reference) {
            let b = mounted.step(&unmounted(&e, scan), *t).unwrap();
            assert_eq!(b.health.refine_status, a.health.refine_status, "{name}");
            assert_eq!(
                b.health.has(HEALTH_REFINED),
                a.health.has(HEALTH_REFINED),
                "{name}"
            );
            let want_r = e.inverse() * a.relative.rotation * e;
            let want_t = e.inverse() * a.relative.translation;
            let dr = (want_r.matrix() - b.relative.rotation.matrix()).amax();
            let dt = (want_t - b.relative.translation).norm();
            let tol_t = 1e-3 * a.relative.translation.norm() + 1e-3;
            assert!(
                dr < 1e-4 && dt < tol_t,
                "{name}: rotation {dr}, translation {dt} m"
            );
        }
    }
}

#[test]
fn a_refinement_that_cannot_run_is_flagged_untrusted() {
    // A grid that does not describe the scan: the VLP-16's rings for the flash LiDAR's
    // points, which look down its spin axis (elevations near 90°, beyond its ±15°): no
    // valid point on the grid, every pair.
    let cfg = EngineConfig {
        refine: RefineConfig {
            sensor: Sensor::Vlp16Drone.grid(),
            ..Sensor::FlashLunar.refine()
        },
        ..Sensor::FlashLunar.engine_config()
    };
    let mut engine = Engine::from_path(model("flight.onnx"), cfg).unwrap();
    let estimates: Vec<_> = scans()[..5]
        .iter()
        .map(|(t, p)| engine.step(p, *t).unwrap())
        .collect();
    assert!(
        !estimates[0].health.has(HEALTH_REFINE_FAILED),
        "a reset frame has no pair"
    );
    for e in &estimates[1..] {
        assert_ne!(e.health.refine_status, 0);
        assert!(
            e.health.has(HEALTH_REFINE_FAILED) && !e.health.trusted(),
            "{:?}",
            e.health
        );
    }
}

/// A shipped model's SHA-256 from models/golden/manifest.json (`"<name>": { "sha256": … }`).
fn manifest_digest(name: &str) -> [u8; 32] {
    let manifest = std::fs::read_to_string(model("golden/manifest.json")).expect("manifest");
    let entry = manifest
        .split(&format!("\"{name}\": {{"))
        .nth(1)
        .expect("the model is in the manifest");
    let hex = entry
        .split("\"sha256\": \"")
        .nth(1)
        .and_then(|h| h.get(..64))
        .expect("its digest");
    let mut out = [0u8; 32];
    for (i, b) in out.iter_mut().enumerate() {
        *b = u8::from_str_radix(&hex[2 * i..2 * i + 2], 16).expect("hex");
    }
    out
}

#[test]
fn a_model_is_checked_against_its_expected_digest() {
    let want = manifest_digest("flight.onnx");
    let bytes = model_bytes("flight.onnx");
    let cfg = EngineConfig {
        expected_sha256: Some(want),
        ..Sensor::FlashLunar.engine_config()
    };
    let engine = Engine::new(&bytes, cfg).unwrap();
    assert_eq!(engine.model_digest(), want, "the digest the manifest names");
    let unchecked = Engine::new(&bytes, Sensor::FlashLunar.engine_config()).unwrap();
    assert_eq!(unchecked.model_digest(), want);
    // 64 bytes flipped in the middle of the weights: refused before the model is parsed.
    let mut flipped = bytes.clone();
    let mid = flipped.len() / 2;
    for b in &mut flipped[mid..mid + 64] {
        *b ^= 0xFF;
    }
    let (code, detail) = init_error(&flipped, cfg);
    assert_eq!(code, Error::ModelDigestMismatch);
    let prefix: String = want[..8].iter().map(|b| format!("{b:02x}")).collect();
    assert!(detail.contains(&prefix), "{prefix} in {detail}");
    // The drone model where the lunar one is expected: refused the same way.
    let (code, _) = init_error(&model_bytes("flight_drone.onnx"), cfg);
    assert_eq!(code, Error::ModelDigestMismatch);
}

#[test]
fn timestamps_have_limits_and_cannot_lock_the_stream() {
    let s = scans();
    let mut engine =
        Engine::from_path(model("flight.onnx"), Sensor::FlashLunar.engine_config()).unwrap();
    assert_eq!(engine.step(&s[0].1, u64::MAX).unwrap_err(), Error::TimeJump);
    engine.step(&s[0].1, s[0].0).unwrap();
    // u64::MAX after a good scan, and a jump past the limit: refused, nothing changes.
    assert_eq!(engine.step(&s[1].1, u64::MAX).unwrap_err(), Error::TimeJump);
    let jump = s[0].0 + MAX_SCAN_INTERVAL_NS + 1;
    assert_eq!(engine.step(&s[1].1, jump).unwrap_err(), Error::TimeJump);
    let next = engine.step(&s[1].1, s[1].0).unwrap();
    assert!(
        !next.health.has(HEALTH_RESET) && next.health.trusted(),
        "{:?}",
        next.health
    );
    // 1 ns after the previous scan: accepted, flagged early, not trusted.
    let early = engine.step(&s[2].1, s[1].0 + 1).unwrap();
    assert!(early.health.has(HEALTH_FRAME_EARLY) && !early.health.trusted());
    let on_time = engine
        .step(&s[3].1, s[1].0 + 1 + (s[3].0 - s[2].0))
        .unwrap();
    assert!(!on_time.health.has(HEALTH_FRAME_EARLY));
    // The limit itself is accepted (with the gap flag).
    let t = s[1].0 + 1 + (s[3].0 - s[2].0);
    let late = engine.step(&s[4].1, t + MAX_SCAN_INTERVAL_NS).unwrap();
    assert!(late.health.has(HEALTH_FRAME_GAP));
}

#[test]
fn degenerate_scans_are_flagged() {
    let s = scans();
    let mut engine =
        Engine::from_path(model("flight.onnx"), Sensor::FlashLunar.engine_config()).unwrap();
    engine.step(&s[0].1, s[0].0).unwrap();
    // One valid point among NaNs: used, flagged.
    let mut one = vec![[f32::NAN; 3]; 100];
    one[0] = s[1].1[0];
    let single = engine.step(&one, s[1].0).unwrap();
    assert_eq!(single.health.points_used, 1);
    assert!(single.health.has(HEALTH_FEW_POINTS) && !single.health.trusted());
    // Every point the same: nothing to register against, flagged.
    let same = vec![s[2].1[0]; 1000];
    let e = engine.step(&same, s[2].0).unwrap();
    assert!(
        e.health.has(HEALTH_FEW_POINTS) || !e.health.trusted(),
        "{:?}",
        e.health
    );
    assert!(
        e.health.flags & (HEALTH_REFINE_FAILED | HEALTH_DEGENERATE) != 0,
        "{:?}",
        e.health
    );
}

#[test]
fn the_cnn_only_model_runs_without_state() {
    let mut engine =
        Engine::from_path(model("cnn_only.onnx"), Sensor::FlashLunar.engine_config()).unwrap();
    assert_eq!(engine.model_info().recurrent, None);
    let mut flight =
        Engine::from_path(model("flight.onnx"), Sensor::FlashLunar.engine_config()).unwrap();
    assert_eq!(flight.model_info().recurrent, Some((2, 192)));
    let s = scans();
    for (t, p) in &s[..5] {
        let a = engine.step(p, *t).unwrap();
        let b = flight.step(p, *t).unwrap();
        assert!(a.raw.iter().all(|v| v.is_finite()));
        assert_eq!(a.health.flags & HEALTH_RESET, b.health.flags & HEALTH_RESET);
    }
    // Its estimates are the same after each reset (the range scale's hysteresis carries
    // history, so only a reset gives the same images again), and they move the sensor along the descent
    // as the LSTM model's do (both models point the same way along the boresight).
    engine.reset();
    let first: Vec<_> = s[5..8]
        .iter()
        .map(|(t, p)| engine.step(p, *t).unwrap())
        .collect();
    engine.reset();
    let again: Vec<_> = s[5..8]
        .iter()
        .map(|(t, p)| engine.step(p, *t).unwrap())
        .collect();
    assert_eq!(first[2].raw, again[2].raw);
    let z = |e: &lidarpose_core::Estimate| e.relative.translation.z;
    let b = flight.step(&s[5].1, s[5].0).unwrap();
    assert!(z(&first[1]) * z(&b) > 0.0, "{} vs {}", z(&first[1]), z(&b));
}

#[test]
fn the_shipped_models_align_as_their_profiles_say() {
    for (file, sensor) in [
        ("flight.onnx", Sensor::FlashLunar),
        ("cnn_only.onnx", Sensor::FlashLunar),
        ("flight_drone.onnx", Sensor::Vlp16Drone),
        ("cnn_only_drone.onnx", Sensor::Vlp16Drone),
    ] {
        let engine = Engine::new(&model_bytes(file), sensor.engine_config()).unwrap();
        assert_eq!(
            engine.model_info().align.as_ref(),
            Some(&sensor.alignment()),
            "{file}"
        );
    }
}
