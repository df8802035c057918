//! The health word: what flight software needs to know about one estimate before it uses it.
//!
//! Every successful engine step returns a [`Health`]: flags a caller can act on, and the
//! measurements behind them. It is `repr(C)` and is handed to C unchanged (`lidarpose.h`).
//! A failed step returns an [`crate::Error`] instead and changes no state.
//!
//! Every flag is decided here, one function per stage's figures: [`Health::projected`]
//! (validate and project), [`Health::record_rotation_block`] (network and so3),
//! [`Health::record_refinement`] (refine) and [`Health::record_prior`] (the caller's prior
//! against the final rotation). The engine only hands them its figures.

use crate::pose::RelativePose;
use crate::projection::FrameReport;
use crate::refine::observability::{axis_sigma, observability};
use crate::refine::{Fallback, Refined};
use crate::so3::angle_between_deg;
use nalgebra::Rotation3;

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
/// Fewer than [`HEALTH_MIN_USED_FRACTION`] of the scan's points, or fewer than
/// [`HEALTH_MIN_USED_POINTS`] points, were used (the rest non-finite or outside the
/// projection window): for example a scan with a single valid point.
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
/// The refinement is on but could not run on this pair: no valid point on the sensor grid
/// (for example an extrinsic or a grid that does not describe the scan), too few inliers, or
/// singular normal equations (`refine_status` says which). The network's pose stands,
/// unverified. (Degenerate geometry has its own flag, [`HEALTH_DEGENERATE`].)
pub const HEALTH_REFINE_FAILED: u32 = 1 << 10;
/// The scan came less than half a nominal frame period after the previous one (a duplicated
/// or mis-stamped frame, for example 1 ns later): the pair spans less motion than the
/// network was trained on. Needs a known period.
pub const HEALTH_FRAME_EARLY: u32 = 1 << 11;

/// The refinement seeded by the caller's rotation prior was not applied or disagreed with
/// the network, so it ran again from the network's seed, and that result was better
/// supported by the scans: the prior was overruled (see the engine's refine stage). The
/// final rotation is then usually [`HEALTH_PRIOR_DISAGREES`] too.
pub const HEALTH_PRIOR_OVERRULED: u32 = 1 << 12;

/// Some axis of the estimate is weakly constrained by the terrain: its information
/// ([`Health::refine_axis_information`]) is under [`HEALTH_AXIS_MIN_INFORMATION`] or under
/// the refinement's remap threshold (the registration left that axis at the network's
/// value; the profile's `remap_eigenvalue`, see the C header's config notes), or its
/// standard deviation ([`Health::refine_axis_sigma`]) exceeds [`HEALTH_AXIS_SIGMA_DEG`] or
/// [`HEALTH_AXIS_SIGMA_M`], and
/// [`Health::refine_weak_axes`] says which (`HEALTH_AXIS_*` bits). The other axes may be used:
/// a host gives the weak ones to its filter with their noise inflated, or leaves them out of
/// the update (`crate::refine::observability`). Not in [`HEALTH_UNTRUSTED`]: the whole-estimate
/// verdict on degenerate geometry stays [`HEALTH_DEGENERATE`].
pub const HEALTH_WEAK_AXIS: u32 = 1 << 13;

/// Bits of [`Health::refine_weak_axes`], one per axis of the estimate (its output frame):
/// rotation about x.
pub const HEALTH_AXIS_RX: u32 = 1 << 0;
/// Rotation about y.
pub const HEALTH_AXIS_RY: u32 = 1 << 1;
/// Rotation about z.
pub const HEALTH_AXIS_RZ: u32 = 1 << 2;
/// Translation along x.
pub const HEALTH_AXIS_TX: u32 = 1 << 3;
/// Translation along y.
pub const HEALTH_AXIS_TY: u32 = 1 << 4;
/// Translation along z.
pub const HEALTH_AXIS_TZ: u32 = 1 << 5;

/// The information under which an axis is weak whatever the residual (which noise-free
/// data make tiny): the whole-scan degeneracy limit,
/// [`crate::refine::DEGENERACY_LIMIT`], applied per axis. The cratered lunar test descent's
/// smallest is 1.4e-4 (the turn about the boresight), the drone mock-up's 8.4e-3.
pub const HEALTH_AXIS_MIN_INFORMATION: f32 = 5e-6;
// A literal for cbindgen (which leaves out a constant defined by a path); held to the limit.
const _: () = assert!(HEALTH_AXIS_MIN_INFORMATION == crate::refine::DEGENERACY_LIMIT);

/// The rotation standard deviation above which a rotation axis is weak
/// ([`HEALTH_WEAK_AXIS`]), degrees: a tenth of [`HEALTH_DISAGREEMENT_DEG`]. The cratered
/// lunar test descent gives 0.001–0.02° and the drone mock-up 0.004–0.06°
/// (models/MODEL_CARD.md, "Per-axis trust").
pub const HEALTH_AXIS_SIGMA_DEG: f32 = 0.1;
/// The translation standard deviation above which a translation axis is weak, metres:
/// [`HEALTH_DISAGREEMENT_M`]. The lunar test descent gives 0.6–39 mm, the drone 0.1–3.5 mm.
pub const HEALTH_AXIS_SIGMA_M: f32 = 0.05;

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
/// The number of used points under which [`HEALTH_FEW_POINTS`] is raised whatever the
/// fraction.
pub const HEALTH_MIN_USED_POINTS: u32 = 32;

