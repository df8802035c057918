use lidarpose_std::sim::*;
use rand::SeedableRng;
fn main() {
    let t = std::time::Instant::now();
    let lunar = LunarConfig::default().generate(1).unwrap();
    println!("lunar generated in {:.2} s", t.elapsed().as_secs_f64());
    let mock = MockupConfig::default().generate(1).unwrap();
    for (terrain, scenario, sensor) in [
        (
            &lunar,
            Scenario::LunarDescent,
            Sensor::Flash(Flash::default()),
        ),
        (
            &mock,
            Scenario::DroneMockup,
            Sensor::Vlp16(Vlp16::default()),
        ),
    ] {
        let traj = Trajectory::random(scenario, 3);
        let mount = sensor.mount();
        let sim = Simulator::new(terrain, sensor, mount, true, 1);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        for &frac in &[0.0, 0.5, 0.95] {
            let stamp = traj.duration() * frac;
            let t = std::time::Instant::now();
            let scan = sim.scan(&traj, stamp, &mut rng);
            let dt = t.elapsed().as_secs_f64();
            let p = scan.pose.translation.vector;
            println!(
                "{:?} t={stamp:.1}: {} pts in {:.1} ms, sensor at ({:.1},{:.1},{:.2})",
                scenario,
                scan.points.len(),
                dt * 1e3,
                p.x,
                p.y,
                p.z
            );
        }
    }
}
