//! [`IoError`]: every way a file driver of [`crate::io`] can fail.
//!
//! Each variant says where the problem is (file, line, byte offset) and what was wrong, so
//! that a bad file is never read as silently shorter or different data.

use std::fmt::Display;
use std::path::{Path, PathBuf};

/// An error of the file drivers in [`crate::io`].
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    /// An operating-system I/O error on `path` (open, create, read, write, flush, rename).
    #[error("{}: {source}", path.display())]
    Io {
        /// The file or folder that the operation was on.
        path: PathBuf,
        /// The underlying error.
        #[source]
        source: std::io::Error,
    },

    /// A line of a text file that does not have the expected form.
    #[error("{}:{line}: {msg}", path.display())]
    Malformed {
        /// The text file.
        path: PathBuf,
        /// 1-based line number.
        line: usize,
        /// What was wrong with the line.
        msg: String,
    },

    /// A binary file whose length is not a whole number of records (a truncated write).
    #[error(
        "{}: truncated: {len} bytes is not a multiple of the {record_size}-byte record",
        path.display()
    )]
    Truncated {
        /// The binary file.
        path: PathBuf,
        /// Its length in bytes.
        len: u64,
        /// The size of one record in bytes.
        record_size: usize,
    },

    /// A folder (e.g. a KITTI sequence) whose files do not agree with each other.
    #[error("{}: {msg}", path.display())]
    Inconsistent {
        /// The folder or file.
        path: PathBuf,
        /// What disagrees.
        msg: String,
    },

    /// An error of the `mcap` crate (reading or writing an MCAP container).
    #[error("MCAP{}: {source}", at_path(path.as_deref()))]
    Mcap {
        /// The MCAP file, where known.
        path: Option<PathBuf>,
        /// The underlying error.
        #[source]
        source: mcap::McapError,
    },

    /// A CDR-encoded ROS 2 message that cannot be decoded.
    #[error("CDR {msg_type} at byte {offset}: {msg}")]
    Cdr {
        /// The ROS 2 message type being decoded, e.g. `sensor_msgs/msg/PointCloud2`.
        msg_type: &'static str,
        /// Byte offset into the serialized message (the 4-byte encapsulation header included).
        offset: usize,
        /// What was wrong.
        msg: String,
    },

    /// A binary or structured file (PCD, PLY, MCAP, ...) that is corrupt or truncated at a
    /// known byte offset. Readers that stream deliver everything valid before it first.
    #[error("{}: at byte {offset}: {msg}", path.display())]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// Byte offset of the first invalid or missing byte.
        offset: u64,
        /// What was wrong.
        msg: String,
    },

    /// A file format or variant this reader does not read (with what it found).
    #[error("{}: unsupported: {msg}", path.display())]
    Unsupported {
        /// The file.
        path: PathBuf,
        /// What is not supported.
        msg: String,
    },

    /// A value that cannot be written in the target format (a non-finite pose, a time stamp
    /// out of range, a key with a separator in it, ...), or a point layout that cannot be read.
    #[error("invalid data: {0}")]
    InvalidData(String),
}

impl From<mcap::McapError> for IoError {
    fn from(source: mcap::McapError) -> Self {
        IoError::Mcap { path: None, source }
    }
}

impl IoError {
    /// An [`IoError::Io`] on `path`.
    pub fn io(path: &Path, source: std::io::Error) -> Self {
        IoError::Io {
            path: path.to_path_buf(),
            source,
        }
    }

    /// An [`IoError::Malformed`] at `path:line`.
    pub fn malformed(path: &Path, line: usize, msg: impl Display) -> Self {
        IoError::Malformed {
            path: path.to_path_buf(),
            line,
            msg: msg.to_string(),
        }
    }

    /// An [`IoError::Inconsistent`] about `path`.
    pub fn inconsistent(path: &Path, msg: impl Display) -> Self {
        IoError::Inconsistent {
            path: path.to_path_buf(),
            msg: msg.to_string(),
        }
    }

    /// An [`IoError::Corrupt`] in `path` at byte `offset`.
    pub fn corrupt(path: &Path, offset: u64, msg: impl Display) -> Self {
        IoError::Corrupt {
            path: path.to_path_buf(),
            offset,
            msg: msg.to_string(),
        }
    }

    /// An [`IoError::Unsupported`] about `path`.
    pub fn unsupported(path: &Path, msg: impl Display) -> Self {
        IoError::Unsupported {
            path: path.to_path_buf(),
            msg: msg.to_string(),
        }
    }

    /// An [`IoError::Mcap`] on `path`.
    pub fn mcap(path: &Path, source: mcap::McapError) -> Self {
        IoError::Mcap {
            path: Some(path.to_path_buf()),
            source,
        }
    }
}

/// `" (path)"`, or nothing when the path is unknown.
fn at_path(path: Option<&Path>) -> String {
    path.map(|p| format!(" ({})", p.display()))
        .unwrap_or_default()
}
