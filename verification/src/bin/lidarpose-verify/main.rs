//! `lidarpose-verify`: what a landing programme runs before it trusts the component.
//!
//! * `golden`: the engine against onnxruntime's outputs for every shipped model;
//! * `timing`: per-frame latency by stage against a budget, or instruction counts under
//!   callgrind against `verification/budgets.json`;
//! * `accuracy`: an estimate (TUM) against ground truth (TUM): the paper's, evo's and KITTI's
//!   figures;
//! * `report`: the paper's Tables 5–7 on the test split, Markdown, JSON and PNG;
//! * `campaign`: a Monte Carlo of descents on unseen terrains, percentiles and requirements;
//! * `calibrate`: the refined row's sigmas calibrated per axis on validation, scored on test.
//!
//! Exit status: 0 pass, 1 a check failed, 2 the check could not run. Each subcommand has its
//! own module; the logic is the `lidarpose_verify` library's.

mod accuracy;
mod args;
mod calibrate;
mod campaign;
mod golden;
mod report;
mod timing;

use clap::{Parser, Subcommand};
use lidarpose_verify::shipped;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

// The frame arena serves the engine's per-frame allocations, as in the C library, so the
// timings are those of the flight configuration.
#[global_allocator]
static ALLOCATOR: lidarpose_core::engine::arena::FrameArena<std::alloc::System> =
    lidarpose_core::engine::arena::FrameArena::new(std::alloc::System);

#[derive(Parser)]
#[command(
    name = "lidarpose-verify",
    version,
    about = "Verification of lidarpose against stated numbers"
)]
struct Cli {
    /// The models folder (default: $LIDARPOSE_MODELS, else the repository's models/).
    #[arg(long, global = true)]
    models: Option<PathBuf>,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Every shipped model against its onnxruntime goldens (digests first).
    Golden(golden::GoldenArgs),
    /// Per-frame latency by stage against a budget; with --instructions, instruction counts
    /// under callgrind against a budget.
    Timing(timing::TimingArgs),
    /// (Internal) the frames that `timing --instructions` runs under callgrind.
    #[command(hide = true)]
    TimingChild(timing::ChildArgs),
    /// An estimate against ground truth, both TUM files (associated as evo does).
    Accuracy(accuracy::AccuracyArgs),
    /// The paper's Tables 5–7 on the test split, CNN-only against CNN-LSTM: report.md,
    /// report.json and PNG plots.
    Report(report::ReportArgs),
    /// A Monte Carlo of descents on terrains no dataset used, in parallel.
    Campaign(campaign::CampaignArgs),
    /// A per-axis calibration of the refined row's sigmas fitted on the validation split,
    /// then both splits scored as reported and as calibrated (issue #32).
    Calibrate(calibrate::CalibrateArgs),
}

/// A check that failed (1) or could not run (2).
enum Failure {
    Check(String),
    Setup(String),
}

fn setup<E: std::fmt::Display>(e: E) -> Failure {
    Failure::Setup(e.to_string())
}

/// Writes `value` as pretty JSON to `path` and says so.
fn write_json(path: &Path, value: &impl serde::Serialize) -> Result<(), Failure> {
    let text = serde_json::to_string_pretty(value).map_err(setup)?;
    lidarpose_verify::report::write_text(path, &(text + "\n")).map_err(setup)?;
    println!("wrote {}", path.display());
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let models = cli.models.unwrap_or_else(shipped::models_dir);
    let result = match cli.command {
        Command::Golden(args) => golden::run(&models, args),
        Command::Timing(args) => timing::run(&models, args),
        Command::TimingChild(args) => timing::child(args),
        Command::Accuracy(args) => accuracy::run(args),
        Command::Report(args) => report::run(&models, args),
        Command::Campaign(args) => campaign::run(&models, args),
        Command::Calibrate(args) => calibrate::run(&models, args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure::Check(m)) => {
            eprintln!("{m}");
            ExitCode::from(1)
        }
        Err(Failure::Setup(m)) => {
            eprintln!("error: {m}");
            ExitCode::from(2)
        }
    }
}
