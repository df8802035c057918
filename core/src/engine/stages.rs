//! The stages of one step that need no engine state beyond what they are handed (the order
//! of the module docs of [`super`]); the network stage is in [`super::network`] and the
//! health decisions in [`crate::health`].

use std::time::Instant;

use nalgebra::{Rotation3, Vector3};

use super::TranslationScale;
use crate::error::Error;
use crate::pose::{RawPose, RelativePose};
use crate::refine::{Refined, Refiner};

/// The longest time between two accepted scans of one sequence, ns (60 s): a later scan is a
/// clock jump (`TimeJump`).
pub const MAX_SCAN_INTERVAL_NS: u64 = 60_000_000_000;

/// Stage 1, validate: a scan that is not empty, fits the capacity, and comes after the
/// previous accepted one, by at most [`MAX_SCAN_INTERVAL_NS`] (`u64::MAX` is never a time).
/// Returns the time since that one, ns (0 on the first).
pub(super) fn validate(
    points: &[[f32; 3]],
    t_ns: u64,
    capacity: usize,
    last_t_ns: Option<u64>,
) -> Result<u64, Error> {
    if points.is_empty() {
        return Err(Error::EmptyScan);
    }
    if points.len() > capacity {
        return Err(Error::ScanTooLarge);
    }
    if t_ns == u64::MAX {
        return Err(Error::TimeJump);
    }
    match last_t_ns {
        Some(last) if t_ns <= last => Err(Error::TimeBackwards),
        Some(last) if t_ns - last > MAX_SCAN_INTERVAL_NS => Err(Error::TimeJump),
        Some(last) => Ok(t_ns - last),
        None => Ok(0),
    }
}

/// Stage 2, extrinsic: the points carried into the frame the model was trained in by E
/// (into the preallocated `buffer`), or the points themselves when there is no E.
pub(super) fn to_model_frame<'a>(
    extrinsic: Option<&Rotation3<f32>>,
    points: &'a [[f32; 3]],
    buffer: &'a mut [[f32; 3]],
) -> Result<&'a [[f32; 3]], Error> {
    let Some(e) = extrinsic else {
        return Ok(points);
    };
    let out = buffer.get_mut(..points.len()).ok_or(Error::ScanTooLarge)?;
    let m = e.matrix();
    for (o, q) in out.iter_mut().zip(points) {
        let v = m * Vector3::new(q[0], q[1], q[2]);
        *o = [v.x, v.y, v.z];
    }
    Ok(out)
}

/// The points as the model sees them: the extrinsic's buffer after
/// [`to_model_frame`] wrote the first `points.len()` of it, or the points themselves.
pub(super) fn model_frame_points<'a>(
    rotated: bool,
    points: &'a [[f32; 3]],
    buffer: &'a [[f32; 3]],
) -> Result<&'a [[f32; 3]], Error> {
    if rotated {
        buffer.get(..points.len()).ok_or(Error::ScanTooLarge)
    } else {
        Ok(points)
    }
}

/// Stage 5, so3: the raw pose's rotation block onto SO(3), and T times the pair's scale `s`
/// for a range-scaled model: the network's pose in the model's frame.
pub(super) fn to_model_pose(
    raw: &RawPose,
    rule: TranslationScale,
    scale: f32,
) -> Result<RelativePose, Error> {
    let mut relative = raw.to_relative()?;
    if rule == TranslationScale::PairScale {
        relative.translation *= scale;
    }
    Ok(relative)
}

/// A pose of the model's frame in the input's sensor frame: E undone
/// (`R_S = Eᵀ R_M E`, `T_S = Eᵀ T_M`).
pub(super) fn to_sensor_frame(
    relative: RelativePose,
    extrinsic: Option<&Rotation3<f32>>,
) -> RelativePose {
    match extrinsic {
        Some(e) => RelativePose {
            rotation: e.inverse() * relative.rotation * e,
            translation: e.inverse() * relative.translation,
        },
        None => relative,
    }
}

/// A rotation of the input's sensor frame in the model's frame: `R_M = E R_S Eᵀ`.
pub(super) fn rotation_to_model_frame(
    rotation: &Rotation3<f32>,
    extrinsic: Option<&Rotation3<f32>>,
) -> Rotation3<f32> {
    match extrinsic {
        Some(e) => e * rotation * e.inverse(),
        None => *rotation,
    }
}

