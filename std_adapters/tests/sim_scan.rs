//! Simulated scans are geometrically exact (noise off), reproducible, and the crater
//! population follows its configured size-frequency law.

use lidarpose_std::sim::terrain::craters::{fit_exponent, CraterField};
use lidarpose_std::sim::terrain::lunar::LevelConfig;
use lidarpose_std::sim::terrain::roughness::Roughness;
use lidarpose_std::sim::*;
use nalgebra::Point3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// A small two-level lunar terrain, quick to generate in tests.
fn small_lunar() -> LunarConfig {
    let mut cfg = LunarConfig::default();
    cfg.levels.truncate(2);
    cfg.levels[0] = LevelConfig {
        size: 6000.0,
        spacing: 8.0,
        ..cfg.levels[0].clone()
    };
    cfg.levels[1] = LevelConfig {
        size: 300.0,
        spacing: 0.5,
        ..cfg.levels[1].clone()
    };
    cfg
}

/// With noise off, every point placed with the sensor's ground-truth pose at its firing
/// time lies on the terrain within 1 mm.
fn points_lie_on_terrain(terrain: &Terrain, scenario: Scenario, sensor: SimSensor) -> usize {
    let trajectory = Trajectory::random(scenario, 11);
    let mount = sensor.mount();
    let sim = Simulator::new(terrain, sensor, mount, false, 1);
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let (mut checked, mut raised) = (0, 0);
    for frac in [0.0, 0.3, 0.7, 0.98] {
        let scan = sim.scan(&trajectory, frac * trajectory.duration(), &mut rng);
        assert!(
            scan.points.len() > 1000,
            "{scenario:?} at {frac}: {} points",
            scan.points.len()
        );
        let mut worst = 0.0f64;
        for p in &scan.points {
            let pose = sim.sensor_pose(&trajectory, scan.stamp + p.time as f64);
            let w = pose * Point3::new(p.xyz[0] as f64, p.xyz[1] as f64, p.xyz[2] as f64);
            let z = terrain
                .height(w.x, w.y)
                .expect("the point lies over the terrain");
            worst = worst.max((w.z - z).abs());
            checked += 1;
            raised += usize::from(w.z > 0.2);
        }
        assert!(
            worst <= 1e-3,
            "{scenario:?} at {frac}: a point is {worst} m off the terrain"
        );
    }
    assert!(checked > 10_000);
    raised
}

#[test]
fn lunar_flash_points_lie_on_the_dem() {
    let terrain = small_lunar().generate(5).unwrap();
    points_lie_on_terrain(
        &terrain,
        Scenario::LunarDescent,
        SimSensor::Flash(Flash::default()),
    );
}

#[test]
fn drone_vlp16_points_lie_on_the_dem_despite_motion_distortion() {
    let terrain = MockupConfig::default().generate(5).unwrap();
    let tilted = Vlp16 {
        tilt_deg: 15.0,
        ..Vlp16::default()
    };
    points_lie_on_terrain(&terrain, Scenario::DroneMockup, SimSensor::Vlp16(tilted));
}

#[test]
fn drone_vlp16_points_lie_on_the_room_walls_crates_and_floor() {
    let terrain = MockupConfig::in_room().generate(5).unwrap();
    let raised = points_lie_on_terrain(
        &terrain,
        Scenario::DroneMockup,
        SimSensor::Vlp16(Vlp16::default()),
    );
    // Walls, crates and tripods rise above the 0.1 m mock-up: the fan sees them.
    assert!(raised > 1000, "only {raised} points above 0.2 m");
}

