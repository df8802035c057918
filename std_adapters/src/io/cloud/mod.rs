//! Point-cloud files: PCD, PLY, KITTI .bin and CSV/XYZ, read and written. [`Cloud`] is the
//! in-memory form every reader returns, MCAP's included.

/// A point cloud as read from a file or a message.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Cloud {
    /// `x y z intensity` per point, sensor frame, metres. Intensity is 0 when the source has
    /// none. Invalid points (NaN) are kept, as the source had them: the engine drops and
    /// counts them.
    pub points: Vec<[f32; 4]>,
    /// Whether the source had an intensity field.
    pub has_intensity: bool,
    /// Organized clouds: points per row (`width · height == points.len()`); unorganized:
    /// `width == points.len()`, `height == 1`.
    pub width: u32,
    /// Rows (1 for an unorganized cloud).
    pub height: u32,
}

impl Cloud {
    /// An unorganized cloud.
    pub fn unorganized(points: Vec<[f32; 4]>, has_intensity: bool) -> Cloud {
        let width = u32::try_from(points.len()).unwrap_or(u32::MAX);
        Cloud {
            points,
            has_intensity,
            width,
            height: 1,
        }
    }

    /// The `x y z` of every point.
    pub fn xyz(&self) -> Vec<[f32; 3]> {
        self.points.iter().map(|p| [p[0], p[1], p[2]]).collect()
    }

    /// Points held.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether it holds no point.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
}

pub mod csv;
pub mod pcd;
pub mod ply;

pub use self::csv::read_csv;
pub use self::pcd::{decode_pcd, encode_pcd, read_pcd, write_pcd, PcdEncoding};
pub use self::ply::{decode_ply, encode_ply, read_ply, write_ply, PlyEncoding};

use super::kitti::{read_velodyne_bin, write_velodyne_bin};
use super::IoError;
use std::io::Write;
use std::path::Path;

/// The path that errors of the in-memory decoders ([`decode_pcd`], [`decode_ply`]) name.
pub const MEMORY_PATH: &str = "<memory>";

impl Cloud {
    /// Whether `width · height == points.len()`, the shape every writer requires.
    pub fn is_consistent(&self) -> bool {
        (self.width as u64).checked_mul(self.height as u64) == Some(self.points.len() as u64)
    }
}

/// A point-cloud file format, as chosen by [`CloudFormat::from_path`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum CloudFormat {
    /// Point Cloud Library `.pcd` (ascii, binary, binary_compressed).
    Pcd,
    /// Polygon File Format `.ply` (ascii, binary little- and big-endian); the `vertex` element.
    Ply,
    /// KITTI Velodyne `.bin`: little-endian `f32` `x y z intensity`.
    KittiBin,
    /// Comma- or whitespace-separated text: `.csv`, `.xyz`, `.txt`.
    Csv,
}

impl CloudFormat {
    /// The format of `path` by its extension (ASCII case ignored): `.pcd`, `.ply`, `.bin`,
    /// `.csv` / `.xyz` / `.txt`; `None` for any other or no extension.
    pub fn from_path(path: &Path) -> Option<CloudFormat> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "pcd" => Some(CloudFormat::Pcd),
            "ply" => Some(CloudFormat::Ply),
            "bin" => Some(CloudFormat::KittiBin),
            "csv" | "xyz" | "txt" => Some(CloudFormat::Csv),
            _ => None,
        }
    }

    /// [`Self::from_path`], or [`IoError::Unsupported`] naming the extension.
    fn of(path: &Path) -> Result<CloudFormat, IoError> {
        CloudFormat::from_path(path).ok_or_else(|| {
            IoError::unsupported(
                path,
                "unknown point-cloud extension (expected .pcd, .ply, .bin, .csv, .xyz or .txt)",
            )
        })
    }
}

/// Reads a point-cloud file of any [`CloudFormat`], chosen by its extension.
///
/// A KITTI `.bin` reads as an unorganized cloud with intensity. An unknown extension is
/// [`IoError::Unsupported`].
pub fn read_cloud(path: &Path) -> Result<Cloud, IoError> {
    match CloudFormat::of(path)? {
        CloudFormat::Pcd => read_pcd(path),
        CloudFormat::Ply => read_ply(path),
        CloudFormat::KittiBin => Ok(Cloud::unorganized(read_velodyne_bin(path)?, true)),
        CloudFormat::Csv => read_csv(path),
    }
}

/// Writes `cloud` in the format its extension names: PCD binary, PLY binary little-endian or
/// KITTI `.bin` (which keeps neither `width`/`height` nor `has_intensity`: it always has an
/// intensity column). CSV/XYZ is not written ([`IoError::Unsupported`]); nor is an unknown
/// extension.
pub fn write_cloud(path: &Path, cloud: &Cloud) -> Result<(), IoError> {
    match CloudFormat::of(path)? {
        CloudFormat::Pcd => write_pcd(path, cloud, PcdEncoding::Binary),
        CloudFormat::Ply => write_ply(path, cloud, PlyEncoding::BinaryLittleEndian),
        CloudFormat::KittiBin => write_velodyne_bin(path, &cloud.points),
        CloudFormat::Csv => Err(IoError::unsupported(
            path,
            "CSV/XYZ clouds are read only; write .pcd, .ply or .bin",
        )),
    }
}

/// Writes `bytes` to `<path>.partial`, then renames it to `path`, so that a crash never
/// leaves a half-written cloud under the final name (as [`write_velodyne_bin`] does).
pub(crate) fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), IoError> {
    let mut partial = path.as_os_str().to_owned();
    partial.push(".partial");
    let partial = Path::new(&partial);
    let mut file = std::fs::File::create(partial).map_err(|e| IoError::io(partial, e))?;
    file.write_all(bytes)
        .and_then(|()| file.flush())
        .map_err(|e| IoError::io(partial, e))?;
    drop(file);
    std::fs::rename(partial, path).map_err(|e| IoError::io(path, e))
}

/// `InvalidData` unless `cloud` is consistent ([`Cloud::is_consistent`]).
pub(crate) fn check_shape(cloud: &Cloud) -> Result<(), IoError> {
    if cloud.is_consistent() {
        Ok(())
    } else {
        Err(IoError::InvalidData(format!(
            "cloud of {} points with width {} × height {}",
            cloud.points.len(),
            cloud.width,
            cloud.height
        )))
    }
}

/// Byte offset of the start of 1-based line `line` of `bytes` (the end of `bytes` for a line
/// past its last one), for errors of parsers that report lines only.
pub(crate) fn line_offset(bytes: &[u8], line: usize) -> u64 {
    if line <= 1 {
        return 0;
    }
    bytes
        .iter()
        .enumerate()
        .filter(|&(_, &b)| b == b'\n')
        .nth(line - 2)
        .map_or(bytes.len() as u64, |(k, _)| k as u64 + 1)
}
