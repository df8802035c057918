//! File drivers.
//!
//! Conventions of every driver: a pose is `Isometry3<f64>` `W_T_L`, the pose of the sensor
//! frame `L(k)` in the world frame `W`; a point is `[f32; 4]` `x y z intensity` in the sensor
//! frame, metres; time stamps are seconds (`f64`) in text files and nanoseconds (`u64`) in
//! MCAP.
//!
//! * [`kitti`]: the KITTI odometry layout (`velodyne/*.bin`, `poses.txt`, `times.txt`,
//!   `calib.txt`) and sequence folders.
//! * [`tum`]: TUM RGB-D trajectories (`t tx ty tz qx qy qz qw`).
//! * [`cdr`], [`ros2`]: CDR encoding of ROS 2 `PointCloud2` and `PoseStamped`, and their
//!   `ros2msg` schemas.
//! * [`cloud`]: point-cloud files (PCD, PLY, KITTI .bin, CSV/XYZ).
//! * [`mcap_in`]: reading MCAP recordings (ROS 2 `PointCloud2`, `foxglove.PointCloud`, poses).
//! * [`mcap_out`]: an MCAP recorder of clouds and poses.
//!
//! Every reader fails with a clear [`IoError`] (file, line, byte) instead of skipping or
//! guessing; every writer hands each frame to the operating system before returning, so a
//! crash leaves complete files up to the last frame (MCAP: readable up to the last frame,
//! with its summary only after [`mcap_out::SequenceMcapWriter::finish`]).

pub mod cdr;
pub mod cloud;
pub mod error;
pub mod foxglove_msgs;
pub mod kitti;
pub mod mcap_in;
pub mod mcap_out;
pub mod ros2;
mod text;
pub mod tum;

pub use error::IoError;
pub use kitti::{
    format_kitti_pose, read_kitti_poses, read_times, read_velodyne_bin, write_velodyne_bin,
    KittiCalib, KittiSequence, KittiSequenceWriter,
};
pub use mcap_in::{McapItem, McapReader, McapReaderOptions, McapSummary};
pub use mcap_out::SequenceMcapWriter;
pub use ros2::{PointCloud2Msg, PointField, PoseStampedMsg};
pub use tum::{format_tum_line, read_tum, TumWriter};

use nalgebra::{Quaternion, UnitQuaternion};

/// `q` as a unit quaternion: unchanged (bit for bit) when its norm is 1 to rounding, so that
/// write-read round trips are exact, else normalized; `None` when `q` is (near) zero or not
/// finite.
pub(crate) fn unit_quaternion(q: Quaternion<f64>) -> Option<UnitQuaternion<f64>> {
    let norm = q.norm();
    if !(norm > 1e-12 && norm.is_finite()) {
        None
    } else if (norm - 1.0).abs() <= 4.0 * f64::EPSILON {
        Some(UnitQuaternion::new_unchecked(q))
    } else {
        Some(UnitQuaternion::new_unchecked(q / norm))
    }
}