#[test]
fn same_seed_same_bytes_other_seed_other_bytes() {
    let cfg = small_lunar();
    let (a, b, c) = (
        cfg.generate(9).unwrap(),
        cfg.generate(9).unwrap(),
        cfg.generate(10).unwrap(),
    );
    for (la, lb) in a.levels().iter().zip(b.levels()) {
        assert_eq!(la.dem().heights(), lb.dem().heights());
    }
    assert_ne!(a.levels()[0].dem().heights(), c.levels()[0].dem().heights());
    let scan = |terrain: &Terrain| {
        let sensor = SimSensor::Flash(Flash::default());
        let sim = Simulator::new(terrain, sensor.clone(), sensor.mount(), true, 3);
        let trajectory = Trajectory::random(Scenario::LunarDescent, 4);
        sim.scan(&trajectory, 10.0, &mut ChaCha8Rng::seed_from_u64(5))
    };
    // Bit for bit (the images hold NaN where there is no return, so compare their text).
    let (sa, sb) = (format!("{:?}", scan(&a)), format!("{:?}", scan(&b)));
    assert!(sa == sb, "the same seed gave different scans");
    let m1 = MockupConfig::default().generate(2).unwrap();
    let m2 = MockupConfig::default().generate(2).unwrap();
    assert_eq!(
        m1.levels()[1].dem().heights(),
        m2.levels()[1].dem().heights()
    );
}

#[test]
fn crater_size_frequency_exponent_is_recovered_within_10_percent() {
    for exponent in [1.8, 2.0, 2.5] {
        let field = CraterField {
            d_min: 5.0,
            d_max: 500.0,
            exponent,
            per_km2: 2000.0,
        };
        let craters = field.sample(
            [0.0, 3000.0, 0.0, 3000.0],
            &mut ChaCha8Rng::seed_from_u64(1),
        );
        let d: Vec<f64> = craters.iter().map(|c| c.diameter).collect();
        assert!(d.len() > 10_000);
        let fitted = fit_exponent(&d, field.d_min, field.d_max).unwrap();
        println!(
            "configured b = {exponent}, fitted b = {fitted:.4} over {} craters",
            d.len()
        );
        assert!(
            (fitted / exponent - 1.0).abs() < 0.1,
            "configured {exponent}, fitted {fitted}"
        );
    }
}

#[test]
fn crater_profile_has_bowl_rim_and_ejecta() {
    let fresh = lidarpose_std::sim::terrain::craters::Crater {
        centre: [0.0, 0.0],
        diameter: 100.0,
        degradation: 0.0,
    };
    let old = lidarpose_std::sim::terrain::craters::Crater {
        degradation: 1.0,
        ..fresh
    };
    assert!(
        (fresh.profile(0.0) + 20.0).abs() < 1e-9,
        "fresh depth is 0.2 D"
    );
    assert!(fresh.profile(50.0) > 3.0, "raised rim");
    assert!(
        fresh.profile(75.0) > 0.0 && fresh.profile(75.0) < fresh.profile(50.0),
        "ejecta falls off"
    );
    assert_eq!(fresh.profile(150.0), 0.0);
    assert!(
        old.profile(0.0) > 0.5 * fresh.profile(0.0) && old.profile(0.0) < 0.0,
        "degraded: shallower"
    );
    let _ = Roughness {
        amplitude: 1.0,
        wavelength: 1.0,
        octaves: 1,
        hurst: 0.5,
    };
}

#[test]
fn nested_levels_meet_continuously() {
    let terrain = small_lunar().generate(6).unwrap();
    for pair in terrain.levels().windows(2) {
        let (coarse, fine) = (pair[0].dem(), pair[1].dem());
        let [x0, x1, y0, y1] = fine.bounds();
        let mut worst = 0.0f64;
        for k in 0..=200 {
            let f = k as f64 / 200.0;
            for (x, y) in [
                (x0 + f * (x1 - x0), y0),
                (x0 + f * (x1 - x0), y1),
                (x0, y0 + f * (y1 - y0)),
                (x1, y0 + f * (y1 - y0)),
            ] {
                worst =
                    worst.max((fine.height(x, y).unwrap() - coarse.height(x, y).unwrap()).abs());
            }
        }
        // Equal up to the f32 rounding of the stored heights.
        assert!(worst < 1e-4, "levels differ by {worst} m on the border");
    }
}
