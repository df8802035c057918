//! Monte Carlo campaigns: many simulated descents, each on a terrain no dataset of the shipped
//! models used, run in parallel (rayon), every row of [`crate::run::shipped_rows`] on the same
//! scans. Runs are independent and identified by their seed alone (run `i` of a campaign with
//! seed `K` flies terrain [`CAMPAIGN_TERRAIN_BASE`]` + K + i`), so a campaign can be split into
//! shards (`--seed`, `--runs`) over many machines and the shards' JSON concatenated.

use crate::calibration::{Calibration, CalibrationCounts};
use crate::metrics::Metrics;
use crate::run::{load_rows, run_descent, DescentSpec, RowSpec, RunError};
use lidarpose_std::sim::Scenario;
use lidarpose_std::stats::percentile;
use rayon::prelude::*;
use std::path::Path;

/// Campaign terrains start here. The shipped models' dataset (master seed 0) used terrain
/// seeds below 2,000 (lunar `t`, drone `1000 + t`); a dataset with master seed `m` uses
/// `10,000 m` to `10,000 m + 1,999`, so campaigns never meet a training terrain of any
/// dataset with a master seed below 100.
pub const CAMPAIGN_TERRAIN_BASE: u64 = 1_000_000;

/// The descent of run `i` of a campaign with seed `seed`.
pub fn campaign_descent(scenario: Scenario, seed: u64, i: u64) -> DescentSpec {
    let terrain_seed = CAMPAIGN_TERRAIN_BASE + seed + i;
    DescentSpec {
        scenario,
        terrain_seed,
        trajectory_seed: terrain_seed * 100,
    }
}

/// One run's figures per row (read back from JSON by the Ray campaign's merge).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct RunRecord {
    /// The descent.
    #[serde(flatten)]
    pub spec: DescentSpec,
    /// Scans in the descent.
    pub scans: usize,
    /// One entry per row.
    pub rows: Vec<RowRecord>,
}

/// One row of one run.
#[derive(Clone, Debug, serde::Serialize)]
pub struct RowRecord {
    /// The row's label.
    pub label: &'static str,
    /// Its metrics (`None`: too few poses).
    pub metrics: Option<Metrics>,
    /// Scans refused.
    pub refused: usize,
    /// Estimates flagged untrusted by the health word.
    pub untrusted: usize,
    /// Estimates whose refinement was applied.
    pub refined: usize,
    /// Estimates flagged degenerate.
    pub degenerate: usize,
    /// The smallest normalized Hessian eigenvalue met (`None`: never refined).
    pub min_eigenvalue: Option<f32>,
    /// Median step latency over the run, ms (measured while the other runs share the cores).
    pub latency_p50_ms: f64,
    /// The z scores of its reported sigmas (`None`: a row without health words).
    pub calibration: Option<CalibrationCounts>,
}

/// [`RowRecord`] as JSON holds it (the label an owned string).
#[derive(serde::Deserialize)]
pub struct RowRecordJson {
    /// The row's label.
    pub label: String,
    /// Its metrics (`None`: too few poses).
    pub metrics: Option<Metrics>,
    /// Scans refused.
    pub refused: usize,
    /// Estimates flagged untrusted by the health word.
    pub untrusted: usize,
    /// Estimates whose refinement was applied.
    pub refined: usize,
    /// Estimates flagged degenerate.
    pub degenerate: usize,
    /// The smallest normalized Hessian eigenvalue met (`None`: never refined).
    pub min_eigenvalue: Option<f32>,
    /// Median step latency over the run, ms (measured while the other runs share the cores).
    pub latency_p50_ms: f64,
    /// The z scores of its reported sigmas (absent in records written before issue #32).
    #[serde(default)]
    pub calibration: Option<CalibrationCounts>,
}

impl<'de> serde::Deserialize<'de> for RowRecord {
    /// Through [`RowRecordJson`] (a derive would borrow the label from the input).
    fn deserialize<D: serde::Deserializer<'de>>(de: D) -> Result<Self, D::Error> {
        RowRecordJson::deserialize(de)?
            .try_into()
            .map_err(serde::de::Error::custom)
    }
}

impl TryFrom<RowRecordJson> for RowRecord {
    type Error = String;

    /// The label mapped to the shipped rows' own ([`crate::run::static_label`]).
    fn try_from(j: RowRecordJson) -> Result<RowRecord, String> {
        Ok(RowRecord {
            label: crate::run::static_label(&j.label)
                .ok_or_else(|| format!("{:?} is not a row of the reports", j.label))?,
            metrics: j.metrics,
            refused: j.refused,
            untrusted: j.untrusted,
            refined: j.refined,
            degenerate: j.degenerate,
            min_eigenvalue: j.min_eigenvalue,
            latency_p50_ms: j.latency_p50_ms,
            calibration: j.calibration,
        })
    }
}

