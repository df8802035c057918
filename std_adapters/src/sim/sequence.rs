//! One simulated sequence, written as a recorded one would be, plus the training tensors
//! made by the core projector (the one implementation of the preprocessing).
//!
//! A sequence folder holds:
//! * `velodyne/NNNNNN.bin`, `times.txt`, `poses.txt`, `calib.txt`: the KITTI layout
//!   (`poses.txt`: `W_T_L(k)` with W = L(0), the convention of `lidarpose_core::pose`;
//!   `calib.txt`: `Tr_body_sensor` (the mount `B_T_S`, 3 × 4 row-major) and
//!   `Tr_terrain_world` (`T_T_L(0)`));
//! * `poses_tum.txt`: the same poses, TUM format;
//! * `sequence.mcap`: `/lidar/points` (`sensor_msgs/msg/PointCloud2`, frame `lidar`),
//!   `/ground_truth/pose` (`geometry_msgs/msg/PoseStamped`, frame `world` = L(0)) and `/tf`
//!   (`tf2_msgs/msg/TFMessage`, `world` → `lidar`, so Foxglove places the clouds in `world`);
//! * `tensors/`: `images.npy` f32 `[N, 1, 6H, W]` (the pair I_{k-1,k}), `targets.npy` f32
//!   `[N, 12]` (the relative pose of eq. 1 in eq. 3 order, metres), `scales.npy` f32 `[N]`
//!   (the pair's normalization scale: divide the translation by it for a range-scaled model),
//!   `frames.npy` i64 `[N]` (the index k of the newer frame), with an alignment
//!   `align.npy` f32 `[N, 9]` (the core's direct-alignment features of each pair, the
//!   contract-2 models' `align` input) and `projection.json` (the projection configuration
//!   that made them).

use super::descent::{frames, Frame};
use super::scan::{Scan, SimSensor};
use super::terrain::Terrain;
use super::trajectory::Trajectory;
use crate::io::IoError;
use crate::io::{KittiCalib, KittiSequenceWriter, SequenceMcapWriter, TumWriter};
use lidarpose_core::align::{AlignConfig, Aligner, FEATURES as ALIGN_FEATURES};
use lidarpose_core::refine::grid::SensorGrid;
use lidarpose_core::{
    Error as CoreError, Modality, Normalization, ProjectionConfig, Projector, RelativePose,
};
use nalgebra::Isometry3;
use npyz::WriterBuilder;
use std::fs;
use std::io::BufWriter;
use std::path::Path;
use thiserror::Error;

