//! Projection of one 28,800-point scan (VLP-16: 16 rings × 1800 columns) into the pair
//! buffer. Reports the time per scan; divide by 28,800 for ns per point.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use lidarpose_core::{Normalization, ProjectionConfig, Projector};
use std::hint::black_box;

/// A VLP-16 scan as the paper's drone carries it (Fig. 17): spin axis horizontal, azimuth 0
/// at nadir (the Velodyne x axis points down), 1.5 m over rough ground; rays that miss the
/// ground return from distant terrain, 25–55 m away. `shift` raises the sensor, and moves
/// the distant returns by the same fraction. Deterministic.
fn vlp16_scan(shift: f32) -> Vec<[f32; 3]> {
    let mut pts = Vec::with_capacity(16 * 1800);
    for col in 0..1800 {
        let az = col as f32 * 0.2f32.to_radians();
        for ring in 0..16 {
            let el = (-15.0 + 2.0 * ring as f32).to_radians();
            let dir = [el.cos() * az.cos(), el.cos() * az.sin(), el.sin()];
            let ground = 1.5 + 0.05 * (az * 7.0).sin() + shift;
            let far = (40.0 + 15.0 * (3.0 * az + 0.7 * ring as f32).sin()) * (1.0 + shift);
            let range = if dir[0] > 0.02 {
                (ground / dir[0]).min(far)
            } else {
                far
            };
            pts.push(dir.map(|d| d * range));
        }
    }
    pts
}

/// The window over the ground below the sensor.
const GROUND: [f32; 3] = [1.5, 0.0, 0.0];

/// Median range of a scan, as the projector measures it.
fn median_range(scan: &[[f32; 3]]) -> f32 {
    let cfg = ProjectionConfig {
        normalization: Normalization::RangeScaled { hysteresis: 0.0 },
        ..ProjectionConfig::default()
    };
    let mut p = Projector::with_owned_storage(cfg).expect("valid config");
    p.push(scan).expect("projects").measured_scale
}

fn bench(c: &mut Criterion) {
    let scans = [vlp16_scan(0.0), vlp16_scan(0.01)];
    // RangeScaled with the same window in metres as the metric case, so that both
    // project the same points: q_f and the centre in units of the scan's median range.
    let s = median_range(&scans[0]);
    let range_scaled = |hysteresis| ProjectionConfig {
        q_f: 20.0 * s,
        centre: GROUND.map(|c| c / s),
        normalization: Normalization::RangeScaled { hysteresis },
        ..ProjectionConfig::default()
    };
    let mut group = c.benchmark_group("project_28800_points");
    group.throughput(Throughput::Elements(scans[0].len() as u64));
    let configs = [
        (
            "metric",
            ProjectionConfig {
                centre: GROUND,
                ..ProjectionConfig::default()
            },
        ),
        // Both scans' median ranges lie within 5 %: projected once each.
        ("range_scaled", range_scaled(0.05)),
        // Every scan re-projected at its own scale: the worst case, two projections.
        ("range_scaled_no_hysteresis", range_scaled(0.0)),
    ];
    for (name, cfg) in configs {
        group.bench_function(name, |b| {
            let mut p = Projector::with_owned_storage(cfg).expect("valid config");
            let mut k = 0usize;
            b.iter_batched_ref(
                || {
                    k += 1;
                    &scans[k % 2]
                },
                |scan| black_box(p.push(black_box(scan)).expect("projects")),
                BatchSize::SmallInput,
            );
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
