//! One chunk, read whole and checked before any of its records is handed on.
//!
//! * The chunk header is parsed here, before anything is allocated for the chunk: its
//!   compression string must fit in the record, its `compressed_size` in what remains, and a
//!   compressed chunk's `uncompressed_size` claim must be within
//!   `min(max_record_bytes, max_compression_ratio × compressed_size)`; a violation is an
//!   [`IoError::Unsupported`] naming the chunk's offset, the claim and the limit.
//! * The compressed bytes are handed, as they are read from the file, to a
//!   `mcap::sans_io::LinearReader` of its own, which decompresses them (zstd, lz4) one record
//!   at a time, so the output buffer grows as output arrives (the `mcap` crate's CRC
//!   pre-validation, which zero-fills the whole claimed size before decompressing anything,
//!   is not used). Its record length limit is the chunk's own bound, so no record of the
//!   chunk can claim more than the chunk may hold.
//! * Each schema, channel and message record it yields is checked ([`super::lengths`], and
//!   schemas and channels parsed) and copied into a staging buffer, not yet handed on. Only
//!   when the chunk has ended exactly where its record ends, with its CRC matching (when the
//!   writer stored one), are the staged records handed to [`Messages`], one a step. So a chunk
//!   that is cut, corrupt, has a bad CRC, lying size fields or a malformed record delivers
//!   none of its messages, whatever its CRC field says.

use super::chain;
use super::messages::Messages;
use super::{lengths, plain};
use crate::io::IoError;
use mcap::records::op;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use mcap::McapError;
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::Path;

/// Opcode and length that start every record.
pub(super) const RECORD_PREFIX: u64 = 9;

/// The fixed fields of a chunk header before its compression string: start and end time,
/// `uncompressed_size`, `uncompressed_crc`, and the string's length.
const HEADER_FIXED: u64 = 8 + 8 + 8 + 4 + 4;

/// The fields of a chunk header that bound what the chunk may allocate.
pub(super) struct ChunkHeader {
    /// The record's bytes up to its compressed data (opcode and length included), to hand to
    /// the linear reader.
    prefix: Vec<u8>,
    compression: String,
    uncompressed_size: u64,
    uncompressed_crc: u32,
    compressed_size: u64,
}

impl ChunkHeader {
    /// The bytes of the header's fixed fields, the record's opcode and length included: read
    /// these first, then [`ChunkHeader::header_len`] says how many in all.
    pub(super) const FIXED_LEN: u64 = RECORD_PREFIX + HEADER_FIXED;

    /// The length of the whole header (prefix included) from its fixed fields, after checking
    /// that the compression string and `compressed_size` fit in the record of `len` bytes.
    pub(super) fn header_len(fixed: &[u8], len: u64) -> Result<u64, String> {
        let at = (RECORD_PREFIX + HEADER_FIXED - 4) as usize;
        let mut n = [0u8; 4];
        n.copy_from_slice(&fixed[at..at + 4]);
        let compression_len = u64::from(u32::from_le_bytes(n));
        let body = HEADER_FIXED + compression_len + 8;
        if body > len {
            return Err(format!(
                "chunk header with a {compression_len}-byte compression name does not fit in \
                 the chunk record's {len} bytes"
            ));
        }
        Ok(RECORD_PREFIX + body)
    }

    /// Parses the whole header `head` (opcode and length, then [`ChunkHeader::header_len`]
    /// bytes in all) of a chunk record of `len` bytes.
    pub(super) fn parse(head: Vec<u8>, len: u64) -> Result<ChunkHeader, String> {
        let u64_at = |at: usize| {
            let mut b = [0u8; 8];
            b.copy_from_slice(&head[at..at + 8]);
            u64::from_le_bytes(b)
        };
        let p = RECORD_PREFIX as usize;
        let uncompressed_size = u64_at(p + 16);
        let mut crc = [0u8; 4];
        crc.copy_from_slice(&head[p + 24..p + 28]);
        let uncompressed_crc = u32::from_le_bytes(crc);
        let name_start = (RECORD_PREFIX + HEADER_FIXED) as usize;
        let name_end = head.len() - 8;
        let compression = std::str::from_utf8(&head[name_start..name_end])
            .map_err(|_| "the chunk's compression name is not UTF-8".to_string())?
            .to_string();
        let compressed_size = u64_at(name_end);
        let room = len - (head.len() as u64 - RECORD_PREFIX);
        if compressed_size > room {
            return Err(format!(
                "chunk claims {compressed_size} compressed bytes, but only {room} remain in \
                 its record"
            ));
        }
        Ok(ChunkHeader {
            prefix: head,
            compression,
            uncompressed_size,
            uncompressed_crc,
            compressed_size,
        })
    }
}

