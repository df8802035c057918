//! Campaign statistics and requirements on hand-made records.

use lidarpose_std::sim::dataset::Split;
use lidarpose_std::sim::Scenario;
use lidarpose_std::stats::percentile;
use lidarpose_verify::accuracy::Accuracy;
use lidarpose_verify::campaign::{
    campaign_descent, distribution, requirements, summarize, RowRecord, RunRecord,
    CAMPAIGN_TERRAIN_BASE,
};
use lidarpose_verify::metrics::Metrics;
use lidarpose_verify::run::split_descents;

fn metrics(t_error_pct: f64) -> Metrics {
    Metrics {
        paper: Accuracy {
            poses: 100,
            path_length_m: 1000.0,
            t_error_pct,
            e_t_m: 2.0 * t_error_pct,
            rpy_mae_deg: [0.1; 3],
            rpy_std_deg: [0.2; 3],
        },
        e_t_se3_m: t_error_pct,
        rpe_1frame_m: 0.5,
        segments: None,
    }
}

fn records(lstm: &[f64], cnn: &[f64]) -> Vec<RunRecord> {
    lstm.iter()
        .zip(cnn)
        .enumerate()
        .map(|(i, (&a, &b))| RunRecord {
            spec: campaign_descent(Scenario::LunarDescent, 0, i as u64),
            scans: 100,
            rows: vec![
                RowRecord {
                    label: "CNN-only",
                    metrics: Some(metrics(b)),
                    refused: 0,
                    untrusted: 0,
                    refined: 0,
                    degenerate: 0,
                    min_eigenvalue: None,
                    latency_p50_ms: 3.0,
                    calibration: None,
                },
                RowRecord {
                    label: "CNN-LSTM",
                    metrics: Some(metrics(a)),
                    refused: 0,
                    untrusted: 1,
                    refined: 0,
                    degenerate: 0,
                    min_eigenvalue: None,
                    latency_p50_ms: 3.5,
                    calibration: None,
                },
            ],
        })
        .collect()
}

#[test]
fn percentiles_interpolate_as_numpy_does() {
    let v = [4.0, 1.0, 3.0, 2.0];
    assert_eq!(percentile(&v, 0.5), 2.5);
    assert_eq!(percentile(&v, 0.0), 1.0);
    assert_eq!(percentile(&v, 1.0), 4.0);
    assert!((percentile(&v, 0.95) - 3.85).abs() < 1e-12);
    assert!(percentile(&[], 0.5).is_nan());
}

#[test]
fn the_distribution_names_the_worst_run_by_its_seed() {
    let r = records(&[1.0, 7.0, 2.0], &[3.0, 3.0, 3.0]);
    let d = distribution(&r, "CNN-LSTM", |m| Some(m.paper.t_error_pct)).unwrap();
    assert_eq!((d.runs, d.median, d.worst), (3, 2.0, 7.0));
    assert_eq!(d.worst_terrain_seed, CAMPAIGN_TERRAIN_BASE + 1);
    assert!((d.mean - 10.0 / 3.0).abs() < 1e-12);
    assert!(distribution(&r, "no such row", |m| Some(m.paper.t_error_pct)).is_none());
    let s = summarize(&r, &["CNN-only", "CNN-LSTM"]);
    assert_eq!(s[1].untrusted, 3);
    assert_eq!(s[1].metrics["e_t_m"].worst, 14.0);
}

#[test]
fn requirements_pass_and_fail_on_the_stated_limits() {
    // Lunar: median ≤ 5 %, p95 ≤ 10 %, CNN-LSTM below CNN-only, nothing refused.
    let good = requirements(
        Scenario::LunarDescent,
        &records(&[2.0, 3.0, 4.0], &[5.0, 6.0, 7.0]),
    );
    assert!(good.iter().all(|r| r.pass), "{good:?}");
    let bad = requirements(
        Scenario::LunarDescent,
        &records(&[6.0, 6.0, 30.0], &[5.0, 5.0, 5.0]),
    );
    assert_eq!(bad.iter().filter(|r| !r.pass).count(), 3, "{bad:?}");
    // The drone's limit is the paper's 2.8 %.
    let drone = requirements(
        Scenario::DroneMockup,
        &records(&[3.0, 3.0, 3.0], &[4.0, 4.0, 4.0]),
    );
    assert!(!drone[0].pass && drone[0].limit == 2.8);
}

#[test]
fn campaign_terrains_are_never_dataset_terrains() {
    let used: Vec<u64> = [Scenario::LunarDescent, Scenario::DroneMockup]
        .into_iter()
        .flat_map(|s| {
            [Split::Train, Split::Val, Split::Test]
                .into_iter()
                .flat_map(move |p| split_descents(s, p))
        })
        .map(|d| d.terrain_seed)
        .collect();
    assert_eq!(used.len(), 240);
    for i in 0..1000 {
        let c = campaign_descent(Scenario::LunarDescent, 0, i);
        assert!(!used.contains(&c.terrain_seed));
        assert_eq!(c.trajectory_seed, c.terrain_seed * 100);
    }
}
