//! The estimator rows of the reports and campaigns: the network-seeded refinement runs with the
//! sensor profile's setting, and the classical anchor is never weakened below 6 iterations by
//! a cheaper network-seeded setting (issue #18 tried 4 for the flash).

use lidarpose_core::refine::{RefineConfig, Refinement};
use lidarpose_std::sim::Scenario;
use lidarpose_verify::run::{anchor_refine, shipped_rows, RowKind, ANCHOR_MIN_ITERATIONS};

fn iterations(mode: Refinement) -> u8 {
    match mode {
        Refinement::Projective { iterations, .. } => iterations,
        Refinement::Off => 0,
    }
}

#[test]
fn the_anchor_keeps_its_iterations_and_the_system_uses_the_profiles() {
    for scenario in [Scenario::LunarDescent, Scenario::DroneMockup] {
        let profile = scenario.profile().refine();
        let rows = shipped_rows(scenario);
        let system = rows
            .iter()
            .find_map(|r| match r.kind {
                RowKind::Network(Some(c)) => Some(c),
                _ => None,
            })
            .expect("a refined row");
        assert_eq!(system, profile, "{scenario:?}");
        let anchor = rows
            .iter()
            .find_map(|r| match r.kind {
                RowKind::Geometric(c) => Some(c),
                _ => None,
            })
            .expect("the anchor row");
        assert_eq!(
            iterations(anchor.mode),
            iterations(profile.mode).max(ANCHOR_MIN_ITERATIONS),
            "{scenario:?}"
        );
    }
    // A cheaper network-seeded setting leaves the anchor at 6; a dearer one carries over.
    let grid = Scenario::LunarDescent.profile().grid();
    for (given, want) in [(4u8, ANCHOR_MIN_ITERATIONS), (10, 10)] {
        let cfg = RefineConfig::projective(grid, given, 6);
        assert_eq!(iterations(anchor_refine(cfg).mode), want);
    }
}
