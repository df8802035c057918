//! The simulator and the refinement's grid cannot disagree: every beam of the simulated
//! sensors falls, as the engine sees it (f32), on the grid cell of the beam that fired it, and
//! so does every return of a simulated scan.

use lidarpose_core::profile::Sensor;
use lidarpose_std::sim::scenario::default_sensor;
use lidarpose_std::sim::{Descent, Flash, Scenario, SimSensor, Vlp16};

fn f32s(d: [f64; 3]) -> [f32; 3] {
    d.map(|v| v as f32)
}

#[test]
fn every_vlp16_beam_falls_on_its_own_grid_cell() {
    let sensor = Vlp16::default();
    let grid = Sensor::Vlp16Drone.grid();
    let (rings, columns) = (sensor.elevations_deg.len(), sensor.columns());
    assert_eq!(grid.dims(), (rings, columns));
    let mut wrong = Vec::new();
    for ring in 0..rings {
        for column in 0..columns {
            let cell = grid.cell(f32s(sensor.direction(ring, column)));
            if cell != Some((ring, column)) {
                wrong.push(((ring, column), cell));
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "{} beams off their cell: {wrong:?}",
        wrong.len()
    );
}

#[test]
fn every_flash_pixel_falls_on_its_own_grid_cell() {
    let sensor = Flash::default();
    let grid = Sensor::FlashLunar.grid();
    let [width, height] = sensor.size;
    // (rows, columns) = (height, width); `cell` gives (row v, column u).
    assert_eq!(grid.dims(), (height, width));
    let mut wrong = Vec::new();
    for v in 0..height {
        for u in 0..width {
            let cell = grid.cell(f32s(sensor.direction(u, v)));
            if cell != Some((v, u)) {
                wrong.push(((v, u), cell));
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "{} pixels off their cell: {wrong:?}",
        wrong.len()
    );
}

/// The scenarios' sensors are the profiles' (the ones the engine is configured with).
#[test]
fn each_scenario_flies_its_profiles_sensor() {
    assert_eq!(
        default_sensor(Scenario::DroneMockup),
        SimSensor::Vlp16(Vlp16::default())
    );
    assert_eq!(
        default_sensor(Scenario::LunarDescent),
        SimSensor::Flash(Flash::default())
    );
    for scenario in [Scenario::DroneMockup, Scenario::LunarDescent] {
        let profile = scenario.profile();
        let sensor = default_sensor(scenario);
        assert_eq!(sensor.beams(), profile.grid().cells(), "{scenario:?}");
        assert_eq!(
            sensor.rate_hz().to_bits(),
            (1e9 / profile.frame_period_ns() as f64).to_bits(),
            "{scenario:?}"
        );
    }
}

/// A simulated return (range noise and all, in f32 as the engine gets it) lies on the grid
/// cell of the beam that fired it: its ring (image row) and column.
#[test]
fn every_simulated_return_falls_on_its_beams_cell() {
    for (scenario, seeds) in [
        (Scenario::DroneMockup, (3, 4)),
        (Scenario::LunarDescent, (1, 2)),
    ] {
        let descent = Descent::new(scenario, seeds.0, seeds.1).expect("terrain");
        let grid = scenario.profile().grid();
        let frame = descent.iter().next().expect("a frame");
        assert!(frame.scan.points.len() > 1000, "{scenario:?}");
        for p in &frame.scan.points {
            let beam = (usize::from(p.ring), usize::from(p.column));
            assert_eq!(grid.cell(p.xyz), Some(beam), "{scenario:?}: {p:?}");
        }
    }
}
