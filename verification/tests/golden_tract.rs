//! tract (the engine) reproduces onnxruntime's goldens for every shipped model: every output
//! element of 50 consecutive frames within the manifest's f32 tolerance (1e-5 absolute + 1e-6 relative).

use lidarpose_verify::golden::check_all;
use lidarpose_verify::shipped::models_dir;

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
