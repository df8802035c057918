//! The shipped models against their golden manifest: the files are the ones the goldens
//! were computed from, each within the size limit, their inputs made with the projection the
//! Rust code uses by default for that scenario, and the golden arrays consistent (shapes,
//! state chained from zero).

use lidarpose_std::sim::sequence::projection_json;
use lidarpose_std::sim::trajectory::Scenario;
use lidarpose_verify::shipped::{read_npz, sha256_hex, Manifest, ShippedError, MAX_MODEL_BYTES};

fn manifest() -> Manifest {
    match Manifest::load(&lidarpose_verify::shipped::models_dir()) {
        Ok(m) => m,
        Err(e) => panic!("{e}"),
    }
}

fn scenario(name: &str) -> Scenario {
    [Scenario::LunarDescent, Scenario::DroneMockup]
        .into_iter()
        .find(|s| s.name() == name)
        .unwrap_or_else(|| panic!("unknown scenario {name}"))
}

#[test]
fn every_shipped_model_is_the_one_its_goldens_were_made_from() {
    let dir = lidarpose_verify::shipped::models_dir();
    let m = manifest();
    m.verify_digests(&dir).unwrap();
    for name in m.models.keys() {
        let size = std::fs::metadata(dir.join(name)).unwrap().len();
        assert!(size <= MAX_MODEL_BYTES, "{name}: {size} bytes");
    }
    for required in ["flight.onnx", "cnn_only.onnx"] {
        assert!(
            m.models.contains_key(required),
            "{required} is not in the manifest"
        );
    }
}

#[test]
fn a_changed_model_fails_the_digest_check() {
    let dir = lidarpose_verify::shipped::models_dir();
    let m = manifest();
    let tmp = std::env::temp_dir().join(format!("lidarpose-shipped-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    let (name, _) = m.models.iter().next().unwrap();
    let mut bytes = std::fs::read(dir.join(name)).unwrap();
    let last = bytes.len() - 1;
    bytes[last] ^= 1;
    std::fs::write(tmp.join(name), &bytes).unwrap();
    let only: Manifest = Manifest {
        models: m
            .models
            .clone()
            .into_iter()
            .filter(|(n, _)| n == name)
            .collect(),
        ..m.clone()
    };
    let err = only.verify_digests(&tmp).unwrap_err();
    assert!(matches!(err, ShippedError::Digest { .. }), "{err}");
    assert_ne!(
        sha256_hex(&tmp.join(name)).unwrap(),
        only.models[name].sha256
    );
    std::fs::remove_dir_all(&tmp).unwrap();
}

/// Whether an input set holds the rse modality's images (a set made before issue #21 names
/// no modality: depth).
fn is_rse(projection: &serde_json::Value) -> bool {
    projection["modality"] == "rse"
}

#[test]
fn golden_inputs_use_the_default_projection_of_their_scenario() {
    for (name, set) in manifest().inputs {
        let profile = scenario(&set.scenario).profile();
        let mut got = set.projection.clone();
        let want = if is_rse(&got) {
            projection_json(&profile.rse_projection().expect("the scenario has rse"))
        } else {
            if let Some(fields) = got.as_object_mut() {
                fields.entry("modality").or_insert("depth".into());
            }
            projection_json(&profile.projection())
        };
        assert_eq!(got, want, "input set {name}");
        assert_eq!(
            set.split, "test",
            "input set {name} must come from the test split"
        );
    }
}

#[test]
fn golden_arrays_have_the_contract_shapes_and_a_chained_state() {
    let dir = lidarpose_verify::shipped::models_dir();
    let m = manifest();
    for (model, entry) in &m.models {
        let set = &m.inputs[&entry.inputs];
        let h = set.projection["plane_h"].as_u64().unwrap();
        let w = set.projection["plane_w"].as_u64().unwrap();
        let f = set.frames as u64;
        let image = read_npz(&dir.join("golden").join(&set.file), "image").unwrap();
        assert_eq!(image.shape, vec![f, 1, 6 * h, w], "{model} inputs");
        if is_rse(&set.projection) {
            // Range over the pair scale (about 1, unbounded above), slope and elevation grey
            // levels in [0, 1]; 0 where empty.
            let plane = (h * w) as usize;
            for (i, v) in image.data.iter().enumerate() {
                let range = (i / plane) % 3 == 0;
                assert!(
                    v.is_finite() && *v >= 0.0 && (range || *v <= 1.0),
                    "{model}: value {v} at {i}"
                );
            }
        } else {
            assert!(image.data.iter().all(|v| (0.0..=1.0).contains(v)));
        }
        let out = dir.join("golden").join(&entry.outputs);
        let pose = read_npz(&out, "pose").unwrap();
        assert_eq!(pose.shape, vec![f, 12], "{model} pose");
        assert!(pose.data.iter().all(|v| v.is_finite()));
        if !entry.stateful {
            assert!(
                read_npz(&out, "h0").is_err(),
                "{model}: stateless with a state"
            );
            continue;
        }
        let [h0, c0, h1, c1] = ["h0", "c0", "h1", "c1"].map(|k| read_npz(&out, k).unwrap());
        assert_eq!(h0.shape, h1.shape);
        assert_eq!(c0.shape, c1.shape);
        assert_eq!(h0.shape[0], f);
        let per = h0.data.len() / f as usize;
        // The state starts from zero and frame k starts from frame k-1's output state.
        assert!(h0.data[..per]
            .iter()
            .chain(&c0.data[..per])
            .all(|v| *v == 0.0));
        assert_eq!(h0.data[per..], h1.data[..h1.data.len() - per]);
        assert_eq!(c0.data[per..], c1.data[..c1.data.len() - per]);
        // The LSTM actually moved: a golden of an all-zero state would check nothing.
        assert!(
            h1.data.iter().any(|v| v.abs() > 1e-3),
            "{model}: state never moves"
        );
    }
}
