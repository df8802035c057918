//! `lidarpose`: the command line of lidarpose, one module per subcommand.
//!
//! * `lidarpose demo`: the main job, a simulated lunar descent (test split) through the
//!   shipped flight model: metrics, latency, health counts, MCAP, TUM and a plot;
//! * `lidarpose replay`: recorded scans (MCAP, KITTI folder, cloud files) through the engine:
//!   poses, MCAP, health counts and metrics against ground truth;
//! * `lidarpose simulate`: one simulated sequence (KITTI folder, TUM poses, MCAP, and
//!   optionally the training tensors and pictures);
//! * `lidarpose dataset`: the training dataset, split by terrain seed, in parallel;
//! * `lidarpose render`: the README pictures of terrains and scans.
//!
//! What they share (the scenario argument, the projection overrides, the progress bar, the
//! shipped models' folder) is in [`common`].

mod common;
mod dataset;
mod demo;
mod render;
mod replay;
mod simulate;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

// The frame arena serves the engine's per-frame allocations, as in the C library.
#[global_allocator]
static ALLOCATOR: lidarpose_core::engine::arena::FrameArena<std::alloc::System> =
    lidarpose_core::engine::arena::FrameArena::new(std::alloc::System);

#[derive(Parser)]
#[command(
    name = "lidarpose",
    version,
    about = "LiDAR relative pose estimation for planetary landers"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// The main job: a simulated lunar descent through the shipped flight model, with its
    /// metrics, latency, MCAP, TUM and plot (README).
    Demo(demo::DemoArgs),
    /// Recorded scans (MCAP, KITTI folder, cloud files) through the engine: poses, MCAP,
    /// metrics against ground truth.
    Replay(replay::ReplayArgs),
    /// Simulate one sequence.
    Simulate(simulate::SimulateArgs),
    /// Generate the training dataset.
    Dataset(dataset::DatasetArgs),
    /// Write the README pictures (terrains, one scan of each sensor).
    Render(render::RenderArgs),
}

fn main() -> ExitCode {
    let result = match Cli::parse().command {
        Command::Demo(args) => demo::demo(args),
        Command::Replay(args) => replay::replay(args),
        Command::Simulate(args) => simulate::simulate(args),
        Command::Dataset(args) => dataset::make_dataset(args),
        Command::Render(args) => render::render(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("lidarpose: {e}");
            ExitCode::FAILURE
        }
    }
}
