//! The calibration of the reported sigmas (issue #32) on a real run: the first lunar test
//! descent through the shipped rows. The refined row scores every estimate after the reset
//! frame, with the per-frame errors that the metrics' own relative poses give; the network's
//! rows report no sigmas and are counted, not scored; the counts survive the campaign JSON.

use lidarpose_core::RelativePose;
use lidarpose_std::sim::dataset::Split;
use lidarpose_std::sim::Scenario;
use lidarpose_verify::campaign::{record, RunRecord};
use lidarpose_verify::run::{load_rows, run_descent, shipped_rows, split_descents};
use lidarpose_verify::shipped::models_dir;

#[test]
fn the_refined_row_is_scored_and_the_network_rows_are_counted() {
    let sc = Scenario::LunarDescent;
    let spec = split_descents(sc, Split::Test)[0];
    let mut rows = load_rows(&models_dir(), sc, &shipped_rows(sc)).expect("rows");
    let run = run_descent(spec, &mut rows).expect("run");
    let calibration = run.calibration();
    let pairs = run.gt.len() - 1;
    for (row, c) in run.rows.iter().zip(&calibration) {
        match row.label {
            "CNN-LSTM + refinement" => {
                let c = c.expect("the engine's rows have health words");
                assert_eq!((c.estimates, c.untrusted), (pairs, 0), "{c:?}");
                assert_eq!((c.scored, c.no_sigma), (pairs, 0), "{c:?}");
                // The RMS translation error along z from the metrics' own relative poses
                // (RelativePose::between, f32) agrees with the scored errors' (f64).
                let sum: f64 = row
                    .est
                    .poses
                    .windows(2)
                    .zip(run.gt.poses.windows(2))
                    .map(|(e, g)| {
                        let e = RelativePose::between(&e[0], &e[1]).translation;
                        let g = RelativePose::between(&g[0], &g[1]).translation;
                        f64::from(e.z - g.z).powi(2)
                    })
                    .sum();
                let rms = c.summary().rms_error[5];
                let want = (sum / pairs as f64).sqrt();
                assert!(
                    (rms - want).abs() < 1e-3 * want + 1e-6,
                    "{rms} against {want}"
                );
            }
            "CNN-only" | "CNN-LSTM" => {
                let c = c.expect("the engine's rows have health words");
                assert_eq!((c.estimates, c.scored, c.no_sigma), (pairs, 0, pairs));
            }
            // The geometric baseline reports no health.
            _ => assert!(c.is_none(), "{}", row.label),
        }
    }
    let rec = record(&run);
    let back: RunRecord =
        serde_json::from_str(&serde_json::to_string(&rec).expect("json")).expect("read back");
    for (a, b) in rec.rows.iter().zip(&back.rows) {
        assert_eq!(a.calibration, b.calibration);
    }
}
