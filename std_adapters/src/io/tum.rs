//! The TUM RGB-D trajectory format (as read by evo and the TUM benchmark tools): one pose a
//! line,
//!
//! ```text
//! # timestamp tx ty tz qx qy qz qw
//! 1305031098.6659 1.3563 0.6305 1.6380 0.6132 0.5962 -0.3311 -0.3986
//! ```
//!
//! with the time in seconds, the translation of `W_T_L` in metres and its rotation as a
//! Hamilton quaternion, scalar last. Lines starting with `#` and blank lines are skipped.

use super::text::LineFile;
use super::text::{check_finite, data_lines, fmt_f64, parse_numbers, pose_values, read_text};
use super::{unit_quaternion, IoError};
use nalgebra::{Isometry3, Quaternion, Translation3};
use std::path::Path;

/// One TUM line (no newline): `t tx ty tz qx qy qz qw`, each number in the shortest form that
/// parses back to the same `f64`.
pub fn format_tum_line(t: f64, pose: &Isometry3<f64>) -> String {
    let tr = &pose.translation.vector;
    let q = &pose.rotation.coords; // [x, y, z, w]
    [t, tr.x, tr.y, tr.z, q.x, q.y, q.z, q.w]
        .map(fmt_f64)
        .join(" ")
}

/// Writes a TUM trajectory one pose at a time, flushing each line.
pub struct TumWriter {
    out: LineFile,
}

impl TumWriter {
    /// Creates (or truncates) `path` and writes the `# timestamp tx ty tz qx qy qz qw` header.
    pub fn create(path: &Path) -> Result<Self, IoError> {
        let mut out = LineFile::create(path, false)?;
        out.write_line("# timestamp tx ty tz qx qy qz qw")?;
        Ok(TumWriter { out })
    }

    /// Appends one line and flushes it. A non-finite time or pose is rejected with
    /// [`IoError::InvalidData`] and nothing is written.
    pub fn push(&mut self, t: f64, pose: &Isometry3<f64>) -> Result<(), IoError> {
        check_finite("time stamp", [t])?;
        check_finite("pose", pose_values(pose))?;
        self.out.write_line(&format_tum_line(t, pose))
    }

    /// Closes the file (with `fsync`).
    pub fn finish(self) -> Result<(), IoError> {
        self.out.finish()
    }
}

/// Reads a TUM trajectory: `(t, W_T_L)` for each line, in file order.
///
/// The quaternion is normalized (kept bit for bit when it is unit already). A line without exactly 8 finite numbers, or with a zero
/// quaternion, is an error with its line number.
pub fn read_tum(path: &Path) -> Result<Vec<(f64, Isometry3<f64>)>, IoError> {
    let text = read_text(path)?;
    data_lines(&text, true)
        .map(|(n, line)| {
            let v = parse_numbers(path, n, line, Some(8))?;
            let q = Quaternion::new(v[7], v[4], v[5], v[6]);
            let q = unit_quaternion(q).ok_or_else(|| {
                IoError::malformed(path, n, "zero quaternion cannot be normalized")
            })?;
            let pose = Isometry3::from_parts(Translation3::new(v[1], v[2], v[3]), q);
            Ok((v[0], pose))
        })
        .collect()
}
