//! The decoding of one message of a decoded type into its [`McapItem`]s: which schema and
//! encodings are decoded ([`MsgType`], the table of the [module docs](super)), ROS 2 CDR
//! through [`crate::io::ros2`], Foxglove protobuf through the `foxglove` crate, a
//! `foxglove.PointCloud` through the `PointCloud2` layout code. Every failure is an
//! [`IoError::InvalidData`]; nothing is made up for a missing field.

use super::{ItemKind, McapItem};
use crate::io::cloud::Cloud;
use crate::io::ros2::{
    PointCloud2Msg, PointField, PoseStampedMsg, TfMessage, POINTCLOUD2_TYPE, POSE_STAMPED_TYPE,
    TF_MESSAGE_TYPE,
};
use crate::io::{unit_quaternion, IoError};
use foxglove::messages::{
    packed_element_field::NumericType, FrameTransform, FrameTransforms, PointCloud, Pose,
    PoseInFrame, Quaternion as FoxQuaternion, Timestamp, Vector3 as FoxVector3,
};
use foxglove::Decode;
use nalgebra::{Isometry3, Quaternion, Translation3};

/// How a channel's messages are decoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum MsgType {
    Ros2Cloud,
    Ros2Pose,
    Ros2Tf,
    FoxCloud,
    FoxPose,
    FoxTransform,
    FoxTransforms,
    /// A type not decoded here (or unknown): skipped.
    Other,
}

impl MsgType {
    /// The type of a channel's messages from its schema's name and encoding and its message
    /// encoding.
    pub(super) fn of(schema: &str, schema_encoding: &str, message_encoding: &str) -> MsgType {
        let ros2 = message_encoding == "cdr" && matches!(schema_encoding, "ros2msg" | "ros2idl");
        let proto = message_encoding == "protobuf" && schema_encoding == "protobuf";
        match schema {
            POINTCLOUD2_TYPE if ros2 => MsgType::Ros2Cloud,
            POSE_STAMPED_TYPE if ros2 => MsgType::Ros2Pose,
            TF_MESSAGE_TYPE if ros2 => MsgType::Ros2Tf,
            "foxglove.PointCloud" if proto => MsgType::FoxCloud,
            "foxglove.PoseInFrame" if proto => MsgType::FoxPose,
            "foxglove.FrameTransform" if proto => MsgType::FoxTransform,
            "foxglove.FrameTransforms" if proto => MsgType::FoxTransforms,
            _ => MsgType::Other,
        }
    }

    /// What its messages decode to (`None`: not decoded).
    pub(super) fn kind(self) -> Option<ItemKind> {
        match self {
            MsgType::Ros2Cloud | MsgType::FoxCloud => Some(ItemKind::Cloud),
            MsgType::Ros2Pose
            | MsgType::Ros2Tf
            | MsgType::FoxPose
            | MsgType::FoxTransform
            | MsgType::FoxTransforms => Some(ItemKind::Pose),
            MsgType::Other => None,
        }
    }
}

/// The items of one message of a decoded type.
pub(super) fn decode(
    msg_type: MsgType,
    topic: &str,
    log_time_ns: u64,
    data: &[u8],
) -> Result<Vec<McapItem>, IoError> {
    let pose = |stamp_ns, parent_frame, child_frame, pose| McapItem::Pose {
        topic: topic.to_string(),
        log_time_ns,
        stamp_ns,
        parent_frame,
        child_frame,
        pose,
    };
    Ok(match msg_type {
        MsgType::Ros2Cloud => {
            let m = PointCloud2Msg::decode(data)?;
            let cloud = m.to_cloud()?;
            vec![McapItem::Cloud {
                topic: topic.to_string(),
                log_time_ns,
                stamp_ns: m.stamp_ns,
                frame_id: m.frame_id,
                cloud,
                origin: None,
            }]
        }
        MsgType::Ros2Pose => {
            let m = PoseStampedMsg::decode(data)?;
            vec![pose(m.stamp_ns, m.frame_id, None, m.pose)]
        }
        MsgType::Ros2Tf => TfMessage::decode(data)?
            .transforms
            .into_iter()
            .map(|t| pose(t.stamp_ns, t.frame_id, Some(t.child_frame_id), t.transform))
            .collect(),
        MsgType::FoxCloud => {
            let m: PointCloud = protobuf(data)?;
            let stamp_ns = fox_stamp(m.timestamp.as_ref())?;
            let origin = match &m.pose {
                None => None,
                Some(p) => Some(fox_pose(p)?).filter(|iso| *iso != Isometry3::identity()),
            };
            let (frame_id, cloud) = fox_cloud(m)?;
            vec![McapItem::Cloud {
                topic: topic.to_string(),
                log_time_ns,
                stamp_ns,
                frame_id,
                cloud,
                origin,
            }]
        }
        MsgType::FoxPose => {
            let m: PoseInFrame = protobuf(data)?;
            let stamp_ns = fox_stamp(m.timestamp.as_ref())?;
            let p = m.pose.as_ref().ok_or_else(|| missing("pose"))?;
            vec![pose(stamp_ns, m.frame_id, None, fox_pose(p)?)]
        }
        MsgType::FoxTransform => {
            let t: FrameTransform = protobuf(data)?;
            let (stamp_ns, parent, child, iso) = fox_transform(t)?;
            vec![pose(stamp_ns, parent, Some(child), iso)]
        }
        MsgType::FoxTransforms => {
            let m: FrameTransforms = protobuf(data)?;
            let mut items = Vec::with_capacity(m.transforms.len());
            for t in m.transforms {
                let (stamp_ns, parent, child, iso) = fox_transform(t)?;
                items.push(pose(stamp_ns, parent, Some(child), iso));
            }
            items
        }
        MsgType::Other => Vec::new(),
    })
}

