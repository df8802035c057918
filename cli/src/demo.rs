//! `lidarpose demo`: the README's main job. A simulated lunar descent over a terrain of the
//! test split (never seen in training) runs through the shipped flight model and the
//! geometric refinement (the flash lunar profile as shipped); the demo prints the paper's
//! metrics, the latency and the health counts, and writes the estimate as TUM and MCAP
//! (Foxglove schemas, with the scans and the ground truth) and a PNG plot against ground
//! truth (plan view and altitude above the landing site).

use crate::common::shipped_model;
use clap::Args;
use lidarpose_core::profile::Sensor;
use lidarpose_core::Engine;
use lidarpose_std::io::TumWriter;
use lidarpose_std::replay::Recorder;
use lidarpose_std::sim::{Descent, Scenario};
use lidarpose_std::stats::percentile;
use lidarpose_verify::accuracy::{accuracy, Accuracy, PoseTrack};
use lidarpose_verify::health::HealthCounts;
use lidarpose_verify::plot::trajectory_png;
use lidarpose_verify::progress::bar;
use lidarpose_verify::run::site_frame;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The demo's sensor profile.
const PROFILE: Sensor = Sensor::FlashLunar;

/// Options of `lidarpose demo`.
#[derive(Args)]
pub struct DemoArgs {
    /// Output folder: demo.mcap, demo_tum.txt, demo_gt_tum.txt, demo.png, demo_metrics.json.
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// The model (default: the shipped lunar flight model; models/flight_rse.onnx runs the
    /// paper's range, slope and elevation modality).
    #[arg(long)]
    model: Option<PathBuf>,
    /// Terrain seed (2: the first terrain of the lunar test split).
    #[arg(long, default_value_t = 2)]
    terrain_seed: u64,
    /// Trajectory and noise seed (200: that terrain's first trajectory).
    #[arg(long, default_value_t = 200)]
    trajectory_seed: u64,
    /// Leave the scans out of demo.mcap (smaller file).
    #[arg(long)]
    no_clouds: bool,
}

/// What the flight through the descent gave.
struct Flight {
    /// The estimate, one pose per accepted scan.
    est: PoseTrack,
    /// Ground truth at the same scans.
    gt: PoseTrack,
    /// Wall time of each step but the reset frame's, ms.
    latency_ms: Vec<f64>,
    /// The health words added up.
    health: HealthCounts,
    /// Messages in demo.mcap.
    messages: u64,
}

/// Steps `engine` through every scan of `descent`, recording the estimate (TUM, MCAP) and the
/// ground truth (TUM) into `out`.
fn fly(descent: &Descent, engine: &mut Engine, out: &Path, clouds: bool) -> Result<Flight, String> {
    let mcap = out.join("demo.mcap");
    let mut recorder =
        Recorder::create(&out.join("demo_tum.txt"), &mcap, clouds).map_err(|e| e.to_string())?;
    let mut gt_tum = TumWriter::create(&out.join("demo_gt_tum.txt")).map_err(|e| e.to_string())?;
    let frames = descent.frames();
    let progress = bar(frames as u64, "simulating and estimating");
    let (mut est, mut gt) = (PoseTrack::default(), PoseTrack::default());
    let mut latency_ms = Vec::with_capacity(frames);
    let mut health = HealthCounts::default();
    for frame in descent.iter() {
        progress.inc(1);
        let points = frame.xyz();
        let start = Instant::now();
        let step = engine.step(&points, frame.t_ns);
        let ms = start.elapsed().as_secs_f64() * 1e3;
        let estimate = match step {
            Ok(e) => e,
            Err(e) => {
                // A refused scan changes no state; the next good one pairs with the last.
                progress.println(format!("scan {}: {e}", frame.index));
                health.refuse();
                continue;
            }
        };
        if frame.index > 0 {
            latency_ms.push(ms);
        }
        health.count(&estimate.health);
        let truth = Some(&frame.w_t_l);
        recorder
            .record(frame.t_ns, frame.stamp, &estimate.pose, truth, &points)
            .map_err(|e| e.to_string())?;
        gt_tum
            .push(frame.stamp, &frame.w_t_l)
            .map_err(|e| e.to_string())?;
        est.push(frame.stamp, estimate.pose);
        gt.push(frame.stamp, frame.w_t_l);
    }
    progress.finish_and_clear();
    let messages = recorder.finish().map_err(|e| e.to_string())?;
    gt_tum.finish().map_err(|e| e.to_string())?;
    Ok(Flight {
        est,
        gt,
        latency_ms,
        health,
        messages,
    })
}

