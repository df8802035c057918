//! The scenario catalogue: for each [`Scenario`], what the simulator flies and over what.
//!
//! | scenario | profile ([`Scenario::profile`]) | simulated sensor | terrain |
//! |---|---|---|---|
//! | `lunar-descent` | `FlashLunar` | [`Flash::default`] | [`LunarConfig::default`] |
//! | `drone-mockup` | `Vlp16Drone` | [`Vlp16::default`] | [`MockupConfig::default`] or [`MockupConfig::in_room`] |
//!
//! The trajectories ([`flight`]) are [`Trajectory::random`]'s (described in
//! [`super::trajectory`]), the lunar one over the terrain's height at the site.
//!
//! The engine's side of each scenario (model file, projection, refinement, frame period) is
//! its profile's ([`lidarpose_core::profile::Sensor`]); the simulated sensors are built from
//! the same profile's geometry ([`super::sensor`]). The dataset writer
//! ([`super::dataset`]), the in-memory descents ([`super::descent`]), the CLI and the
//! verification campaigns all take their scenarios from here.

use super::scan::SimSensor;
use super::sensor::{Flash, Vlp16};
use super::terrain::{LunarConfig, MockupConfig, Terrain};
use super::trajectory::Trajectory;

pub use super::trajectory::Scenario;

/// Both scenarios, in the dataset's order.
pub const SCENARIOS: [Scenario; 2] = [Scenario::LunarDescent, Scenario::DroneMockup];

/// Parses a scenario name ([`Scenario::name`]).
pub fn scenario_named(name: &str) -> Option<Scenario> {
    SCENARIOS.into_iter().find(|s| s.name() == name)
}

/// A scenario from its name ([`Scenario::name`]), as command lines take it; the error names
/// the scenarios there are.
impl std::str::FromStr for Scenario {
    type Err = String;

    fn from_str(name: &str) -> Result<Scenario, String> {
        scenario_named(name).ok_or_else(|| {
            let names: Vec<&str> = SCENARIOS.iter().map(|s| s.name()).collect();
            format!("unknown scenario '{name}' (one of: {})", names.join(", "))
        })
    }
}

/// The simulated sensor each scenario flies (its default mount and noise).
pub fn default_sensor(scenario: Scenario) -> SimSensor {
    match scenario {
        Scenario::DroneMockup => SimSensor::Vlp16(Vlp16::default()),
        Scenario::LunarDescent => SimSensor::Flash(Flash::default()),
    }
}

/// The terrain of a scenario and seed (the drone's mock-up on the open floor).
pub fn terrain(scenario: Scenario, seed: u64) -> Option<Terrain> {
    terrain_in(scenario, seed, false)
}

/// The terrain of a scenario and seed; `room` puts the drone's mock-up inside the flight
/// room ([`MockupConfig::in_room`]; the lunar terrain has none).
pub fn terrain_in(scenario: Scenario, seed: u64, room: bool) -> Option<Terrain> {
    match scenario {
        Scenario::DroneMockup if room => MockupConfig::in_room().generate(seed),
        Scenario::DroneMockup => MockupConfig::default().generate(seed),
        Scenario::LunarDescent => LunarConfig::default().generate(seed),
    }
}

/// The trajectory of a scenario and seed, its altitudes over the terrain's height at the
/// site (lunar; the drone's are over the lab floor, z = 0).
pub fn flight(scenario: Scenario, seed: u64, terrain: &Terrain) -> Trajectory {
    let trajectory = Trajectory::random(scenario, seed);
    match scenario {
        Scenario::LunarDescent => trajectory.over_ground(terrain.height(0.0, 0.0).unwrap_or(0.0)),
        Scenario::DroneMockup => trajectory,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scenario_names_parse_back_and_unknown_ones_are_named() {
        for s in SCENARIOS {
            assert_eq!(s.name().parse::<Scenario>(), Ok(s));
        }
        let err = "moon".parse::<Scenario>().unwrap_err();
        assert!(
            err.contains("'moon'") && err.contains("drone-mockup"),
            "{err}"
        );
    }
}
