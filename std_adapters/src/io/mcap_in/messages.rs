//! The schema, channel and message records: which channels are decoded and how (their
//! schema and encodings, [`MsgType`]), which topics are selected, the counts of the
//! [`McapSummary`], and the queue of items (and per-message decode errors) waiting to be
//! yielded. Everything between the container walk and the decoding, with no I/O.

use super::decode::{decode, MsgType};
use super::{chain, lengths, ItemKind, McapItem, McapSummary, TopicSummary};
use crate::io::IoError;
use mcap::records::{op, Record};
use std::collections::{BTreeSet, HashMap, VecDeque};
use std::path::{Path, PathBuf};

/// A schema as far as the reader needs it.
struct SchemaInfo {
    name: String,
    encoding: String,
}

/// A channel as far as the reader needs it.
struct ChannelInfo {
    topic: String,
    schema: String,
    msg_type: MsgType,
    selected: bool,
}

/// Schemas, channels, counts and the items waiting to be yielded: everything but the I/O.
pub(super) struct Messages {
    path: PathBuf,
    topics: Option<BTreeSet<String>>,
    schemas: HashMap<u16, SchemaInfo>,
    channels: HashMap<u16, ChannelInfo>,
    /// What was read so far.
    pub(super) summary: McapSummary,
    /// Items (and decode errors) waiting to be yielded, in file order.
    pub(super) pending: VecDeque<Result<McapItem, IoError>>,
}

impl Messages {
    /// Nothing read yet, from the file `path`; `topics`: the selected topics (`None`: all).
    pub(super) fn new(path: &Path, topics: Option<BTreeSet<String>>) -> Messages {
        Messages {
            path: path.to_path_buf(),
            topics,
            schemas: HashMap::new(),
            channels: HashMap::new(),
            summary: McapSummary::default(),
            pending: VecDeque::new(),
        }
    }

    /// Handles a schema, channel or message record (the only ones a chunk may hold) at byte
    /// `at` (for one in a chunk: the chunk's offset); other records are ignored.
    pub(super) fn record(
        &mut self,
        opcode: u8,
        body: &[u8],
        at: u64,
        in_chunk: bool,
    ) -> Result<(), IoError> {
        let what = match opcode {
            op::SCHEMA => "schema",
            op::CHANNEL => "channel",
            op::MESSAGE => "message",
            _ => return Ok(()),
        };
        let bad = |msg: String| {
            let place = if in_chunk { " in this chunk" } else { "" };
            IoError::corrupt(&self.path, at, format!("bad {what} record{place}: {msg}"))
        };
        // The `mcap` parser reserves what a length prefix claims before it checks it against
        // the record: check every prefix first.
        lengths::check(opcode, body).map_err(bad)?;
        let record = mcap::parse_record(opcode, body).map_err(|e| bad(chain(&e)))?;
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
        let msg_type = schema.map_or(MsgType::Other, |s| {
            MsgType::of(&s.name, &s.encoding, &ch.message_encoding)
        });
        let schema_name = schema.map_or_else(String::new, |s| s.name.clone());
        let selected = self
            .topics
            .as_ref()
            .is_none_or(|topics| topics.contains(&ch.topic));
        // A topic's description is its first channel's; items are counted by their own kind
        // (below), so a second channel of another type on the topic is still counted right.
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
                for item in &items {
                    match item.kind() {
                        ItemKind::Cloud => counts.clouds += 1,
                        ItemKind::Pose => counts.poses += 1,
                    }
                }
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
