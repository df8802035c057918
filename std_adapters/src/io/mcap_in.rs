//! [`McapReader`]: streams the point clouds and poses of an MCAP recording, in file order.
//!
//! Decoded message types (every other type is skipped and counted in the [`McapSummary`]):
//!
//! | schema | encoding | item |
//! |---|---|---|
//! | `sensor_msgs/msg/PointCloud2` | `ros2msg`/`ros2idl`, `cdr` | [`McapItem::Cloud`] |
//! | `geometry_msgs/msg/PoseStamped` | `ros2msg`/`ros2idl`, `cdr` | [`McapItem::Pose`] |
//! | `tf2_msgs/msg/TFMessage` | `ros2msg`/`ros2idl`, `cdr` | one [`McapItem::Pose`] a transform |
//! | `foxglove.PointCloud` | `protobuf` | [`McapItem::Cloud`] |
//! | `foxglove.PoseInFrame` | `protobuf` | [`McapItem::Pose`] |
//! | `foxglove.FrameTransform`, `foxglove.FrameTransforms` | `protobuf` | [`McapItem::Pose`] a transform |
//!
//! Point layouts: any fields, offsets, `point_step`, `row_step` and byte order; `x y z`
//! `FLOAT32` or `FLOAT64`, `intensity` optional in any numeric type, other fields ignored,
//! organized clouds kept organized, NaN points kept (see [`PointCloud2Msg::to_cloud`]; a
//! `foxglove.PointCloud` goes through the same code as one little-endian row). Foxglove
//! messages must carry their `timestamp` and whole poses (position and orientation): a
//! missing one is a decode error, never a made-up value. `foxglove.PosesInFrame` (a path, not
//! a pose sample) is skipped.
//!
//! # Streaming
//!
//! The reader walks the top-level records itself, so that it knows the byte offset of each.
//! A chunk is handed, as it is read from the file, to a `mcap::sans_io::LinearReader` of its
//! own, which decompresses it (zstd, lz4 or none) and checks its CRC (when the writer stored
//! one) **before** any of its messages is delivered. Memory is therefore bounded by the largest chunk (compressed plus
//! uncompressed) or unchunked message, never by the file. Records that are not needed
//! (indexes, attachments, metadata, the whole summary section) are skipped by seeking. No
//! summary section is needed: the file is read linearly from the magic to the footer.
//!
//! # Errors
//!
//! The iterator yields `Result<McapItem, IoError>`:
//!
//! * **A message that cannot be decoded** (bad CDR or protobuf, a point layout that cannot be
//!   read, a pose that is not finite): one `Err(IoError::InvalidData)` naming the file, topic,
//!   log time and schema, then reading **goes on**: the container is intact, so later messages
//!   are still good. A message of a decoded type is never skipped silently.
//! * Messages whose type is unknown (a channel with no schema or naming an undefined one, a
//!   message on a channel id that no channel record defines, as in some test files) are
//!   skipped and counted like the other types not decoded, not errors.
//! * **A damaged container** (truncated or corrupt file, bad chunk CRC, bad magic):
//!   every message before the damage is delivered, then one `Err(IoError::Corrupt { offset, .. })`,
//!   and the iterator **ends**. `offset` is the start of the first record (or magic) that could
//!   not be read whole, so everything before it was read; a file that simply stops after a
//!   complete record with no footer (a crashed writer) gives the file length. A chunk that is
//!   cut, or whose CRC does not match, delivers none of its messages. [`McapReader::open`]
//!   itself fails (with the same variants) when the magic or the header record is bad.
//! * Other errors that end the iteration: [`IoError::Io`] (reading the file),
//!   [`IoError::Unsupported`] (a chunk compression the `mcap` crate does not know, or a record
//!   over [`McapReaderOptions::max_record_bytes`]).
//!
//! The data-section and summary CRCs are not checked (the chunk CRCs cover every chunked
//! message). Nothing here panics, whatever the bytes.

