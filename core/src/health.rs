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

/// The orthonormality residual above which [`HEALTH_ROTATION_RESIDUAL`] is raised (about
/// 3° of shear in the raw rotation block).
pub const HEALTH_RESIDUAL_LIMIT: f32 = 0.1;
/// The used fraction of points under which [`HEALTH_FEW_POINTS`] is raised.
pub const HEALTH_MIN_USED_FRACTION: f32 = 0.25;

/// Flags that mean "do not trust this estimate without another source".
pub const HEALTH_UNTRUSTED: u32 = HEALTH_FRAME_GAP | HEALTH_ROTATION_RESIDUAL | HEALTH_FEW_POINTS;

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
