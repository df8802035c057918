//! `lidarpose-verify accuracy`: an estimate against ground truth, both TUM files.

use crate::{setup, write_json, Failure};
use clap::Args;
use lidarpose_verify::accuracy::PoseTrack;
use lidarpose_verify::metrics::{self, Metrics};
use std::path::{Path, PathBuf};

/// Options of `accuracy`.
#[derive(Args)]
pub struct AccuracyArgs {
    /// The estimate.
    #[arg(long)]
    est: PathBuf,
    /// The ground truth.
    #[arg(long)]
    gt: PathBuf,
    /// Also write the metrics as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
}

fn read_track(path: &Path) -> Result<PoseTrack, Failure> {
    let poses = lidarpose_std::io::tum::read_tum(path)
        .map_err(|e| setup(format!("{}: {e}", path.display())))?;
    Ok(poses.into_iter().collect())
}

/// Prints the metrics as a Markdown table.
fn print_table(m: &Metrics) {
    let p = &m.paper;
    println!("| metric | value |");
    println!("|---|---|");
    println!("| poses associated | {} |", p.poses);
    println!("| ground-truth path length | {:.3} m |", p.path_length_m);
    println!(
        "| T_error (end-point drift / path length) | {:.3} % |",
        p.t_error_pct
    );
    println!("| e^T (position RMSE, no alignment) | {:.4} m |", p.e_t_m);
    println!(
        "| e^T after SE(3) Umeyama alignment | {:.4} m |",
        m.e_t_se3_m
    );
    println!(
        "| RPE over 1 frame (translation RMSE) | {:.5} m |",
        m.rpe_1frame_m
    );
    match &m.segments {
        Some(s) => println!(
            "| KITTI segment error ({} segments) | {:.3} % , {:.5} °/m |",
            s.segments, s.translation_pct, s.rotation_deg_per_m
        ),
        None => println!("| KITTI segment error | no segment fits |"),
    }
    for (i, axis) in ["roll", "pitch", "yaw"].iter().enumerate() {
        println!(
            "| {axis} error per frame, MAE ± std | {:.4} ± {:.4} ° |",
            p.rpy_mae_deg[i], p.rpy_std_deg[i]
        );
    }
}

/// Runs `accuracy`.
pub fn run(args: AccuracyArgs) -> Result<(), Failure> {
    let (e, g) = (read_track(&args.est)?, read_track(&args.gt)?);
    let m = metrics::metrics(&e, &g).ok_or_else(|| {
        setup(format!(
            "fewer than three poses associated within {} s ({} estimated, {} ground truth)",
            metrics::MAX_DIFF_S,
            e.len(),
            g.len()
        ))
    })?;
    print_table(&m);
    if let Some(path) = args.json {
        write_json(&path, &m)?;
    }
    Ok(())
}
