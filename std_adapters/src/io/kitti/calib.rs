//! `calib.txt` of a KITTI odometry sequence: lines `Key: v1 v2 ...`.

use crate::io::text::{check_finite, data_lines, fmt_f64, parse_numbers, read_text, LineFile};
use crate::io::IoError;
use std::path::Path;

/// The entries of a `calib.txt` in file order, e.g. `("P0", 12 numbers)`, `("Tr", 12 numbers)`.
///
/// Keys are non-empty, hold no whitespace and no `:`, and appear once; values are finite.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct KittiCalib {
    /// `(key, values)` in file order.
    pub entries: Vec<(String, Vec<f64>)>,
}

impl KittiCalib {
    /// The values of `key`, if present.
    pub fn get(&self, key: &str) -> Option<&[f64]> {
        self.entries
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_slice())
    }

    /// Writes the entries to `path` (created or truncated), one line each. Fails with
    /// [`IoError::InvalidData`], before writing anything, for a bad key, a duplicate key or a
    /// non-finite value.
    pub fn write(&self, path: &Path) -> Result<(), IoError> {
        for (i, (key, values)) in self.entries.iter().enumerate() {
            if key.is_empty() || key.contains(':') || key.contains(char::is_whitespace) {
                return Err(IoError::InvalidData(format!(
                    "calib key `{key}` must be non-empty, without `:` or whitespace"
                )));
            }
            if self.entries[..i].iter().any(|(k, _)| k == key) {
                return Err(IoError::InvalidData(format!("calib key `{key}` twice")));
            }
            check_finite(&format!("calib entry `{key}`"), values.iter().copied())?;
        }
        let mut out = LineFile::create(path, false)?;
        for (key, values) in &self.entries {
            let mut line = format!("{key}:");
            for v in values {
                line.push(' ');
                line.push_str(&fmt_f64(*v));
            }
            out.write_line(&line)?;
        }
        out.finish()
    }

    /// Reads a `calib.txt`. Blank lines are skipped; a line without `Key:`, with a
    /// non-numeric or non-finite value, or repeating a key is an error with its line number.
    pub fn read(path: &Path) -> Result<Self, IoError> {
        let text = read_text(path)?;
        let mut entries: Vec<(String, Vec<f64>)> = Vec::new();
        for (n, line) in data_lines(&text, false) {
            let (key, rest) = line
                .split_once(':')
                .ok_or_else(|| IoError::malformed(path, n, "expected `Key: v1 v2 ...`"))?;
            let key = key.trim();
            if key.is_empty() || key.contains(char::is_whitespace) {
                return Err(IoError::malformed(path, n, format!("bad key `{key}`")));
            }
            if entries.iter().any(|(k, _)| k == key) {
                return Err(IoError::malformed(path, n, format!("key `{key}` twice")));
            }
            let values = parse_numbers(path, n, rest, None)?;
            entries.push((key.to_string(), values));
        }
        Ok(KittiCalib { entries })
    }
}