use super::cloud::Cloud;
use super::ros2::{
    PointCloud2Msg, PointField, PoseStampedMsg, TfMessage, POINTCLOUD2_TYPE, POSE_STAMPED_TYPE,
    TF_MESSAGE_TYPE,
};
use super::{unit_quaternion, IoError};
use foxglove::messages::{
    packed_element_field::NumericType, FrameTransform, FrameTransforms, PointCloud, Pose,
    PoseInFrame, Quaternion as FoxQuaternion, Timestamp, Vector3 as FoxVector3,
};
use foxglove::Decode;
use mcap::records::{op, Record};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::McapError;
use nalgebra::{Isometry3, Quaternion, Translation3};
use std::collections::{BTreeMap, BTreeSet, HashMap, VecDeque};
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};

/// The default of [`McapReaderOptions::max_record_bytes`]: 1 GiB.
pub const DEFAULT_MAX_RECORD_BYTES: usize = 1 << 30;

/// Opcode and length that start every record.
const RECORD_PREFIX: u64 = 9;

/// Options of [`McapReader::open_with`].
#[derive(Debug, Clone)]
pub struct McapReaderOptions {
    topics: Option<BTreeSet<String>>,
    max_record_bytes: usize,
}

impl Default for McapReaderOptions {
    fn default() -> Self {
        Self::new()
    }
}

impl McapReaderOptions {
    /// Every topic, records up to [`DEFAULT_MAX_RECORD_BYTES`].
    pub fn new() -> Self {
        McapReaderOptions {
            topics: None,
            max_record_bytes: DEFAULT_MAX_RECORD_BYTES,
        }
    }

    /// Keeps only the messages on these topics (exact names); the others are counted in the
    /// summary as skipped (with [`TopicSummary::selected`] false) and not decoded.
    pub fn topics<I, S>(mut self, topics: I) -> Self
    where
        I: IntoIterator<Item = S>,
        S: Into<String>,
    {
        self.topics = Some(topics.into_iter().map(Into::into).collect());
        self
    }

    /// The largest record (an unchunked message, or a chunk, compressed and uncompressed) that
    /// is read into memory. A larger one ends the iteration with [`IoError::Unsupported`]:
    /// this bounds what a corrupt length field can make the reader allocate.
    pub fn max_record_bytes(mut self, bytes: usize) -> Self {
        self.max_record_bytes = bytes;
        self
    }
}

/// One decoded message (or, for a transform list, one of its transforms).
#[derive(Debug, Clone, PartialEq)]
pub enum McapItem {
    /// A point cloud (`sensor_msgs/msg/PointCloud2` or `foxglove.PointCloud`).
    Cloud {
        /// The channel's topic.
        topic: String,
        /// The MCAP message log time, ns.
        log_time_ns: u64,
        /// The message's own stamp (`header.stamp`, `timestamp`), ns.
        stamp_ns: u64,
        /// The frame of the points (`header.frame_id`, `frame_id`).
        frame_id: String,
        /// The points, as the message has them (NaN points kept).
        cloud: Cloud,
        /// `foxglove.PointCloud` only: its `pose`, the pose of the points' origin in
        /// `frame_id`, when it is given and not exactly the identity (the points are left in
        /// that origin's frame, not moved). Always `None` for `PointCloud2`.
        origin: Option<Isometry3<f64>>,
    },
    /// A pose: `parent_T_child`, the pose of the child (sensor, body) frame in the parent.
    Pose {
        /// The channel's topic.
        topic: String,
        /// The MCAP message log time, ns.
        log_time_ns: u64,
        /// The message's (or the transform's) own stamp, ns.
        stamp_ns: u64,
        /// The parent frame: `header.frame_id` / `frame_id` / `parent_frame_id`.
        parent_frame: String,
        /// The child frame of a transform (`child_frame_id`); `None` for a `PoseStamped` or a
        /// `PoseInFrame`, which do not name it.
        child_frame: Option<String>,
        /// `parent_T_child`. The quaternion is normalized (bit for bit unchanged when it is
        /// unit already).
        pose: Isometry3<f64>,
    },
}

impl McapItem {
    /// The topic.
    pub fn topic(&self) -> &str {
        match self {
            McapItem::Cloud { topic, .. } | McapItem::Pose { topic, .. } => topic,
        }
    }

