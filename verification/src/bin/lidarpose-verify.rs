//! `lidarpose-verify`: what a landing programme runs before it trusts the component.
//!
//! * `golden`: the engine against onnxruntime's outputs for every shipped model;
//! * `timing`: per-frame latency by stage against a budget, or instruction counts under
//!   callgrind against `verification/budgets.json`;
//! * `accuracy`: an estimate (TUM) against ground truth (TUM): the paper's, evo's and KITTI's
//!   figures;
//! * `report`: the paper's Tables 5–7 on the test split, Markdown, JSON and PNG;
//! * `campaign`: a Monte Carlo of descents on unseen terrains, percentiles and requirements.
//!
//! Exit status: 0 pass, 1 a check failed, 2 the check could not run.

use clap::ValueEnum;
use clap::{Args, Parser, Subcommand};
use lidarpose_core::refine::{RefineConfig, Refinement};
use lidarpose_core::Engine;
use lidarpose_std::sim::dataset::Split;
use lidarpose_std::sim::Scenario;
use lidarpose_verify::accuracy::Trajectory;
use lidarpose_verify::args::{progress_bar as bar, ScenarioArg};
use lidarpose_verify::run::{engine_config, flight_model, shipped_rows, RowKind, RowSpec};
use lidarpose_verify::{golden, metrics, report, shipped, timing};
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
    Golden {
        /// Also write the reports as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// Per-frame latency by stage against a budget; with --instructions, instruction counts
    /// under callgrind against a budget.
    Timing(TimingArgs),
    /// (Internal) the frames that `timing --instructions` runs under callgrind.
    #[command(hide = true)]
    TimingChild {
        #[arg(long)]
        no_refine: bool,
        #[arg(long)]
        scans: PathBuf,
        #[arg(long)]
        model: PathBuf,
        #[arg(long, value_enum)]
        scenario: ScenarioArg,
    },
    /// An estimate against ground truth, both TUM files (associated as evo does).
    Accuracy {
        /// The estimate.
        #[arg(long)]
        est: PathBuf,
        /// The ground truth.
        #[arg(long)]
        gt: PathBuf,
        /// Also write the metrics as JSON here.
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// The paper's Tables 5–7 on the test split, CNN-only against CNN-LSTM: report.md,
    /// report.json and PNG plots.
    Report {
        /// Output folder.
        #[arg(long, default_value = "out/report")]
        out: PathBuf,
        /// Scenarios (default: both).
        #[arg(long, value_enum)]
        scenario: Vec<ScenarioArg>,
        /// The split: test (what is reported) or val (for choosing settings).
        #[arg(long, value_enum, default_value = "test")]
        split: SplitArg,
        #[command(flatten)]
        refine: RefineArgs,
    },
    /// A Monte Carlo of descents on terrains no dataset used, in parallel.
    Campaign {
        /// Scenario.
        #[arg(long, value_enum)]
        scenario: ScenarioArg,
        /// Runs.
        #[arg(long, default_value_t = 100)]
        runs: u64,
        /// Seed: run i flies terrain 1,000,000 + seed + i.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Output folder: campaign_<scenario>_<seed>.json and .md.
        #[arg(long, default_value = "out/campaign")]
        out: PathBuf,
        #[command(flatten)]
        refine: RefineArgs,
    },
}

/// A dataset split on the command line.
#[derive(Copy, Clone, ValueEnum)]
enum SplitArg {
    /// Terrains never seen in training nor used for choices.
    Test,
    /// The validation split.
    Val,
}

/// Overrides of the shipped refinement settings (for choosing them on the validation split).
#[derive(Args, Clone, Copy)]
struct RefineArgs {
    /// Gauss–Newton iterations.
    #[arg(long)]
    refine_iterations: Option<u8>,
    /// Subsampling stride over the grid cells.
    #[arg(long)]
    refine_stride: Option<u16>,
    /// Huber's k, cell footprints.
    #[arg(long)]
    refine_huber: Option<f32>,
    /// Match gate, cell footprints.
    #[arg(long)]
    refine_max_distance: Option<f32>,
}

/// The scenario's rows with the refinement overrides applied.
fn rows(sc: Scenario, o: RefineArgs) -> Vec<RowSpec> {
    let patch = |mut r: RefineConfig| {
        if let Refinement::Projective { iterations, stride } = &mut r.mode {
            *iterations = o.refine_iterations.unwrap_or(*iterations);
            *stride = o.refine_stride.unwrap_or(*stride);
        }
        r.huber = o.refine_huber.unwrap_or(r.huber);
        r.max_distance = o.refine_max_distance.unwrap_or(r.max_distance);
        r
    };
    shipped_rows(sc)
        .into_iter()
        .map(|mut row| {
            row.kind = match row.kind {
                RowKind::Network(r) => RowKind::Network(r.map(patch)),
                RowKind::Geometric(r) => RowKind::Geometric(patch(r)),
            };
            row
        })
        .collect()
}

/// Options of `timing`.
#[derive(Args)]
struct TimingArgs {
    /// Frames to measure (after the reset frame).
    #[arg(long, default_value_t = 1000)]
    frames: usize,
    /// Wall-time budget per frame, ms (every frame must fit).
    #[arg(long, default_value_t = 100.0)]
    budget_ms: f64,
    /// Scenario (its first test-split descent supplies the scans).
    #[arg(long, value_enum, default_value = "lunar-descent")]
    scenario: ScenarioArg,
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

/// A check that failed (1) or could not run (2).
enum Failure {
    Check(String),
    Setup(String),
}

fn setup<E: std::fmt::Display>(e: E) -> Failure {
    Failure::Setup(e.to_string())
}

fn write_json(path: &Path, value: &impl serde::Serialize) -> Result<(), Failure> {
    let text = serde_json::to_string_pretty(value).map_err(setup)?;
    report::write_text(path, &(text + "\n")).map_err(setup)?;
    println!("wrote {}", path.display());
    Ok(())
}

fn golden_cmd(models: &Path, json: Option<PathBuf>) -> Result<(), Failure> {
    let reports = golden::check_all(models).map_err(|e| Failure::Check(format!("golden: {e}")))?;
    let mut failed = Vec::new();
    println!("| model | frames | elements | output | worst |d| | worst excess over tolerance | at frame, index | tract | onnxruntime | result |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for r in &reports {
        for w in &r.worst {
            println!(
                "| {} | {} | {} | {} | {:.3e} | {:.3e} | {}, {} | {} | {} | {} |",
                r.model,
                r.frames,
                r.elements,
                w.output,
                w.abs_diff,
                w.excess,
                w.frame,
                w.index,
                w.tract,
                w.golden,
                if w.excess <= 0.0 { "pass" } else { "FAIL" }
            );
        }
        if !r.pass() {
            failed.push(r.model.clone());
        }
    }
    if let Some(path) = json {
        write_json(&path, &reports)?;
    }
    if failed.is_empty() {
        println!(
            "golden: {} models pass (f32: 1e-5 abs + 1e-6 rel)",
            reports.len()
        );
        Ok(())
    } else {
        Err(Failure::Check(format!(
            "golden: FAIL: {}",
            failed.join(", ")
        )))
    }
}

/// The engine configuration of a scenario, refinement on (shipped) or off.
fn config(sc: Scenario, no_refine: bool) -> lidarpose_core::EngineConfig {
    let mut cfg = engine_config(sc);
    if no_refine {
        cfg.refine = RefineConfig::off(cfg.refine.sensor);
    }
    cfg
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

fn timing_cmd(models: &Path, args: TimingArgs) -> Result<(), Failure> {
    let TimingArgs {
        frames,
        budget_ms,
        scenario,
        model,
        instructions,
        no_refine,
        budget_instructions,
        json,
    } = args;
    let sc: Scenario = scenario.into();
    let model = model.unwrap_or_else(|| models.join(flight_model(sc)));
    println!(
        "simulating {} scans of the first {} test descent",
        frames + 1,
        sc.name()
    );
    let scans = timing::timing_scans(sc, frames).map_err(setup)?;
    if instructions {
        let budget = match budget_instructions {
            Some(b) => b,
            None => budget_from_file(&model, no_refine)?,
        };
        let dir = std::env::temp_dir().join(format!("lidarpose-scans-{}", std::process::id()));
        timing::write_scans(&dir, &scans).map_err(setup)?;
        let exe = std::env::current_exe().map_err(setup)?;
        let name = match scenario {
            ScenarioArg::LunarDescent => "lunar-descent",
            ScenarioArg::DroneMockup => "drone-mockup",
        };
        let child: Vec<String> = vec![
            exe.display().to_string(),
            "timing-child".into(),
            "--scans".into(),
            dir.display().to_string(),
            "--model".into(),
            model.display().to_string(),
            "--scenario".into(),
            name.into(),
        ];
        let child = if no_refine {
            [child, vec!["--no-refine".into()]].concat()
        } else {
            child
        };
        println!(
            "running {} frames under callgrind (about a second each)",
            frames + 1
        );
        let r = timing::callgrind_counts(&child, Some(budget));
        let _ = std::fs::remove_dir_all(&dir);
        let r = r.map_err(setup)?;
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
        if let Some(path) = json {
            write_json(&path, &r)?;
        }
        return if r.pass {
            Ok(())
        } else {
            Err(Failure::Check(format!(
                "timing: {} instructions exceed the budget {budget}",
                r.max
            )))
        };
    }
    let mut engine = Engine::from_path(&model, config(sc, no_refine))
        .map_err(|e| setup(format!("{}: {e}", model.display())))?;
    let period = engine.config().frame_period_ns;
    let steps = timing::run_frames(&mut engine, &scans, period).map_err(setup)?;
    let r = timing::wall_report(&steps, budget_ms);
    println!("{}: {} frames, ms", model.display(), r.frames);
    println!("| stage | min | p50 | p99 | max | p99/p50 |");
    println!("|---|---|---|---|---|---|");
    for (name, s) in [
        ("step (wall)", r.total),
        ("projection", r.projection),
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
        "budget {budget_ms} ms per frame, largest {:.3} ms: {}",
        r.total.max,
        if r.pass { "pass" } else { "FAIL" }
    );
    if let Some(path) = json {
        write_json(&path, &r)?;
    }
    if r.pass {
        Ok(())
    } else {
        Err(Failure::Check(format!(
            "timing: a frame took {:.3} ms, over the {budget_ms} ms budget",
            r.total.max
        )))
    }
}

fn timing_child(
    scans: &Path,
    model: &Path,
    scenario: ScenarioArg,
    no_refine: bool,
) -> Result<(), Failure> {
    let scans = timing::read_scans(scans).map_err(setup)?;
    let mut engine = Engine::from_path(model, config(scenario.into(), no_refine))
        .map_err(|e| setup(format!("{}: {e}", model.display())))?;
    let period = engine.config().frame_period_ns;
    timing::run_frames(&mut engine, &scans, period).map_err(setup)?;
    Ok(())
}

fn read_trajectory(path: &Path) -> Result<Trajectory, Failure> {
    let poses = lidarpose_std::io::tum::read_tum(path)
        .map_err(|e| setup(format!("{}: {e}", path.display())))?;
    let mut t = Trajectory::default();
    for (s, p) in poses {
        t.push(s, p);
    }
    Ok(t)
}

fn accuracy_cmd(est: &Path, gt: &Path, json: Option<PathBuf>) -> Result<(), Failure> {
    let (e, g) = (read_trajectory(est)?, read_trajectory(gt)?);
    let m = metrics::metrics(&e, &g).ok_or_else(|| {
        setup(format!(
            "fewer than three poses associated within {} s ({} estimated, {} ground truth)",
            metrics::MAX_DIFF_S,
            e.len(),
            g.len()
        ))
    })?;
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
    if let Some(path) = json {
        write_json(&path, &m)?;
    }
    Ok(())
}

fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines().find_map(|l| {
                l.strip_prefix("model name")
                    .map(|v| v.trim_start_matches([' ', '\t', ':']).to_string())
            })
        })
        .unwrap_or_else(|| "an unknown CPU".into());
    format!("{} ({} threads)", cpu, rayon::current_num_threads())
}

