//! Where a run's estimates go: a TUM file and an MCAP recording in Foxglove schemas, both
//! written and flushed frame by frame, so that an interrupted run leaves valid files behind
//! (the MCAP's chunks are complete; `finish` adds its summary).
//!
//! MCAP topics (frame `world` = W = L(0), `lidar` = the sensor):
//! * `/estimate/pose` (`foxglove.PoseInFrame`) and `/estimate/path` (`foxglove.PosesInFrame`,
//!   the path, every [`Recorder::PATH_EVERY`] frames and at the end; its last
//!   [`Recorder::PATH_MAX`] poses, so memory stays bounded on any input);
//! * `/ground_truth/pose`, `/ground_truth/path` when ground truth is given;
//! * `/tf` (`foxglove.FrameTransform`, world → lidar at the estimate) and, optionally,
//!   `/lidar/points` (`foxglove.PointCloud`), so Foxglove draws the scans where the estimate
//!   puts them.

use crate::io::foxglove_msgs::{point_cloud, pose_in_frame, poses_in_frame, timestamp};
use crate::io::{IoError, SequenceMcapWriter, TumWriter};
use foxglove::messages::{FrameTransform, Quaternion, Vector3};
use nalgebra::Isometry3;
use std::collections::VecDeque;
use std::path::Path;

/// Writes a run's estimates (and its ground truth, when known) as it goes.
pub struct Recorder {
    tum: TumWriter,
    mcap: SequenceMcapWriter,
    clouds: bool,
    estimated: VecDeque<Isometry3<f64>>,
    truth: VecDeque<Isometry3<f64>>,
    frames: usize,
    last_ns: u64,
}

fn push_capped(path: &mut VecDeque<Isometry3<f64>>, pose: Isometry3<f64>) {
    if path.len() == Recorder::PATH_MAX {
        path.pop_front();
    }
    path.push_back(pose);
}

impl Recorder {
    /// The path messages are written every this many frames (a path message holds every pose
    /// so far, so writing it every frame would grow the file with the square of its length).
    pub const PATH_EVERY: usize = 10;
    /// The most poses a path message holds (the latest ones).
    pub const PATH_MAX: usize = 10_000;

    /// Creates the TUM file and the MCAP file. `clouds`: also record the input scans.
    pub fn create(tum: &Path, mcap: &Path, clouds: bool) -> Result<Recorder, IoError> {
        Ok(Recorder {
            tum: TumWriter::create(tum)?,
            mcap: SequenceMcapWriter::create_foxglove(mcap)?,
            clouds,
            estimated: VecDeque::new(),
            truth: VecDeque::new(),
            frames: 0,
            last_ns: 0,
        })
    }

    /// Records one frame: the estimate `W_T_L(k)` at `t_ns` (written to the TUM file at
    /// `stamp` seconds), the ground truth if known, and the scan if clouds are recorded.
    pub fn record(
        &mut self,
        t_ns: u64,
        stamp: f64,
        estimate: &Isometry3<f64>,
        truth: Option<&Isometry3<f64>>,
        points: &[[f32; 3]],
    ) -> Result<(), IoError> {
        self.tum.push(stamp, estimate)?;
        self.mcap.write_foxglove(
            "/estimate/pose",
            t_ns,
            &pose_in_frame(t_ns, "world", estimate),
        )?;
        let t = estimate.translation.vector;
        let q = estimate.rotation;
        let tf = FrameTransform {
            timestamp: Some(timestamp(t_ns)),
            parent_frame_id: "world".into(),
            child_frame_id: "lidar".into(),
            translation: Some(Vector3 {
                x: t.x,
                y: t.y,
                z: t.z,
            }),
            rotation: Some(Quaternion {
                x: q.i,
                y: q.j,
                z: q.k,
                w: q.w,
            }),
        };
        self.mcap.write_foxglove("/tf", t_ns, &tf)?;
        if let Some(g) = truth {
            self.mcap.write_foxglove(
                "/ground_truth/pose",
                t_ns,
                &pose_in_frame(t_ns, "world", g),
            )?;
            push_capped(&mut self.truth, *g);
        }
        if self.clouds {
            self.mcap
                .write_foxglove("/lidar/points", t_ns, &point_cloud(t_ns, "lidar", points))?;
        }
        push_capped(&mut self.estimated, *estimate);
        self.frames += 1;
        self.last_ns = t_ns;
        if self.frames % Self::PATH_EVERY == 0 {
            self.write_paths()?;
        }
        Ok(())
    }

    fn write_paths(&mut self) -> Result<(), IoError> {
        let t = self.last_ns;
        self.mcap.write_foxglove(
            "/estimate/path",
            t,
            &poses_in_frame(t, "world", &self.estimated),
        )?;
        if !self.truth.is_empty() {
            self.mcap.write_foxglove(
                "/ground_truth/path",
                t,
                &poses_in_frame(t, "world", &self.truth),
            )?;
        }
        Ok(())
    }

    /// Frames recorded.
    pub fn frames(&self) -> usize {
        self.frames
    }

    /// Writes the final paths, the MCAP summary and footer, and closes both files. Returns
    /// the number of MCAP messages.
    pub fn finish(mut self) -> Result<u64, IoError> {
        if self.frames % Self::PATH_EVERY != 0 {
            self.write_paths()?;
        }
        self.tum.finish()?;
        self.mcap.finish()
    }
}
