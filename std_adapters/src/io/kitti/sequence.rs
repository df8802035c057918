//! A KITTI odometry sequence folder:
//!
//! ```text
//! dir/calib.txt
//! dir/times.txt            one time stamp (s) a frame
//! dir/poses.txt            one W_T_L pose a frame (optional when reading)
//! dir/velodyne/000000.bin  one scan a frame, numbered from 0
//! ```

use super::{read_kitti_poses, read_times, read_velodyne_bin, write_velodyne_bin, KittiCalib};
use crate::io::text::{check_finite, fmt_f64, pose_values, LineFile};
use crate::io::IoError;
use nalgebra::Isometry3;
use std::path::{Path, PathBuf};

/// Writes a sequence folder frame by frame.
///
/// Each [`push`](Self::push) writes the scan (atomically, see [`write_velodyne_bin`]) and then
/// appends and flushes one line to `times.txt` and to `poses.txt`, so a crash leaves every
/// completed frame readable. A crash inside `push` can leave one scan without its lines,
/// which [`KittiSequence::open`] reports as a count mismatch.
pub struct KittiSequenceWriter {
    velodyne: PathBuf,
    times: LineFile,
    poses: LineFile,
    frames: usize,
}

impl KittiSequenceWriter {
    /// Creates `dir` (and parents) and `dir/velodyne/`, and writes `dir/calib.txt`.
    ///
    /// Refuses (before writing anything) to write into a folder that already holds
    /// `calib.txt`, `times.txt`, `poses.txt` or a non-empty `velodyne/`.
    pub fn create(dir: &Path, calib: &KittiCalib) -> Result<Self, IoError> {
        let velodyne = dir.join("velodyne");
        for name in ["calib.txt", "times.txt", "poses.txt"] {
            let p = dir.join(name);
            if p.exists() {
                return Err(IoError::inconsistent(&p, "exists already; not overwritten"));
            }
        }
        std::fs::create_dir_all(&velodyne).map_err(|e| IoError::io(&velodyne, e))?;
        let mut entries = std::fs::read_dir(&velodyne).map_err(|e| IoError::io(&velodyne, e))?;
        if entries.next().is_some() {
            return Err(IoError::inconsistent(
                &velodyne,
                "is not empty; not overwritten",
            ));
        }
        calib.write(&dir.join("calib.txt"))?;
        Ok(KittiSequenceWriter {
            velodyne,
            times: LineFile::create(&dir.join("times.txt"), true)?,
            poses: LineFile::create(&dir.join("poses.txt"), true)?,
            frames: 0,
        })
    }

    /// Writes frame [`frames()`](Self::frames): `velodyne/NNNNNN.bin` (6 digits, more past
    /// 999999), one line of `times.txt` and one of `poses.txt`.
    ///
    /// A non-finite time or pose is rejected with [`IoError::InvalidData`] before anything is
    /// written. Points are written as they are (NaN included).
    pub fn push(
        &mut self,
        t_s: f64,
        points: &[[f32; 4]],
        pose: &Isometry3<f64>,
    ) -> Result<(), IoError> {
        check_finite("time stamp", [t_s])?;
        check_finite("pose", pose_values(pose))?;
        let bin = self.velodyne.join(format!("{:06}.bin", self.frames));
        write_velodyne_bin(&bin, points)?;
        self.times.write_line(&fmt_f64(t_s))?;
        self.poses.write_line(&super::format_kitti_pose(pose))?;
        self.frames += 1;
        Ok(())
    }

    /// Number of frames written so far.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Closes the text files (with `fsync`) and returns the number of frames written.
    pub fn finish(self) -> Result<usize, IoError> {
        self.times.finish()?;
        self.poses.finish()?;
        Ok(self.frames)
    }
}

