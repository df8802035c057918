//! The health word: what flight software needs to know about one estimate before it uses it.
//!
//! Every successful engine step returns a [`Health`]: flags a caller can act on, and the
//! measurements behind them. It is `repr(C)` and is handed to C unchanged (`lidarpose.h`).
//! A failed step returns an [`crate::Error`] instead and changes no state.

/// This frame started a new sequence (the first scan after init or `reset`): there is no
/// pair yet, the relative pose is the identity and the accumulated pose is W = L(0).
pub const HEALTH_RESET: u32 = 1 << 0;
/// The time since the previous scan exceeds the engine's `max_frame_gap` factor times the
/// nominal frame period: frames were missed, and the estimate spans the whole interval,
/// which the network was not trained for.
pub const HEALTH_FRAME_GAP: u32 = 1 << 1;
/// The network's 3 × 3 rotation block was further from orthonormal than
/// [`HEALTH_RESIDUAL_LIMIT`] before `so3` corrected it: the input is unlike the training data.
pub const HEALTH_ROTATION_RESIDUAL: u32 = 1 << 2;
/// Fewer than [`HEALTH_MIN_USED_FRACTION`] of the scan's points were used (non-finite or
/// outside the projection window).
pub const HEALTH_FEW_POINTS: u32 = 1 << 3;
/// The range scale stepped between the two frames of this pair (`RangeScaled` only): the
/// scan was projected twice. Informational.
pub const HEALTH_SCALE_STEP: u32 = 1 << 4;
/// The frame arena is not installed as the global allocator: the runtime's per-frame
/// allocations went to the system allocator. Informational on the ground; a flight build
/// installs it (the C library always does).
pub const HEALTH_ARENA_OFF: u32 = 1 << 5;

/// The refinement ran and its pose was applied (its integrity figures held).
pub const HEALTH_REFINED: u32 = 1 << 6;
/// The refinement found the geometry degenerate ([`Health::refine_min_eigenvalue`] under
/// the refinement's `min_eigenvalue`): flat or self-similar terrain leaves some
/// motion unobservable. The network's pose stands, unrefined.
pub const HEALTH_DEGENERATE: u32 = 1 << 7;
/// The refined pose differs from the network's by more than [`HEALTH_DISAGREEMENT_DEG`] in
/// rotation or [`HEALTH_DISAGREEMENT_FRACTION`] · |T| + [`HEALTH_DISAGREEMENT_M`] in
/// translation: one of the two is wrong.
pub const HEALTH_NETWORK_DISAGREES: u32 = 1 << 8;
/// The final rotation differs from the caller's rotation prior by more than
/// [`HEALTH_DISAGREEMENT_DEG`].
pub const HEALTH_PRIOR_DISAGREES: u32 = 1 << 9;

/// Rotation disagreement limit, degrees (about 5× the network's per-frame error).
pub const HEALTH_DISAGREEMENT_DEG: f32 = 1.0;
/// Translation disagreement limit, fraction of the frame's translation.
pub const HEALTH_DISAGREEMENT_FRACTION: f32 = 0.5;
/// Translation disagreement floor, metres.
pub const HEALTH_DISAGREEMENT_M: f32 = 0.05;

/// The orthonormality residual above which [`HEALTH_ROTATION_RESIDUAL`] is raised (about
/// 3° of shear in the raw rotation block).
pub const HEALTH_RESIDUAL_LIMIT: f32 = 0.1;
/// The used fraction of points under which [`HEALTH_FEW_POINTS`] is raised.
pub const HEALTH_MIN_USED_FRACTION: f32 = 0.25;

/// Flags that mean "do not trust this estimate without another source".
pub const HEALTH_UNTRUSTED: u32 = HEALTH_FRAME_GAP
    | HEALTH_ROTATION_RESIDUAL
    | HEALTH_FEW_POINTS
    | HEALTH_DEGENERATE
    | HEALTH_NETWORK_DISAGREES
    | HEALTH_PRIOR_DISAGREES;

/// The health of one estimate. Plain data, `repr(C)`.
#[derive(Copy, Clone, Debug, Default, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
#[repr(C)]
pub struct Health {
    /// `LIDARPOSE_HEALTH_*` bits (Rust: `lidarpose_core::health::HEALTH_*`).
    pub flags: u32,
    /// Points handed in.
    pub points_in: u32,
    /// Points used by the projection (finite, inside a plane's window).
    pub points_used: u32,
    /// Points dropped: non-finite or outside every plane's window.
    pub points_dropped: u32,
    /// Frobenius norm of `RᵀR − I` of the network's raw rotation block, before `so3`.
    pub orthonormality_residual: f32,
    /// The pair's range scale `s` (metres per unit; 1 in `Metric`).
    pub pair_scale: f32,
    /// Time since the previous accepted scan, ns (0 on a reset frame).
    pub dt_ns: u64,
    /// Scans accepted since init or the last reset, this one included.
    pub frames: u64,
    /// Bytes in use in the frame arena at its peak so far (0 when it is not installed).
    pub arena_high_water: u64,
    /// The refinement: 0 applied; else why not, 1 + `lidarpose_core::refine::Fallback`
    /// (1 no older scan or off, 2 no valid point, 3 too few inliers, 4 singular, 5
    /// degenerate). 0 with refinement off too: see [`HEALTH_REFINED`].
    pub refine_status: u32,
    /// The refinement's final robust residual: root of the Huber-weighted mean squared
    /// point-to-plane distance, metres.
    pub refine_residual_m: f32,
    /// Sampled points of the newer scan matched in the older one, fraction.
    pub refine_inlier_fraction: f32,
    /// The smallest eigenvalue of the normalized Gauss–Newton Hessian (0–1; near 0:
    /// degenerate).
    pub refine_min_eigenvalue: f32,
    /// Rotation between the network's and the refined pose, degrees (0 when not applied).
    pub refine_correction_deg: f32,
    /// Translation between the network's and the refined pose, metres (0 when not applied).
    pub refine_correction_m: f32,
}

impl Health {
    /// Whether every flag in `mask` is set.
    pub const fn has(&self, mask: u32) -> bool {
        self.flags & mask == mask
    }

    /// Whether the estimate may be used without another source: no [`HEALTH_UNTRUSTED`] flag.
    pub const fn trusted(&self) -> bool {
        self.flags & HEALTH_UNTRUSTED == 0
    }
}
