//! The estimator rows of the reports and campaigns: the network-seeded refinement runs with the
//! sensor profile's setting, and the classical anchor is never weakened below the refinement's
//! earlier setting of 6 iterations (issue #18 cut the flash's network-seeded count to 4).

use lidarpose_core::refine::Refinement;
use lidarpose_std::sim::Scenario;
use lidarpose_verify::run::{shipped_rows, RowKind, ANCHOR_MIN_ITERATIONS};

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
    // The flash's network-seeded count is below the anchor's: the rule is not vacuous.
    assert!(iterations(Scenario::LunarDescent.profile().refine().mode) < ANCHOR_MIN_ITERATIONS);
}
