//! `geometry_msgs/msg/PoseStamped`.

use super::{read_header, write_header, POSE_STAMPED_TYPE};
use crate::io::cdr::{CdrReader, CdrWriter};
use crate::io::text::{check_finite, pose_values};
use crate::io::{unit_quaternion, IoError};
use nalgebra::{Isometry3, Quaternion, Translation3};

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
        check_finite("pose", pose_values(&self.pose))?;
        let mut w = CdrWriter::with_capacity(96 + self.frame_id.len());
        write_header(&mut w, self.stamp_ns, &self.frame_id)?;
        let t = &self.pose.translation.vector;
        let q = &self.pose.rotation.coords; // [x, y, z, w]
        for v in [t.x, t.y, t.z, q.x, q.y, q.z, q.w] {
            w.f64(v);
        }
        Ok(w.into_bytes())
    }

    /// Decodes a CDR message. The orientation is normalized (kept bit for bit when it is
    /// unit already); a non-finite pose or a zero quaternion is an [`IoError::Cdr`].
    pub fn decode(bytes: &[u8]) -> Result<Self, IoError> {
        let mut r = CdrReader::new(bytes, POSE_STAMPED_TYPE)?;
        let (stamp_ns, frame_id) = read_header(&mut r)?;
        let mut v = [0.0; 7];
        for x in &mut v {
            *x = r.f64()?;
        }
        if !v.iter().all(|x| x.is_finite()) {
            return Err(r.error(format!("non-finite pose {v:?}")));
        }
        let q = unit_quaternion(Quaternion::new(v[6], v[3], v[4], v[5]))
            .ok_or_else(|| r.error("zero orientation quaternion"))?;
        r.finish()?;
        Ok(PoseStampedMsg {
            stamp_ns,
            frame_id,
            pose: Isometry3::from_parts(Translation3::new(v[0], v[1], v[2]), q),
        })
    }
}
