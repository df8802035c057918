//! The KITTI odometry layout: Velodyne `.bin` scans, `poses.txt`, `times.txt`, `calib.txt`,
//! and whole sequence folders ([`KittiSequenceWriter`], [`KittiSequence`]).
//!
//! * A `.bin` scan is a flat array of little-endian `f32` `x y z intensity`, 16 bytes a point,
//!   in the sensor frame, metres.
//! * A line of `poses.txt` is the 3×4 matrix `[R | t]` of one pose, row-major, 12 numbers
//!   separated by spaces. Here it is `W_T_L`: the pose of the sensor frame in the world frame
//!   (KITTI's own ground truth gives the left camera in the first camera frame; the layout is
//!   the same).
//! * A line of `times.txt` is one time stamp in seconds.
//!
//! Numbers are written in the shortest form that parses back to the same `f64`.

mod calib;
mod sequence;

pub use calib::KittiCalib;
pub use sequence::{KittiSequence, KittiSequenceWriter};

use super::text::{data_lines, fmt_f64, parse_numbers, read_text};
use super::IoError;
use nalgebra::{Isometry3, Matrix3, Translation3, Vector3};
use std::io::Write;
use std::path::Path;

/// Bytes of one point in a `.bin` scan: four little-endian `f32`.
pub const POINT_BYTES: usize = 16;

/// Largest ‖RᵀR − I‖_F accepted in `poses.txt`. KITTI files print about 7 significant
/// digits (residual ~1e-6); a larger deviation means the line is not a rotation at all, and
/// it is rejected rather than silently projected.
pub const ROTATION_TOLERANCE: f64 = 1e-2;

/// Writes `points` as a KITTI Velodyne scan.
///
/// The bytes go to `<path>.partial` first, which is then renamed to `path`, so that a crash
/// never leaves a half-written scan under the final name.
pub fn write_velodyne_bin(path: &Path, points: &[[f32; 4]]) -> Result<(), IoError> {
    let mut bytes = Vec::with_capacity(points.len() * POINT_BYTES);
    for p in points {
        for v in p {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
    }
    let mut partial = path.as_os_str().to_owned();
    partial.push(".partial");
    let partial = Path::new(&partial);
    let mut file = std::fs::File::create(partial).map_err(|e| IoError::io(partial, e))?;
    file.write_all(&bytes)
        .and_then(|()| file.flush())
        .map_err(|e| IoError::io(partial, e))?;
    drop(file);
    std::fs::rename(partial, path).map_err(|e| IoError::io(path, e))
}

/// Reads a KITTI Velodyne scan. Fails with [`IoError::Truncated`] (and the byte length) when
/// the file size is not a multiple of 16.
pub fn read_velodyne_bin(path: &Path) -> Result<Vec<[f32; 4]>, IoError> {
    let bytes = std::fs::read(path).map_err(|e| IoError::io(path, e))?;
    if bytes.len() % POINT_BYTES != 0 {
        return Err(IoError::Truncated {
            path: path.to_path_buf(),
            len: bytes.len() as u64,
            record_size: POINT_BYTES,
        });
    }
    Ok(bytes
        .chunks_exact(POINT_BYTES)
        .map(|c| {
            let f = |i: usize| f32::from_le_bytes([c[i], c[i + 1], c[i + 2], c[i + 3]]);
            [f(0), f(4), f(8), f(12)]
        })
        .collect())
}

/// One `poses.txt` line (no newline): the 12 entries of `[R | t]`, row-major.
pub fn format_kitti_pose(pose: &Isometry3<f64>) -> String {
    let m = pose.to_homogeneous();
    let mut fields = Vec::with_capacity(12);
    for r in 0..3 {
        for c in 0..4 {
            fields.push(fmt_f64(m[(r, c)]));
        }
    }
    fields.join(" ")
}

/// Reads a `poses.txt`: one pose a line, blank lines skipped.
///
/// Each rotation is replaced by the nearest proper rotation
/// ([`lidarpose_core::so3::nearest_rotation_f64`]); lines with other than 12 numbers, with
/// non-finite numbers, or whose `R` is no rotation (a reflection, or further than
/// [`ROTATION_TOLERANCE`] from orthonormal) are errors with their line number.
pub fn read_kitti_poses(path: &Path) -> Result<Vec<Isometry3<f64>>, IoError> {
    let text = read_text(path)?;
    data_lines(&text, false)
        .map(|(n, line)| {
            let v = parse_numbers(path, n, line, Some(12))?;
            pose_from_rows(&v).map_err(|msg| IoError::malformed(path, n, msg))
        })
        .collect()
}

/// The pose of the 12 row-major entries of `[R | t]`.
fn pose_from_rows(v: &[f64]) -> Result<Isometry3<f64>, String> {
    let m = Matrix3::new(v[0], v[1], v[2], v[4], v[5], v[6], v[8], v[9], v[10]);
    let t = Vector3::new(v[3], v[7], v[11]);
    let residual = (m.transpose() * m - Matrix3::identity()).norm();
    if residual > ROTATION_TOLERANCE {
        return Err(format!(
            "R is not a rotation: |RᵀR − I| = {residual:.3e} > {ROTATION_TOLERANCE:e}"
        ));
    }
    if m.determinant() <= 0.0 {
        return Err("R is a reflection (det R ≤ 0), not a rotation".to_string());
    }
    let q = lidarpose_core::so3::nearest_rotation_f64(&m)
        .map_err(|e| format!("R has no nearest rotation: {e:?}"))?;
    Ok(Isometry3::from_parts(Translation3::from(t), q))
}

/// Reads a `times.txt`: one time stamp (seconds) a line, blank lines skipped; a line with
/// other than one finite number is an error with its line number.
pub fn read_times(path: &Path) -> Result<Vec<f64>, IoError> {
    let text = read_text(path)?;
    data_lines(&text, false)
        .map(|(n, line)| Ok(parse_numbers(path, n, line, Some(1))?[0]))
        .collect()
}
