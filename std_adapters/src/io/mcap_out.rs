//! [`SequenceMcapWriter`]: records point clouds and poses into an MCAP file (zstd chunks),
//! either as ROS 2 messages (profile `ros2`, schema encoding `ros2msg`, message encoding
//! `cdr`), readable by Foxglove, `ros2 bag` (rosbag2 MCAP storage) and the `mcap` tools, or
//! as Foxglove schemas (no profile, `protobuf`; [`SequenceMcapWriter::create_foxglove`]),
//! which Foxglove shows natively.

use super::ros2::{
    PointCloud2Msg, PoseStampedMsg, TfMessage, TransformStampedMsg, POINTCLOUD2_SCHEMA,
    POINTCLOUD2_TYPE, POSE_STAMPED_SCHEMA, POSE_STAMPED_TYPE, SCHEMA_ENCODING, TF_MESSAGE_SCHEMA,
    TF_MESSAGE_TYPE,
};
use super::IoError;
use mcap::records::MessageHeader;
use mcap::{Compression, WriteOptions, Writer};
use nalgebra::Isometry3;
use std::collections::{BTreeMap, HashMap};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// One registered topic: its MCAP channel, its message type, its next sequence number.
struct Topic {
    channel_id: u16,
    msg_type: String,
    sequence: u32,
}

/// A message type as MCAP records it.
struct SchemaSpec<'a> {
    name: &'a str,
    encoding: &'a str,
    data: &'a [u8],
    message_encoding: &'a str,
}

/// A ROS 2 message type (`ros2msg` schema, CDR messages).
fn ros2(name: &'static str, schema: &'static str) -> SchemaSpec<'static> {
    SchemaSpec {
        name,
        encoding: SCHEMA_ENCODING,
        data: schema.as_bytes(),
        message_encoding: "cdr",
    }
}

/// Writes `sensor_msgs/msg/PointCloud2` and `geometry_msgs/msg/PoseStamped` messages to an
/// MCAP file. Each message is logged with `log_time = publish_time = stamp_ns`.
///
/// # Crash safety and `finish`
///
/// After every message the open chunk is closed and flushed to the file
/// ([`mcap::Writer::flush`]), so a crash leaves every message written so far in complete
/// chunks that streaming readers (e.g. [`mcap::MessageStream`]) and `mcap recover` read back;
/// only the summary section (indexes, statistics) is missing. That costs one chunk per
/// message, which is small next to a point cloud.
///
/// Call [`finish`](Self::finish) to write the summary and footer and to see any error. If the
/// writer is dropped instead, the `mcap` writer's own `Drop` still tries to finish the file,
/// but errors are lost.
pub struct SequenceMcapWriter {
    path: PathBuf,
    writer: Writer<BufWriter<File>>,
    schemas: HashMap<String, u16>,
    profile: &'static str,
    topics: HashMap<String, Topic>,
    messages: u64,
}

impl SequenceMcapWriter {
    /// Creates (or truncates) `path` and writes the MCAP header (profile `ros2`): for the
    /// ROS 2 messages (`write_cloud`, `write_pose`, `write_transform`).
    pub fn create(path: &Path) -> Result<Self, IoError> {
        Self::create_with_profile(path, "ros2")
    }

    /// Creates (or truncates) `path` with no profile: for the Foxglove schemas
    /// (`write_foxglove`).
    pub fn create_foxglove(path: &Path) -> Result<Self, IoError> {
        Self::create_with_profile(path, "")
    }

    fn create_with_profile(path: &Path, profile: &'static str) -> Result<Self, IoError> {
        let file = File::create(path).map_err(|e| IoError::io(path, e))?;
        let writer = WriteOptions::new()
            .profile(profile)
            .compression(Some(Compression::Zstd))
            .create(BufWriter::new(file))
            .map_err(|e| IoError::mcap(path, e))?;
        Ok(SequenceMcapWriter {
            path: path.to_path_buf(),
            writer,
            schemas: HashMap::new(),
            profile,
            topics: HashMap::new(),
            messages: 0,
        })
    }

    /// Writes `points` (`x y z intensity`, sensor frame) as an unorganized `PointCloud2`
    /// ([`PointCloud2Msg::from_xyzi`]) on `topic`.
    pub fn write_cloud(
        &mut self,
        topic: &str,
        stamp_ns: u64,
        frame_id: &str,
        points: &[[f32; 4]],
    ) -> Result<(), IoError> {
        let data = PointCloud2Msg::from_xyzi(stamp_ns, frame_id, points)?.encode()?;
        self.write_message(
            topic,
            &ros2(POINTCLOUD2_TYPE, POINTCLOUD2_SCHEMA),
            stamp_ns,
            &data,
        )
    }