/// A sequence folder opened for reading; scans are read on demand with [`scan`](Self::scan).
#[derive(Debug, Clone)]
pub struct KittiSequence {
    /// The sequence folder.
    pub dir: PathBuf,
    /// One time stamp (s) a frame, from `times.txt`.
    pub times: Vec<f64>,
    /// One `W_T_L` a frame, from `poses.txt`, when that file exists.
    pub poses: Option<Vec<Isometry3<f64>>>,
    /// `calib.txt`, when that file exists.
    pub calib: Option<KittiCalib>,
    /// The scan files in frame order.
    bins: Vec<PathBuf>,
}

impl KittiSequence {
    /// Opens `dir`: reads `times.txt` (required), `poses.txt` and `calib.txt` (optional) and
    /// lists `velodyne/`.
    ///
    /// Fails with [`IoError::Inconsistent`] unless the scans are numbered `0..n` without gaps
    /// or duplicates (`*.bin` files with a non-numeric name count as errors; other files such
    /// as `*.partial` leftovers are ignored) and `times.txt` and `poses.txt` have `n` lines.
    pub fn open(dir: &Path) -> Result<Self, IoError> {
        let bins = list_bins(&dir.join("velodyne"))?;
        let times_path = dir.join("times.txt");
        let times = read_times(&times_path)?;
        if times.len() != bins.len() {
            return Err(IoError::inconsistent(
                &times_path,
                format!("{} time stamps for {} scans", times.len(), bins.len()),
            ));
        }
        let poses_path = dir.join("poses.txt");
        let poses = if poses_path.exists() {
            let poses = read_kitti_poses(&poses_path)?;
            if poses.len() != bins.len() {
                return Err(IoError::inconsistent(
                    &poses_path,
                    format!("{} poses for {} scans", poses.len(), bins.len()),
                ));
            }
            Some(poses)
        } else {
            None
        };
        let calib_path = dir.join("calib.txt");
        let calib = if calib_path.exists() {
            Some(KittiCalib::read(&calib_path)?)
        } else {
            None
        };
        Ok(KittiSequence {
            dir: dir.to_path_buf(),
            times,
            poses,
            calib,
            bins,
        })
    }

    /// Number of frames.
    pub fn len(&self) -> usize {
        self.bins.len()
    }

    /// Whether the sequence has no frames.
    pub fn is_empty(&self) -> bool {
        self.bins.is_empty()
    }

    /// The path of scan `i`, if `i < len()`.
    pub fn scan_path(&self, i: usize) -> Option<&Path> {
        self.bins.get(i).map(PathBuf::as_path)
    }

    /// Reads scan `i`; [`IoError::InvalidData`] when `i >= len()`.
    pub fn scan(&self, i: usize) -> Result<Vec<[f32; 4]>, IoError> {
        let path = self.scan_path(i).ok_or_else(|| {
            IoError::InvalidData(format!("scan {i} out of range: {} scans", self.len()))
        })?;
        read_velodyne_bin(path)
    }
}

/// The `*.bin` files of `velodyne` in frame order, checked to be numbered `0..n`.
fn list_bins(velodyne: &Path) -> Result<Vec<PathBuf>, IoError> {
    let mut numbered: Vec<(usize, PathBuf)> = Vec::new();
    for entry in std::fs::read_dir(velodyne).map_err(|e| IoError::io(velodyne, e))? {
        let path = entry.map_err(|e| IoError::io(velodyne, e))?.path();
        if path.extension().is_none_or(|e| e != "bin") {
            continue;
        }
        let index = path
            .file_stem()
            .and_then(|s| s.to_str())
            .filter(|s| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit()))
            .and_then(|s| s.parse::<usize>().ok())
            .ok_or_else(|| IoError::inconsistent(&path, "scan name is not a frame number"))?;
        numbered.push((index, path));
    }
    numbered.sort();
    for (expected, (index, path)) in numbered.iter().enumerate() {
        if *index != expected {
            let msg = if *index < expected {
                format!("frame {index} twice")
            } else {
                format!("frame {expected} missing")
            };
            return Err(IoError::inconsistent(path, msg));
        }
    }
    Ok(numbered.into_iter().map(|(_, p)| p).collect())
}
