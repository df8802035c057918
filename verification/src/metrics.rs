//! Every accuracy figure of a run in one record: the paper's (T_error, e^T, Table 7's
//! roll/pitch/yaw), evo's (APE with and without SE(3) alignment, RPE over 1 frame) and
//! KITTI's segment error. The estimate and ground truth are associated first, as evo does.

use crate::accuracy::{accuracy, associate, Accuracy, PoseTrack};
use crate::ape::{ape_translation, rpe_translation_1frame, Alignment};
use crate::segments::{segment_error_for, SegmentError};

/// evo's default association window, seconds.
pub const MAX_DIFF_S: f64 = 0.01;

/// All metrics of one trajectory against its ground truth.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Metrics {
    /// The paper's: T_error, e^T (no alignment), roll/pitch/yaw MAE and std.
    #[serde(flatten)]
    pub paper: Accuracy,
    /// Position RMSE after SE(3) Umeyama alignment, m (evo_ape -a).
    pub e_t_se3_m: f64,
    /// RPE over 1 frame, translation RMSE, m (evo_rpe --delta 1 --delta_unit f).
    pub rpe_1frame_m: f64,
    /// KITTI's segment error (`None` for a path too short for any segment).
    pub segments: Option<SegmentError>,
}

/// The metrics of `est` against `gt` after evo's association (`None` with fewer than three
/// associated poses, too few for an SE(3) alignment).
pub fn metrics(est: &PoseTrack, gt: &PoseTrack) -> Option<Metrics> {
    let (e, g) = associate(est, gt, MAX_DIFF_S);
    let paper = accuracy(&e, &g)?;
    Some(Metrics {
        paper,
        e_t_se3_m: ape_translation(&e, &g, Alignment::Se3)?.rmse,
        rpe_1frame_m: rpe_translation_1frame(&e, &g)?.rmse,
        segments: segment_error_for(&e, &g),
    })
}
