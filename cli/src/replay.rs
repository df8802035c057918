//! `lidarpose replay`: recorded scans (MCAP, KITTI folder, folder of cloud files) through the
//! engine. Writes `DIR/poses_tum.txt`, `DIR/estimates.mcap` and, with ground truth,
//! `DIR/metrics.json` (the verification crate's metrics), and prints the health counts
//! (estimates refined, flagged untrusted, degenerate; scans refused) as the demo does.
//!
//! `poses_tum.txt` is written frame by frame in W = L(0) (the first scan's sensor frame). When
//! the input has ground truth, it is re-expressed at the end in the ground truth's frame,
//! `G_T_L(k) = G_T_L(0) · W_T_L(k)` with `G_T_L(0)` the ground-truth pose associated with the
//! first estimate (the command says which it wrote). Ctrl-C stops at the
//! next scan and the outputs are finished as at the end of the input.
//!
//! An input error that the source can go on past (an MCAP message that cannot be decoded, a
//! cloud file of a folder that cannot be read) is reported, skipped and counted (in the
//! printed summary and in `metrics.json`), unless `--stop-on-error` asks to end the replay
//! there. An error that ends the input (a truncated or corrupt MCAP container) ends the
//! replay: the outputs hold every scan before it and the command fails (exit status 1).

use crate::common::shipped_model;
use clap::{Args, ValueEnum};
use lidarpose_core::profile::Sensor;
use lidarpose_core::refine::{BackEnd, RefineConfig};
use lidarpose_core::so3::rotation_from_rpy;
use lidarpose_core::{Engine, EngineConfig};
use lidarpose_std::io::{read_tum, TumWriter};
use lidarpose_std::replay::{run, Estimator, OnBadInput, Progress, Recorder, ReplayStats, Source};
use lidarpose_verify::accuracy::{accuracy, associate, PoseTrack};
use lidarpose_verify::health::HealthCounts;
use lidarpose_verify::progress::bar;
use nalgebra::Isometry3;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// The sensor profile: projection, refinement, frame period and default model
/// (`lidarpose_core::profile::Sensor`).
#[derive(Copy, Clone, ValueEnum)]
pub enum SensorArg {
    /// Flash LiDAR of the lunar descent, optical frame (the flash-lunar profile).
    Flash,
    /// Velodyne VLP-16 of the drone, Velodyne frame (the vlp16-drone profile).
    Vlp16,
    /// Velodyne HDL-32E (for example KITTI), Velodyne frame: the drone's models and
    /// projection with the refinement on the HDL-32E's grid (the hdl32e profile).
    Hdl32e,
}

impl From<SensorArg> for Sensor {
    fn from(s: SensorArg) -> Self {
        match s {
            SensorArg::Flash => Sensor::FlashLunar,
            SensorArg::Vlp16 => Sensor::Vlp16Drone,
            SensorArg::Hdl32e => Sensor::Hdl32e,
        }
    }
}

/// The refinement of a replay.
#[derive(Copy, Clone, ValueEnum)]
pub enum RefineArg {
    /// The sensor profile's, as shipped.
    Default,
    /// Off: the network's pose.
    Off,
    /// The hdl32e profile's: on the Velodyne HDL-32E's grid (32 rings, −30.67° to
    /// +10.67°), with more iterations over more cells (the settings measured on the real
    /// HDL-32E pair in verification/tests/real_refinement.rs), for data from that sensor
    /// through another profile: the drone network was never trained on that sensor, so its
    /// seed is far off, and a replay is not held to the flight budget.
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
    /// The model (default: the shipped model of the sensor). A model that declares the rse
    /// modality (models/flight_rse.onnx) gets the profile's range, slope and elevation images.
    #[arg(long)]
    model: Option<PathBuf>,
    /// Sensor profile.
    #[arg(long, value_enum, default_value = "flash")]
    sensor: SensorArg,
    /// The geometric refinement after the network (its grid must be the recording sensor's).
    #[arg(long, value_enum, default_value = "default")]
    refine: RefineArg,
    /// What the newer scan registers against: `pair` (the older scan), `map` (the local map
    /// of earlier scans) or `both` (the older scan, then the map). Default: the profile's
    /// (`pair` for every profile).
    #[arg(long)]
    refine_back_end: Option<BackEnd>,
    /// Deskew a spinning sensor's sweep before the refinement (`true`/`false`). Default:
    /// the profile's (off for every profile); refused for the flash LiDAR, which has no
    /// sweep.
    #[arg(long)]
    refine_deskew: Option<bool>,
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
    /// End the replay at the first input error (an undecodable MCAP message, an unreadable
    /// cloud file), with exit status 1, instead of skipping and counting it.
    #[arg(long)]
    stop_on_error: bool,
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
}

