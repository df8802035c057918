//! The container walk: [`McapReader`] reads the top-level records itself, so that it knows
//! the byte offset of each, hands each chunk as it is read to a `mcap::sans_io::LinearReader`
//! of its own (decompression, and the chunk's CRC checked before any of its messages is
//! delivered), skips by seeking what is not needed (indexes, attachments, metadata, the
//! summary section), and turns what goes wrong into the container errors of the
//! [module docs](super). The schema, channel and message records it finds go to
//! [`Messages`].

use super::messages::Messages;
use super::{chain, McapItem, McapReaderOptions, McapSummary};
use crate::io::IoError;
use mcap::records::{op, Record};
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::McapError;
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};

/// Opcode and length that start every record.
const RECORD_PREFIX: u64 = 9;

/// Streams an MCAP file's clouds and poses; see the [module docs](super) for what is decoded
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
            messages: Messages::new(path, options.topics),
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
