//! ROS 2 messages in CDR (see [`crate::io::cdr`]), hand-written for the two types that a
//! lidarpose sequence needs:
//!
//! * `sensor_msgs/msg/PointCloud2`: [`PointCloud2Msg`], with [`PointCloud2Msg::from_xyzi`]
//!   and the readers [`PointCloud2Msg::to_xyz`] / [`PointCloud2Msg::to_xyzi`];
//! * `geometry_msgs/msg/PoseStamped`: [`PoseStampedMsg`];
//! * `tf2_msgs/msg/TFMessage`: [`TfMessage`] of [`TransformStampedMsg`].
//!
//! and their `ros2msg` schema texts for MCAP ([`POINTCLOUD2_SCHEMA`], [`POSE_STAMPED_SCHEMA`]).
//!
//! Time stamps are nanoseconds since the epoch as `u64`; on the wire they are
//! `builtin_interfaces/Time {int32 sec, uint32 nanosec}`, so stamps from 2^31 s on (year
//! 2038) cannot be encoded, and negative or non-normalized (`nanosec ≥ 1e9`) stamps are
//! decode errors.

mod point_cloud2;
mod pose_stamped;
mod schema;
mod tf;

pub use point_cloud2::{PointCloud2Msg, PointField};
pub use pose_stamped::PoseStampedMsg;
pub use schema::{
    POINTCLOUD2_SCHEMA, POINTCLOUD2_TYPE, POSE_STAMPED_SCHEMA, POSE_STAMPED_TYPE, SCHEMA_ENCODING,
    TF_MESSAGE_SCHEMA, TF_MESSAGE_TYPE,
};
pub use tf::{TfMessage, TransformStampedMsg};

use super::cdr::{CdrReader, CdrWriter};
use super::text::{check_finite, pose_values};
use super::{unit_quaternion, IoError};
use nalgebra::{Isometry3, Quaternion, Translation3};

const NS_PER_S: u64 = 1_000_000_000;

/// Writes a `std_msgs/Header`.
fn write_header(w: &mut CdrWriter, stamp_ns: u64, frame_id: &str) -> Result<(), IoError> {
    let sec = i32::try_from(stamp_ns / NS_PER_S).map_err(|_| {
        IoError::InvalidData(format!(
            "stamp {stamp_ns} ns is past the int32 seconds of builtin_interfaces/Time"
        ))
    })?;
    w.i32(sec);
    w.u32((stamp_ns % NS_PER_S) as u32);
    w.string(frame_id)
}

/// Reads a `std_msgs/Header`: `(stamp_ns, frame_id)`.
fn read_header(r: &mut CdrReader<'_>) -> Result<(u64, String), IoError> {
    let sec = r.i32()?;
    let nanosec = r.u32()?;
    let sec = u64::try_from(sec).map_err(|_| r.error(format!("negative stamp: {sec} s")))?;
    if u64::from(nanosec) >= NS_PER_S {
        return Err(r.error(format!("stamp nanosec {nanosec} ≥ 1e9")));
    }
    Ok((sec * NS_PER_S + u64::from(nanosec), r.string()?))
}

/// Writes a pose as `geometry_msgs` Point/Vector3 then Quaternion (x, y, z, w): the layout
/// of `Pose` and of `Transform`. A non-finite pose is [`IoError::InvalidData`].
fn write_isometry(w: &mut CdrWriter, pose: &Isometry3<f64>) -> Result<(), IoError> {
    check_finite("pose", pose_values(pose))?;
    let t = &pose.translation.vector;
    let q = &pose.rotation.coords; // [x, y, z, w]
    for v in [t.x, t.y, t.z, q.x, q.y, q.z, q.w] {
        w.f64(v);
    }
    Ok(())
}

/// Reads what [`write_isometry`] writes. The quaternion is normalized (kept bit for bit when
/// it is unit already); a non-finite value or a zero quaternion is an [`IoError::Cdr`].
fn read_isometry(r: &mut CdrReader<'_>) -> Result<Isometry3<f64>, IoError> {
    let mut v = [0.0; 7];
    for x in &mut v {
        *x = r.f64()?;
    }
    if !v.iter().all(|x| x.is_finite()) {
        return Err(r.error(format!("non-finite pose {v:?}")));
    }
    let q = unit_quaternion(Quaternion::new(v[6], v[3], v[4], v[5]))
        .ok_or_else(|| r.error("zero orientation quaternion"))?;
    Ok(Isometry3::from_parts(
        Translation3::new(v[0], v[1], v[2]),
        q,
    ))
}