/// Prints the demo's table.
fn print_table(acc: &Accuracy, (p50, p99): (f64, f64), health: &HealthCounts) {
    println!();
    println!("| metric | value |");
    println!("|---|---|");
    println!(
        "| T_error (end drift / path length) | {:.2} % |",
        acc.t_error_pct
    );
    println!("| e^T (position RMSE, no alignment) | {:.1} m |", acc.e_t_m);
    println!(
        "| path length (ground truth) | {:.0} m |",
        acc.path_length_m
    );
    println!(
        "| roll / pitch / yaw MAE per frame | {:.3} / {:.3} / {:.3} ° |",
        acc.rpy_mae_deg[0], acc.rpy_mae_deg[1], acc.rpy_mae_deg[2]
    );
    println!(
        "| latency per scan, p50 / p99 (projection + alignment + network + so3 + refinement) | {p50:.2} / {p99:.2} ms |"
    );
    println!("| scans refused | {} |", health.refused);
    println!(
        "| estimates refined / flagged untrusted | {} / {} of {} |",
        health.refined, health.untrusted, health.estimates
    );
    println!();
}

/// Writes demo_metrics.json.
fn write_metrics(
    path: &Path,
    model: &Path,
    args: &DemoArgs,
    scans: usize,
    flight: &Flight,
    acc: &Accuracy,
    latency: (f64, f64),
) -> Result<(), String> {
    let metrics = serde_json::json!({
        "model": model.display().to_string(),
        "terrain_seed": args.terrain_seed,
        "trajectory_seed": args.trajectory_seed,
        "scans": scans,
        "refused": flight.health.refused,
        "refined": flight.health.refined,
        "untrusted": flight.health.untrusted,
        "accuracy": acc,
        "latency_ms": {"p50": latency.0, "p99": latency.1, "frames": flight.latency_ms.len()},
    });
    std::fs::write(path, format!("{metrics:#}\n")).map_err(|e| format!("{}: {e}", path.display()))
}

/// Says what was written into `out`.
fn print_written(out: &Path, messages: u64, text: bool) {
    println!(
        "wrote {} ({messages} messages)",
        out.join("demo.mcap").display()
    );
    println!(
        "wrote {} and {}",
        out.join("demo_tum.txt").display(),
        out.join("demo_gt_tum.txt").display()
    );
    println!(
        "wrote {}{}",
        out.join("demo.png").display(),
        if text {
            ""
        } else {
            " (no TrueType font found: no labels; install fonts-dejavu-core)"
        }
    );
    println!("wrote {}", out.join("demo_metrics.json").display());
}

/// Runs the demo.
pub fn demo(args: DemoArgs) -> Result<(), String> {
    let model = args
        .model
        .clone()
        .unwrap_or_else(|| shipped_model(PROFILE.model_file()));
    let descent = Descent::new(
        Scenario::LunarDescent,
        args.terrain_seed,
        args.trajectory_seed,
    )
    .ok_or("terrain generation failed")?;
    let cfg = PROFILE
        .engine_config_for(&model)
        .map_err(|e| format!("{}: {e}", model.display()))?;
    let mut engine =
        Engine::from_path(&model, cfg).map_err(|e| format!("{}: {e}", model.display()))?;
    std::fs::create_dir_all(&args.out).map_err(|e| format!("{}: {e}", args.out.display()))?;
    println!(
        "lunar descent: terrain {} (test split, never seen in training), trajectory {}, {} scans at {} Hz; model {}",
        args.terrain_seed,
        args.trajectory_seed,
        descent.frames(),
        1e9 / PROFILE.frame_period_ns() as f64,
        model.display()
    );
    let flight = fly(&descent, &mut engine, &args.out, !args.no_clouds)?;
    let acc = accuracy(&flight.est, &flight.gt).ok_or("fewer than two estimates")?;
    let latency = (
        percentile(&flight.latency_ms, 0.5),
        percentile(&flight.latency_ms, 0.99),
    );
    let png = args.out.join("demo.png");
    let plot = trajectory_png(
        &png,
        &format!(
            "lunar descent, terrain {}: flight model + refinement (red) against ground truth (black); T_error {:.2} %",
            args.terrain_seed, acc.t_error_pct
        ),
        &flight.est,
        &flight.gt,
        &site_frame(&descent),
    )
    .map_err(|e| e.to_string())?;
    let metrics_path = args.out.join("demo_metrics.json");
    write_metrics(
        &metrics_path,
        &model,
        &args,
        descent.frames(),
        &flight,
        &acc,
        latency,
    )?;
    print_table(&acc, latency, &flight.health);
    print_written(&args.out, flight.messages, plot.text);
    Ok(())
}
