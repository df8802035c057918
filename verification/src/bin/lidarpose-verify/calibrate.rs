//! `lidarpose-verify calibrate`: a per-axis calibration of the refined rows' sigmas
//! (`σ² = a · σ_H² + b`, `calibration_fit.rs`) fitted on the validation split, then the
//! validation and test splits scored with the sigmas as reported and as calibrated.

use crate::{setup, write_json, Failure};
use clap::Args;
use lidarpose_core::health::Health;
use lidarpose_std::sim::dataset::Split;
use lidarpose_std::sim::Scenario;
use lidarpose_verify::calibration::{markdown, track_errors, Calibration};
use lidarpose_verify::calibration_fit::{counts_with, fit, AxisFit};
use lidarpose_verify::campaign::run_all;
use lidarpose_verify::progress::bar as progress_bar;
use lidarpose_verify::run::{rse_rows, shipped_rows, split_descents, RowKind, RowSpec};
use std::path::{Path, PathBuf};

/// Options of `calibrate`.
#[derive(Args)]
pub struct CalibrateArgs {
    /// Scenario: `lunar-descent` or `drone-mockup`.
    #[arg(long)]
    scenario: Scenario,
    /// The paper's range, slope and elevation model (models/flight_rse.onnx) in place of
    /// the depth model, where the scenario has it.
    #[arg(long)]
    rse: bool,
    /// Output folder: calibrate_<scenario>[_rse].json and .md.
    #[arg(long, default_value = "out/calibrate")]
    out: PathBuf,
}

/// What `calibrate` writes.
#[derive(serde::Serialize)]
struct CalibrateReport {
    scenario: &'static str,
    row: &'static str,
    /// Per axis (rx ry rz tx ty tz), fitted on validation.
    fits: [Option<AxisFit>; 6],
    validation_reported: Calibration,
    validation_calibrated: Calibration,
    test_reported: Calibration,
    test_calibrated: Calibration,
}

/// The refined row of the scenario (depth, or rse).
fn refined_row(sc: Scenario, rse: bool) -> Option<RowSpec> {
    let rows = if rse { rse_rows(sc) } else { shipped_rows(sc) };
    rows.into_iter()
        .find(|r| matches!(r.kind, RowKind::Network(Some(_))))
}

/// Every scored frame of `row` over a split.
fn split_frames(
    models: &Path,
    sc: Scenario,
    row: &RowSpec,
    split: Split,
) -> Result<Vec<([f64; 6], Health)>, Failure> {
    let specs = split_descents(sc, split);
    let progress = progress_bar(
        specs.len() as u64,
        &format!("{} {}", sc.name(), split.name()),
    );
    let runs = run_all(models, sc, std::slice::from_ref(row), &specs, &|| {
        progress.inc(1)
    })
    .map_err(setup)?;
    progress.finish_and_clear();
    Ok(runs
        .iter()
        .flat_map(|run| {
            run.rows
                .iter()
                .flat_map(|r| track_errors(&r.est.poses, &r.frames, &run.gt.poses))
        })
        .collect())
}

/// Runs `calibrate`.
pub fn run(models: &Path, args: CalibrateArgs) -> Result<(), Failure> {
    let sc = args.scenario;
    let row = refined_row(sc, args.rse)
        .ok_or_else(|| setup(format!("{} has no rse model", sc.name())))?;
    let val = split_frames(models, sc, &row, Split::Val)?;
    let fits = fit(&val);
    let test = split_frames(models, sc, &row, Split::Test)?;
    let none = [None; 6];
    let report = CalibrateReport {
        scenario: sc.name(),
        row: row.label,
        fits,
        validation_reported: counts_with(&val, &none).summary(),
        validation_calibrated: counts_with(&val, &fits).summary(),
        test_reported: counts_with(&test, &none).summary(),
        test_calibrated: counts_with(&test, &fits).summary(),
    };
    let labels = [
        ("validation, as reported", &report.validation_reported),
        ("validation, calibrated", &report.validation_calibrated),
        ("test, as reported", &report.test_reported),
        ("test, calibrated", &report.test_calibrated),
    ];
    let rows: Vec<(&str, &str, &Calibration)> =
        labels.iter().map(|(l, c)| (sc.name(), *l, *c)).collect();
    let mut md = format!(
        "**{} — {}: σ² = a σ_H² + b per axis, fitted on validation**\n\n| axis | a | √b |\n|---|---|---|\n",
        sc.name(),
        row.label
    );
    for (axis, f) in lidarpose_verify::calibration::AXES.iter().zip(&fits) {
        let (scale, unit) = if axis.starts_with('r') {
            (180.0 / std::f64::consts::PI, "°")
        } else {
            (1e3, "mm")
        };
        md += &match f {
            Some(f) => format!(
                "| {axis} | {:.3} | {:.4} {unit} |\n",
                f.a,
                scale * f.b.sqrt()
            ),
            None => format!("| {axis} | – | – |\n"),
        };
    }
    md += "\n";
    md += &markdown(&rows);
    println!("{md}");
    let stem = format!(
        "calibrate_{}{}",
        sc.name(),
        if args.rse { "_rse" } else { "" }
    );
    std::fs::create_dir_all(&args.out)
        .map_err(|e| setup(format!("{}: {e}", args.out.display())))?;
    let md_path = args.out.join(format!("{stem}.md"));
    lidarpose_verify::report::write_text(&md_path, &md).map_err(setup)?;
    println!("wrote {}", md_path.display());
    write_json(&args.out.join(format!("{stem}.json")), &report)
}