    /// The MCAP log time, ns.
    pub fn log_time_ns(&self) -> u64 {
        match self {
            McapItem::Cloud { log_time_ns, .. } | McapItem::Pose { log_time_ns, .. } => {
                *log_time_ns
            }
        }
    }

    /// The message's own stamp, ns.
    pub fn stamp_ns(&self) -> u64 {
        match self {
            McapItem::Cloud { stamp_ns, .. } | McapItem::Pose { stamp_ns, .. } => *stamp_ns,
        }
    }

    /// Which kind of item this is.
    pub fn kind(&self) -> ItemKind {
        match self {
            McapItem::Cloud { .. } => ItemKind::Cloud,
            McapItem::Pose { .. } => ItemKind::Pose,
        }
    }
}

/// What a topic's messages decode to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ItemKind {
    /// [`McapItem::Cloud`].
    Cloud,
    /// [`McapItem::Pose`].
    Pose,
}

/// Counts for one topic (see [`McapSummary`]).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct TopicSummary {
    /// Schema name of the topic's (first) channel; empty for a channel with no schema (or an
    /// undefined one).
    pub schema: String,
    /// Message encoding of that channel (`cdr`, `protobuf`, `ros1`, ...).
    pub message_encoding: String,
    /// What its messages decode to; `None` for a type this reader does not decode.
    pub kind: Option<ItemKind>,
    /// Whether the topic passed [`McapReaderOptions::topics`].
    pub selected: bool,
    /// Messages read on the topic.
    pub messages: u64,
    /// Items delivered (a transform list gives one a transform).
    pub items: u64,
    /// Messages not decoded: a type not decoded here, or a topic not selected.
    pub skipped: u64,
    /// Messages that failed to decode (each one was an `Err` item).
    pub failed: u64,
}

/// What a [`McapReader`] has read so far; complete once the iterator has ended.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct McapSummary {
    /// The header's profile (`ros2`, `ros1`, empty, ...).
    pub profile: String,
    /// The header's writer library.
    pub library: String,
    /// Counts by topic, for every channel met.
    pub topics: BTreeMap<String, TopicSummary>,
    /// Messages on a channel id that no channel record defined (skipped: their type is
    /// unknown).
    pub unknown_channel: u64,
    /// Chunks read whole.
    pub chunks: u64,
    /// Whether the file was read to its end magic with no container error.
    pub complete: bool,
}

impl McapSummary {
    /// Messages read, on all topics and on undefined channels.
    pub fn messages(&self) -> u64 {
        self.topics.values().map(|t| t.messages).sum::<u64>() + self.unknown_channel
    }

    /// Items of `kind` delivered.
    pub fn items(&self, kind: ItemKind) -> u64 {
        self.topics
            .values()
            .filter(|t| t.kind == Some(kind))
            .map(|t| t.items)
            .sum()
    }

    /// Messages skipped, on all topics and on undefined channels.
    pub fn skipped(&self) -> u64 {
        self.topics.values().map(|t| t.skipped).sum::<u64>() + self.unknown_channel
    }

    /// Messages that failed to decode, on all topics.
    pub fn failed(&self) -> u64 {
        self.topics.values().map(|t| t.failed).sum()
    }
}

/// Streams an MCAP file's clouds and poses; see the [module docs](self) for what is decoded
/// and for the error rules.
///
/// ```no_run
/// use lidarpose_std::io::mcap_in::{McapItem, McapReader};
/// # fn main() -> Result<(), lidarpose_std::io::IoError> {
/// let mut reader = McapReader::open("run.mcap".as_ref())?;
/// for item in reader.by_ref() {
///     if let McapItem::Cloud { cloud, stamp_ns, .. } = item? {
///         println!("{stamp_ns}: {} points", cloud.len());
///     }
/// }
/// println!("{:?}", reader.summary());
/// # Ok(())
/// # }
/// ```
pub struct McapReader {
    path: PathBuf,
    file: BufReader<File>,
    file_len: u64,
    /// Offset of the next top-level record (or of the end magic in [`Section::EndMagic`]).
    pos: u64,
    section: Section,
    /// The chunk being read, if any.
    chunk: Option<ChunkRead>,
    /// Body of the current top-level record.
    buf: Vec<u8>,
    max_record: usize,
    messages: Messages,
    /// Set once the iteration has ended (end magic or a container error).
    done: bool,
}

