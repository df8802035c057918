//! Reports: the paper's tables on the test split (Table 5: T_error and e^T, with evo's and
//! KITTI's figures beside them; Table 6: time per frame; Table 7: roll/pitch/yaw errors),
//! CNN-only against CNN-LSTM, as Markdown and JSON, with PNG plots of the first test descent
//! (trajectories in plan view and altitude, position error against time, per-axis angle
//! errors); and the Markdown of a campaign.

use crate::campaign::{
    record, requirements, run_all, summarize, Requirement, RowSummary, RunRecord,
};
use crate::plot::{angle_errors_png, trajectories_png};
use crate::run::{load_rows, split_descents, DescentSpec, RowEstimator, RowSpec, RunError};
use crate::timing::{run_frames, timing_descent, timing_scans, wall_report, WallReport};
use lidarpose_std::sim::dataset::Split;
use lidarpose_std::sim::Scenario;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Frames of the serial timing run behind Table 6.
pub const TIMING_FRAMES: usize = 200;

/// One scenario's report.
#[derive(Clone, Debug, serde::Serialize)]
pub struct ScenarioReport {
    /// The scenario.
    pub scenario: &'static str,
    /// The split ("test").
    pub split: &'static str,
    /// The descents.
    pub descents: Vec<DescentSpec>,
    /// Each row's distributions over them.
    pub rows: Vec<RowSummary>,
    /// Each row's timing (Table 6), serial, on the first descent's scans.
    pub timing: Vec<(&'static str, WallReport)>,
    /// Every run's figures.
    pub runs: Vec<RunRecord>,
    /// The PNG files written, relative to the report folder.
    pub plots: Vec<String>,
}

/// What stops a report.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A run.
    #[error(transparent)]
    Run(#[from] RunError),
    /// A plot.
    #[error(transparent)]
    Plot(#[from] crate::plot::PlotError),
    /// The timing run.
    #[error(transparent)]
    Timing(#[from] crate::timing::TimingError),
    /// Writing the outputs.
    #[error("{0}")]
    Io(String),
}

/// Runs every row of `scenario` over a split of the shipped models' dataset (in parallel;
/// the test split for what is reported, the validation split for choosing settings), times
/// each engine row serially, and draws the first descent's plots into `out`.
pub fn scenario_report(
    models: &Path,
    scenario: Scenario,
    rows: &[RowSpec],
    split: Split,
    out: &Path,
    done: &(dyn Fn() + Sync),
) -> Result<ScenarioReport, ReportError> {
    let specs = split_descents(scenario, split);
    let runs = run_all(models, scenario, rows, &specs, done)?;
    let records: Vec<RunRecord> = runs.iter().map(record).collect();
    let labels: Vec<&'static str> = rows.iter().map(|r| r.label).collect();
    let mut plots = Vec::new();
    if let Some(first) = runs.first() {
        let ests: Vec<(&str, &crate::accuracy::PoseTrack)> =
            first.rows.iter().map(|r| (r.label, &r.est)).collect();
        let name = format!("{}_trajectory.png", scenario.name());
        let what = format!(
            "{} terrain {} trajectory {} ({} split)",
            scenario.name(),
            first.spec.terrain_seed,
            first.spec.trajectory_seed,
            split.name()
        );
        trajectories_png(
            &out.join(&name),
            &format!("{what}: estimates against ground truth (black)"),
            &first.gt,
            &ests,
            &first.site_t_w,
        )?;
        plots.push(name);
        let name = format!("{}_angles.png", scenario.name());
        angle_errors_png(
            &out.join(&name),
            &format!("{what}: per-frame angle errors"),
            &first.gt,
            &ests,
        )?;
        plots.push(name);
    }
    let scans = timing_scans(&timing_descent(scenario)?, TIMING_FRAMES)?;
    let mut timing = Vec::new();
    for (row, estimator) in load_rows(models, scenario, rows)? {
        // The engine's rows (the geometric baseline is not a flight configuration).
        if let RowEstimator::Engine(mut engine) = estimator {
            let period = engine.config().frame_period_ns;
            let steps = run_frames(&mut engine, &scans, period)?;
            timing.push((row.label, wall_report(&steps, f64::INFINITY)));
        }
    }
    Ok(ScenarioReport {
        scenario: scenario.name(),
        split: split.name(),
        descents: specs,
        rows: summarize(&records, &labels),
        timing,
        runs: records,
        plots,
    })
}

fn dist(r: &RowSummary, name: &str) -> (f64, f64, f64) {
    r.metrics
        .get(name)
        .map_or((f64::NAN, f64::NAN, f64::NAN), |d| {
            (d.mean, d.median, d.p95)
        })
}

/// The report's Markdown.
pub fn markdown(reports: &[ScenarioReport], command: &str, machine: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# lidarpose verification report\n");
    let _ = writeln!(
        s,
        "Made by `{command}` on {machine}. Every figure is on the test split of the shipped \
         models' dataset (terrains never seen in training, never used to choose anything), \
         through the Rust engine (tract), as measured.\n"
    );
    let _ = writeln!(s, "## Table 5: drift and position error\n");
    let _ = writeln!(
        s,
        "T_error: end-point drift over the ground-truth path length (the paper's). e^T: position \
         RMSE without alignment (the paper's; evo_ape) and after SE(3) Umeyama alignment \
         (evo_ape -a). RPE: evo_rpe over 1 frame, translation RMSE. KITTI: the odometry \
         devkit's segment errors. Mean over descents unless named.\n"
    );
    let _ = writeln!(s, "| scenario | model | descents | T_error mean (%) | T_error median (%) | T_error p95 (%) | e^T (m) | e^T SE(3) (m) | RPE 1 frame (m) | KITTI t (%) | KITTI r (°/m) |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|");
    for r in reports {
        for row in &r.rows {
            let t = dist(row, "t_error_pct");
            let _ = writeln!(
                s,
                "| {} | {} | {} | {:.2} | {:.2} | {:.2} | {:.3} | {:.3} | {:.4} | {:.2} | {:.4} |",
                r.scenario,
                row.label,
                r.descents.len(),
                t.0,
                t.1,
                t.2,
                dist(row, "e_t_m").0,
                dist(row, "e_t_se3_m").0,
                dist(row, "rpe_1frame_m").0,
                dist(row, "kitti_translation_pct").0,
                row.kitti_rotation_deg_per_m
            );
        }
    }
    let _ = writeln!(s, "\n## Table 6: time per frame\n");
    let _ = writeln!(
        s,
        "One engine step (projection + alignment + network + so3 + refinement where on), serial, {TIMING_FRAMES} frames of the \
         first test descent after its reset frame, wall time, ms.\n"
    );
    let _ = writeln!(s, "| scenario | model | min | p50 | p99 | max | p99/p50 | of which projection p50 | inference p50 | so3 p50 | refinement p50 |");
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|---|---|");
    for r in reports {
        for (label, t) in &r.timing {
            let _ = writeln!(
                s,
                "| {} | {label} | {:.2} | {:.2} | {:.2} | {:.2} | {:.2} | {:.3} | {:.2} | {:.4} | {:.3} |",
                r.scenario,
                t.total.min,
                t.total.p50,
                t.total.p99,
                t.total.max,
                t.total.p99_over_p50,
                t.projection.p50,
                t.inference.p50,
                t.so3.p50,
                t.refine.p50
            );
        }
    }
    let _ = writeln!(s, "\n## Table 7: per-frame roll, pitch and yaw errors\n");
    let _ = writeln!(
        s,
        "MAE ± std of the per-frame relative-rotation angle errors, degrees, mean over descents.\n"
    );
    let _ = writeln!(s, "| scenario | model | roll | pitch | yaw |");
    let _ = writeln!(s, "|---|---|---|---|---|");
    for r in reports {
        for row in &r.rows {
            let m = ["roll_mae_deg", "pitch_mae_deg", "yaw_mae_deg"].map(|n| dist(row, n).0);
            let _ = writeln!(
                s,
                "| {} | {} | {:.3} ± {:.3} | {:.3} ± {:.3} | {:.3} ± {:.3} |",
                r.scenario,
                row.label,
                m[0],
                row.rpy_std_deg[0],
                m[1],
                row.rpy_std_deg[1],
                m[2],
                row.rpy_std_deg[2]
            );
        }
    }
    let _ = writeln!(s, "\n## Health\n");
    let _ = writeln!(
        s,
        "Per row, all descents: scans refused, estimates flagged untrusted \
         (`HEALTH_UNTRUSTED`), refined (`HEALTH_REFINED`) and degenerate \
         (`HEALTH_DEGENERATE`), and the smallest normalized Gauss–Newton eigenvalue met.\n"
    );
    let _ = writeln!(
        s,
        "| scenario | model | estimates | refused | untrusted | refined | degenerate | smallest eigenvalue |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
    for r in reports {
        for row in &r.rows {
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {} | {} | {} | {} |",
                r.scenario,
                row.label,
                row.estimates,
                row.refused,
                row.untrusted,
                row.refined,
                row.degenerate,
                row.min_eigenvalue
                    .map_or("–".into(), |e| format!("{e:.2e}"))
            );
        }
    }
    let calibrated: Vec<(&str, &str, &crate::calibration::Calibration)> = reports
        .iter()
        .flat_map(|r| {
            r.rows
                .iter()
                .filter_map(move |row| Some((r.scenario, row.label, row.calibration.as_ref()?)))
        })
        .collect();
    if !calibrated.is_empty() {
        let _ = writeln!(s, "\n## Calibration of the reported sigmas (issue #32)\n");
        s.push_str(&crate::calibration::markdown(&calibrated));
    }
    let _ = writeln!(s, "\n## Per descent (T_error, %)\n");
    for r in reports {
        let labels: Vec<&str> = r.rows.iter().map(|x| x.label).collect();
        let _ = writeln!(s, "**{}**\n", r.scenario);
        let _ = writeln!(
            s,
            "| terrain | trajectory | scans | {} |",
            labels.join(" | ")
        );
        let _ = writeln!(s, "|---|---|---|{}", "---|".repeat(labels.len()));
        for run in &r.runs {
            let cells: Vec<String> = labels
                .iter()
                .map(|l| {
                    run.rows
                        .iter()
                        .find(|x| x.label == *l)
                        .and_then(|x| x.metrics.as_ref())
                        .map_or("–".into(), |m| format!("{:.2}", m.paper.t_error_pct))
                })
                .collect();
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} |",
                run.spec.terrain_seed,
                run.spec.trajectory_seed,
                run.scans,
                cells.join(" | ")
            );
        }
        let _ = writeln!(s);
    }
    let _ = writeln!(s, "## Plots\n");
    for r in reports {
        for p in &r.plots {
            let _ = writeln!(s, "![{p}]({p})\n");
        }
    }
    s
}

/// A campaign's results.
#[derive(Clone, Debug, serde::Serialize)]
pub struct CampaignReport {
    /// The scenario.
    pub scenario: &'static str,
    /// The campaign seed.
    pub seed: u64,
    /// Runs.
    pub runs: usize,
    /// Wall time of the whole campaign, s.
    pub wall_s: f64,
    /// Worker threads.
    pub threads: usize,
    /// Each row's distributions.
    pub rows: Vec<RowSummary>,
    /// The stated requirements, measured.
    pub requirements: Vec<Requirement>,
    /// Every run.
    pub records: Vec<RunRecord>,
}

/// Runs a campaign: `runs` descents of `scenario` from seed `seed`, every row.
pub fn campaign(
    models: &Path,
    scenario: Scenario,
    rows: &[RowSpec],
    seed: u64,
    runs: u64,
    done: &(dyn Fn() + Sync),
) -> Result<CampaignReport, ReportError> {
    let start = std::time::Instant::now();
    let specs: Vec<DescentSpec> = (0..runs)
        .map(|i| crate::campaign::campaign_descent(scenario, seed, i))
        .collect();
    let out = run_all(models, scenario, rows, &specs, done)?;
    let records: Vec<RunRecord> = out.iter().map(record).collect();
    let labels: Vec<&'static str> = rows.iter().map(|r| r.label).collect();
    Ok(campaign_report(
        scenario,
        seed,
        records,
        &labels,
        start.elapsed().as_secs_f64(),
        rayon::current_num_threads(),
    ))
}

/// The campaign of `records` (in run order), whoever ran them: this machine's pool
/// ([`campaign`]) or a cluster's tasks (the Python package's `lidarpose.campaign`, which
/// hands the records back as JSON). `workers`: the threads or worker processes.
pub fn campaign_report(
    scenario: Scenario,
    seed: u64,
    records: Vec<RunRecord>,
    labels: &[&'static str],
    wall_s: f64,
    workers: usize,
) -> CampaignReport {
    CampaignReport {
        scenario: scenario.name(),
        seed,
        runs: records.len(),
        wall_s,
        threads: workers,
        rows: summarize(&records, labels),
        requirements: requirements(scenario, &records),
        records,
    }
}

/// Writes `c` as `campaign_<scenario>_<seed>.md` and `.json` under `out` (the JSON pretty,
/// one final newline). Returns the two paths.
pub fn write_campaign(c: &CampaignReport, out: &Path) -> Result<[PathBuf; 2], ReportError> {
    let stem = out.join(format!("campaign_{}_{}", c.scenario, c.seed));
    let (md, json) = (stem.with_extension("md"), stem.with_extension("json"));
    write_text(&md, &campaign_markdown(c))?;
    let text = serde_json::to_string_pretty(c)
        .map_err(|e| ReportError::Io(format!("{}: {e}", json.display())))?;
    write_text(&json, &(text + "\n"))?;
    Ok([md, json])
}

/// A campaign's Markdown summary.
pub fn campaign_markdown(c: &CampaignReport) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "**{} campaign: {} runs, seed {}, {:.0} s on {} threads**\n",
        c.scenario, c.runs, c.seed, c.wall_s, c.threads
    );
    let _ = writeln!(
        s,
        "| model | metric | mean | median | p95 | worst (terrain seed) |"
    );
    let _ = writeln!(s, "|---|---|---|---|---|---|");
    for row in &c.rows {
        for (name, d) in &row.metrics {
            let _ = writeln!(
                s,
                "| {} | {name} | {:.3} | {:.3} | {:.3} | {:.3} ({}) |",
                row.label, d.mean, d.median, d.p95, d.worst, d.worst_terrain_seed
            );
        }
    }
    let _ = writeln!(s, "\n| requirement | measured | limit | result |");
    let _ = writeln!(s, "|---|---|---|---|");
    for r in &c.requirements {
        let _ = writeln!(
            s,
            "| {} | {:.3} | {:.3} | {} |",
            r.text,
            r.measured,
            r.limit,
            if r.pass { "pass" } else { "FAIL" }
        );
    }
    let calibrated: Vec<(&str, &str, &crate::calibration::Calibration)> = c
        .rows
        .iter()
        .filter_map(|row| Some((c.scenario, row.label, row.calibration.as_ref()?)))
        .collect();
    if !calibrated.is_empty() {
        let _ = writeln!(s, "\n**Calibration of the reported sigmas**\n");
        s.push_str(&crate::calibration::markdown(&calibrated));
    }
    s
}

/// Writes `text` to `path`, creating its folder.
pub fn write_text(path: &Path, text: &str) -> Result<(), ReportError> {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)
            .map_err(|e| ReportError::Io(format!("{}: {e}", dir.display())))?;
    }
    std::fs::write(path, text).map_err(|e| ReportError::Io(format!("{}: {e}", path.display())))
}
