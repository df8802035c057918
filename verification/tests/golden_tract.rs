//! tract (the engine) reproduces onnxruntime's goldens for every shipped model: every output
//! element of 50 consecutive frames within the manifest's f32 tolerance (1e-5 absolute + 1e-6 relative).

use lidarpose_verify::golden::{check_all, check_model_file};
use lidarpose_verify::shipped::{models_dir, Manifest};

#[test]
fn tract_matches_the_onnxruntime_goldens_of_every_shipped_model() {
    let reports = check_all(&models_dir()).unwrap_or_else(|e| panic!("{e}"));
    assert!(reports.len() >= 2);
    for r in &reports {
        for w in &r.worst {
            println!(
                "{:<22} {:<4} worst |tract - ort| {:.3e}; closest to the tolerance at frame {}, \
                 element {}: {} vs {} (excess {:.2e})",
                r.model, w.output, w.abs_diff, w.frame, w.index, w.tract, w.golden, w.excess
            );
        }
        assert!(
            r.pass(),
            "{} exceeds {:?}: {:?}",
            r.model,
            r.tolerance,
            r.worst
        );
        assert_eq!(r.frames, 50);
    }
}

/// `flight.onnx` with one weight of its regression head changed by 0.05.
fn flight_with_one_weight_changed() -> Vec<u8> {
    use prost::Message;
    use tract_onnx::pb::ModelProto;
    let bytes = std::fs::read(models_dir().join("flight.onnx")).expect("flight.onnx");
    let mut model = ModelProto::decode(bytes.as_slice()).expect("an ONNX protobuf");
    let graph = model.graph.as_mut().expect("a graph");
    // The last Gemm is the head; its second input is the weight matrix.
    let weight = graph
        .node
        .iter()
        .rev()
        .find(|n| n.op_type == "Gemm")
        .and_then(|n| n.input.get(1).cloned())
        .expect("a Gemm head");
    let init = graph
        .initializer
        .iter_mut()
        .find(|t| t.name == weight)
        .expect("the head's weights are an initializer");
    if init.raw_data.len() >= 4 {
        let w = f32::from_le_bytes(init.raw_data[..4].try_into().expect("4 bytes")) + 0.05;
        init.raw_data[..4].copy_from_slice(&w.to_le_bytes());
    } else {
        init.float_data[0] += 0.05;
    }
    model.encode_to_vec()
}

#[test]
fn a_single_changed_weight_fails_the_golden_check_loudly() {
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("golden_one_weight");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("dir");
    let models = models_dir();
    let manifest = Manifest::load(&models).expect("manifest");
    let changed = dir.join("flight.onnx");
    std::fs::write(&changed, flight_with_one_weight_changed()).expect("write");

    // The comparison itself catches it, with the digest check out of the way.
    let r = check_model_file(&changed, &models.join("golden"), &manifest, "flight.onnx")
        .expect("the changed model still runs");
    assert!(
        !r.pass(),
        "one changed weight passed the golden check: {:?}",
        r.worst
    );
    let pose = &r.worst[0];
    assert_eq!(pose.output, "pose");
    // The head's output is de-standardized (× target_std), so a 0.05 change of one weight
    // moves the pose by about 2e-5: twice the tolerance, caught.
    assert!(
        pose.excess > 0.0,
        "the pose moved by only {}",
        pose.abs_diff
    );
    println!(
        "one head weight + 0.05: pose element {} of frame {} moved {:.3e} (tolerance 1e-5 + 1e-6 rel)",
        pose.index, pose.frame, pose.abs_diff
    );

    // And through the binary, on a models folder holding it: the digest check refuses it
    // first, naming the file, with exit status 1.
    for name in manifest.models.keys().filter(|n| *n != "flight.onnx") {
        std::os::unix::fs::symlink(models.join(name), dir.join(name)).expect("link");
    }
    std::os::unix::fs::symlink(models.join("golden"), dir.join("golden")).expect("link");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_lidarpose-verify"))
        .arg("--models")
        .arg(&dir)
        .arg("golden")
        .output()
        .expect("lidarpose-verify runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("flight.onnx"), "{stderr}");
    assert!(check_all(&dir).is_err());
}
