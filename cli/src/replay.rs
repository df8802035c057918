//! `lidarpose replay`: recorded scans (MCAP, KITTI folder, folder of cloud files) through the
//! engine. Writes `DIR/poses_tum.txt`, `DIR/estimates.mcap` and, with ground truth,
//! `DIR/metrics.json` (the verification crate's metrics).
//!
//! `poses_tum.txt` is written frame by frame in W = L(0) (the first scan's sensor frame). When
//! the input has ground truth, it is re-expressed at the end in the ground truth's frame,
//! `G_T_L(k) = G_T_L(0) · W_T_L(k)` with `G_T_L(0)` the ground-truth pose associated with the
//! first estimate (the command says which it wrote). Ctrl-C stops at the
//! next scan and the outputs are finished as at the end of the input.

use crate::bar;
use crate::demo::shipped_model;
use clap::{Args, ValueEnum};
use lidarpose_core::refine::{grid::SensorGrid, RefineConfig};
use lidarpose_core::so3::rotation_from_rpy;
use lidarpose_core::{Engine, EngineConfig};
use lidarpose_std::io::{read_tum, TumWriter};
use lidarpose_std::replay::{run, Estimator, Recorder, Source};
use lidarpose_verify::accuracy::{accuracy, associate, Trajectory};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// The sensor profile: projection, frame period and default model.
#[derive(Copy, Clone, ValueEnum)]
pub enum SensorArg {
    /// Flash LiDAR of the lunar descent (models/flight.onnx), 2 Hz, optical frame.
    Flash,
    /// Velodyne VLP-16 of the drone (models/flight_drone.onnx), 10 Hz, Velodyne frame.
    Vlp16,
}

/// The refinement of a replay.
#[derive(Copy, Clone, ValueEnum)]
pub enum RefineArg {
    /// The sensor profile's (its own grid, 6 iterations, stride 6).
    Default,
    /// Off: the network's pose.
    Off,
    /// On the Velodyne HDL-32E's grid (32 rings, −30.67° to +10.67°), for data from that
    /// sensor through the VLP-16 profile, with 16 iterations at stride 2 (the settings
    /// measured on the real HDL-32E pair in verification/tests/real_refinement.rs): the
    /// drone network was never trained on that sensor, so its seed is far off, and a replay
    /// is not held to the flight budget.
    Hdl32e,
}

/// Options of `lidarpose replay`.
#[derive(Args)]
pub struct ReplayArgs {
    /// An .mcap file, a KITTI-layout folder (velodyne/, times.txt, poses.txt) or a folder of
    /// .pcd/.ply/.bin/.csv files.
    #[arg(long)]
    input: PathBuf,
    /// Ground truth, TUM format (otherwise the input's own, when it has one).
    #[arg(long)]
    gt: Option<PathBuf>,
    /// The model (default: the shipped model of the sensor).
    #[arg(long)]
    model: Option<PathBuf>,
    /// Sensor profile.
    #[arg(long, value_enum, default_value = "flash")]
    sensor: SensorArg,
    /// The geometric refinement after the network (its grid must be the recording sensor's).
    #[arg(long, value_enum, default_value = "default")]
    refine: RefineArg,
    /// Rotation from the input's sensor frame to the model's, as roll,pitch,yaw in degrees
    /// (intrinsic Z-Y-X), for data recorded in another frame convention or mount.
    #[arg(long, value_delimiter = ',', num_args = 3)]
    extrinsic: Option<Vec<f32>>,
    /// MCAP topic of the scans (default: the first cloud topic).
    #[arg(long)]
    topic: Option<String>,
    /// Also record the input scans in estimates.mcap.
    #[arg(long)]
    clouds: bool,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
}

struct EngineEstimator(Engine);

impl Estimator for EngineEstimator {
    fn step(&mut self, points: &[[f32; 3]], t_ns: u64) -> Result<nalgebra::Isometry3<f64>, String> {
        self.0
            .step(points, t_ns)
            .map(|e| e.pose)
            .map_err(|e| e.to_string())
    }
}

fn trajectory(poses: Vec<(f64, nalgebra::Isometry3<f64>)>) -> Trajectory {
    let mut t = Trajectory::default();
    for (s, p) in poses {
        t.push(s, p);
    }
    t
}

/// Rewrites `path` (TUM, W = L(0)) in the ground truth's frame.
fn reexpress(path: &Path, g_t_l0: &nalgebra::Isometry3<f64>) -> Result<(), String> {
    let poses = read_tum(path).map_err(|e| e.to_string())?;
    let tmp = path.with_extension("txt.partial");
    let mut w = TumWriter::create(&tmp).map_err(|e| e.to_string())?;
    for (t, p) in poses {
        w.push(t, &(g_t_l0 * p)).map_err(|e| e.to_string())?;
    }
    w.finish().map_err(|e| e.to_string())?;
    std::fs::rename(&tmp, path).map_err(|e| format!("{}: {e}", path.display()))
}

