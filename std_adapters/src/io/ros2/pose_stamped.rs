//! `geometry_msgs/msg/PoseStamped`.

use super::{read_header, read_isometry, write_header, write_isometry, POSE_STAMPED_TYPE};
use crate::io::cdr::{CdrReader, CdrWriter};
use crate::io::IoError;
use nalgebra::Isometry3;

/// A `geometry_msgs/msg/PoseStamped`: `pose` is `W_T_L`, the pose of the sensor frame in
/// the frame `frame_id`.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseStampedMsg {
    /// `header.stamp` in nanoseconds.
    pub stamp_ns: u64,
    /// `header.frame_id` (the world frame).
    pub frame_id: String,
    /// `pose.position` and `pose.orientation`.
    pub pose: Isometry3<f64>,
}

impl PoseStampedMsg {
    /// The CDR message (little-endian, with its encapsulation header). A non-finite pose is
    /// rejected with [`IoError::InvalidData`].
    pub fn encode(&self) -> Result<Vec<u8>, IoError> {
        let mut w = CdrWriter::with_capacity(96 + self.frame_id.len());
        write_header(&mut w, self.stamp_ns, &self.frame_id)?;
        write_isometry(&mut w, &self.pose)?;
        Ok(w.into_bytes())
    }

    /// Decodes a CDR message. The orientation is normalized (kept bit for bit when it is
    /// unit already); a non-finite pose or a zero quaternion is an [`IoError::Cdr`].
    pub fn decode(bytes: &[u8]) -> Result<Self, IoError> {
        let mut r = CdrReader::new(bytes, POSE_STAMPED_TYPE)?;
        let (stamp_ns, frame_id) = read_header(&mut r)?;
        let pose = read_isometry(&mut r)?;
        r.finish()?;
        Ok(PoseStampedMsg {
            stamp_ns,
            frame_id,
            pose,
        })
    }
}
