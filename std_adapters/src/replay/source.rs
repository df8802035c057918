//! Where a replay's scans come from, one at a time (memory does not grow with the input):
//! an MCAP recording, a KITTI-layout folder, or a folder of point-cloud files.
//!
//! * MCAP: every cloud message (ROS 2 `PointCloud2` or `foxglove.PointCloud`) on the cloud
//!   topic (the first cloud topic met, unless one is named), stamped by its header; poses on
//!   other topics (PoseStamped, TF, PoseInFrame) are collected as ground truth, keyed by
//!   their stamp.
//! * KITTI: `velodyne/NNNNNN.bin`, `times.txt` (seconds), and `poses.txt` as ground truth when
//!   present.
//! * A folder of `.pcd`, `.ply`, `.bin` or `.csv` files, in name order. Stamps come from a
//!   `times.txt` beside them (one line per file, seconds), else from the nominal period (file
//!   names are not read as times: their units cannot be known).

use super::OnBadInput;
use crate::io::cloud::{read_cloud, CloudFormat};
use crate::io::{read_times, IoError, KittiSequence, McapItem, McapReader};
use nalgebra::Isometry3;
use std::path::{Path, PathBuf};

/// One scan of a replay.
#[derive(Clone, Debug)]
pub struct ScanFrame {
    /// Index in the input (0-based, counting the scans of the cloud topic only).
    pub index: usize,
    /// Stamp, ns.
    pub t_ns: u64,
    /// `x y z` in the input's sensor frame, metres (invalid points kept).
    pub points: Vec<[f32; 3]>,
}

/// A ground-truth pose of the input.
#[derive(Clone, Debug, PartialEq)]
pub struct TruthPose {
    /// Stamp, ns.
    pub t_ns: u64,
    /// The pose, in the ground truth's own world frame.
    pub pose: Isometry3<f64>,
}

enum Kind {
    Mcap {
        reader: Box<McapReader>,
        cloud_topic: Option<String>,
        gt_topic: Option<String>,
    },
    Kitti {
        seq: KittiSequence,
        next: usize,
    },
    Files {
        files: Vec<PathBuf>,
        stamps: Vec<u64>,
        next: usize,
    },
}

/// A scan source.
pub struct Source {
    kind: Kind,
    truth: Vec<TruthPose>,
    index: usize,
    /// What the source is, for messages.
    pub description: String,
}

fn ns(seconds: f64) -> u64 {
    (seconds * 1e9).round().max(0.0) as u64
}

