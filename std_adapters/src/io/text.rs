//! Shared helpers of the text formats: round-trip number formatting, line parsing with line
//! numbers, and line-flushed output files.

use super::IoError;
use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// `x` in the shortest decimal form that parses back to the same `f64` bits.
///
/// Plain notation for magnitudes in [1e-4, 1e15) (and zero), scientific (`1.5e-7`) otherwise,
/// so that neither tiny nor huge values print hundreds of digits. Non-finite values print as
/// `NaN`, `inf`, `-inf`; the writers of this module reject them before they get here.
pub(crate) fn fmt_f64(x: f64) -> String {
    let a = x.abs();
    if a == 0.0 || !a.is_finite() || (1e-4..1e15).contains(&a) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

/// The whole file as UTF-8 text.
pub(crate) fn read_text(path: &Path) -> Result<String, IoError> {
    let bytes = std::fs::read(path).map_err(|e| IoError::io(path, e))?;
    String::from_utf8(bytes).map_err(|e| {
        // Report the line of the first invalid byte.
        let good = e.utf8_error().valid_up_to();
        let line = 1 + e.as_bytes()[..good].iter().filter(|&&b| b == b'\n').count();
        IoError::malformed(path, line, "not valid UTF-8 text")
    })
}

/// The non-blank lines of `text` with their 1-based line numbers, trimmed. With
/// `skip_comments`, lines whose first non-blank character is `#` are skipped too.
pub(crate) fn data_lines(text: &str, skip_comments: bool) -> impl Iterator<Item = (usize, &str)> {
    text.lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(move |(_, l)| !(l.is_empty() || (skip_comments && l.starts_with('#'))))
}

/// The whitespace-separated fields of `line` as finite `f64`, exactly `expected` of them when
/// given. Errors name the file, the line and the offending field.
pub(crate) fn parse_numbers(
    path: &Path,
    line_no: usize,
    line: &str,
    expected: Option<usize>,
) -> Result<Vec<f64>, IoError> {
    let mut out = Vec::with_capacity(expected.unwrap_or(8));
    for (i, field) in line.split_whitespace().enumerate() {
        let v: f64 = field.parse().map_err(|_| {
            IoError::malformed(
                path,
                line_no,
                format!("field {}: `{field}` is not a number", i + 1),
            )
        })?;
        if !v.is_finite() {
            return Err(IoError::malformed(
                path,
                line_no,
                format!("field {}: `{field}` is not finite", i + 1),
            ));
        }
        out.push(v);
    }
    if let Some(n) = expected {
        if out.len() != n {
            return Err(IoError::malformed(
                path,
                line_no,
                format!("expected {n} numbers, found {}", out.len()),
            ));
        }
    }
    Ok(out)
}

/// An output text file that hands every line to the operating system as soon as it is
/// written, so that a crash of the process leaves every completed line in the file.
pub(crate) struct LineFile {
    path: PathBuf,
    out: BufWriter<File>,
}

impl LineFile {
    /// Creates `path`; fails if it exists already (`create_new`), or truncates it
    /// (`create_new == false`).
    pub(crate) fn create(path: &Path, create_new: bool) -> Result<Self, IoError> {
        let mut opts = OpenOptions::new();
        opts.write(true);
        if create_new {
            opts.create_new(true);
        } else {
            opts.create(true).truncate(true);
        }
        let file = opts.open(path).map_err(|e| IoError::io(path, e))?;
        Ok(LineFile {
            path: path.to_path_buf(),
            out: BufWriter::new(file),
        })
    }

    /// Writes `line` and a `\n`, then flushes.
    pub(crate) fn write_line(&mut self, line: &str) -> Result<(), IoError> {
        self.out
            .write_all(line.as_bytes())
            .and_then(|()| self.out.write_all(b"\n"))
            .and_then(|()| self.out.flush())
            .map_err(|e| IoError::io(&self.path, e))
    }

    /// Flushes and closes the file, reporting any error of the last write.
    pub(crate) fn finish(self) -> Result<(), IoError> {
        let path = self.path;
        let file = self
            .out
            .into_inner()
            .map_err(|e| IoError::io(&path, e.into_error()))?;
        file.sync_all().map_err(|e| IoError::io(&path, e))
    }
}

/// `Ok` when every value is finite, else [`IoError::InvalidData`] naming `what`.
pub(crate) fn check_finite(
    what: &str,
    values: impl IntoIterator<Item = f64>,
) -> Result<(), IoError> {
    if values.into_iter().all(f64::is_finite) {
        Ok(())
    } else {
        Err(IoError::InvalidData(format!("{what} is not finite")))
    }
}

/// Every entry of `pose` (rotation quaternion and translation) as an iterator, for
/// [`check_finite`].
pub(crate) fn pose_values(pose: &nalgebra::Isometry3<f64>) -> impl Iterator<Item = f64> + '_ {
    pose.rotation
        .coords
        .iter()
        .chain(pose.translation.vector.iter())
        .copied()
}
