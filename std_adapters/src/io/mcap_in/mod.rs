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
//! A chunk is read record by record, as it is read from the file, through a
//! `mcap::sans_io::LinearReader` of its own, which decompresses it (zstd, lz4 or none) and
//! checks its CRC (when the writer stored one); its schema, channel and message records are
//! staged, and handed on only once the whole chunk has been read and checked. Records that are
//! not needed (indexes, attachments, metadata, the whole summary section) are skipped by
//! seeking. No summary section is needed: the file is read linearly from the magic to the
//! footer.
//!
//! # Memory: bounded by the bytes the file has
//!
//! Every length read from the file is checked against the bytes that remain before anything
//! is allocated for it:
//!
//! * A record's length against the file's length, and against
//!   [`McapReaderOptions::max_record_bytes`] (default [`DEFAULT_MAX_RECORD_BYTES`], 1 GiB).
//! * **The length check in front of the `mcap` parser** (`lengths`): `mcap::parse_record`
//!   trusts the length prefixes of strings and maps (it reserves what they claim first: 4 GiB
//!   for a 21-byte file). So every header, schema, channel and message record, at top level or
//!   in a chunk, is walked field by field first, and each length prefix (strings, byte arrays,
//!   maps, and each map entry against its map) is checked against the bytes left in the
//!   record. A record that fails is a container error naming the field.
//! * A chunk's header (compression name, `compressed_size`) against the chunk record, and a
//!   compressed chunk's claimed `uncompressed_size` against
//!   `min(max_record_bytes, max_compression_ratio × compressed_size)` before anything is
//!   decompressed ([`McapReaderOptions::max_compression_ratio`], default
//!   [`DEFAULT_MAX_COMPRESSION_RATIO`], 1024:1: zstd's format allows about 32 000:1 and lz4's
//!   about 250:1, while real point clouds compress 2–10× and even mostly-empty organized clouds
//!   stay far below 1024×). A claim over it is an [`IoError::Unsupported`] naming the chunk's
//!   offset, the claim and the limit. Decompression then grows its buffer as output arrives, a
//!   record at a time; no record in the chunk may claim more than the chunk (its record length
//!   limit is the chunk's bound), and a decompressor writing past the claim is an error.
//!
//! So a file of `n` bytes makes the reader hold at most about `n` bytes of its own plus, for
//! a compressed chunk of `c` bytes, what it really decompresses to (at most 1024 `c`, and at
//! most the absolute limit) and one staged copy of it. The zstd and lz4 C libraries allocate
//! their own decoding contexts outside this bound, as any reader of those formats does: an
//! lz4 block buffer (at most 4 MiB) and a zstd window sized by the frame header (zstd caps it
//! at 128 MiB by default), whose pages are touched only as output is written.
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
//!   every message before the damage is delivered, then one
//!   `Err(IoError::Corrupt { offset, .. })`, and the iterator **ends**. `offset` is the start
//!   of the first record (or magic) that could not be read whole, so everything before it
//!   was read; a file that simply stops after a complete record with no footer (a crashed
//!   writer) gives the file length. **A chunk that is damaged in any way delivers none of its
//!   messages**: cut, bad CRC, sizes that disagree with its record (whether or not the writer
//!   stored a CRC), a record in it that is malformed or runs past its end, an unsupported
//!   compression, a claim over the limits. Its `offset` is the chunk's. [`McapReader::open`]
//!   itself fails (with the same variants) when the magic or the header record is bad.
//! * Other errors that end the iteration: [`IoError::Io`] (reading the file),
//!   [`IoError::Unsupported`] (a chunk compression the `mcap` crate does not know, a record
//!   over [`McapReaderOptions::max_record_bytes`], a chunk over the compression-ratio limit).
//!
//! [`McapReader::is_finished`] tells, after an `Err`, whether reading goes on (a message's
//! error) or has ended (a container error).
//!
//! The data-section and summary CRCs are not checked (the chunk CRCs cover every chunked
//! message). Nothing here panics, whatever the bytes.
//!
//! # Code layout
//!
//! One stage a module, in the order a message goes through them:
//!
//! * `container`: [`McapReader`], the walk over the file's top-level records (magic,
//!   header, seeking past what is not needed), and the container errors;
//! * `chunk`: one chunk: its header checked against the limits, decompression, CRC, the
//!   staging of its records until it is whole;
//! * `lengths`: the length check of every record before the `mcap` parser sees it;
//! * `messages`: the schema, channel and message records: which channels are decoded and
//!   how, the counts of the [`McapSummary`], and the queue of items;
//! * `decode`: one message's bytes to its [`McapItem`]s (CDR through [`super::ros2`],
//!   protobuf through `foxglove`).