fn report_cmd(
    models: &Path,
    out: &Path,
    scenarios: Vec<ScenarioArg>,
    split: SplitArg,
    refine: RefineArgs,
) -> Result<(), Failure> {
    let scenarios: Vec<Scenario> = if scenarios.is_empty() {
        vec![Scenario::LunarDescent, Scenario::DroneMockup]
    } else {
        scenarios.into_iter().map(Into::into).collect()
    };
    let split = match split {
        SplitArg::Test => Split::Test,
        SplitArg::Val => Split::Val,
    };
    std::fs::create_dir_all(out).map_err(|e| setup(format!("{}: {e}", out.display())))?;
    let mut reports = Vec::new();
    for sc in scenarios {
        let n = lidarpose_verify::run::split_descents(sc, split).len();
        let progress = bar(n as u64, &format!("{} {} split", sc.name(), split.name()));
        let r = report::scenario_report(models, sc, &rows(sc, refine), split, out, &|| {
            progress.inc(1)
        })
        .map_err(setup)?;
        progress.finish_and_clear();
        reports.push(r);
    }
    let command: Vec<String> = std::env::args().skip(1).collect();
    let md = report::markdown(
        &reports,
        &format!("lidarpose-verify {}", command.join(" ")),
        &machine(),
    );
    let path = out.join("report.md");
    report::write_text(&path, &md).map_err(setup)?;
    println!("{md}");
    println!("wrote {}", path.display());
    write_json(&out.join("report.json"), &reports)
}