/// The engine, with its health words added up as it goes.
struct EngineEstimator {
    engine: Engine,
    health: HealthCounts,
}

impl Estimator for EngineEstimator {
    fn step(&mut self, points: &[[f32; 3]], t_ns: u64) -> Result<Isometry3<f64>, String> {
        match self.engine.step(points, t_ns) {
            Ok(e) => {
                self.health.count(&e.health);
                Ok(e.pose)
            }
            Err(e) => {
                self.health.refuse();
                Err(e.to_string())
            }
        }
    }
}

/// Rewrites `path` (TUM, W = L(0)) in the ground truth's frame.
fn reexpress(path: &Path, g_t_l0: &Isometry3<f64>) -> Result<(), String> {
    let poses = read_tum(path).map_err(|e| e.to_string())?;
    let tmp = path.with_extension("txt.partial");
    let mut w = TumWriter::create(&tmp).map_err(|e| e.to_string())?;
    for (t, p) in poses {
        w.push(t, &(g_t_l0 * p)).map_err(|e| e.to_string())?;
    }
    w.finish().map_err(|e| e.to_string())?;
    std::fs::rename(&tmp, path).map_err(|e| format!("{}: {e}", path.display()))
}

/// The engine configuration of the options for `model`: the profile's (with the projection
/// of the modality the model declares, depth or rse), with the refinement and extrinsic
/// asked for.
fn engine_config(args: &ReplayArgs, model: &Path) -> Result<EngineConfig, String> {
    let mut cfg = Sensor::from(args.sensor)
        .engine_config_for(model)
        .map_err(|e| format!("{}: {e}", model.display()))?;
    match args.refine {
        RefineArg::Default => {}
        RefineArg::Off => cfg.refine = RefineConfig::off(cfg.refine.sensor),
        RefineArg::Hdl32e => cfg.refine = Sensor::Hdl32e.refine(),
    }
    cfg.refine.back_end = args.refine_back_end.unwrap_or(cfg.refine.back_end);
    cfg.refine.deskew = args.refine_deskew.unwrap_or(cfg.refine.deskew);
    if cfg.refine.deskew && !cfg.refine.sensor.wraps() {
        return Err(format!(
            "--refine-deskew true deskews a spinning sensor's sweep; the {} grid has none",
            Sensor::from(args.sensor).name()
        ));
    }
    if let Some(rpy) = &args.extrinsic {
        let r = |i: usize| rpy.get(i).copied().unwrap_or(0.0).to_radians();
        cfg.extrinsic = Some(rotation_from_rpy(r(0), r(1), r(2)));
    }
    Ok(cfg)
}

/// Steps `estimator` through the scans of `source` into `recorder` until the input ends or
/// Ctrl-C; returns the driver's counts (the skipped errors of the ground-truth reading after
/// the last scan included) and the messages written.
fn step_through(
    source: &mut Source,
    estimator: &mut EngineEstimator,
    mut recorder: Recorder,
    on_bad_input: OnBadInput,
) -> Result<(ReplayStats, u64), String> {
    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    // A second handler cannot be installed in one process; a failure only loses Ctrl-C.
    let _ = ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed));
    let progress = bar(0, "scans");
    let stats = run(
        source,
        estimator,
        &mut recorder,
        &stop,
        on_bad_input,
        |event| match event {
            Progress::Scan(n) => progress.set_position(n as u64),
            Progress::Refused { index, why } => {
                progress.println(format!("scan {index} refused: {why}"))
            }
            Progress::Skipped(e) => progress.println(format!("skipped: {e}")),
        },
    );
    progress.finish_and_clear();
    // The outputs are finished whatever happened above.
    let finished = recorder.finish();
    let mut stats = stats.map_err(|e| e.to_string())?;
    let messages = finished.map_err(|e| e.to_string())?;
    if !stats.stopped && stats.input_error.is_none() {
        stats.skipped += source.drain_truth(on_bad_input);
    }
    Ok((stats, messages))
}

