//! The core's `rse` images (lidarpose-core `projection::rse`, issue #21) against the
//! simulator's own PANGU-style images (`FlashImages`: range and elevation from the beam,
//! slope from the terrain's analytic normal), on noise-free flash scans of a lunar descent.
//! The core sees only the points.

use lidarpose_core::profile::Sensor;
use lidarpose_core::{Modality, Normalization, ProjectionConfig, Projector};
use lidarpose_std::sim::scenario::{default_sensor, flight, terrain};
use lidarpose_std::sim::{Scenario, Simulator};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// The `rse` projection at the sensor's full 128 × 128 resolution, in metres.
fn full_resolution() -> ProjectionConfig {
    ProjectionConfig {
        plane_h: 128,
        plane_w: 128,
        normalization: Normalization::Metric,
        modality: Modality::Rse {
            sensor: Sensor::FlashLunar.grid(),
        },
        ..ProjectionConfig::default()
    }
}

/// The `q`-quantile of `v` (sorted in place).
fn quantile(v: &mut [f64], q: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

#[test]
fn the_core_images_match_the_simulator_images_on_noise_free_scans() {
    let scenario = Scenario::LunarDescent;
    let terrain = terrain(scenario, 7).expect("terrain");
    let trajectory = flight(scenario, 701, &terrain);
    let sensor = default_sensor(scenario);
    let sim = Simulator::new(&terrain, sensor.clone(), sensor.mount(), false, 1);
    let cfg = full_resolution();
    let mut projector = Projector::with_owned_storage(cfg).expect("projector");
    // The grey levels' e_max: the corner's elevation, atan(tan 10° · √2) for 20° × 20°.
    let corner_deg = (10f64.to_radians().tan() * 2f64.sqrt()).atan().to_degrees();
    let n = cfg.plane_len();
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let (mut slope_err, mut compared) = (Vec::new(), 0usize);
    for frac in [0.05, 0.5, 0.95] {
        let scan = sim.scan(&trajectory, frac * trajectory.duration(), &mut rng);
        let oracle = scan.images.as_ref().expect("a flash scan has its images");
        let xyz: Vec<[f32; 3]> = scan.points.iter().map(|p| p.xyz).collect();
        let report = projector.push(&xyz).expect("a good scan");
        assert_eq!(report.stats.used as usize, xyz.len());
        projector.push(&xyz).expect("the same scan again");
        let image = projector.pair().expect("a pair").newer().to_vec();
        for i in 0..n {
            let want_range = oracle.range[i];
            let (range, slope, elevation) = (image[i], image[n + i], image[2 * n + i]);
            // The same pixels hold a return.
            assert_eq!(want_range.is_nan(), range == 0.0, "pixel {i} at {frac}");
            if want_range.is_nan() {
                continue;
            }
            compared += 1;
            assert!(
                (range - want_range).abs() <= 1e-5 * want_range,
                "range {range} against {want_range} at pixel {i}"
            );
            let elevation_deg = (1.0 - f64::from(elevation)) * corner_deg;
            let want_elevation = f64::from(oracle.elevation_deg[i]);
            assert!(
                (elevation_deg - want_elevation).abs() < 2e-3,
                "elevation {elevation_deg}° against {want_elevation}° at pixel {i}"
            );
            if slope > 0.0 {
                let slope_deg = 90.0 * (1.0 - f64::from(slope));
                slope_err.push((slope_deg - f64::from(oracle.slope_deg[i])).abs());
            }
        }
    }
    assert!(compared > 3 * 10_000, "{compared} pixels compared");
    // Every compared pixel has neighbours on a noise-free scan, hence a slope.
    assert_eq!(slope_err.len(), compared);
    // The grid neighbours' normal against the terrain's analytic one at the hit point: the
    // first spans two pixels' footprint (6 m at 1 km, 0.2 m at 30 m), the second sees the
    // metre-scale roughness and the crater rims inside it. Measured on these three scans
    // (altitudes 1064, 394 and 30 m): median 0.15, 0.16 and 0.42°, 95th percentile 7.0, 4.6
    // and 2.9°; all together 0.26° and 5.2°.
    let (median, p95) = (
        quantile(&mut slope_err, 0.5),
        quantile(&mut slope_err, 0.95),
    );
    eprintln!("slope |error|: median {median:.3}°, 95th percentile {p95:.3}°");
    assert!(median < 0.5, "median slope error {median}°");
    assert!(p95 < 8.0, "95th-percentile slope error {p95}°");
}