/// Whether `refined` and the network's pose part beyond the limits of
/// [`HEALTH_NETWORK_DISAGREES`]: more than [`HEALTH_DISAGREEMENT_DEG`] in rotation, or more
/// than [`HEALTH_DISAGREEMENT_FRACTION`] · |T| + [`HEALTH_DISAGREEMENT_M`] in translation.
pub fn disagrees(network: &RelativePose, refined: &RelativePose) -> bool {
    let deg = angle_between_deg(&network.rotation, &refined.rotation);
    let m = (network.translation - refined.translation).norm();
    deg > HEALTH_DISAGREEMENT_DEG
        || m > HEALTH_DISAGREEMENT_FRACTION * refined.translation.norm() + HEALTH_DISAGREEMENT_M
}

/// Flags that mean "do not trust this estimate without another source".
pub const HEALTH_UNTRUSTED: u32 = HEALTH_FRAME_GAP
    | HEALTH_ROTATION_RESIDUAL
    | HEALTH_FEW_POINTS
    | HEALTH_DEGENERATE
    | HEALTH_NETWORK_DISAGREES
    | HEALTH_PRIOR_DISAGREES
    | HEALTH_REFINE_FAILED
    | HEALTH_FRAME_EARLY;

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
    /// `HEALTH_AXIS_*` bits of the weak axes ([`HEALTH_WEAK_AXIS`]): information under
    /// [`HEALTH_AXIS_MIN_INFORMATION`] or under the refinement's remap threshold (the axis
    /// was left at the network's value), or `refine_axis_sigma` above
    /// [`HEALTH_AXIS_SIGMA_DEG`] or [`HEALTH_AXIS_SIGMA_M`]; 0 where the refinement did not
    /// judge the scan.
    pub refine_weak_axes: u32,
    /// The motion the newer scan constrains least: the unit eigenvector of
    /// `refine_min_eigenvalue`, rotation about x, y, z (radians times the scan's mean range)
    /// then translation along x, y, z, in the output's frame (the input's sensor frame),
    /// largest component positive; zeros where the refinement did not judge the scan.
    pub refine_weak_direction: [f32; 6],
    /// Per axis, in the order of `refine_weak_direction`, the information `1 / (H⁻¹)_ii` of
    /// the normalized Hessian: 0 for an axis the scan cannot see, about 1 at most.
    pub refine_axis_information: [f32; 6],
    /// Per axis, the standard deviation the fit's residual gives it
    /// (`crate::refine::observability::axis_sigma`): radians for the rotations, metres for the
    /// translations; infinite for an axis of no information. What a host's filter takes as
    /// the measurement noise of each axis.
    pub refine_axis_sigma: [f32; 6],
}

impl Health {
    /// The figures of the validate and project stages: the point counts and the pair's scale
    /// of `report`, the time since the previous scan `dt_ns` against the nominal frame period
    /// (`period_ns`, 0: unknown) times `max_frame_gap`, and `frames` accepted with this one.
    /// Flags: [`HEALTH_RESET`], [`HEALTH_FEW_POINTS`], [`HEALTH_SCALE_STEP`],
    /// [`HEALTH_FRAME_GAP`], [`HEALTH_FRAME_EARLY`].
    pub fn projected(
        report: &FrameReport,
        dt_ns: u64,
        frames: u64,
        period_ns: u64,
        max_frame_gap: f32,
    ) -> Health {
        let stats = report.stats;
        let mut flags = 0;
        if !report.pair_ready {
            flags |= HEALTH_RESET;
        }
        let few = (stats.used as f32) < HEALTH_MIN_USED_FRACTION * stats.input as f32
            || stats.used < HEALTH_MIN_USED_POINTS;
        if few {
            flags |= HEALTH_FEW_POINTS;
        }
        if report.reprojected {
            flags |= HEALTH_SCALE_STEP;
        }
        if period_ns > 0 && dt_ns as f64 > max_frame_gap as f64 * period_ns as f64 {
            flags |= HEALTH_FRAME_GAP;
        }
        if period_ns > 0 && report.pair_ready && dt_ns < period_ns / 2 {
            flags |= HEALTH_FRAME_EARLY;
        }
        Health {
            flags,
            points_in: stats.input,
            points_used: stats.used,
            points_dropped: stats.non_finite.saturating_add(stats.outside_window),
            pair_scale: report.pair_scale,
            dt_ns,
            frames,
            ..Health::default()
        }
    }