mod chunk;
mod container;
mod decode;
mod lengths;
mod messages;
mod plain;

pub use container::McapReader;

use super::cloud::Cloud;
#[cfg(doc)]
use super::{IoError, PointCloud2Msg};
use nalgebra::Isometry3;
use std::collections::{BTreeMap, BTreeSet};

/// The default of [`McapReaderOptions::max_record_bytes`]: 1 GiB.
pub const DEFAULT_MAX_RECORD_BYTES: usize = 1 << 30;

/// The default of [`McapReaderOptions::max_compression_ratio`]: 1024 uncompressed bytes a
/// compressed byte (see the [module docs](self) for why).
pub const DEFAULT_MAX_COMPRESSION_RATIO: u32 = 1024;

/// Options of [`McapReader::open_with`].
#[derive(Debug, Clone)]
pub struct McapReaderOptions {
    topics: Option<BTreeSet<String>>,
    max_record_bytes: usize,
    max_compression_ratio: u32,
}

impl Default for McapReaderOptions {
    fn default() -> Self {
        Self::new()
    }
}

impl McapReaderOptions {
    /// Every topic, records up to [`DEFAULT_MAX_RECORD_BYTES`], chunks compressed up to
    /// [`DEFAULT_MAX_COMPRESSION_RATIO`].
    pub fn new() -> Self {
        McapReaderOptions {
            topics: None,
            max_record_bytes: DEFAULT_MAX_RECORD_BYTES,
            max_compression_ratio: DEFAULT_MAX_COMPRESSION_RATIO,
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

    /// The largest `uncompressed_size` a compressed chunk may claim, per byte of its
    /// compressed data (the smaller of this bound and [`Self::max_record_bytes`] applies). A
    /// chunk claiming more ends the iteration with [`IoError::Unsupported`] before anything
    /// is decompressed: this bounds what a decompression bomb can make the reader hold.
    pub fn max_compression_ratio(mut self, ratio: u32) -> Self {
        self.max_compression_ratio = ratio;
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
    /// Schema name of the topic's first channel; empty for a channel with no schema (or an
    /// undefined one).
    pub schema: String,
    /// Message encoding of that channel (`cdr`, `protobuf`, `ros1`, ...).
    pub message_encoding: String,
    /// What that channel's messages decode to; `None` for a type this reader does not
    /// decode. Other channels on the topic may differ: the item counts below are by the
    /// kind each item has.
    pub kind: Option<ItemKind>,
    /// Whether the topic passed [`McapReaderOptions::topics`].
    pub selected: bool,
    /// Messages read on the topic.
    pub messages: u64,
    /// Items delivered (a transform list gives one a transform): `clouds + poses`.
    pub items: u64,
    /// [`McapItem::Cloud`] items delivered.
    pub clouds: u64,
    /// [`McapItem::Pose`] items delivered.
    pub poses: u64,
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

    /// Items of `kind` delivered (counted by each item's own kind, whatever the topic's).
    pub fn items(&self, kind: ItemKind) -> u64 {
        self.topics
            .values()
            .map(|t| match kind {
                ItemKind::Cloud => t.clouds,
                ItemKind::Pose => t.poses,
            })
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
