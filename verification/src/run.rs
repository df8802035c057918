//! Runs of the shipped estimators over simulated descents: the rows of the paper's Table 5
//! (CNN-only against CNN-LSTM), each stepped through the engine on the same scans, with
//! ground truth, per-frame latency and health kept for the metrics, reports and campaigns.

use crate::accuracy::Trajectory;
use crate::metrics::{metrics, Metrics};
use lidarpose_core::engine::StageTimes;
use lidarpose_core::health::HEALTH_UNTRUSTED;
use lidarpose_core::{Engine, EngineConfig, InitError};
use lidarpose_std::sim::dataset::{DatasetConfig, Split};
use lidarpose_std::sim::{Descent, Scenario};
use std::path::Path;
use std::time::Instant;

/// One descent: scenario and seeds (the simulator makes the same descent from them
/// everywhere).
#[derive(Copy, Clone, Debug, PartialEq, Eq, serde::Serialize)]
pub struct DescentSpec {
    /// The scenario.
    #[serde(serialize_with = "scenario_name")]
    pub scenario: Scenario,
    /// Terrain seed.
    pub terrain_seed: u64,
    /// Trajectory and noise seed.
    pub trajectory_seed: u64,
}

fn scenario_name<S: serde::Serializer>(s: &Scenario, ser: S) -> Result<S::Ok, S::Error> {
    ser.serialize_str(s.name())
}

/// The dataset the shipped models were trained on (models/MODEL_CARD.md:
/// `lidarpose dataset --trajectories 240`), whose test split the reports use.
pub fn shipped_dataset() -> DatasetConfig {
    DatasetConfig {
        trajectories: 240,
        ..DatasetConfig::default()
    }
}

/// The descents of one split of the shipped models' dataset for a scenario.
pub fn split_descents(scenario: Scenario, split: Split) -> Vec<DescentSpec> {
    shipped_dataset()
        .plan()
        .into_iter()
        .flatten()
        .filter(|s| s.split == split && s.scenario == scenario.name())
        .map(|s| DescentSpec {
            scenario,
            terrain_seed: s.terrain_seed,
            trajectory_seed: s.trajectory_seed,
        })
        .collect()
}

/// The engine configuration of each scenario's sensor.
pub fn engine_config(scenario: Scenario) -> EngineConfig {
    match scenario {
        Scenario::LunarDescent => EngineConfig::flash_lunar(),
        Scenario::DroneMockup => EngineConfig::vlp16_drone(),
    }
}

/// One estimator of the tables: its label and how it is built.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RowSpec {
    /// The label in the tables ("CNN-only", "CNN-LSTM").
    pub label: &'static str,
    /// The model file under models/.
    pub model: &'static str,
}

/// The shipped flight model (CNN-LSTM) of a scenario.
pub fn flight_model(scenario: Scenario) -> &'static str {
    match scenario {
        Scenario::LunarDescent => "flight.onnx",
        Scenario::DroneMockup => "flight_drone.onnx",
    }
}

/// The shipped estimators of a scenario, in the order of the paper's Table 5.
pub fn shipped_rows(scenario: Scenario) -> Vec<RowSpec> {
    let (cnn, lstm) = match scenario {
        Scenario::LunarDescent => ("cnn_only.onnx", flight_model(scenario)),
        Scenario::DroneMockup => ("cnn_only_drone.onnx", flight_model(scenario)),
    };
    vec![
        RowSpec {
            label: "CNN-only",
            model: cnn,
        },
        RowSpec {
            label: "CNN-LSTM",
            model: lstm,
        },
    ]
}

/// What stops a run.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// A model was refused.
    #[error("{model}: {source}")]
    Init {
        /// The model file.
        model: String,
        /// Why.
        source: InitError,
    },
    /// A worker thread could not load the models (they loaded once before the pool).
    #[error("a worker could not load the models: {0}")]
    Worker(String),
    /// The simulator could not make the terrain.
    #[error("{scenario} terrain {seed}: generation failed")]
    Terrain {
        /// The scenario.
        scenario: &'static str,
        /// The seed.
        seed: u64,
    },
}

/// The engines of a scenario's rows, loaded from `models`.
pub fn load_rows(
    models: &Path,
    scenario: Scenario,
    rows: &[RowSpec],
) -> Result<Vec<(RowSpec, Engine)>, RunError> {
    rows.iter()
        .map(|row| {
            Engine::from_path(models.join(row.model), engine_config(scenario))
                .map(|e| (row.clone(), e))
                .map_err(|source| RunError::Init {
                    model: row.model.to_string(),
                    source,
                })
        })
        .collect()
}

/// One estimator's run over one descent.
#[derive(Clone, Debug)]
pub struct RowRun {
    /// The row's label.
    pub label: &'static str,
    /// Its estimate, one pose per accepted scan.
    pub est: Trajectory,
    /// Wall time of each inference step (every frame but the first), ms.
    pub latency_ms: Vec<f64>,
    /// The engine's stage split of the same frames.
    pub stages: Vec<StageTimes>,
    /// Scans the engine refused (an error: no pose).
    pub refused: usize,
    /// Estimates whose health word carried an untrusted flag.
    pub untrusted: usize,
}

/// Every row over one descent, with its ground truth.
#[derive(Clone, Debug)]
pub struct DescentRun {
    /// The descent.
    pub spec: DescentSpec,
    /// Ground truth at every scan.
    pub gt: Trajectory,
    /// One run per row.
    pub rows: Vec<RowRun>,
}

impl DescentRun {
    /// The metrics of each row (`None` for a row with fewer than three poses).
    pub fn metrics(&self) -> Vec<(&'static str, Option<Metrics>)> {
        self.rows
            .iter()
            .map(|r| (r.label, metrics(&r.est, &self.gt)))
            .collect()
    }
}

/// Simulates the descent once and steps every engine through its scans (each reset first).
pub fn run_descent(
    spec: DescentSpec,
    engines: &mut [(RowSpec, Engine)],
) -> Result<DescentRun, RunError> {
    let descent = Descent::new(spec.scenario, spec.terrain_seed, spec.trajectory_seed).ok_or(
        RunError::Terrain {
            scenario: spec.scenario.name(),
            seed: spec.terrain_seed,
        },
    )?;
    let mut rows: Vec<RowRun> = engines
        .iter_mut()
        .map(|(row, engine)| {
            engine.reset();
            RowRun {
                label: row.label,
                est: Trajectory::default(),
                latency_ms: Vec::new(),
                stages: Vec::new(),
                refused: 0,
                untrusted: 0,
            }
        })
        .collect();
    let mut gt = Trajectory::default();
    for frame in descent.iter() {
        let points = frame.xyz();
        gt.push(frame.stamp, frame.w_t_l);
        for ((_, engine), run) in engines.iter_mut().zip(&mut rows) {
            let start = Instant::now();
            let step = engine.step(&points, frame.t_ns);
            let ms = start.elapsed().as_secs_f64() * 1e3;
            match step {
                Ok(e) => {
                    if frame.index > 0 {
                        run.latency_ms.push(ms);
                        run.stages.push(e.times);
                    }
                    if e.health.flags & HEALTH_UNTRUSTED != 0 {
                        run.untrusted += 1;
                    }
                    run.est.push(frame.stamp, e.pose);
                }
                Err(_) => run.refused += 1,
            }
        }
    }
    Ok(DescentRun { spec, gt, rows })
}