/// What a sequence run can fail on.
#[derive(Debug, Error)]
pub enum SequenceError {
    /// Writing an output failed.
    #[error(transparent)]
    Io(#[from] IoError),
    /// Writing a tensor failed.
    #[error("writing {path}: {source}")]
    Npy {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The projector refused its configuration.
    #[error("projection: {0}")]
    Projection(CoreError),
    /// An output of the sequence exists already (it is never overwritten).
    #[error("{0} exists already; not overwritten")]
    Exists(String),
    /// A terrain could not be made.
    #[error("terrain: {0}")]
    Terrain(String),
    /// A JSON side file could not be serialized.
    #[error("serializing {0}: {1}")]
    Json(String, String),
}

/// Which outputs to write.
#[derive(Clone, Debug, PartialEq)]
pub struct SequenceOutputs {
    /// The KITTI folder.
    pub kitti: bool,
    /// The TUM poses.
    pub tum: bool,
    /// The MCAP recording.
    pub mcap: bool,
    /// Training tensors made with this projection, if any.
    pub tensors: Option<ProjectionConfig>,
    /// With the tensors, the direct alignment's features of each pair (`align.npy`, the
    /// contract-2 models' `align` input), made by the core's stage; `None`: none.
    pub align: Option<AlignConfig>,
}

/// What was written.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SequenceSummary {
    /// Scans simulated.
    pub frames: usize,
    /// Training pairs written.
    pub pairs: usize,
    /// Points in all scans.
    pub points: usize,
    /// Scans the projector refused (no point in its window): no pair across them.
    pub refused: usize,
    /// Ground-truth path length, metres.
    pub path_length: f64,
}

/// Simulates `trajectory` over `terrain` with `sensor` (noise from `seed`) and writes the
/// chosen outputs under `dir`. `progress` is called after each frame.
pub fn run_sequence(
    terrain: &Terrain,
    sensor: SimSensor,
    trajectory: &Trajectory,
    seed: u64,
    dir: &Path,
    outputs: &SequenceOutputs,
    mut progress: impl FnMut(usize, usize),
) -> Result<SequenceSummary, SequenceError> {
    // Nothing already written is overwritten: refuse before creating any file.
    let planned = [
        (outputs.kitti, "calib.txt"),
        (outputs.tum, "poses_tum.txt"),
        (outputs.mcap, "sequence.mcap"),
        (outputs.tensors.is_some(), "tensors"),
    ];
    for (wanted, name) in planned {
        let path = dir.join(name);
        if wanted && path.exists() {
            return Err(SequenceError::Exists(path.display().to_string()));
        }
    }
    fs::create_dir_all(dir).map_err(|e| IoError::io(dir, e))?;
    let mut scans = frames(terrain, sensor, trajectory, seed);
    let mount = scans.mount();
    let t_t_l0 = scans.terrain_t_world();
    let frames = scans.len();
    let mut kitti = None;
    let mut tum = if outputs.tum {
        Some(TumWriter::create(&dir.join("poses_tum.txt"))?)
    } else {
        None
    };
    if outputs.kitti {
        let calib = KittiCalib {
            entries: vec![
                ("Tr_body_sensor".into(), pose_3x4(&mount)),
                ("Tr_terrain_world".into(), pose_3x4(&t_t_l0)),
            ],
        };
        kitti = Some(KittiSequenceWriter::create(dir, &calib)?);
    }
    let mut mcap = if outputs.mcap {
        Some(SequenceMcapWriter::create(&dir.join("sequence.mcap"))?)
    } else {
        None
    };
    let mut tensors = match outputs.tensors {
        Some(cfg) => {
            Some(Tensors::new(cfg, outputs.align.clone()).map_err(SequenceError::Projection)?)
        }
        None => None,
    };
    let mut summary = SequenceSummary {
        frames,
        pairs: 0,
        points: 0,
        refused: 0,
        path_length: 0.0,
    };
    let mut previous: Option<Isometry3<f64>> = None;
    for frame in scans.by_ref() {
        let Frame {
            index: k,
            stamp,
            t_ns,
            w_t_l,
            scan,
        } = frame;
        let xyzi: Vec<[f32; 4]> = scan
            .points
            .iter()
            .map(|p| [p.xyz[0], p.xyz[1], p.xyz[2], p.intensity])
            .collect();
        summary.points += xyzi.len();
        if let Some(w) = kitti.as_mut() {
            w.push(stamp, &xyzi, &w_t_l)?;
        }
        if let Some(t) = tum.as_mut() {
            t.push(stamp, &w_t_l)?;
        }
        if let Some(m) = mcap.as_mut() {
            let ns = t_ns;
            m.write_cloud("/lidar/points", ns, "lidar", &xyzi)?;
            m.write_pose("/ground_truth/pose", ns, "world", &w_t_l)?;
            m.write_transform("/tf", ns, "world", "lidar", &w_t_l)?;
        }
        if let Some(p) = previous {
            summary.path_length += (w_t_l.translation.vector - p.translation.vector).norm();
        }
        if let Some(t) = tensors.as_mut() {
            match t.push(&scan, &w_t_l, k) {
                Ok(paired) => summary.pairs += usize::from(paired),
                Err(_) => summary.refused += 1,
            }
        }
        previous = Some(w_t_l);
        progress(k + 1, frames);
    }
    if let Some(w) = kitti {
        w.finish()?;
    }
    if let Some(t) = tum {
        t.finish()?;
    }
    if let Some(m) = mcap {
        m.finish()?;
    }
    if let Some(t) = tensors {
        t.write(&dir.join("tensors"))?;
    }
    Ok(summary)
}

/// A pose as the 12 values of a 3 × 4 `[R | t]`, row-major.
fn pose_3x4(pose: &Isometry3<f64>) -> Vec<f64> {
    let m = pose.to_homogeneous();
    (0..3)
        .flat_map(|r| (0..4).map(move |c| (r, c)))
        .map(|(r, c)| m[(r, c)])
        .collect()
}

/// The training tensors of one sequence, kept in memory until written.
struct Tensors {
    projector: Projector<Vec<f32>>,
    aligner: Option<Aligner<Vec<f32>>>,
    images: Vec<f32>,
    align: Vec<f32>,
    targets: Vec<f32>,
    scales: Vec<f32>,
    frames: Vec<i64>,
    /// Pose of the last scan the projector accepted.
    last_good: Option<Isometry3<f64>>,
}

impl Tensors {
    fn new(cfg: ProjectionConfig, align: Option<AlignConfig>) -> Result<Self, CoreError> {
        let aligner = match align {
            Some(a) => {
                let storage = vec![0.0f32; a.storage_len()];
                Some(Aligner::new(a, storage)?)
            }
            None => None,
        };
        Ok(Tensors {
            projector: Projector::with_owned_storage(cfg)?,
            aligner,
            images: Vec::new(),
            align: Vec::new(),
            targets: Vec::new(),
            scales: Vec::new(),
            frames: Vec::new(),
            last_good: None,
        })
    }

