//! `lidarpose-verify timing`: per-frame latency by stage against a budget, or instruction
//! counts under callgrind (the hidden `timing-child` runs the frames there).

use crate::{setup, write_json, Failure};
use clap::Args;
use lidarpose_core::refine::RefineConfig;
use lidarpose_core::{Engine, EngineConfig};
use lidarpose_std::sim::Scenario;
use lidarpose_verify::timing::{self, InstructionReport, WallReport};
use std::path::{Path, PathBuf};

/// Options of `timing`.
#[derive(Args)]
pub struct TimingArgs {
    /// Frames to measure (after the reset frame); a descent shorter than that is played
    /// forward and back.
    #[arg(long, default_value_t = 1000)]
    frames: usize,
    /// Wall-time budget per frame, ms (every frame must fit).
    #[arg(long, default_value_t = 100.0)]
    budget_ms: f64,
    /// Scenario, `lunar-descent` or `drone-mockup` (its first test-split descent supplies the
    /// scans).
    #[arg(long, default_value = "lunar-descent")]
    scenario: Scenario,
    /// Model file (default: the scenario's CNN-LSTM flight model).
    #[arg(long)]
    model: Option<PathBuf>,
    /// Count instructions under callgrind instead of timing.
    #[arg(long)]
    instructions: bool,
    /// The network alone: refinement off (default: the shipped configuration, refinement on).
    #[arg(long)]
    no_refine: bool,
    /// Instruction budget per frame (default: verification/budgets.json for the model).
    #[arg(long)]
    budget_instructions: Option<u64>,
    /// Also write the report as JSON here.
    #[arg(long)]
    json: Option<PathBuf>,
}

/// Options of the hidden `timing-child`.
#[derive(Args)]
pub struct ChildArgs {
    #[arg(long)]
    no_refine: bool,
    #[arg(long)]
    scans: PathBuf,
    #[arg(long)]
    model: PathBuf,
    #[arg(long)]
    scenario: Scenario,
}

/// The engine configuration of a scenario's sensor profile for `model` (the projection of
/// the modality it declares), refinement on (shipped) or off.
fn config(sc: Scenario, model: &Path, no_refine: bool) -> Result<EngineConfig, Failure> {
    let mut cfg = sc
        .profile()
        .engine_config_for(model)
        .map_err(|e| setup(format!("{}: {e}", model.display())))?;
    if no_refine {
        cfg.refine = RefineConfig::off(cfg.refine.sensor);
    }
    Ok(cfg)
}

/// The instruction budget of a model (and refinement setting) from verification/budgets.json.
fn budget_from_file(model: &Path, no_refine: bool) -> Result<u64, Failure> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("budgets.json");
    let text =
        std::fs::read_to_string(&path).map_err(|e| setup(format!("{}: {e}", path.display())))?;
    let v: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| setup(format!("{}: {e}", path.display())))?;
    let name = model
        .file_name()
        .and_then(|n| n.to_str())
        .unwrap_or_default();
    let name = format!("{name}{}", if no_refine { " (no refinement)" } else { "" });
    v["instructions_per_frame"][name.as_str()]["budget"]
        .as_u64()
        .ok_or_else(|| {
            setup(format!(
                "{}: no instructions_per_frame.{name}.budget",
                path.display()
            ))
        })
}

/// The reset frame and `frames` more from the scenario's first test descent, saying whether
/// the descent is long enough or is played forward and back.
fn scans(sc: Scenario, frames: usize) -> Result<Vec<Vec<[f32; 3]>>, Failure> {
    let descent = timing::timing_descent(sc).map_err(setup)?;
    let have = descent.frames();
    if frames < have {
        println!(
            "simulating {} scans of the first {} test descent",
            frames + 1,
            sc.name()
        );
    } else {
        println!(
            "the first {} test descent has {have} scans; it is played forward and back \
             (ping-pong, no reset) to time {frames} frames after the reset frame",
            sc.name()
        );
    }
    timing::timing_scans(&descent, frames).map_err(setup)
}

/// Runs `timing`.
pub fn run(models: &Path, args: TimingArgs) -> Result<(), Failure> {
    let sc = args.scenario;
    let model = args
        .model
        .clone()
        .unwrap_or_else(|| models.join(sc.profile().model_file()));
    let scans = scans(sc, args.frames)?;
    if args.instructions {
        instructions(&args, sc, &model, &scans)
    } else {
        wall(&args, sc, &model, &scans)
    }
}