fn campaign_cmd(
    models: &Path,
    scenario: ScenarioArg,
    runs: u64,
    seed: u64,
    out: &Path,
    refine: RefineArgs,
) -> Result<(), Failure> {
    let sc: Scenario = scenario.into();
    let progress = bar(runs, &format!("{} campaign", sc.name()));
    let c = report::campaign(models, sc, &rows(sc, refine), seed, runs, &|| {
        progress.inc(1)
    })
    .map_err(setup)?;
    progress.finish_and_clear();
    let md = report::campaign_markdown(&c);
    println!("{md}");
    let stem = out.join(format!("campaign_{}_{seed}", sc.name()));
    report::write_text(&stem.with_extension("md"), &md).map_err(setup)?;
    write_json(&stem.with_extension("json"), &c)?;
    if c.requirements.iter().all(|r| r.pass) {
        Ok(())
    } else {
        Err(Failure::Check(
            "campaign: a requirement fails (see the table)".into(),
        ))
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let models = cli.models.unwrap_or_else(shipped::models_dir);
    let result = match cli.command {
        Command::Golden { json } => golden_cmd(&models, json),
        Command::Timing(args) => timing_cmd(&models, args),
        Command::TimingChild {
            scans,
            model,
            scenario,
            no_refine,
        } => timing_child(&scans, &model, scenario, no_refine),
        Command::Accuracy { est, gt, json } => accuracy_cmd(&est, &gt, json),
        Command::Report {
            out,
            scenario,
            split,
            refine,
        } => report_cmd(&models, &out, scenario, split, refine),
        Command::Campaign {
            scenario,
            runs,
            seed,
            out,
            refine,
        } => campaign_cmd(&models, scenario, runs, seed, &out, refine),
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
