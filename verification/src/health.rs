//! The engine's health words added up over a run: estimates refined, flagged untrusted or
//! degenerate, scans refused, and the smallest Hessian eigenvalue the refinement met. The
//! demo, the replay, the reports and the campaigns count with this one implementation.

use lidarpose_core::health::{
    Health, HEALTH_DEGENERATE, HEALTH_REFINED, HEALTH_RESET, HEALTH_UNTRUSTED,
};

/// Counts of the health words of a run.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct HealthCounts {
    /// Estimates counted (steps that returned a pose and a health word).
    pub estimates: usize,
    /// Scans the engine refused (an error: no pose).
    pub refused: usize,
    /// Estimates whose health word carried an untrusted flag
    /// ([`lidarpose_core::health::HEALTH_UNTRUSTED`]).
    pub untrusted: usize,
    /// Estimates whose refinement was applied.
    pub refined: usize,
    /// Estimates flagged degenerate.
    pub degenerate: usize,
    /// The smallest normalized Hessian eigenvalue met where the refinement ran on a pair
    /// (applied, or judged and refused); infinite when it never did.
    pub min_eigenvalue: f32,
}

impl Default for HealthCounts {
    fn default() -> Self {
        HealthCounts {
            estimates: 0,
            refused: 0,
            untrusted: 0,
            refined: 0,
            degenerate: 0,
            min_eigenvalue: f32::INFINITY,
        }
    }
}

impl HealthCounts {
    /// Counts one estimate's health word.
    pub fn count(&mut self, h: &Health) {
        self.estimates += 1;
        self.untrusted += usize::from(h.flags & HEALTH_UNTRUSTED != 0);
        self.refined += usize::from(h.flags & HEALTH_REFINED != 0);
        self.degenerate += usize::from(h.flags & HEALTH_DEGENERATE != 0);
        // Refinement ran on this pair (applied, or judged and refused).
        let judged = h.flags & (HEALTH_REFINED | HEALTH_DEGENERATE) != 0 || h.refine_status > 1;
        if h.flags & HEALTH_RESET == 0 && judged {
            self.min_eigenvalue = self.min_eigenvalue.min(h.refine_min_eigenvalue);
        }
    }

    /// Counts one refused scan.
    pub fn refuse(&mut self) {
        self.refused += 1;
    }
}

impl std::fmt::Display for HealthCounts {
    /// "R refined, U flagged untrusted, D degenerate of N estimates; scans refused: F".
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} refined, {} flagged untrusted, {} degenerate of {} estimates; scans refused: {}",
            self.refined, self.untrusted, self.degenerate, self.estimates, self.refused
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use lidarpose_core::health::{HEALTH_FRAME_GAP, HEALTH_SCALE_STEP};

    fn health(flags: u32, refine_status: u32, eig: f32) -> Health {
        Health {
            flags,
            refine_status,
            refine_min_eigenvalue: eig,
            ..Health::default()
        }
    }

    #[test]
    fn each_flag_is_counted_and_the_eigenvalue_only_where_refinement_ran() {
        let mut c = HealthCounts::default();
        c.count(&health(HEALTH_RESET, 1, 0.01));
        c.count(&health(HEALTH_REFINED, 0, 0.3));
        c.count(&health(HEALTH_DEGENERATE, 5, 0.02));
        c.count(&health(HEALTH_SCALE_STEP, 1, 0.001));
        c.count(&health(HEALTH_FRAME_GAP | HEALTH_REFINED, 0, 0.2));
        c.refuse();
        assert_eq!(
            (c.estimates, c.refined, c.untrusted, c.degenerate, c.refused),
            (5, 2, 2, 1, 1)
        );
        assert_eq!(c.min_eigenvalue, 0.02);
        assert_eq!(
            c.to_string(),
            "2 refined, 2 flagged untrusted, 1 degenerate of 5 estimates; scans refused: 1"
        );
    }
}