/// Runs `specs` in parallel, each worker with its own engines. `done` is called after each
/// run (for a progress bar). Results come back in the order of `specs`.
pub fn run_all(
    models: &Path,
    scenario: Scenario,
    rows: &[RowSpec],
    specs: &[DescentSpec],
    done: &(dyn Fn() + Sync),
) -> Result<Vec<crate::run::DescentRun>, RunError> {
    // Fail on a bad model before the pool starts.
    drop(load_rows(models, scenario, rows)?);
    specs
        .par_iter()
        .map_init(
            || load_rows(models, scenario, rows).map_err(|e| e.to_string()),
            |engines, spec| {
                let engines = engines.as_mut().map_err(|e| RunError::Worker(e.clone()))?;
                let run = run_descent(*spec, engines);
                done();
                run
            },
        )
        .collect()
}

/// The record of a finished run.
pub fn record(run: &crate::run::DescentRun) -> RunRecord {
    RunRecord {
        spec: run.spec,
        scans: run.gt.len(),
        rows: run
            .rows
            .iter()
            .zip(run.metrics())
            .zip(run.calibration())
            .map(|((r, (label, m)), calibration)| RowRecord {
                label,
                metrics: m,
                refused: r.health.refused,
                untrusted: r.health.untrusted,
                refined: r.health.refined,
                degenerate: r.health.degenerate,
                min_eigenvalue: r
                    .health
                    .min_eigenvalue
                    .is_finite()
                    .then_some(r.health.min_eigenvalue),
                latency_p50_ms: percentile(&r.latency_ms, 0.5),
                calibration,
            })
            .collect(),
    }
}

/// The distribution of one metric of one row over the runs.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Distribution {
    /// Runs with a value.
    pub runs: usize,
    /// Mean.
    pub mean: f64,
    /// Median.
    pub median: f64,
    /// 95th percentile.
    pub p95: f64,
    /// The largest (worst) value.
    pub worst: f64,
    /// The terrain seed of the worst run (rerun it alone with `--seed` = this − base, `--runs 1`).
    pub worst_terrain_seed: u64,
}

/// The distribution of `value` over `records` for the row `label`.
pub fn distribution(
    records: &[RunRecord],
    label: &str,
    value: impl Fn(&Metrics) -> Option<f64>,
) -> Option<Distribution> {
    let pairs: Vec<(f64, u64)> = records
        .iter()
        .filter_map(|r| {
            let row = r.rows.iter().find(|x| x.label == label)?;
            let v = value(row.metrics.as_ref()?)?;
            v.is_finite().then_some((v, r.spec.terrain_seed))
        })
        .collect();
    let values: Vec<f64> = pairs.iter().map(|p| p.0).collect();
    let (worst, seed) = pairs.iter().copied().max_by(|a, b| a.0.total_cmp(&b.0))?;
    Some(Distribution {
        runs: values.len(),
        mean: values.iter().sum::<f64>() / values.len() as f64,
        median: percentile(&values, 0.5),
        p95: percentile(&values, 0.95),
        worst,
        worst_terrain_seed: seed,
    })
}

/// One figure read from a run's metrics (`None` where it does not apply).
pub type Figure = fn(&Metrics) -> Option<f64>;

/// The metrics a campaign summarizes, by name.
pub const SUMMARIZED: [(&str, Figure); 8] = [
    ("t_error_pct", |m| Some(m.paper.t_error_pct)),
    ("e_t_m", |m| Some(m.paper.e_t_m)),
    ("e_t_se3_m", |m| Some(m.e_t_se3_m)),
    ("rpe_1frame_m", |m| Some(m.rpe_1frame_m)),
    ("kitti_translation_pct", |m| {
        m.segments.as_ref().map(|s| s.translation_pct)
    }),
    ("roll_mae_deg", |m| Some(m.paper.rpy_mae_deg[0])),
    ("pitch_mae_deg", |m| Some(m.paper.rpy_mae_deg[1])),
    ("yaw_mae_deg", |m| Some(m.paper.rpy_mae_deg[2])),
];

/// A stated requirement on a campaign.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Requirement {
    /// What is required, in words.
    pub text: String,
    /// The measured figure.
    pub measured: f64,
    /// The limit.
    pub limit: f64,
    /// Whether it holds.
    pub pass: bool,
}

/// The T_error limit for the network alone (issue #4's bar: 5 % lunar; the paper's 2.8 %
/// on the drone).
pub fn t_error_limit_pct(scenario: Scenario) -> f64 {
    match scenario {
        Scenario::LunarDescent => 5.0,
        Scenario::DroneMockup => 2.8,
    }
}

