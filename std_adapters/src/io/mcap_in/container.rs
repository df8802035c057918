//! The container walk: [`McapReader`] reads the top-level records itself, so that it knows
//! the byte offset of each, hands each chunk to a [`ChunkRead`] (its header checked against
//! the limits, decompression, and the whole chunk checked before any of its messages is
//! delivered), skips by seeking what is not needed (indexes, attachments, metadata, the
//! summary section), and turns what goes wrong into the container errors of the
//! [module docs](super). The schema, channel and message records it finds go to
//! [`Messages`]. Every length it reads is checked against the bytes that remain in the file
//! before anything is allocated for it.

use super::chunk::{ChunkHeader, ChunkRead, ChunkStep, RECORD_PREFIX};
use super::messages::Messages;
use super::{chain, lengths, McapItem, McapReaderOptions, McapSummary};
use crate::io::IoError;
use mcap::records::{op, Record};
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};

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
    /// `McapReaderOptions::max_compression_ratio`.
    max_ratio: u32,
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
            // No larger than the file: a small file costs no 64 KiB buffer.
            file: BufReader::with_capacity(
                usize::try_from(file_len).map_or(1 << 16, |n| n.min(1 << 16)),
                file,
            ),
            file_len,
            pos: 0,
            section: Section::Data,
            chunk: None,
            buf: Vec::new(),
            max_record: options.max_record_bytes,
            max_ratio: options.max_compression_ratio,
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

    /// Whether the iterator has nothing more to yield: it has returned, or is about to
    /// return, `None`. After an `Err` item, `false` means that the error was one message's
    /// and reading goes on; `true` that it ended the iteration (a container error).
    pub fn is_finished(&self) -> bool {
        self.done && self.messages.pending.is_empty()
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
        // The `mcap` parser trusts the strings' lengths: check them first.
        if let Err(e) = lengths::check(opcode, &self.buf) {
            return Err(self.corrupt(magic_len, format!("bad header record: {e}")));
        }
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
                self.chunk = Some(self.chunk_start(start, opcode, len)?);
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

    /// Reads and checks the header of the chunk record at `start` (`len` bytes after its
    /// opcode and length): every length in it must fit in the record before the chunk is
    /// read further.
    fn chunk_start(&mut self, start: u64, opcode: u8, len: u64) -> Result<ChunkRead, IoError> {
        let fixed = ChunkHeader::FIXED_LEN - RECORD_PREFIX;
        if len < fixed + 8 {
            return Err(self.corrupt(
                start,
                format!("chunk record of {len} bytes is too short for a chunk header"),
            ));
        }
        let mut head = Vec::with_capacity(ChunkHeader::FIXED_LEN as usize + 16);
        head.push(opcode);
        head.extend_from_slice(&len.to_le_bytes());
        self.read_buf(fixed, start)?;
        head.extend_from_slice(&self.buf);
        let header_len = ChunkHeader::header_len(&head, len).map_err(|m| self.corrupt(start, m))?;
        self.read_buf(header_len - head.len() as u64, start)?;
        head.extend_from_slice(&self.buf);
        let header = ChunkHeader::parse(head, len).map_err(|m| self.corrupt(start, m))?;
        ChunkRead::new(
            &self.path,
            start,
            len,
            header,
            (self.max_record, self.max_ratio),
        )
    }

    /// Moves the current chunk on by one record (staging it, or handing it on once the chunk
    /// is whole); drops the chunk once every record was handed on.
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
        if let ChunkStep::Done = chunk.step(path, file, messages, *max_record)? {
            *slot = None;
        }
        Ok(())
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
