//! `tf2_msgs/msg/TFMessage` (a list of `geometry_msgs/msg/TransformStamped`): the transform
//! tree Foxglove and RViz use to place each frame's data in a common frame.

use super::{read_header, write_header, TF_MESSAGE_TYPE};
use crate::io::cdr::{CdrReader, CdrWriter};
use crate::io::text::{check_finite, pose_values};
use crate::io::{unit_quaternion, IoError};
use nalgebra::{Isometry3, Quaternion, Translation3};

/// One `geometry_msgs/msg/TransformStamped`: `transform` is `parent_T_child`, the pose of
/// `child_frame_id` in `frame_id`.
#[derive(Debug, Clone, PartialEq)]
pub struct TransformStampedMsg {
    /// `header.stamp` in nanoseconds.
    pub stamp_ns: u64,
    /// `header.frame_id`: the parent frame.
    pub frame_id: String,
    /// The child frame.
    pub child_frame_id: String,
    /// `parent_T_child`.
    pub transform: Isometry3<f64>,
}

/// A `tf2_msgs/msg/TFMessage`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TfMessage {
    /// The transforms.
    pub transforms: Vec<TransformStampedMsg>,
}

impl TfMessage {
    /// The CDR message (little-endian, with its encapsulation header).
    pub fn encode(&self) -> Result<Vec<u8>, IoError> {
        let mut w = CdrWriter::with_capacity(16 + 120 * self.transforms.len());
        w.seq_len(self.transforms.len())?;
        for t in &self.transforms {
            check_finite("transform", pose_values(&t.transform))?;
            write_header(&mut w, t.stamp_ns, &t.frame_id)?;
            w.string(&t.child_frame_id)?;
            let v = &t.transform.translation.vector;
            let q = &t.transform.rotation.coords; // [x, y, z, w]
            for x in [v.x, v.y, v.z, q.x, q.y, q.z, q.w] {
                w.f64(x);
            }
        }
        Ok(w.into_bytes())
    }

    /// Decodes a CDR message; a non-finite transform or a zero quaternion is an error.
    pub fn decode(bytes: &[u8]) -> Result<Self, IoError> {
        let mut r = CdrReader::new(bytes, TF_MESSAGE_TYPE)?;
        // A TransformStamped takes at least 4 + 4 + 4 + 4 + 56 bytes.
        let n = r.seq_len(72)?;
        let mut transforms = Vec::with_capacity(n);
        for _ in 0..n {
            let (stamp_ns, frame_id) = read_header(&mut r)?;
            let child_frame_id = r.string()?;
            let mut v = [0.0; 7];
            for x in &mut v {
                *x = r.f64()?;
            }
            if !v.iter().all(|x| x.is_finite()) {
                return Err(r.error(format!("non-finite transform {v:?}")));
            }
            let q = unit_quaternion(Quaternion::new(v[6], v[3], v[4], v[5]))
                .ok_or_else(|| r.error("zero rotation quaternion"))?;
            transforms.push(TransformStampedMsg {
                stamp_ns,
                frame_id,
                child_frame_id,
                transform: Isometry3::from_parts(Translation3::new(v[0], v[1], v[2]), q),
            });
        }
        r.finish()?;
        Ok(TfMessage { transforms })
    }
}
