//! The length check in front of the `mcap` crate's record parser.
//!
//! `mcap::parse_record` (through binrw) trusts a string's or a map's length prefix: it
//! reserves the claimed size before it finds out that the record is shorter (4 GiB for a
//! 21-byte file). So every record that this reader hands to it (header, schema, channel,
//! message, at top level or in a chunk) is walked here first, field by field, and each
//! length prefix is checked against the bytes that remain in the record (a map's entries
//! against the map's own length) before anything is allocated. The walk allocates nothing.
//! A record that passes holds every byte its lengths claim, so the parser then allocates at
//! most the record's size.

use mcap::records::op;

/// One field of a record, as laid out in the file (little-endian).
#[derive(Clone, Copy)]
enum Field {
    U16,
    U32,
    U64,
    /// `u32` byte length, then UTF-8 bytes.
    Str,
    /// `u32` byte length, then the bytes.
    Bytes,
    /// `u32` byte length of the entries, then `Str` key and `Str` value pairs.
    StrMap,
    /// The rest of the record.
    Rest,
}

use Field::*;

/// The fields of the records this reader parses (the MCAP specification's order). Fields
/// after these (a later version of the format may add some) are left to the parser, which
/// ignores them.
fn layout(opcode: u8) -> Option<&'static [(&'static str, Field)]> {
    Some(match opcode {
        op::HEADER => &[("profile", Str), ("library", Str)],
        op::SCHEMA => &[
            ("id", U16),
            ("name", Str),
            ("encoding", Str),
            ("data", Bytes),
        ],
        op::CHANNEL => &[
            ("id", U16),
            ("schema_id", U16),
            ("topic", Str),
            ("message_encoding", Str),
            ("metadata", StrMap),
        ],
        op::MESSAGE => &[
            ("channel_id", U16),
            ("sequence", U32),
            ("log_time", U64),
            ("publish_time", U64),
            ("data", Rest),
        ],
        _ => return None,
    })
}

/// A cursor over a record's body that never reads past its end.
struct Cursor<'a> {
    body: &'a [u8],
    pos: usize,
}

impl Cursor<'_> {
    fn left(&self) -> usize {
        self.body.len() - self.pos
    }

    /// Moves `n` bytes on, or says what claimed them.
    fn skip(&mut self, n: usize, what: &str) -> Result<(), String> {
        if n > self.left() {
            return Err(format!(
                "{what} needs {n} bytes at byte {} of the record, but only {} remain",
                self.pos,
                self.left()
            ));
        }
        self.pos += n;
        Ok(())
    }

    /// A `u32` length prefix, then the bytes it claims.
    fn prefixed(&mut self, what: &str) -> Result<usize, String> {
        let at = self.pos;
        self.skip(4, what)?;
        let mut len = [0u8; 4];
        len.copy_from_slice(&self.body[at..at + 4]);
        // u32 always fits in usize on the 32- and 64-bit targets this builds for.
        let len = u32::from_le_bytes(len) as usize;
        self.skip(len, &format!("{what} (length prefix {len})"))?;
        Ok(len)
    }
}

/// Checks the length prefixes of a record of `opcode` (`body`: the record without its
/// opcode and length) against its size. `Err`: which field claims more bytes than remain.
/// Records of other opcodes are not parsed by this reader and pass.
pub(super) fn check(opcode: u8, body: &[u8]) -> Result<(), String> {
    let Some(fields) = layout(opcode) else {
        return Ok(());
    };
    let mut c = Cursor { body, pos: 0 };
    for &(name, field) in fields {
        match field {
            U16 => c.skip(2, name)?,
            U32 => c.skip(4, name)?,
            U64 => c.skip(8, name)?,
            Str | Bytes => {
                c.prefixed(name)?;
            }
            StrMap => {
                let start = c.pos;
                let len = c.prefixed(name)?;
                // The entries must lie inside the map's own length.
                let mut entries = Cursor {
                    body: &body[start + 4..start + 4 + len],
                    pos: 0,
                };
                while entries.left() > 0 {
                    entries.prefixed(&format!("{name} key"))?;
                    entries.prefixed(&format!("{name} value"))?;
                }
            }
            Rest => c.pos = body.len(),
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn string(s: &str) -> Vec<u8> {
        let mut v = (s.len() as u32).to_le_bytes().to_vec();
        v.extend_from_slice(s.as_bytes());
        v
    }

    #[test]
    fn whole_records_pass_and_overlong_prefixes_are_named() {
        let header = [string("ros2"), string("lib")].concat();
        assert_eq!(check(op::HEADER, &header), Ok(()));
        let mut bad = header.clone();
        bad[..4].copy_from_slice(&u32::MAX.to_le_bytes());
        let e = check(op::HEADER, &bad).unwrap_err();
        assert!(e.contains("profile") && e.contains("4294967295"), "{e}");
        assert!(check(op::HEADER, &header[..header.len() - 1]).is_err());

        let map = [string("k"), string("v")].concat();
        let mut channel = vec![1, 0, 2, 0];
        channel.extend(string("/t"));
        channel.extend(string("cdr"));
        channel.extend((map.len() as u32).to_le_bytes());
        channel.extend(&map);
        assert_eq!(check(op::CHANNEL, &channel), Ok(()));
        // A map whose entries run past its own length (but not past the record).
        let n = channel.len();
        channel[n - map.len() - 4..n - map.len()].copy_from_slice(&6u32.to_le_bytes());
        channel.extend([0; 16]);
        let e = check(op::CHANNEL, &channel).unwrap_err();
        assert!(e.contains("metadata"), "{e}");

        assert!(check(op::MESSAGE, &[0; 21]).is_err());
        assert_eq!(check(op::MESSAGE, &[0; 22]), Ok(()));
        assert_eq!(check(op::FOOTER, &[]), Ok(()));
    }
}