/// Where the top-level walk is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Section {
    /// Before the `DataEnd` record.
    Data,
    /// After it: summary records are skipped up to the footer.
    Summary,
    /// After the footer: the end magic is next.
    EndMagic,
}

/// A chunk being fed, as it is read from the file, to its own linear reader.
struct ChunkRead {
    reader: LinearReader,
    /// Offset of the chunk record.
    start: u64,
    /// Bytes of the chunk record not yet handed to `reader`.
    left: u64,
}

/// A schema as far as the reader needs it.
struct SchemaInfo {
    name: String,
    encoding: String,
}

/// How a channel's messages are decoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum MsgType {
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
    fn of(schema: Option<&SchemaInfo>, message_encoding: &str) -> MsgType {
        let Some(s) = schema else {
            return MsgType::Other;
        };
        let ros2 =
            message_encoding == "cdr" && matches!(s.encoding.as_str(), "ros2msg" | "ros2idl");
        let proto = message_encoding == "protobuf" && s.encoding == "protobuf";
        match s.name.as_str() {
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

    fn kind(self) -> Option<ItemKind> {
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

/// A channel as far as the reader needs it.
struct ChannelInfo {
    topic: String,
    schema: String,
    msg_type: MsgType,
    selected: bool,
}

/// Schemas, channels, counts and the items waiting to be yielded: everything but the I/O.
struct Messages {
    path: PathBuf,
    topics: Option<BTreeSet<String>>,
    schemas: HashMap<u16, SchemaInfo>,
    channels: HashMap<u16, ChannelInfo>,
    summary: McapSummary,
    pending: VecDeque<Result<McapItem, IoError>>,
}

impl McapReader {
    /// Opens `path` with the default options. Fails if the file cannot be opened or does not
    /// start with the MCAP magic and a header record.
    pub fn open(path: &Path) -> Result<McapReader, IoError> {
        Self::open_with(path, McapReaderOptions::new())
    }

    /// Opens `path`: checks the magic and reads the header (see [`McapSummary::profile`]).
    pub fn open_with(path: &Path, options: McapReaderOptions) -> Result<McapReader, IoError> {
        let file = File::open(path).map_err(|e| IoError::io(path, e))?;
        let file_len = file.metadata().map_err(|e| IoError::io(path, e))?.len();
        let mut reader = McapReader {
            path: path.to_path_buf(),
            file: BufReader::with_capacity(1 << 16, file),
            file_len,
            pos: 0,
            section: Section::Data,
            chunk: None,
            buf: Vec::new(),
            max_record: options.max_record_bytes,
            messages: Messages {
                path: path.to_path_buf(),
                topics: options.topics,
                schemas: HashMap::new(),
                channels: HashMap::new(),
                summary: McapSummary::default(),
                pending: VecDeque::new(),
            },
            done: false,
        };
        reader.read_start()?;
        Ok(reader)
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Counts so far (complete once the iterator has returned `None`).
    pub fn summary(&self) -> &McapSummary {
        &self.messages.summary
    }

    fn corrupt(&self, offset: u64, msg: impl std::fmt::Display) -> IoError {
        IoError::corrupt(&self.path, offset, msg)
    }

    /// Fills `self.buf` with the next `n` bytes of the file. The lengths were checked against
    /// the file length found at open, so a file that ends first shrank meanwhile: corrupt at
    /// `offset` (the record being read).
    fn read_buf(&mut self, n: u64, offset: u64) -> Result<(), IoError> {
        let n = usize::try_from(n)
            .ok()
            .filter(|&n| n <= self.max_record)
            .ok_or_else(|| {
                IoError::unsupported(
                    &self.path,
                    format!(
                        "record at byte {offset} has {n} bytes, over the limit of {} \
                         (McapReaderOptions::max_record_bytes)",
                        self.max_record
                    ),
                )
            })?;
        self.buf.clear();
        self.buf.resize(n, 0);
        if let Err(e) = self.file.read_exact(&mut self.buf) {
            return Err(if e.kind() == std::io::ErrorKind::UnexpectedEof {
                self.corrupt(offset, "the file ended while being read (did it shrink?)")
            } else {
                IoError::io(&self.path, e)
            });
        }
        Ok(())
    }

    /// Moves `n` bytes on in the file without reading them.
    fn skip(&mut self, n: u64) -> Result<(), IoError> {
        let n = i64::try_from(n).map_err(|_| self.corrupt(self.pos, "record too long"))?;
        self.file
            .seek_relative(n)
            .map_err(|e| IoError::io(&self.path, e))
    }

    /// The magic and the header record.
    fn read_start(&mut self) -> Result<(), IoError> {
        let magic_len = mcap::MAGIC.len() as u64;
        if self.file_len < magic_len {
            return Err(self.corrupt(
                0,
                format!(
                    "{} bytes: too short for the MCAP magic (not an MCAP file, or truncated)",
                    self.file_len
                ),
            ));
        }
        self.read_buf(magic_len, 0)?;
        if self.buf != mcap::MAGIC {
            return Err(self.corrupt(0, "no MCAP magic: not an MCAP file"));
        }
        self.pos = magic_len;
        let (opcode, len) = self.record_prefix()?;
        if opcode != op::HEADER {
            return Err(self.corrupt(
                magic_len,
                format!("the first record has opcode {opcode:#04x}, not a header (0x01)"),
            ));
        }
        self.read_buf(len, magic_len)?;
        match mcap::parse_record(opcode, &self.buf) {
            Ok(Record::Header(h)) => {
                self.messages.summary.profile = h.profile;
                self.messages.summary.library = h.library;
                Ok(())
            }
            Ok(_) => Err(self.corrupt(magic_len, "the header record does not parse as one")),
            Err(e) => Err(self.corrupt(magic_len, format!("bad header record: {}", chain(&e)))),
        }
    }

    /// Reads the opcode and length of the record at `self.pos` and moves `self.pos` past the
    /// whole record, after checking that it fits in the file.
    fn record_prefix(&mut self) -> Result<(u8, u64), IoError> {
        let start = self.pos;
        if self.file_len - start < RECORD_PREFIX {
            return Err(self.corrupt(
                start,
                format!(
                    "the file ends at byte {} inside the opcode and length of a record: \
                     truncated",
                    self.file_len
                ),
            ));
        }
        self.read_buf(RECORD_PREFIX, start)?;
        let opcode = self.buf[0];
        let mut len = [0u8; 8];
        len.copy_from_slice(&self.buf[1..9]);
        let len = u64::from_le_bytes(len);
        let end = (start + RECORD_PREFIX)
            .checked_add(len)
            .filter(|&end| end <= self.file_len)
            .ok_or_else(|| {
                self.corrupt(
                    start,
                    format!(
                        "record (opcode {opcode:#04x}) of {len} bytes runs past the end of the \
                         file at byte {}: truncated, or a chunk never closed",
                        self.file_len
                    ),
                )
            })?;
        self.pos = end;
        Ok((opcode, len))
    }

    /// Reads one top-level record (or the end magic), queueing what it yields.
    fn step_file(&mut self) -> Result<(), IoError> {
        if self.section == Section::EndMagic {
            return self.read_end_magic();
        }
        let start = self.pos;
        if start == self.file_len {
            return Err(self.corrupt(
                start,
                "the file ends with no footer: truncated (a writer that did not finish); \
                 every message before this offset was read",
            ));
        }
        let (opcode, len) = self.record_prefix()?;
        match (self.section, opcode) {
            (_, 0) => Err(self.corrupt(start, "opcode 0x00 is not a record: corrupt data")),
            (Section::Data, op::CHUNK) => {
                let mut reader = LinearReader::new_with_options(
                    LinearReaderOptions::default()
                        .with_skip_start_magic(true)
                        .with_skip_end_magic(true)
                        .with_prevalidate_chunk_crcs(true)
                        .with_record_length_limit(self.max_record),
                );
                // The opcode and length are already read: hand them over first.
                let prefix = reader.insert(RECORD_PREFIX as usize);
                prefix[0] = opcode;
                prefix[1..].copy_from_slice(&len.to_le_bytes());
                reader.notify_read(RECORD_PREFIX as usize);
                self.chunk = Some(ChunkRead {
                    reader,
                    start,
                    left: len,
                });
                Ok(())
            }
            (Section::Data, op::SCHEMA | op::CHANNEL | op::MESSAGE) => {
                self.read_buf(len, start)?;
                self.messages.record(opcode, &self.buf, start, false)
            }
            (Section::Data, op::HEADER) => Err(self.corrupt(start, "a second header record")),
            (Section::Data, op::DATA_END) => {
                self.section = Section::Summary;
                self.skip(len)
            }
            (_, op::FOOTER) => {
                self.section = Section::EndMagic;
                self.skip(len)
            }
            // Indexes, attachments, metadata, statistics, the summary's copies of schemas and
            // channels, and records of unknown (e.g. private) opcodes.
            _ => self.skip(len),
        }
    }

    /// The end magic, last in the file.
    fn read_end_magic(&mut self) -> Result<(), IoError> {
        let start = self.pos;
        let magic_len = mcap::MAGIC.len() as u64;
        if self.file_len - start < magic_len {
            return Err(self.corrupt(start, "the file ends before the end magic: truncated"));
        }
        self.read_buf(magic_len, start)?;
        if self.buf != mcap::MAGIC {
            return Err(self.corrupt(start, "bad end magic after the footer"));
        }
        let end = start + magic_len;
        if end != self.file_len {
            return Err(self.corrupt(
                end,
                format!("{} bytes after the end magic", self.file_len - end),
            ));
        }
        self.messages.summary.complete = true;
        self.done = true;
        Ok(())
    }

    /// Moves the current chunk on to its next record, queueing what it yields; drops the chunk
    /// once it is read whole.
    fn step_chunk(&mut self) -> Result<(), IoError> {
        let McapReader {
            path,
            file,
            chunk: slot,
            messages,
            max_record,
            ..
        } = self;
        let Some(chunk) = slot.as_mut() else {
            return Ok(());
        };
        let start = chunk.start;
        loop {
            match chunk.reader.next_event() {
                None => {
                    messages.summary.chunks += 1;
                    *slot = None;
                    return Ok(());
                }
                Some(Err(e)) => return Err(chunk_error(path, start, *max_record, &e)),
                Some(Ok(LinearReadEvent::ReadRequest(n))) => {
                    if chunk.left == 0 {
                        // The whole chunk record is in: say so. The reader then ends cleanly
                        // only if the chunk's own lengths agree with the record's.
                        chunk.reader.notify_read(0);
                        continue;
                    }
                    let want = usize::try_from(chunk.left).map_or(n, |left| n.clamp(1, left));
                    let dst = chunk.reader.insert(want);
                    let got = loop {
                        match file.read(dst) {
                            Ok(got) => break got,
                            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                            Err(e) => return Err(IoError::io(path, e)),
                        }
                    };
                    if got == 0 {
                        return Err(IoError::corrupt(
                            path,
                            start,
                            "the file ended inside this chunk while being read (did it shrink?)",
                        ));
                    }
                    chunk.reader.notify_read(got);
                    chunk.left -= got as u64;
                }
                Some(Ok(LinearReadEvent::Record { opcode, data })) => {
                    return messages.record(opcode, data, start, true);
                }
            }
        }
    }
}

impl Iterator for McapReader {
    type Item = Result<McapItem, IoError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if let Some(item) = self.messages.pending.pop_front() {
                return Some(item);
            }
            if self.done {
                return None;
            }
            let step = if self.chunk.is_some() {
                self.step_chunk()
            } else {
                self.step_file()
            };
            if let Err(e) = step {
                // A container error ends the iteration, after what was queued before it.
                self.done = true;
                self.chunk = None;
                self.messages.pending.push_back(Err(e));
            }
        }
    }
}

impl std::iter::FusedIterator for McapReader {}

/// `e` and its sources, `: `-separated (`McapError::Parse` says only "Record parse failed").
fn chain(e: &dyn std::error::Error) -> String {
    let mut s = e.to_string();
    let mut source = e.source();
    while let Some(e) = source {
        s.push_str(": ");
        s.push_str(&e.to_string());
        source = e.source();
    }
    s
}

/// The [`IoError`] for an error of the `mcap` crate inside the chunk at byte `start`.
fn chunk_error(path: &Path, start: u64, limit: usize, e: &McapError) -> IoError {
    match e {
        McapError::UnsupportedCompression(name) => IoError::unsupported(
            path,
            format!("chunk at byte {start}: compression `{name}` is not supported"),
        ),
        McapError::ChunkTooLarge(_) | McapError::RecordTooLarge { .. } => IoError::unsupported(
            path,
            format!(
                "chunk at byte {start}: {e}: corrupt, or over the limit of {limit} bytes \
                 (McapReaderOptions::max_record_bytes)"
            ),
        ),
        e => IoError::corrupt(path, start, format!("bad chunk: {}", chain(e))),
    }
}

impl Messages {
    /// Handles a schema, channel or message record (the only ones a chunk may hold) at byte
    /// `at` (for one in a chunk: the chunk's offset); other records are ignored.
    fn record(&mut self, opcode: u8, body: &[u8], at: u64, in_chunk: bool) -> Result<(), IoError> {
        let what = match opcode {
            op::SCHEMA => "schema",
            op::CHANNEL => "channel",
            op::MESSAGE => "message",
            _ => return Ok(()),
        };
        let record = mcap::parse_record(opcode, body).map_err(|e| {
            let place = if in_chunk { " in this chunk" } else { "" };
            IoError::corrupt(
                &self.path,
                at,
                format!("bad {what} record{place}: {}", chain(&e)),
            )
        })?;
        match record {
            Record::Schema { header, .. } => {
                let info = SchemaInfo {
                    name: header.name,
                    encoding: header.encoding,
                };
                self.schemas.insert(header.id, info);
            }
            Record::Channel(ch) => self.channel(ch),
            Record::Message { header, data } => self.message(&header, &data),
            _ => {}
        }
        Ok(())
    }

    fn channel(&mut self, ch: mcap::records::Channel) {
        // Schema id 0 means "no schema"; an undefined schema leaves the type unknown too.
        let schema = self
            .schemas
            .get(&ch.schema_id)
            .filter(|_| ch.schema_id != 0);
        let msg_type = MsgType::of(schema, &ch.message_encoding);
        let schema_name = schema.map_or_else(String::new, |s| s.name.clone());
        let selected = self
            .topics
            .as_ref()
            .is_none_or(|topics| topics.contains(&ch.topic));
        self.summary
            .topics
            .entry(ch.topic.clone())
            .or_insert_with(|| TopicSummary {
                schema: schema_name.clone(),
                message_encoding: ch.message_encoding.clone(),
                kind: msg_type.kind(),
                selected,
                ..TopicSummary::default()
            });
        let info = ChannelInfo {
            topic: ch.topic,
            schema: schema_name,
            msg_type,
            selected,
        };
        self.channels.insert(ch.id, info);
    }

    fn message(&mut self, header: &mcap::records::MessageHeader, data: &[u8]) {
        let log_time_ns = header.log_time;
        let Some(ch) = self.channels.get(&header.channel_id) else {
            self.summary.unknown_channel += 1;
            return;
        };
        let counts = self.summary.topics.entry(ch.topic.clone()).or_default();
        counts.messages += 1;
        if !ch.selected || ch.msg_type == MsgType::Other {
            counts.skipped += 1;
            return;
        }
        match decode(ch.msg_type, &ch.topic, log_time_ns, data) {
            Ok(items) => {
                counts.items += items.len() as u64;
                self.pending.extend(items.into_iter().map(Ok));
            }
            Err(e) => {
                counts.failed += 1;
                let e = match e {
                    IoError::InvalidData(msg) => msg,
                    e => e.to_string(),
                };
                self.pending.push_back(Err(IoError::InvalidData(format!(
                    "{}: message on {} at log time {log_time_ns} ns ({}): {e}",
                    self.path.display(),
                    ch.topic,
                    ch.schema
                ))));
            }
        }
    }
}

/// The items of one message of a decoded type.
fn decode(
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