/// The requirements: the CNN-LSTM's median T_error within the scenario's limit, its 95th
/// percentile within twice it, the CNN-LSTM's median below the CNN-only's, and no scan
/// refused by any row.
pub fn requirements(scenario: Scenario, records: &[RunRecord]) -> Vec<Requirement> {
    let limit = t_error_limit_pct(scenario);
    let t = |label: &str| distribution(records, label, |m| Some(m.paper.t_error_pct));
    let mut out = Vec::new();
    if let Some(lstm) = t("CNN-LSTM") {
        out.push(Requirement {
            text: format!("CNN-LSTM median T_error ≤ {limit} %"),
            measured: lstm.median,
            limit,
            pass: lstm.median <= limit,
        });
        out.push(Requirement {
            text: format!("CNN-LSTM 95th-percentile T_error ≤ {} %", 2.0 * limit),
            measured: lstm.p95,
            limit: 2.0 * limit,
            pass: lstm.p95 <= 2.0 * limit,
        });
        if let Some(cnn) = t("CNN-only") {
            out.push(Requirement {
                text: "CNN-LSTM median T_error below the CNN-only's (%)".into(),
                measured: lstm.median,
                limit: cnn.median,
                pass: lstm.median < cnn.median,
            });
        }
    }
    // The refinement issue: CNN-LSTM + refinement beats the network alone and the
    // refinement alone in median and 95th percentile, and reaches 1 % on lunar descents.
    if let (Some(joint), Some(lstm), Some(geo)) = (
        t("CNN-LSTM + refinement"),
        t("CNN-LSTM"),
        t("refinement (constant velocity)"),
    ) {
        for (name, other) in [("CNN-LSTM", &lstm), ("refinement alone", &geo)] {
            out.push(Requirement {
                text: format!("CNN-LSTM + refinement median T_error below {name}'s (%)"),
                measured: joint.median,
                limit: other.median,
                pass: joint.median < other.median,
            });
            out.push(Requirement {
                text: format!("CNN-LSTM + refinement p95 T_error below {name}'s (%)"),
                measured: joint.p95,
                limit: other.p95,
                pass: joint.p95 < other.p95,
            });
        }
        if scenario == Scenario::LunarDescent {
            out.push(Requirement {
                text: "CNN-LSTM + refinement median T_error ≤ 1 % (goal)".into(),
                measured: joint.median,
                limit: 1.0,
                pass: joint.median <= 1.0,
            });
        }
    }
    let refused: usize = records
        .iter()
        .flat_map(|r| r.rows.iter().map(|x| x.refused))
        .sum();
    out.push(Requirement {
        text: "scans refused, all rows and runs".into(),
        measured: refused as f64,
        limit: 0.0,
        pass: refused == 0,
    });
    out
}

/// One row's distributions over a set of runs.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct RowSummary {
    /// The row's label.
    pub label: &'static str,
    /// The distribution of each metric of [`SUMMARIZED`], by name.
    pub metrics: std::collections::BTreeMap<&'static str, Distribution>,
    /// The mean over runs of each axis's per-frame error std (Table 7), degrees.
    pub rpy_std_deg: [f64; 3],
    /// The mean over runs of KITTI's rotation segment error, degrees per metre.
    pub kitti_rotation_deg_per_m: f64,
    /// Scans refused, all runs.
    pub refused: usize,
    /// Estimates flagged untrusted, all runs.
    pub untrusted: usize,
    /// Estimates refined, all runs.
    pub refined: usize,
    /// Estimates flagged degenerate, all runs.
    pub degenerate: usize,
    /// The smallest normalized Hessian eigenvalue over all runs (`None`: never refined).
    pub min_eigenvalue: Option<f32>,
    /// Estimates, all runs.
    pub estimates: usize,
    /// The calibration of its reported sigmas over all runs (`None`: no health words).
    pub calibration: Option<Calibration>,
}

/// The summary of each row over `records`.
pub fn summarize(records: &[RunRecord], labels: &[&'static str]) -> Vec<RowSummary> {
    labels
        .iter()
        .map(|&label| {
            let rows: Vec<&RowRecord> = records
                .iter()
                .filter_map(|r| r.rows.iter().find(|x| x.label == label))
                .collect();
            let ms: Vec<&Metrics> = rows.iter().filter_map(|r| r.metrics.as_ref()).collect();
            let mean = |f: &dyn Fn(&Metrics) -> Option<f64>| -> f64 {
                let v: Vec<f64> = ms.iter().filter_map(|m| f(m)).collect();
                v.iter().sum::<f64>() / v.len() as f64
            };
            RowSummary {
                label,
                metrics: SUMMARIZED
                    .iter()
                    .filter_map(|(name, f)| Some((*name, distribution(records, label, f)?)))
                    .collect(),
                rpy_std_deg: [0, 1, 2].map(|i| mean(&|m| Some(m.paper.rpy_std_deg[i]))),
                kitti_rotation_deg_per_m: mean(&|m| {
                    m.segments.as_ref().map(|s| s.rotation_deg_per_m)
                }),
                refused: rows.iter().map(|r| r.refused).sum(),
                untrusted: rows.iter().map(|r| r.untrusted).sum(),
                refined: rows.iter().map(|r| r.refined).sum(),
                degenerate: rows.iter().map(|r| r.degenerate).sum(),
                min_eigenvalue: rows
                    .iter()
                    .filter_map(|r| r.min_eigenvalue)
                    .reduce(f32::min),
                estimates: ms.iter().map(|m| m.paper.poses).sum(),
                calibration: rows
                    .iter()
                    .filter_map(|r| r.calibration)
                    .reduce(|mut a, b| {
                        a.merge(&b);
                        a
                    })
                    .map(|c| c.summary()),
            }
        })
        .collect()
}
