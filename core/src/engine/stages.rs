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
pub(super) fn refine(
    refiner: &mut Refiner<std::vec::Vec<f32>>,
    points: &[[f32; 3]],
    network: &RelativePose,
    prior: Option<&Rotation3<f32>>,
) -> Option<Refined> {
    refiner.prepare(points);
    if !refiner.enabled() {
        return None;
    }
    let seed = RelativePose {
        rotation: prior.copied().unwrap_or(network.rotation),
        translation: network.translation,
    };
    Some(refiner.refine(&seed))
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
