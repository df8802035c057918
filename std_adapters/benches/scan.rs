//! Simulator throughput: one full scan, single-threaded.
//!
//! * `vlp16_dem4096`: a VLP-16 scan (default sensor and mount, noise on) from a drone pose
//!   2.0 m above the centre of one 4096 × 4096 DEM at 5 mm (20.5 m square, centred on
//!   the origin) carrying regolith-scale craters (5 cm – 2 m), fBm roughness and small
//!   rocks. Requirement: ≤ 50 ms per scan on one core.
//! * `flash_lunar`: a flash LiDAR frame (128 × 128, noise on) at 60 % of the lunar descent
//!   of seed 1 (273 m up) over the default three-level lunar terrain of seed 1.
//!
//! Each prints its sensor position and return count before it is timed.
//!
//! `cargo bench -p lidarpose-std --bench scan`

use criterion::measurement::WallTime;
use criterion::{criterion_group, criterion_main, BenchmarkGroup, Criterion, Throughput};
use lidarpose_std::sim::terrain::craters::CraterField;
use lidarpose_std::sim::terrain::roughness::{Boulders, Roughness};
use lidarpose_std::sim::terrain::Dem;
use lidarpose_std::sim::{
    Flash, LunarConfig, Scenario, SimSensor, Simulator, Surface, Terrain, Trajectory, Vlp16,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::hint::black_box;

/// Samples per side of the drone DEM.
const N: usize = 4096;
/// Its spacing, metres.
const SPACING: f64 = 0.005;

/// One 4096² level of lunar-like surface at 5 mm, centred on the origin.
fn drone_terrain(seed: u64) -> Terrain {
    let half = 0.5 * (N - 1) as f64 * SPACING;
    let mut dem = Dem::new(N, N, SPACING, [-half, -half], vec![0.0; N * N]).expect("dem");
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let craters = CraterField {
        d_min: 0.05,
        d_max: 2.0,
        exponent: 2.0,
        per_km2: 2.0e6,
    };
    for crater in craters.sample(dem.bounds(), &mut rng) {
        crater.stamp(&mut dem);
    }
    Roughness {
        amplitude: 0.02,
        wavelength: 2.0,
        octaves: 5,
        hurst: 0.85,
    }
    .apply(&mut dem, 7, |_, _| 1.0);
    Boulders {
        d_min: 0.02,
        d_max: 0.3,
        exponent: 2.5,
        per_km2: 2.0e5,
    }
    .apply(&mut dem, &mut rng, |_, _| 1.0);
    Terrain::new(vec![Surface::new(dem)]).expect("one level")
}

/// Times one scan of `sensor` (default mount, noise on) at `stamp` along `flight`.
fn bench_sensor(
    group: &mut BenchmarkGroup<'_, WallTime>,
    name: &str,
    terrain: &Terrain,
    sensor: SimSensor,
    flight: &Trajectory,
    stamp: f64,
    rng: &mut ChaCha8Rng,
) {
    let sim = Simulator::new(terrain, sensor.clone(), sensor.mount(), true, 1);
    let p = sim.sensor_pose(flight, stamp).translation.vector;
    let points = sim.scan(flight, stamp, rng).points.len();
    eprintln!(
        "{name}: sensor at ({:.2}, {:.2}, {:.2}) m, {} beams, {points} returns",
        p.x,
        p.y,
        p.z,
        sensor.beams()
    );
    group.throughput(Throughput::Elements(sensor.beams() as u64));
    group.bench_function(name, |b| {
        b.iter(|| black_box(sim.scan(flight, stamp, &mut *rng)))
    });
}

fn simulate_scan(c: &mut Criterion) {
    let mut group = c.benchmark_group("simulate_scan");
    let mut rng = ChaCha8Rng::seed_from_u64(2);

    let flight = Trajectory::random(Scenario::DroneMockup, 1);
    // A quarter of the way down: about 2.2 m up, near the origin. The DEM is dropped before
    // the lunar terrain is built.
    let vlp16 = SimSensor::Vlp16(Vlp16::default());
    let stamp = 0.25 * flight.duration();
    bench_sensor(
        &mut group,
        "vlp16_dem4096",
        &drone_terrain(1),
        vlp16,
        &flight,
        stamp,
        &mut rng,
    );

    let lunar = LunarConfig::default().generate(1).expect("lunar terrain");
    let descent = Trajectory::random(Scenario::LunarDescent, 1);
    let flash = SimSensor::Flash(Flash::default());
    let stamp = 0.6 * descent.duration();
    bench_sensor(
        &mut group,
        "flash_lunar",
        &lunar,
        flash,
        &descent,
        stamp,
        &mut rng,
    );
    group.finish();
}

criterion_group!(benches, simulate_scan);
criterion_main!(benches);