/// How a chunk's records are read.
enum Source {
    /// Compressed: through the `mcap` crate's linear reader.
    Compressed(Box<LinearReader>),
    /// Uncompressed: read and checked here ([`super::plain`]); the CRC stored, and the
    /// records' length (`compressed_size`).
    Plain { crc: u32, records: u64 },
}

/// A chunk being read: first read and staged, then delivered.
pub(super) struct ChunkRead {
    source: Source,
    /// Offset of the chunk record.
    start: u64,
    /// Bytes of the chunk record not yet read from the file.
    left: u64,
    /// The records read so far, each as opcode, `u64` length and body (the layout of a
    /// chunk's records; a compressed chunk's keep only schemas, channels and messages): none
    /// is handed on before the chunk is whole.
    staged: Vec<u8>,
    /// Once the chunk is whole: where the next staged record starts.
    delivering: Option<usize>,
}

/// What one step of a chunk did.
pub(super) enum ChunkStep {
    /// Read on (or handed a record on); call again.
    More,
    /// Every record was handed on: the chunk is done.
    Done,
}

impl ChunkRead {
    /// Checks the header of the chunk record at `start` (`len` bytes after its prefix)
    /// against the limits (`max_record`: `McapReaderOptions::max_record_bytes`, `ratio`:
    /// `McapReaderOptions::max_compression_ratio`), and sets up its reader.
    pub(super) fn new(
        path: &Path,
        start: u64,
        len: u64,
        header: ChunkHeader,
        (max_record, ratio): (usize, u32),
    ) -> Result<ChunkRead, IoError> {
        let max_record = max_record as u64;
        if len > max_record {
            return Err(IoError::unsupported(
                path,
                format!(
                    "chunk at byte {start} has {len} bytes, over the limit of {max_record} \
                     (McapReaderOptions::max_record_bytes)"
                ),
            ));
        }
        let left = len + RECORD_PREFIX - header.prefix.len() as u64;
        if header.compression.is_empty() {
            let chunk = ChunkRead {
                source: Source::Plain {
                    crc: header.uncompressed_crc,
                    records: header.compressed_size,
                },
                start,
                left,
                staged: Vec::new(),
                delivering: None,
            };
            return Ok(chunk);
        }
        let by_ratio = header.compressed_size.saturating_mul(u64::from(ratio));
        let limit = by_ratio.min(max_record);
        if header.uncompressed_size > limit {
            return Err(IoError::unsupported(
                path,
                format!(
                    "chunk at byte {start} claims {} uncompressed bytes from {} `{}` \
                     bytes, over the limit of {limit} bytes (the smaller of {ratio}:1 \
                     McapReaderOptions::max_compression_ratio and {max_record} \
                     McapReaderOptions::max_record_bytes): a decompression bomb or a \
                     corrupt size",
                    header.uncompressed_size, header.compressed_size, header.compression,
                ),
            ));
        }
        // No record of the chunk may claim more than the chunk holds; the chunk record itself
        // (compressed) must pass the limit too.
        let limit = header.uncompressed_size.max(len).min(max_record);
        let limit = usize::try_from(limit).unwrap_or(usize::MAX);
        let mut reader = LinearReader::new_with_options(
            LinearReaderOptions::default()
                .with_skip_start_magic(true)
                .with_skip_end_magic(true)
                .with_validate_chunk_crcs(true)
                .with_record_length_limit(limit),
        );
        let head = header.prefix.len();
        reader.insert(head).copy_from_slice(&header.prefix);
        reader.notify_read(head);
        Ok(ChunkRead {
            source: Source::Compressed(Box::new(reader)),
            start,
            left,
            staged: Vec::new(),
            delivering: None,
        })
    }