/// A protobuf message.
fn protobuf<M: Decode>(data: &[u8]) -> Result<M, IoError> {
    M::decode(data).map_err(|e| IoError::InvalidData(format!("protobuf: {e}")))
}

fn missing(field: &str) -> IoError {
    IoError::InvalidData(format!("no `{field}`"))
}

/// A Foxglove timestamp in ns. A missing one is an error, not 0: every Foxglove writer sets
/// it, and a made-up stamp would be silently wrong.
fn fox_stamp(t: Option<&Timestamp>) -> Result<u64, IoError> {
    t.map(Timestamp::total_nanos)
        .ok_or_else(|| missing("timestamp"))
}

/// A Foxglove pose as an isometry (position and orientation both required).
fn fox_pose(p: &Pose) -> Result<Isometry3<f64>, IoError> {
    let t = p
        .position
        .as_ref()
        .ok_or_else(|| missing("pose.position"))?;
    let q = p
        .orientation
        .as_ref()
        .ok_or_else(|| missing("pose.orientation"))?;
    isometry(t, q)
}

/// A `foxglove.FrameTransform`: `(stamp_ns, parent, child, parent_T_child)`.
fn fox_transform(t: FrameTransform) -> Result<(u64, String, String, Isometry3<f64>), IoError> {
    let stamp_ns = fox_stamp(t.timestamp.as_ref())?;
    let v = t
        .translation
        .as_ref()
        .ok_or_else(|| missing("translation"))?;
    let q = t.rotation.as_ref().ok_or_else(|| missing("rotation"))?;
    Ok((
        stamp_ns,
        t.parent_frame_id,
        t.child_frame_id,
        isometry(v, q)?,
    ))
}

/// Translation and quaternion (x y z w) as an isometry; non-finite values or a zero quaternion
/// are errors. A unit quaternion is kept bit for bit, so write-read round trips are exact.
fn isometry(t: &FoxVector3, q: &FoxQuaternion) -> Result<Isometry3<f64>, IoError> {
    let v = [t.x, t.y, t.z, q.x, q.y, q.z, q.w];
    if !v.iter().all(|x| x.is_finite()) {
        return Err(IoError::InvalidData(format!("non-finite pose {v:?}")));
    }
    let rotation = unit_quaternion(Quaternion::new(q.w, q.x, q.y, q.z))
        .ok_or_else(|| IoError::InvalidData("zero orientation quaternion".into()))?;
    Ok(Isometry3::from_parts(
        Translation3::new(t.x, t.y, t.z),
        rotation,
    ))
}

/// A `foxglove.PointCloud`'s frame and points, read through the `PointCloud2` layout code
/// (one row, little-endian, as the Foxglove schema specifies).
fn fox_cloud(m: PointCloud) -> Result<(String, Cloud), IoError> {
    let (len, stride) = (m.data.len(), m.point_stride);
    let n = match stride {
        0 if len == 0 => 0,
        0 => {
            return Err(IoError::InvalidData(format!(
                "point_stride 0 with {len} bytes of data"
            )))
        }
        s => len / s as usize,
    };
    if n * stride as usize != len {
        return Err(IoError::InvalidData(format!(
            "data of {len} bytes is not a whole number of {stride}-byte points"
        )));
    }
    let too_big = || IoError::InvalidData(format!("data of {len} bytes is too large"));
    let fields = m
        .fields
        .iter()
        .map(|f| PointField {
            name: f.name.clone(),
            offset: f.offset,
            datatype: point_field_datatype(f.r#type),
            count: 1,
        })
        .collect();
    let msg = PointCloud2Msg {
        stamp_ns: 0,
        frame_id: m.frame_id,
        height: 1,
        width: u32::try_from(n).map_err(|_| too_big())?,
        fields,
        is_bigendian: false,
        point_step: stride,
        row_step: u32::try_from(len).map_err(|_| too_big())?,
        data: Vec::from(m.data),
        is_dense: false,
    };
    let cloud = msg.to_cloud()?;
    Ok((msg.frame_id, cloud))
}

/// The `PointField` datatype of a Foxglove `NumericType` (0, no datatype, for an unknown one:
/// an error only if that field is read).
fn point_field_datatype(t: i32) -> u8 {
    match NumericType::try_from(t) {
        Ok(NumericType::Int8) => PointField::INT8,
        Ok(NumericType::Uint8) => PointField::UINT8,
        Ok(NumericType::Int16) => PointField::INT16,
        Ok(NumericType::Uint16) => PointField::UINT16,
        Ok(NumericType::Int32) => PointField::INT32,
        Ok(NumericType::Uint32) => PointField::UINT32,
        Ok(NumericType::Float32) => PointField::FLOAT32,
        Ok(NumericType::Float64) => PointField::FLOAT64,
        Ok(NumericType::Unknown) | Err(_) => 0,
    }
}
