//! `tf2_msgs/msg/TFMessage` (a list of `geometry_msgs/msg/TransformStamped`): the transform
//! tree Foxglove and RViz use to place each frame's data in a common frame.

use super::{read_header, read_isometry, write_header, write_isometry, TF_MESSAGE_TYPE};
use crate::io::cdr::{CdrReader, CdrWriter};
use crate::io::IoError;
use nalgebra::Isometry3;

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
            write_header(&mut w, t.stamp_ns, &t.frame_id)?;
            w.string(&t.child_frame_id)?;
            write_isometry(&mut w, &t.transform)?;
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
            let transform = read_isometry(&mut r)?;
            transforms.push(TransformStampedMsg {
                stamp_ns,
                frame_id,
                child_frame_id,
                transform,
            });
        }
        r.finish()?;
        Ok(TfMessage { transforms })
    }
}
