//! `lidarpose demo`: the README's main job. A simulated lunar descent over a terrain of the
//! test split (never seen in training) runs through the shipped flight model and the
//! geometric refinement (the engine's default configuration); the demo prints
//! the paper's metrics and the latency, and writes the estimate as TUM and MCAP (Foxglove
//! schemas, with the scans and the ground truth) and a PNG plot against ground truth.

use crate::bar;
use clap::Args;
use lidarpose_core::health::HEALTH_REFINED;
use lidarpose_core::{Engine, EngineConfig};
use lidarpose_std::replay::Recorder;
use lidarpose_std::sim::{Descent, Scenario};
use lidarpose_verify::accuracy::{accuracy, Trajectory};
use lidarpose_verify::plot::trajectory_png;
use std::path::PathBuf;
use std::time::Instant;

/// Options of `lidarpose demo`.
#[derive(Args)]
pub struct DemoArgs {
    /// Output folder: demo.mcap, demo_tum.txt, demo_gt_tum.txt, demo.png, demo_metrics.json.
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// The model (default: the shipped lunar flight model).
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

/// The shipped models folder, from the build's source tree, or `models/` under the
/// working directory.
pub fn shipped_model(name: &str) -> PathBuf {
    let built = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../models")
        .join(name);
    if built.exists() {
        built
    } else {
        PathBuf::from("models").join(name)
    }
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let ix = ((sorted.len() - 1) as f64 * p).round() as usize;
    sorted[ix.min(sorted.len() - 1)]
}

/// Runs the demo.
pub fn demo(args: DemoArgs) -> Result<(), String> {
    let model = args.model.unwrap_or_else(|| shipped_model("flight.onnx"));
    let descent = Descent::new(
        Scenario::LunarDescent,
        args.terrain_seed,
        args.trajectory_seed,
    )
    .ok_or("terrain generation failed")?;
    let mut engine = Engine::from_path(&model, EngineConfig::flash_lunar())
        .map_err(|e| format!("{}: {e}", model.display()))?;
    std::fs::create_dir_all(&args.out).map_err(|e| format!("{}: {e}", args.out.display()))?;
    let mcap = args.out.join("demo.mcap");
    let tum = args.out.join("demo_tum.txt");
    let mut recorder = Recorder::create(&tum, &mcap, !args.no_clouds).map_err(|e| e.to_string())?;
    let mut gt_tum = lidarpose_std::io::TumWriter::create(&args.out.join("demo_gt_tum.txt"))
        .map_err(|e| e.to_string())?;

    let frames = descent.frames();
    println!(
        "lunar descent: terrain {} (test split, never seen in training), trajectory {}, {} scans at 2 Hz; model {}",
        args.terrain_seed,
        args.trajectory_seed,
        frames,
        model.display()
    );
    let progress = bar(frames as u64, "simulating and estimating");
    let (mut est, mut gt) = (Trajectory::default(), Trajectory::default());
    let mut latency_ms = Vec::with_capacity(frames);
    let mut refused = 0;
    let (mut refined, mut untrusted) = (0usize, 0usize);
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
                refused += 1;
                continue;
            }
        };
        if frame.index > 0 {
            latency_ms.push(ms);
        }
        refined += usize::from(estimate.health.has(HEALTH_REFINED));
        untrusted += usize::from(!estimate.health.trusted());
        recorder
            .record(
                frame.t_ns,
                frame.stamp,
                &estimate.pose,
                Some(&frame.w_t_l),
                &points,
            )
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

    let acc = accuracy(&est, &gt).ok_or("fewer than two estimates")?;
    latency_ms.sort_by(f64::total_cmp);
    let (p50, p99) = (percentile(&latency_ms, 0.5), percentile(&latency_ms, 0.99));
    let png = args.out.join("demo.png");
    let plot = trajectory_png(
        &png,
        &format!(
            "lunar descent, terrain {}: flight model + refinement (red) against ground truth (black); T_error {:.2} %",
            args.terrain_seed, acc.t_error_pct
        ),
        &est,
        &gt,
    )
    .map_err(|e| e.to_string())?;
    let metrics = serde_json::json!({
        "model": model.display().to_string(),
        "terrain_seed": args.terrain_seed,
        "trajectory_seed": args.trajectory_seed,
        "scans": frames,
        "refused": refused,
        "refined": refined,
        "untrusted": untrusted,
        "accuracy": acc,
        "latency_ms": {"p50": p50, "p99": p99, "frames": latency_ms.len()},
    });
    let metrics_path = args.out.join("demo_metrics.json");
    std::fs::write(&metrics_path, format!("{metrics:#}\n"))
        .map_err(|e| format!("{}: {e}", metrics_path.display()))?;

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
        "| latency per scan, p50 / p99 (projection + network + so3 + refinement) | {p50:.2} / {p99:.2} ms |"
    );
    println!("| scans refused | {refused} |");
    println!(
        "| estimates refined / flagged untrusted | {refined} / {untrusted} of {} |",
        est.len()
    );
    println!();
    println!("wrote {} ({messages} messages)", mcap.display());
    println!(
        "wrote {} and {}",
        tum.display(),
        args.out.join("demo_gt_tum.txt").display()
    );
    println!(
        "wrote {}{}",
        png.display(),
        if plot.text {
            ""
        } else {
            " (no TrueType font found: no labels; install fonts-dejavu-core)"
        }
    );
    println!("wrote {}", metrics_path.display());
    Ok(())
}