/// Stage 6, refine, in the model's frame (where the profile's sensor grid lies): the newer
/// scan's grid built into the refiner's spare half (the older one stays until commit), then,
/// with the refinement on, the registration seeded by the network's pose, its rotation
/// replaced by the caller's prior (model frame too) when one is given.
///
/// A wrong prior must not win silently (issue #17, finding 6). The rule: when the prior's
/// rotation is more than [`PRIOR_SAME_SEED_DEG`] from the network's, or the refinement from
/// the prior's seed is not applied, the refinement runs again from the network's own seed,
/// and the better-supported of the two results is kept ([`better_supported`]). When the
/// network's seed wins, the second value is true (`HEALTH_PRIOR_OVERRULED`). So a frame with
/// a prior costs one refinement, or two when the prior and the network part. (A seed 1° off
/// at the lunar range lands in a local minimum about 0.3° and 1 m from the truth, inside the
/// disagreement limits, so agreement with the network is not enough to keep it.)
pub(super) fn refine(
    refiner: &mut Refiner<std::vec::Vec<f32>>,
    points: &[[f32; 3]],
    organized: Option<&[f32]>,
    network: &RelativePose,
    prior: Option<&Rotation3<f32>>,
) -> Option<(Refined, bool)> {
    // Constant velocity over the sweep: the network's pose of this pair (issue #19).
    let sweep = refiner
        .config()
        .deskew
        .then(|| crate::refine::deskew::SweepMotion::from_frame(network))
        .flatten();
    prepare(refiner, points, organized, sweep.as_ref());
    if !refiner.enabled() {
        return None;
    }
    let Some(prior) = prior else {
        return Some((refiner.refine(network), false));
    };
    let from_prior = refiner.refine(&RelativePose {
        rotation: *prior,
        translation: network.translation,
    });
    if from_prior.applied()
        && crate::so3::angle_between_deg(prior, &network.rotation) <= PRIOR_SAME_SEED_DEG
    {
        return Some((from_prior, false));
    }
    let from_network = refiner.refine(network);
    Some(if better_supported(&from_network, &from_prior) {
        (from_network, true)
    } else {
        (from_prior, false)
    })
}

/// The newer scan's grid into the refiner: copied from the `rse` images' organized scan
/// when that is one of the same points on the same grid with no deskew (`organized`, see
/// [`shared_grid`]), else built (with the sweep's deskew).
pub(super) fn prepare(
    refiner: &mut Refiner<std::vec::Vec<f32>>,
    points: &[[f32; 3]],
    organized: Option<&[f32]>,
    sweep: Option<&crate::refine::deskew::SweepMotion>,
) {
    let copied = match (organized, sweep) {
        (Some(grid), None) => refiner.prepare_organized(grid),
        _ => false,
    };
    if !copied {
        refiner.prepare_deskewed(points, sweep);
    }
}

/// Whether the projection's organized scan is the refiner's grid of the same scan: the
/// `rse` modality on the refinement's own sensor grid, without deskew (the flash profile's).
/// Then the refiner copies it instead of building it again (issue #21: 16,384 points and
/// two passes over the cells, once per frame).
pub(super) fn shared_grid(
    projection: &crate::projection::ProjectionConfig,
    refine: &crate::refine::RefineConfig,
) -> bool {
    matches!(projection.modality, crate::projection::Modality::Rse { sensor } if sensor == refine.sensor)
        && !refine.deskew
}

/// A prior within this angle of the network's rotation seeds the same registration: one
/// refinement, from the prior's seed, is enough. About the refinement's capture radius at
/// the lunar range, and 10× the network's per-frame rotation error.
pub(super) const PRIOR_SAME_SEED_DEG: f32 = 0.1;

/// Whether `a` is better supported by the scans than `b`: applied beats not applied; then
/// the larger inlier fraction, when it is larger by more than 0.02 (a registration pulled
/// off the overlap matches fewer cells); then the smaller residual.
pub(super) fn better_supported(a: &Refined, b: &Refined) -> bool {
    match (a.applied(), b.applied()) {
        (true, false) => true,
        (false, true) => false,
        (false, false) => true,
        (true, true) if (a.inlier_fraction - b.inlier_fraction).abs() > 0.02 => {
            a.inlier_fraction > b.inlier_fraction
        }
        (true, true) => a.residual_m <= b.residual_m,
    }
}

/// The pose a refinement leaves: the refined one when it was applied, else the network's.
pub(super) fn chosen(network: RelativePose, refined: Option<&Refined>) -> RelativePose {
    match refined {
        Some(r) if r.applied() => r.relative,
        _ => network,
    }
}

/// Lap times of the stages.
pub(super) struct Clock(Instant);

impl Clock {
    pub(super) fn starting_at(start: Instant) -> Self {
        Clock(start)
    }

    /// Nanoseconds since the previous lap (or the start).
    pub(super) fn lap(&mut self) -> u64 {
        let now = Instant::now();
        let ns = now.saturating_duration_since(self.0).as_nanos();
        self.0 = now;
        u64::try_from(ns).unwrap_or(u64::MAX)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn result(applied: bool, inlier_fraction: f32, residual_m: f32) -> Refined {
        Refined {
            relative: RelativePose::identity(),
            fallback: (!applied).then_some(crate::refine::Fallback::FewInliers),
            residual_m,
            inlier_fraction,
            min_eigenvalue: 1.0,
            self_hessian: None,
        }
    }

    #[test]
    fn the_better_supported_result_is_applied_then_matches_more_then_fits_closer() {
        let good = result(true, 0.95, 0.10);
        assert!(better_supported(&good, &result(false, 0.99, 0.01)));
        assert!(!better_supported(&result(false, 0.99, 0.01), &good));
        // More inliers by over 0.02 wins whatever the residual (a pose pulled off the overlap).
        assert!(better_supported(&good, &result(true, 0.90, 0.05)));
        assert!(!better_supported(&result(true, 0.90, 0.05), &good));
        // Within 0.02, the smaller residual wins, either way round.
        assert!(better_supported(&good, &result(true, 0.94, 0.12)));
        assert!(!better_supported(&result(true, 0.94, 0.12), &good));
    }
}