/// Runs the replay.
pub fn replay(args: ReplayArgs) -> Result<(), String> {
    let default_model = Sensor::from(args.sensor).model_file();
    let model = args
        .model
        .clone()
        .unwrap_or_else(|| shipped_model(default_model));
    let cfg = engine_config(&args, &model)?;
    let engine = Engine::from_path(&model, cfg).map_err(|e| format!("{}: {e}", model.display()))?;
    let mut source = Source::open(&args.input, args.topic.as_deref(), cfg.frame_period_ns)
        .map_err(|e| e.to_string())?;
    std::fs::create_dir_all(&args.out).map_err(|e| format!("{}: {e}", args.out.display()))?;
    let tum = args.out.join("poses_tum.txt");
    let mcap = args.out.join("estimates.mcap");
    let recorder = Recorder::create(&tum, &mcap, args.clouds).map_err(|e| e.to_string())?;

    println!("replaying {} with {}", source.description, model.display());
    let mut estimator = EngineEstimator {
        engine,
        health: HealthCounts::default(),
    };
    let on_bad_input = if args.stop_on_error {
        OnBadInput::Stop
    } else {
        OnBadInput::Skip
    };
    let (stats, messages) = step_through(&mut source, &mut estimator, recorder, on_bad_input)?;
    println!(
        "{} scans, {} refused, {} input errors skipped{}{}",
        stats.scans,
        stats.refused,
        stats.skipped,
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
    println!("health: {}", estimator.health);
    println!(
        "wrote {} and {} ({messages} messages)",
        tum.display(),
        mcap.display()
    );
    score(&args, &model, &source, &stats, &estimator.health)?;
    input_verdict(&stats)
}

/// The ground truth: `--gt`, else the input's own (empty when it has none).
fn ground_truth(args: &ReplayArgs, source: &Source) -> Result<PoseTrack, String> {
    Ok(match &args.gt {
        Some(path) => read_tum(path)
            .map_err(|e| e.to_string())?
            .into_iter()
            .collect(),
        None => source
            .truth()
            .iter()
            .map(|p| (p.t_ns as f64 * 1e-9, p.pose))
            .collect(),
    })
}

/// With ground truth, re-expresses poses_tum.txt in its frame and writes metrics.json.
fn score(
    args: &ReplayArgs,
    model: &Path,
    source: &Source,
    stats: &ReplayStats,
    health: &HealthCounts,
) -> Result<(), String> {
    let gt = ground_truth(args, source)?;
    if gt.is_empty() {
        println!("no ground truth: no metrics");
        return Ok(());
    }
    let tum = args.out.join("poses_tum.txt");
    let est: PoseTrack = read_tum(&tum)
        .map_err(|e| e.to_string())?
        .into_iter()
        .collect();
    let (est_a, gt_a) = associate(&est, &gt, 0.01);
    let Some(first) = gt_a.poses.first() else {
        return Err("no estimate within 0.01 s of a ground-truth stamp".into());
    };
    let g_t_l0 = first * est_a.poses[0].inverse();
    reexpress(&tum, &g_t_l0)?;
    let est_g = PoseTrack {
        stamps: est_a.stamps.clone(),
        poses: est_a.poses.iter().map(|p| g_t_l0 * p).collect(),
    };
    let acc = accuracy(&est_g, &gt_a).ok_or("fewer than two associated poses")?;
    let metrics = serde_json::json!({
        "input": args.input.display().to_string(),
        "model": model.display().to_string(),
        "scans": stats.scans,
        "refused": stats.refused,
        "skipped": stats.skipped,
        "refined": health.refined,
        "untrusted": health.untrusted,
        "degenerate": health.degenerate,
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
    Ok(())
}

/// A replay cut short by a damaged input fails (exit status 1) after its outputs are written.
fn input_verdict(stats: &ReplayStats) -> Result<(), String> {
    match &stats.input_error {
        Some(e) => Err(format!(
            "the input ended early ({e}); the outputs hold the {} scans before it",
            stats.scans
        )),
        None => Ok(()),
    }
}