/// Runs the replay.
pub fn replay(args: ReplayArgs) -> Result<(), String> {
    let (mut cfg, default_model) = match args.sensor {
        SensorArg::Flash => (EngineConfig::flash_lunar(), "flight.onnx"),
        SensorArg::Vlp16 => (EngineConfig::vlp16_drone(), "flight_drone.onnx"),
    };
    match args.refine {
        RefineArg::Default => {}
        RefineArg::Off => cfg.refine = RefineConfig::off(cfg.refine.sensor),
        RefineArg::Hdl32e => cfg.refine = RefineConfig::projective(SensorGrid::hdl32e(), 16, 2),
    }
    if let Some(rpy) = &args.extrinsic {
        let r = |i: usize| rpy.get(i).copied().unwrap_or(0.0).to_radians();
        cfg.extrinsic = Some(rotation_from_rpy(r(0), r(1), r(2)));
    }
    let model = args.model.unwrap_or_else(|| shipped_model(default_model));
    let engine = Engine::from_path(&model, cfg).map_err(|e| format!("{}: {e}", model.display()))?;
    let mut source = Source::open(&args.input, args.topic.as_deref(), cfg.frame_period_ns)
        .map_err(|e| e.to_string())?;
    std::fs::create_dir_all(&args.out).map_err(|e| format!("{}: {e}", args.out.display()))?;
    let tum = args.out.join("poses_tum.txt");
    let mcap = args.out.join("estimates.mcap");
    let mut recorder = Recorder::create(&tum, &mcap, args.clouds).map_err(|e| e.to_string())?;

    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    // A second handler cannot be installed in one process; a failure only loses Ctrl-C.
    let _ = ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed));

    println!("replaying {} with {}", source.description, model.display());
    let progress = bar(0, "scans");
    let mut estimator = EngineEstimator(engine);
    let stats = run(
        &mut source,
        &mut estimator,
        &mut recorder,
        &stop,
        |n| progress.set_position(n as u64),
        |k, why| progress.println(format!("scan {k} refused: {why}")),
    );
    progress.finish_and_clear();
    // The outputs are finished whatever happened above.
    let finished = recorder.finish();
    let stats = stats.map_err(|e| e.to_string())?;
    let messages = finished.map_err(|e| e.to_string())?;
    if !stats.stopped {
        source.drain_truth();
    }
    println!(
        "{} scans, {} refused{}{}",
        stats.scans,
        stats.refused,
        if stats.stopped {
            ", stopped by Ctrl-C"
        } else {
            ""
        },
        stats
            .input_error
            .as_deref()
            .map(|e| format!("; input ended early: {e}"))
            .unwrap_or_default()
    );
    println!(
        "wrote {} and {} ({messages} messages)",
        tum.display(),
        mcap.display()
    );

    let gt = match &args.gt {
        Some(path) => trajectory(read_tum(path).map_err(|e| e.to_string())?),
        None => {
            let mut t = Trajectory::default();
            for p in source.truth() {
                t.push(p.t_ns as f64 * 1e-9, p.pose);
            }
            t
        }
    };
    if gt.is_empty() {
        println!("no ground truth: no metrics");
        return input_verdict(&stats);
    }
    let est = trajectory(read_tum(&tum).map_err(|e| e.to_string())?);
    let (est_a, gt_a) = associate(&est, &gt, 0.01);
    let Some(first) = gt_a.poses.first() else {
        return Err("no estimate within 0.01 s of a ground-truth stamp".into());
    };
    let g_t_l0 = first * est_a.poses[0].inverse();
    reexpress(&tum, &g_t_l0)?;
    let est_g = Trajectory {
        stamps: est_a.stamps.clone(),
        poses: est_a.poses.iter().map(|p| g_t_l0 * p).collect(),
    };
    let acc = accuracy(&est_g, &gt_a).ok_or("fewer than two associated poses")?;
    let metrics = serde_json::json!({
        "input": args.input.display().to_string(),
        "model": model.display().to_string(),
        "scans": stats.scans,
        "refused": stats.refused,
        "associated": acc.poses,
        "accuracy": acc,
    });
    let path = args.out.join("metrics.json");
    std::fs::write(&path, format!("{metrics:#}\n"))
        .map_err(|e| format!("{}: {e}", path.display()))?;
    println!(
        "T_error {:.2} %, e^T {:.3} m over {} associated poses; wrote {} ({} re-expressed in the ground truth's frame)",
        acc.t_error_pct,
        acc.e_t_m,
        acc.poses,
        path.display(),
        tum.display()
    );
    input_verdict(&stats)
}

/// A replay cut short by a damaged input fails (exit status 1) after its outputs are written.
fn input_verdict(stats: &lidarpose_std::replay::ReplayStats) -> Result<(), String> {
    match &stats.input_error {
        Some(e) => Err(format!(
            "the input ended early ({e}); the outputs hold the {} scans before it",
            stats.scans
        )),
        None => Ok(()),
    }
}