impl Source {
    /// Opens `input`: an `.mcap` file, a KITTI folder (it has `velodyne/`) or a folder of
    /// cloud files. `cloud_topic` picks the MCAP topic of the scans; `period_ns` stamps
    /// cloud files that carry no time.
    pub fn open(
        input: &Path,
        cloud_topic: Option<&str>,
        period_ns: u64,
    ) -> Result<Source, IoError> {
        let (kind, truth, description) = if input.is_file() {
            let reader = Box::new(McapReader::open(input)?);
            let kind = Kind::Mcap {
                reader,
                cloud_topic: cloud_topic.map(str::to_string),
                gt_topic: None,
            };
            (kind, Vec::new(), format!("MCAP {}", input.display()))
        } else if input.join("velodyne").is_dir() {
            let seq = KittiSequence::open(input)?;
            let truth = match &seq.poses {
                Some(poses) => seq
                    .times
                    .iter()
                    .zip(poses)
                    .map(|(t, p)| TruthPose {
                        t_ns: ns(*t),
                        pose: *p,
                    })
                    .collect(),
                None => Vec::new(),
            };
            let d = format!("KITTI folder {} ({} scans)", input.display(), seq.len());
            (Kind::Kitti { seq, next: 0 }, truth, d)
        } else if input.is_dir() {
            let mut files: Vec<PathBuf> = std::fs::read_dir(input)
                .map_err(|e| IoError::io(input, e))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.is_file() && CloudFormat::from_path(p).is_some())
                .filter(|p| p.file_name().is_some_and(|n| n != "times.txt"))
                .collect();
            files.sort();
            if files.is_empty() {
                return Err(IoError::inconsistent(
                    input,
                    "no .pcd, .ply, .bin or .csv file",
                ));
            }
            let stamps = file_stamps(input, &files, period_ns)?;
            let d = format!("folder {} ({} cloud files)", input.display(), files.len());
            (
                Kind::Files {
                    files,
                    stamps,
                    next: 0,
                },
                Vec::new(),
                d,
            )
        } else {
            return Err(IoError::io(
                input,
                std::io::Error::new(std::io::ErrorKind::NotFound, "no such file or folder"),
            ));
        };
        Ok(Source {
            kind,
            truth,
            index: 0,
            description,
        })
    }

    /// The ground truth met so far (all of it for KITTI; for MCAP, the poses read up to the
    /// current scan, and all of them once the source is exhausted).
    pub fn truth(&self) -> &[TruthPose] {
        &self.truth
    }

    /// The next scan, `None` at the end. After an `Err`, [`Source::goes_on_after_error`] says
    /// whether later scans can still be read (a message or a file that cannot be decoded) or
    /// the source has ended (MCAP: a damaged container, after every scan before the damage
    /// was delivered).
    pub fn next_scan(&mut self) -> Option<Result<ScanFrame, IoError>> {
        let index = self.index;
        let frame = match &mut self.kind {
            Kind::Mcap {
                reader,
                cloud_topic,
                gt_topic,
            } => loop {
                match reader.next()? {
                    Err(e) => return Some(Err(e)),
                    Ok(McapItem::Cloud {
                        topic,
                        stamp_ns,
                        cloud,
                        ..
                    }) => {
                        if cloud_topic.get_or_insert_with(|| topic.clone()) == &topic {
                            break ScanFrame {
                                index,
                                t_ns: stamp_ns,
                                points: cloud.xyz(),
                            };
                        }
                    }
                    Ok(McapItem::Pose {
                        topic,
                        stamp_ns,
                        pose,
                        ..
                    }) => {
                        if gt_topic.get_or_insert_with(|| topic.clone()) == &topic {
                            self.truth.push(TruthPose {
                                t_ns: stamp_ns,
                                pose,
                            });
                        }
                    }
                }
            },
            Kind::Kitti { seq, next } => {
                if *next >= seq.len() {
                    return None;
                }
                let i = *next;
                *next += 1;
                let points = match seq.scan(i) {
                    Ok(p) => p.iter().map(|q| [q[0], q[1], q[2]]).collect(),
                    Err(e) => return Some(Err(e)),
                };
                ScanFrame {
                    index,
                    t_ns: ns(seq.times.get(i).copied().unwrap_or(0.0)),
                    points,
                }
            }
            Kind::Files {
                files,
                stamps,
                next,
            } => {
                let i = *next;
                let path = files.get(i)?;
                *next += 1;
                let cloud = match read_cloud(path) {
                    Ok(c) => c,
                    Err(e) => return Some(Err(e)),
                };
                ScanFrame {
                    index,
                    t_ns: stamps.get(i).copied().unwrap_or(0),
                    points: cloud.xyz(),
                }
            }
        };
        self.index += 1;
        Some(Ok(frame))
    }

    /// After [`Source::next_scan`] gave an `Err`: whether the source can go on past it. MCAP:
    /// the error was one message's (the reader goes on), not the container's. Folders: always
    /// (each scan is a file of its own).
    pub fn goes_on_after_error(&self) -> bool {
        match &self.kind {
            Kind::Mcap { reader, .. } => !reader.is_finished(),
            Kind::Kitti { .. } | Kind::Files { .. } => true,
        }
    }

    /// Reads the rest of an MCAP source for ground truth after the last scan. Errors the
    /// source can go on past are skipped with [`OnBadInput::Skip`] and end the reading with
    /// [`OnBadInput::Stop`]; returns how many were skipped.
    pub fn drain_truth(&mut self, on_bad_input: OnBadInput) -> usize {
        // A folder's ground truth is known from the start: nothing to read (scans are slow).
        if !matches!(self.kind, Kind::Mcap { .. }) {
            return 0;
        }
        let mut skipped = 0;
        loop {
            match self.next_scan() {
                None => return skipped,
                Some(Ok(_)) => {}
                Some(Err(_)) if on_bad_input == OnBadInput::Skip && self.goes_on_after_error() => {
                    skipped += 1
                }
                Some(Err(_)) => return skipped,
            }
        }
    }
}

/// Stamps of cloud files: `times.txt` beside them, else the nominal period.
fn file_stamps(dir: &Path, files: &[PathBuf], period_ns: u64) -> Result<Vec<u64>, IoError> {
    let times = dir.join("times.txt");
    if times.exists() {
        let t = read_times(&times)?;
        if t.len() != files.len() {
            return Err(IoError::inconsistent(
                &times,
                format!("{} stamps for {} cloud files", t.len(), files.len()),
            ));
        }
        return Ok(t.into_iter().map(ns).collect());
    }
    // File names are not read as times: their units cannot be known.
    Ok((0..files.len() as u64)
        .map(|k| k * period_ns.max(1))
        .collect())
}
