//! `lidarpose-verify report`: the paper's Tables 5–7 on a split, Markdown, JSON and PNG.

use crate::args::{RefineArgs, SplitArg};
use crate::{setup, write_json, Failure};
use clap::Args;
use lidarpose_std::sim::dataset::Split;
use lidarpose_std::sim::scenario::SCENARIOS;
use lidarpose_std::sim::Scenario;
use lidarpose_verify::progress::bar as progress_bar;
use lidarpose_verify::report;
use lidarpose_verify::run::{rse_rows, split_descents};
use std::path::{Path, PathBuf};

/// Options of `report`.
#[derive(Args)]
pub struct ReportArgs {
    /// Output folder.
    #[arg(long, default_value = "out/report")]
    out: PathBuf,
    /// Scenarios (default: both): `lunar-descent` or `drone-mockup`.
    #[arg(long)]
    scenario: Vec<Scenario>,
    /// The split: test (what is reported) or val (for choosing settings).
    #[arg(long, value_enum, default_value = "test")]
    split: SplitArg,
    /// Add the rows of the paper's range, slope and elevation modality (models/flight_rse.onnx,
    /// alone and refined) where the scenario has it (issue #21: the lunar flash).
    #[arg(long)]
    rse: bool,
    #[command(flatten)]
    refine: RefineArgs,
}

/// The CPU model and the worker threads, for the report's header.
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

/// Runs `report`.
pub fn run(models: &Path, args: ReportArgs) -> Result<(), Failure> {
    let ReportArgs {
        out,
        scenario,
        split,
        rse,
        refine,
    } = args;
    let scenarios: Vec<Scenario> = if scenario.is_empty() {
        SCENARIOS.to_vec()
    } else {
        scenario
    };
    let split: Split = split.into();
    std::fs::create_dir_all(&out).map_err(|e| setup(format!("{}: {e}", out.display())))?;
    let mut reports = Vec::new();
    for sc in scenarios {
        let n = split_descents(sc, split).len();
        let progress = progress_bar(n as u64, &format!("{} {} split", sc.name(), split.name()));
        let mut rows = refine.rows(sc);
        if rse {
            rows.extend(refine.patched(rse_rows(sc)));
        }
        let r = report::scenario_report(models, sc, &rows, split, &out, &|| progress.inc(1))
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