    /// The network and so3 stages: the orthonormality residual of the network's raw rotation
    /// block. Flag: [`HEALTH_ROTATION_RESIDUAL`] above [`HEALTH_RESIDUAL_LIMIT`] (or NaN).
    pub fn record_rotation_block(&mut self, residual: f32) {
        self.orthonormality_residual = residual;
        if residual.is_nan() || residual > HEALTH_RESIDUAL_LIMIT {
            self.flags |= HEALTH_ROTATION_RESIDUAL;
        }
    }

    /// The refine stage: the refinement `r` of the network's pose `network` (both in the
    /// same frame). Flags: [`HEALTH_REFINED`] when it was applied, [`HEALTH_DEGENERATE`]
    /// when the geometry was, [`HEALTH_REFINE_FAILED`] when it could not run for another
    /// reason, and [`HEALTH_NETWORK_DISAGREES`] when an applied refinement moved the pose by
    /// more than the disagreement limits.
    pub fn record_refinement(&mut self, network: &RelativePose, r: &Refined) {
        self.refine_residual_m = r.residual_m;
        self.refine_inlier_fraction = r.inlier_fraction;
        self.refine_min_eigenvalue = r.min_eigenvalue;
        self.refine_status = r.fallback.map_or(0, |f| f as u32 + 1);
        match r.fallback {
            None => {}
            Some(Fallback::Degenerate) => self.flags |= HEALTH_DEGENERATE,
            Some(_) => self.flags |= HEALTH_REFINE_FAILED,
        }
        if !r.applied() {
            return;
        }
        self.flags |= HEALTH_REFINED;
        self.refine_correction_deg = angle_between_deg(&network.rotation, &r.relative.rotation);
        self.refine_correction_m = (network.translation - r.relative.translation).norm();
        if disagrees(network, &r.relative) {
            self.flags |= HEALTH_NETWORK_DISAGREES;
        }
    }

    /// The refinement's observability figures, in the output's frame (`to_output` rotates the
    /// model frame into it; `None`: the same frame): the weak direction, the per-axis
    /// information, the per-axis standard deviation and the weak axes (see
    /// [`HEALTH_WEAK_AXIS`]). Flag:
    /// [`HEALTH_WEAK_AXIS`]. Nothing where the refinement had no Hessian (no points).
    ///
    /// `remap_eigenvalue` is the refinement's [`crate::refine::RefineConfig::remap_eigenvalue`]:
    /// an axis whose information is under it is weak too, since the registration's steps
    /// left (nearly) all of it at the seed, the network's value, not the geometry's.
    pub fn record_observability(
        &mut self,
        r: &Refined,
        to_output: Option<&Rotation3<f32>>,
        remap_eigenvalue: f32,
    ) {
        let Some(h) = &r.self_hessian else {
            return;
        };
        let o = observability(h, to_output);
        self.refine_weak_direction = o.weak_direction;
        self.refine_axis_information = o.information;
        self.refine_axis_sigma = axis_sigma(&o.information, r.residual_m, h.terms, h.mean_range_m);
        let limit_rad = HEALTH_AXIS_SIGMA_DEG.to_radians();
        let weak = |i: usize, info: f32, sigma: f32| {
            let limit = if i < 3 {
                limit_rad
            } else {
                HEALTH_AXIS_SIGMA_M
            };
            // NaN (no terms) and infinite (no information) are weak too.
            info.is_nan()
                || sigma.is_nan()
                || info < HEALTH_AXIS_MIN_INFORMATION.max(remap_eigenvalue)
                || sigma > limit
        };
        self.refine_weak_axes = (0..6)
            .zip(o.information.iter().zip(self.refine_axis_sigma.iter()))
            .filter(|&(i, (&info, &sigma))| weak(i, info, sigma))
            .fold(0, |bits, (i, _)| bits | 1 << i);
        if self.refine_weak_axes != 0 {
            self.flags |= HEALTH_WEAK_AXIS;
        }
    }

    /// The caller's rotation prior against the final rotation. Flags:
    /// [`HEALTH_PRIOR_DISAGREES`] beyond [`HEALTH_DISAGREEMENT_DEG`], and
    /// [`HEALTH_PRIOR_OVERRULED`] when the refinement from the network's seed won over the
    /// prior's (`overruled`).
    pub fn record_prior(
        &mut self,
        prior: Option<&Rotation3<f32>>,
        rotation: &Rotation3<f32>,
        overruled: bool,
    ) {
        if overruled {
            self.flags |= HEALTH_PRIOR_OVERRULED;
        }
        if let Some(p) = prior {
            if angle_between_deg(p, rotation) > HEALTH_DISAGREEMENT_DEG {
                self.flags |= HEALTH_PRIOR_DISAGREES;
            }
        }
    }

    /// Whether every flag in `mask` is set.
    pub const fn has(&self, mask: u32) -> bool {
        self.flags & mask == mask
    }

    /// Whether the estimate may be used without another source: no [`HEALTH_UNTRUSTED`] flag.
    pub const fn trusted(&self) -> bool {
        self.flags & HEALTH_UNTRUSTED == 0
    }
}
