//! `lidarpose dataset`: the training dataset, split by terrain seed, in parallel.

use crate::common::{check_room, ProjectionArgs};
use clap::Args;
use lidarpose_core::ProjectionConfig;
use lidarpose_std::sim::dataset::{self, DatasetConfig};
use lidarpose_std::sim::sequence::SequenceOutputs;
use lidarpose_std::sim::Scenario;
use lidarpose_verify::progress::bar;
use std::path::PathBuf;

/// Options of `lidarpose dataset`.
#[derive(Args)]
pub struct DatasetArgs {
    /// Output folder (sequences already in it are never overwritten: the run stops).
    #[arg(long, default_value = "out/dataset")]
    out: PathBuf,
    /// Trajectories in all, half per scenario.
    #[arg(long, default_value_t = 120)]
    trajectories: usize,
    /// Only this scenario's sequences (`lunar-descent` or `drone-mockup`), the same ones the
    /// full dataset holds: `lunar-descent` or `drone-mockup`.
    #[arg(long)]
    scenario: Option<Scenario>,
    /// Trajectories per terrain.
    #[arg(long, default_value_t = 3)]
    per_terrain: usize,
    /// Master seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Worker threads (default: all cores).
    #[arg(long)]
    jobs: Option<usize>,
    /// Also write the KITTI folders.
    #[arg(long)]
    kitti: bool,
    /// Also write the MCAP recordings.
    #[arg(long)]
    mcap: bool,
    /// Fly the drone's mock-up inside a seeded flight room (walls, crates, tripods) instead
    /// of on the open floor.
    #[arg(long, alias = "arena")]
    room: bool,
    /// The frame images: `depth` (the profiles' projections) or `rse` (the flash LiDAR's
    /// range, slope and elevation images, issue #21; with `--scenario lunar-descent`). The
    /// plane overrides apply on top of it (`--plane-h 128 --plane-w 64`: the paper's 768 × 64
    /// pair input).
    #[arg(long, default_value = "depth", value_parser = ["depth", "rse"])]
    modality: String,
    #[command(flatten)]
    projection: ProjectionArgs,
}

/// Runs `lidarpose dataset`.
pub fn make_dataset(args: DatasetArgs) -> Result<(), String> {
    if let Some(jobs) = args.jobs {
        rayon::ThreadPoolBuilder::new()
            .num_threads(jobs)
            .build_global()
            .map_err(|e| e.to_string())?;
    }
    check_room(args.room, args.scenario, false)?;
    let cfg = DatasetConfig {
        trajectories: args.trajectories,
        per_terrain: args.per_terrain,
        seed: args.seed,
        only: args.scenario,
        room: args.room,
        ..DatasetConfig::default()
    };
    let outputs = SequenceOutputs {
        kitti: args.kitti,
        tum: true,
        mcap: args.mcap,
        tensors: Some(ProjectionConfig::default()),
        align: None,
    };
    // Overrides apply on top of the default of the drone scenario if given; the `rse`
    // modality is the flash profile's, with the overrides on top.
    let projection = if args.modality == "rse" {
        if args.scenario != Some(Scenario::LunarDescent) {
            return Err(
                "--modality rse is the flash LiDAR's: it needs --scenario lunar-descent".into(),
            );
        }
        let rse = Scenario::LunarDescent
            .profile()
            .rse_projection()
            .ok_or("the lunar profile has no rse projection")?;
        Some(args.projection.apply(rse))
    } else {
        args.projection.any().then(|| {
            args.projection
                .apply(Scenario::DroneMockup.profile().projection())
        })
    };
    if let Some(p) = projection {
        p.validate().map_err(|e| format!("projection: {e}"))?;
    }
    std::fs::create_dir_all(&args.out).map_err(|e| format!("{}: {e}", args.out.display()))?;
    let pb = bar(cfg.trajectories as u64, "dataset");
    let started = std::time::Instant::now();
    let index = dataset::run_dataset(&cfg, &args.out, &outputs, projection, |done, _| {
        pb.set_position(done as u64)
    })
    .map_err(|e| e.to_string())?;
    pb.finish();
    let pairs: usize = index.iter().map(|e| e.summary.pairs).sum();
    println!(
        "{} sequences, {pairs} training pairs in {:.1} s; index at {}",
        index.len(),
        started.elapsed().as_secs_f64(),
        args.out.join("index.json").display()
    );
    Ok(())
}