    /// One step: reads on until the next record is staged (or the chunk is whole), or hands
    /// the next staged record to `messages`.
    pub(super) fn step(
        &mut self,
        path: &Path,
        file: &mut BufReader<File>,
        messages: &mut Messages,
        max_record: usize,
    ) -> Result<ChunkStep, IoError> {
        if let Some(pos) = self.delivering {
            return Ok(self.deliver(pos, messages));
        }
        let start = self.start;
        let reader = match &mut self.source {
            Source::Compressed(reader) => reader,
            &mut Source::Plain { crc, records } => {
                self.read_plain(path, file, crc, records)?;
                messages.summary.chunks += 1;
                self.delivering = Some(0);
                return Ok(ChunkStep::More);
            }
        };
        loop {
            match reader.next_event() {
                None => {
                    messages.summary.chunks += 1;
                    self.delivering = Some(0);
                    return Ok(ChunkStep::More);
                }
                Some(Err(e)) => return Err(chunk_error(path, start, max_record, &e)),
                Some(Ok(LinearReadEvent::ReadRequest(n))) => {
                    if self.left == 0 {
                        // The whole chunk record is in: say so. The reader then ends cleanly
                        // only if the chunk's own lengths agree with the record's.
                        reader.notify_read(0);
                        continue;
                    }
                    let want = usize::try_from(self.left).map_or(n, |left| n.clamp(1, left));
                    let dst = reader.insert(want);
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
                    reader.notify_read(got);
                    self.left -= got as u64;
                }
                Some(Ok(LinearReadEvent::Record { opcode, data })) => {
                    if matches!(opcode, op::SCHEMA | op::CHANNEL | op::MESSAGE) {
                        check_record(opcode, data)
                            .map_err(|msg| IoError::corrupt(path, start, msg))?;
                        self.staged.push(opcode);
                        self.staged
                            .extend_from_slice(&(data.len() as u64).to_le_bytes());
                        self.staged.extend_from_slice(data);
                    }
                    return Ok(ChunkStep::More);
                }
            }
        }
    }

    /// Reads the `records` bytes of an uncompressed chunk into the staging buffer (they are
    /// already in the staged layout) and checks them and the CRC, then moves past the
    /// chunk's padding.
    fn read_plain(
        &mut self,
        path: &Path,
        file: &mut BufReader<File>,
        crc: u32,
        records: u64,
    ) -> Result<(), IoError> {
        let start = self.start;
        // `records` fits in the chunk record (checked on parsing), which fits in the file and
        // in max_record_bytes (checked by the container): bytes the file has.
        let n = usize::try_from(records)
            .map_err(|_| IoError::unsupported(path, format!("chunk at byte {start} too large")))?;
        self.staged.resize(n, 0);
        file.read_exact(&mut self.staged).map_err(|e| {
            if e.kind() == std::io::ErrorKind::UnexpectedEof {
                IoError::corrupt(
                    path,
                    start,
                    "the file ended inside this chunk (did it shrink?)",
                )
            } else {
                IoError::io(path, e)
            }
        })?;
        let padding = self.left - records;
        file.seek_relative(padding as i64)
            .map_err(|e| IoError::io(path, e))?;
        self.left = 0;
        plain::check_records(&self.staged, crc, |opcode, body| {
            if matches!(opcode, op::SCHEMA | op::CHANNEL | op::MESSAGE) {
                check_record(opcode, body)
            } else {
                Ok(())
            }
        })
        .map_err(|msg| IoError::corrupt(path, start, format!("bad uncompressed chunk: {msg}")))
    }

    /// Hands the staged record at `pos` to `messages`.
    fn deliver(&mut self, pos: usize, messages: &mut Messages) -> ChunkStep {
        let Some(&opcode) = self.staged.get(pos) else {
            return ChunkStep::Done;
        };
        let mut len = [0u8; 8];
        len.copy_from_slice(&self.staged[pos + 1..pos + 9]);
        // Staged above from a slice's length: it fits.
        let len = u64::from_le_bytes(len) as usize;
        let body = &self.staged[pos + 9..pos + 9 + len];
        // Checked when staged, so it cannot fail here; were it to, the error is queued in
        // order and the chunk goes on (its records are whole).
        if let Err(e) = messages.record(opcode, body, self.start, true) {
            messages.pending.push_back(Err(e));
        }
        self.delivering = Some(pos + 9 + len);
        ChunkStep::More
    }
}

/// Checks a record of a chunk as [`Messages::record`] will parse it, so that a chunk is
/// rejected whole before any of its records is handed on. `Err`: what is wrong.
fn check_record(opcode: u8, data: &[u8]) -> Result<(), String> {
    let what = match opcode {
        op::SCHEMA => "schema",
        op::CHANNEL => "channel",
        _ => "message",
    };
    let bad = |msg: String| format!("bad {what} record in this chunk: {msg}");
    lengths::check(opcode, data).map_err(bad)?;
    // Messages parse once their fixed fields are there (checked above); schemas and channels
    // can still fail (UTF-8, duplicate keys): they are small, so parse them now too.
    if opcode != op::MESSAGE {
        mcap::parse_record(opcode, data).map_err(|e| bad(chain(&e)))?;
    }
    Ok(())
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
                "chunk at byte {start}: {e}: corrupt, or over the chunk's limit (its claimed \
                 uncompressed size, at most {limit} bytes, McapReaderOptions::max_record_bytes)"
            ),
        ),
        e => IoError::corrupt(path, start, format!("bad chunk: {}", chain(e))),
    }
}