    /// Projects the scan; returns whether a pair was made.
    fn push(&mut self, scan: &Scan, w_t_l: &Isometry3<f64>, k: usize) -> Result<bool, CoreError> {
        let xyz: Vec<[f32; 3]> = scan.points.iter().map(|p| p.xyz).collect();
        let report = self.projector.push(&xyz)?;
        let older = self.last_good.replace(*w_t_l);
        let (Some(older), Some(pair)) = (older, self.projector.pair()) else {
            return Ok(false);
        };
        if let Some(aligner) = self.aligner.as_mut() {
            self.align
                .extend(aligner.features(pair.older(), pair.newer())?);
        }
        let start = self.images.len();
        self.images
            .resize(start + self.projector.config().pair_len(), 0.0);
        pair.copy_to(&mut self.images[start..])?;
        self.targets
            .extend(RelativePose::between(&older, w_t_l).to_eq3());
        self.scales.push(report.pair_scale);
        self.frames.push(k as i64);
        Ok(true)
    }

    fn write(&self, dir: &Path) -> Result<(), SequenceError> {
        fs::create_dir_all(dir).map_err(|e| IoError::io(dir, e))?;
        let n = self.scales.len() as u64;
        let cfg = self.projector.config();
        let (h6, w) = (6 * cfg.plane_h as u64, cfg.plane_w as u64);
        write_npy(&dir.join("images.npy"), &[n, 1, h6, w], &self.images)?;
        write_npy(&dir.join("targets.npy"), &[n, 12], &self.targets)?;
        if self.aligner.is_some() {
            write_npy(
                &dir.join("align.npy"),
                &[n, ALIGN_FEATURES as u64],
                &self.align,
            )?;
        }
        write_npy(&dir.join("scales.npy"), &[n], &self.scales)?;
        write_npy(&dir.join("frames.npy"), &[n], &self.frames)?;
        let path = dir.join("projection.json");
        let json = serde_json::to_string_pretty(&projection_json(cfg))
            .map_err(|e| SequenceError::Json(path.display().to_string(), e.to_string()))?;
        fs::write(&path, json).map_err(|e| IoError::io(&path, e))?;
        Ok(())
    }
}

/// Writes `data` as a little-endian `.npy` of `shape`.
fn write_npy<T: npyz::AutoSerialize + Copy>(
    path: &Path,
    shape: &[u64],
    data: &[T],
) -> Result<(), SequenceError> {
    let err = |source| SequenceError::Npy {
        path: path.display().to_string(),
        source,
    };
    let file = fs::File::create(path).map_err(err)?;
    let mut writer = npyz::WriteOptions::new()
        .default_dtype()
        .shape(shape)
        .writer(BufWriter::new(file))
        .begin_nd()
        .map_err(err)?;
    writer.extend(data.iter().copied()).map_err(err)?;
    writer.finish().map_err(err)
}

/// The projection that made the tensors, for the training code and the model metadata.
pub fn projection_json(cfg: &ProjectionConfig) -> serde_json::Value {
    let (normalization, hysteresis) = match cfg.normalization {
        Normalization::Metric => ("metric", 0.0),
        Normalization::RangeScaled { hysteresis } => ("range_scaled", hysteresis),
    };
    let mut json = serde_json::json!({
        "modality": cfg.modality.name(),
        "plane_h": cfg.plane_h,
        "plane_w": cfg.plane_w,
        "depth_cells": cfg.depth_cells,
        "q_f": cfg.q_f,
        "centre": cfg.centre,
        "normalization": normalization,
        "hysteresis": hysteresis,
        "quantize_depth": cfg.quantize_depth,
        "max_points": cfg.max_points,
    });
    // The `rse` images' flash grid: columns x rows and the focal lengths (the model's
    // `lidarpose.rse_sensor` and `lidarpose.rse_focal`).
    if let Modality::Rse {
        sensor:
            SensorGrid::Pinhole {
                width,
                height,
                focal,
            },
    } = cfg.modality
    {
        json["rse_sensor"] = serde_json::json!([width, height]);
        json["rse_focal"] = serde_json::json!(focal);
    }
    json
}
