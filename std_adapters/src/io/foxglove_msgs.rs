//! Foxglove schema messages from lidarpose data: poses (`foxglove.PoseInFrame`), paths
//! (`foxglove.PosesInFrame`) and clouds (`foxglove.PointCloud`, x y z float32), for
//! [`super::SequenceMcapWriter::write_foxglove`]. The `foxglove` crate encodes them with
//! their protobuf descriptors, no protoc needed.

use foxglove::messages::packed_element_field::NumericType;
use foxglove::messages::{
    PackedElementField, PointCloud, Pose, PoseInFrame, PosesInFrame, Quaternion, Timestamp, Vector3,
};
use nalgebra::Isometry3;

/// A stamp in ns as a Foxglove timestamp (seconds saturate at `u32::MAX`, about year 2106).
pub fn timestamp(stamp_ns: u64) -> Timestamp {
    let sec = u32::try_from(stamp_ns / 1_000_000_000).unwrap_or(u32::MAX);
    Timestamp::new(sec, (stamp_ns % 1_000_000_000) as u32)
}

/// `pose` as a Foxglove pose (position, quaternion x y z w).
pub fn pose(pose: &Isometry3<f64>) -> Pose {
    let t = pose.translation.vector;
    let q = pose.rotation;
    Pose {
        position: Some(Vector3 {
            x: t.x,
            y: t.y,
            z: t.z,
        }),
        orientation: Some(Quaternion {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        }),
    }
}

/// `W_T_L` at `stamp_ns`, `frame_id` naming W.
pub fn pose_in_frame(stamp_ns: u64, frame_id: &str, w_t_l: &Isometry3<f64>) -> PoseInFrame {
    PoseInFrame {
        timestamp: Some(timestamp(stamp_ns)),
        frame_id: frame_id.to_string(),
        pose: Some(pose(w_t_l)),
    }
}

/// A path of poses in `frame_id`, stamped `stamp_ns`.
pub fn poses_in_frame<'a>(
    stamp_ns: u64,
    frame_id: &str,
    poses: impl IntoIterator<Item = &'a Isometry3<f64>>,
) -> PosesInFrame {
    PosesInFrame {
        timestamp: Some(timestamp(stamp_ns)),
        frame_id: frame_id.to_string(),
        poses: poses.into_iter().map(pose).collect(),
    }
}

/// Points `x y z` (float32, little-endian, stride 12) in `frame_id`, at the origin of that
/// frame.
pub fn point_cloud(stamp_ns: u64, frame_id: &str, points: &[[f32; 3]]) -> PointCloud {
    let mut data = Vec::with_capacity(points.len() * 12);
    for p in points {
        for v in p {
            data.extend_from_slice(&v.to_le_bytes());
        }
    }
    let field = |name: &str, offset| PackedElementField {
        name: name.to_string(),
        offset,
        r#type: NumericType::Float32 as i32,
    };
    PointCloud {
        timestamp: Some(timestamp(stamp_ns)),
        frame_id: frame_id.to_string(),
        pose: Some(pose(&Isometry3::identity())),
        point_stride: 12,
        fields: vec![field("x", 0), field("y", 4), field("z", 8)],
        data: data.into(),
    }
}
