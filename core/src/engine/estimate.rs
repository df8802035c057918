//! What one successful step returns.

use nalgebra::Isometry3;

use crate::health::Health;
use crate::pose::RelativePose;

/// Wall time of each stage of one step, ns (`std::time::Instant`; no allocation).
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub struct StageTimes {
    /// Validate, extrinsic and projection.
    pub projection_ns: u64,
    /// The direct alignment of the boresight planes (contract-2 models; 0 otherwise).
    pub align_ns: u64,
    /// The network.
    pub inference_ns: u64,
    /// so3, scaling and the extrinsic undone.
    pub so3_ns: u64,
    /// The refinement: the newer scan's grid and the Gauss–Newton iterations (the grid
    /// alone when the refinement is off or on a reset frame), then the frame's commit (the
    /// local map's insertion and eviction where it is on, the LSTM state, the pose).
    pub refine_ns: u64,
}

/// The result of one successful step.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Estimate {
    /// (R, T) of eq. 1 from the previous scan's frame into this one's, in the input's sensor
    /// frame, metres. The identity on a reset frame.
    pub relative: RelativePose,
    /// W_T_L(k), W = L(0) of the current sequence.
    pub pose: Isometry3<f64>,
    /// The network's 12 raw outputs (eq. 3, model frame, before so3 and scaling); zeros on a
    /// reset frame.
    pub raw: [f32; 12],
    /// See [`Health`].
    pub health: Health,
    /// See [`StageTimes`].
    pub times: StageTimes,
}