/// The wall-time run: every frame's step against `--budget-ms`.
fn wall(
    args: &TimingArgs,
    sc: Scenario,
    model: &Path,
    scans: &[Vec<[f32; 3]>],
) -> Result<(), Failure> {
    let mut engine = Engine::from_path(model, config(sc, model, args.no_refine)?)
        .map_err(|e| setup(format!("{}: {e}", model.display())))?;
    let period = engine.config().frame_period_ns;
    let steps = timing::run_frames(&mut engine, scans, period).map_err(setup)?;
    let budget_ms = args.budget_ms;
    let r = timing::wall_report(&steps, budget_ms);
    print_wall(model, &r);
    let largest = r.total.max;
    verdict(args, &r, r.pass, || {
        format!("timing: a frame took {largest:.3} ms, over the {budget_ms} ms budget")
    })
}

/// Writes `report` to `--json` when asked, then passes or fails with `failure`'s text.
fn verdict(
    args: &TimingArgs,
    report: &impl serde::Serialize,
    pass: bool,
    failure: impl FnOnce() -> String,
) -> Result<(), Failure> {
    if let Some(path) = &args.json {
        write_json(path, report)?;
    }
    if pass {
        Ok(())
    } else {
        Err(Failure::Check(failure()))
    }
}

fn print_wall(model: &Path, r: &WallReport) {
    println!("{}: {} frames, ms", model.display(), r.frames);
    println!("| stage | min | p50 | p99 | max | p99/p50 |");
    println!("|---|---|---|---|---|---|");
    for (name, s) in [
        ("step (wall)", r.total),
        ("projection", r.projection),
        ("alignment", r.align),
        ("inference", r.inference),
        ("so3", r.so3),
        ("refinement", r.refine),
    ] {
        println!(
            "| {name} | {:.3} | {:.3} | {:.3} | {:.3} | {:.2} |",
            s.min, s.p50, s.p99, s.max, s.p99_over_p50
        );
    }
    println!(
        "budget {} ms per frame, largest {:.3} ms: {}",
        r.budget_ms,
        r.total.max,
        if r.pass { "pass" } else { "FAIL" }
    );
}

/// The instruction-count run: the frames in a `timing-child` under callgrind, against
/// `--budget-instructions` or budgets.json.
fn instructions(
    args: &TimingArgs,
    sc: Scenario,
    model: &Path,
    scans: &[Vec<[f32; 3]>],
) -> Result<(), Failure> {
    let budget = match args.budget_instructions {
        Some(b) => b,
        None => budget_from_file(model, args.no_refine)?,
    };
    let dir = std::env::temp_dir().join(format!("lidarpose-scans-{}", std::process::id()));
    timing::write_scans(&dir, scans).map_err(setup)?;
    let exe = std::env::current_exe().map_err(setup)?;
    let mut child: Vec<String> = [
        &exe.display().to_string(),
        "timing-child",
        "--scans",
        &dir.display().to_string(),
        "--model",
        &model.display().to_string(),
        "--scenario",
        sc.name(),
    ]
    .map(String::from)
    .to_vec();
    if args.no_refine {
        child.push("--no-refine".into());
    }
    println!(
        "running {} frames under callgrind (about a second each)",
        scans.len()
    );
    let r = timing::callgrind_counts(&child, Some(budget));
    let _ = std::fs::remove_dir_all(&dir);
    let r = r.map_err(setup)?;
    print_instructions(model, &r, budget);
    let max = r.max;
    verdict(args, &r, r.pass, || {
        format!("timing: {max} instructions exceed the budget {budget}")
    })
}

fn print_instructions(model: &Path, r: &InstructionReport, budget: u64) {
    for (k, c) in r.counts.iter().enumerate() {
        println!("frame {:3}: {c:12} instructions", k + 1);
    }
    println!(
        "{}: reset frame {}; inference frames: min {}, median {}, max {}, spread {:.3} %; budget {} ({:.1} % headroom over the max): {}",
        model.display(),
        r.reset_frame,
        r.min,
        r.median,
        r.max,
        r.spread_pct,
        budget,
        100.0 * (budget as f64 / r.max as f64 - 1.0),
        if r.pass { "pass" } else { "FAIL" }
    );
}

/// Runs `timing-child`: the scans through the engine, one `measured_frame` per scan.
pub fn child(args: ChildArgs) -> Result<(), Failure> {
    let scans = timing::read_scans(&args.scans).map_err(setup)?;
    let cfg = config(args.scenario, &args.model, args.no_refine)?;
    let mut engine = Engine::from_path(&args.model, cfg)
        .map_err(|e| setup(format!("{}: {e}", args.model.display())))?;
    let period = engine.config().frame_period_ns;
    timing::run_frames(&mut engine, &scans, period).map_err(setup)?;
    Ok(())
}