    /// Writes `pose` (`W_T_L`, with `frame_id` naming `W`) as a `PoseStamped` on `topic`.
    pub fn write_pose(
        &mut self,
        topic: &str,
        stamp_ns: u64,
        frame_id: &str,
        pose: &Isometry3<f64>,
    ) -> Result<(), IoError> {
        let msg = PoseStampedMsg {
            stamp_ns,
            frame_id: frame_id.to_string(),
            pose: *pose,
        };
        let data = msg.encode()?;
        self.write_message(
            topic,
            &ros2(POSE_STAMPED_TYPE, POSE_STAMPED_SCHEMA),
            stamp_ns,
            &data,
        )
    }

    /// Writes one transform `parent_T_child` as a `tf2_msgs/msg/TFMessage` on `topic`
    /// (usually `/tf`), so that viewers can place `child`'s data in `parent`.
    pub fn write_transform(
        &mut self,
        topic: &str,
        stamp_ns: u64,
        parent: &str,
        child: &str,
        transform: &Isometry3<f64>,
    ) -> Result<(), IoError> {
        let msg = TfMessage {
            transforms: vec![TransformStampedMsg {
                stamp_ns,
                frame_id: parent.to_string(),
                child_frame_id: child.to_string(),
                transform: *transform,
            }],
        };
        let data = msg.encode()?;
        self.write_message(
            topic,
            &ros2(TF_MESSAGE_TYPE, TF_MESSAGE_SCHEMA),
            stamp_ns,
            &data,
        )
    }

    /// Writes a Foxglove schema message (`foxglove::messages::PoseInFrame`, `PosesInFrame`,
    /// `PointCloud`, ...: protobuf, with its descriptor as the schema) on `topic`. Only in a
    /// file made by [`create_foxglove`](Self::create_foxglove): the `ros2` profile requires
    /// CDR on every channel.
    pub fn write_foxglove<M: foxglove::Encode>(
        &mut self,
        topic: &str,
        stamp_ns: u64,
        msg: &M,
    ) -> Result<(), IoError> {
        if self.profile == "ros2" {
            return Err(IoError::InvalidData(format!(
                "{}: a ros2-profile file takes CDR messages only, not Foxglove protobuf",
                self.path.display()
            )));
        }
        let schema = M::get_schema().ok_or_else(|| {
            IoError::InvalidData(format!("{topic}: the message type has no schema"))
        })?;
        let mut data = Vec::with_capacity(msg.encoded_len().unwrap_or(256));
        msg.encode(&mut data)
            .map_err(|e| IoError::InvalidData(format!("{topic}: encoding failed: {e}")))?;
        let spec = SchemaSpec {
            name: &schema.name,
            encoding: &schema.encoding,
            data: &schema.data,
            message_encoding: &M::get_message_encoding(),
        };
        self.write_message(topic, &spec, stamp_ns, &data)
    }

    /// Number of messages written so far.
    pub fn messages(&self) -> u64 {
        self.messages
    }

    /// Writes one CDR message on `topic`, registering its schema and channel on first use,
    /// and flushes it to the file. A topic keeps the type of its first message.
    fn write_message(
        &mut self,
        topic: &str,
        schema: &SchemaSpec<'_>,
        stamp_ns: u64,
        data: &[u8],
    ) -> Result<(), IoError> {
        let path = &self.path;
        let msg_type = schema.name;
        if !self.topics.contains_key(topic) {
            let schema_id = match self.schemas.get(msg_type) {
                Some(&id) => id,
                None => {
                    let id = self
                        .writer
                        .add_schema(msg_type, schema.encoding, schema.data)
                        .map_err(|e| IoError::mcap(path, e))?;
                    self.schemas.insert(msg_type.to_string(), id);
                    id
                }
            };
            let channel_id = self
                .writer
                .add_channel(schema_id, topic, schema.message_encoding, &BTreeMap::new())
                .map_err(|e| IoError::mcap(path, e))?;
            let t = Topic {
                channel_id,
                msg_type: msg_type.to_string(),
                sequence: 0,
            };
            self.topics.insert(topic.to_string(), t);
        }
        let Some(t) = self.topics.get_mut(topic) else {
            unreachable!("the topic was registered above")
        };
        if t.msg_type != msg_type {
            return Err(IoError::InvalidData(format!(
                "topic {topic} carries {}, not {msg_type}",
                t.msg_type
            )));
        }
        let header = MessageHeader {
            channel_id: t.channel_id,
            sequence: t.sequence,
            log_time: stamp_ns,
            publish_time: stamp_ns,
        };
        self.writer
            .write_to_known_channel(&header, data)
            .and_then(|()| self.writer.flush())
            .map_err(|e| IoError::mcap(path, e))?;
        t.sequence = t.sequence.wrapping_add(1);
        self.messages += 1;
        Ok(())
    }

    /// Writes the summary section and footer, flushes and `fsync`s the file, and returns
    /// the number of messages written.
    pub fn finish(mut self) -> Result<u64, IoError> {
        let path = self.path.clone();
        self.writer.finish().map_err(|e| IoError::mcap(&path, e))?;
        let file = self
            .writer
            .into_inner()
            .into_inner()
            .map_err(|e| IoError::io(&path, e.into_error()))?;
        file.sync_all().map_err(|e| IoError::io(&path, e))?;
        Ok(self.messages)
    }
}
