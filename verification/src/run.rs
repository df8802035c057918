//! Runs of the shipped estimators over simulated descents: the rows of the paper's Table 5
//! (CNN-only against CNN-LSTM), each stepped through the engine on the same scans, with
//! ground truth, per-frame latency and health kept for the metrics, reports and campaigns.

use crate::accuracy::PoseTrack;
use crate::calibration::{track_counts, CalibrationCounts};
use crate::health::HealthCounts;
use crate::metrics::{metrics, Metrics};
use lidarpose_core::engine::StageTimes;
use lidarpose_core::health::Health;
use lidarpose_core::pose::PoseAccumulator;
use lidarpose_core::refine::{RefineConfig, Refiner};
use lidarpose_core::{Engine, Error, InitError, RelativePose};
use lidarpose_std::sim::dataset::{DatasetConfig, Split};
use lidarpose_std::sim::{Descent, Scenario};
use nalgebra::{Isometry3, Translation3};
use std::path::Path;
use std::time::Instant;

/// One descent: scenario and seeds (the simulator makes the same descent from them
/// everywhere).
#[derive(Copy, Clone, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct DescentSpec {
    /// The scenario.
    #[serde(
        serialize_with = "scenario_name",
        deserialize_with = "scenario_from_name"
    )]
    pub scenario: Scenario,
    /// Terrain seed.
    pub terrain_seed: u64,
    /// Trajectory and noise seed.
    pub trajectory_seed: u64,
}

impl DescentSpec {
    /// The simulated descent.
    pub fn descent(&self) -> Result<Descent, RunError> {
        Descent::new(self.scenario, self.terrain_seed, self.trajectory_seed).ok_or(
            RunError::Terrain {
                scenario: self.scenario.name(),
                seed: self.terrain_seed,
            },
        )
    }
}

fn scenario_name<S: serde::Serializer>(s: &Scenario, ser: S) -> Result<S::Ok, S::Error> {
    ser.serialize_str(s.name())
}

fn scenario_from_name<'de, D: serde::Deserializer<'de>>(de: D) -> Result<Scenario, D::Error> {
    let name = <String as serde::Deserialize>::deserialize(de)?;
    name.parse().map_err(serde::de::Error::custom)
}

/// `label` as the `'static` label of a shipped row ([`shipped_rows`]), for records read
/// back from JSON.
pub fn static_label(label: &str) -> Option<&'static str> {
    shipped_rows(Scenario::LunarDescent)
        .into_iter()
        .chain(shipped_rows(Scenario::DroneMockup))
        .chain(rse_rows(Scenario::LunarDescent))
        .map(|r| r.label)
        .find(|l| *l == label)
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

/// How a row estimates.
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum RowKind {
    /// The engine on the row's model, refinement as given (`None`: off).
    Network(Option<RefineConfig>),
    /// Refinement alone, seeded by the previous frame's estimate (constant velocity; the
    /// identity on the first pair): the classical frame-to-frame baseline, no network.
    Geometric(RefineConfig),
}

/// One estimator of the tables: its label and how it is built.
#[derive(Clone, Debug, PartialEq)]
pub struct RowSpec {
    /// The label in the tables ("CNN-only", "CNN-LSTM", ...).
    pub label: &'static str,
    /// The model file under models/ (also loaded, unused, by a geometric row).
    pub model: &'static str,
    /// How it estimates.
    pub kind: RowKind,
}

/// The rows of the paper's Table 5 (CNN-only, CNN-LSTM) and of the refinement issue
/// (CNN-LSTM + refinement; refinement alone from constant velocity), with the models and
/// the refinement of the scenario's sensor profile.
pub fn shipped_rows(scenario: Scenario) -> Vec<RowSpec> {
    let profile = scenario.profile();
    let refine = profile.refine();
    let lstm = profile.model_file();
    vec![
        RowSpec {
            label: "CNN-only",
            model: profile.cnn_only_model_file(),
            kind: RowKind::Network(None),
        },
        RowSpec {
            label: "CNN-LSTM",
            model: lstm,
            kind: RowKind::Network(None),
        },
        RowSpec {
            label: "CNN-LSTM + refinement",
            model: lstm,
            kind: RowKind::Network(Some(refine)),
        },
        RowSpec {
            label: "refinement (constant velocity)",
            model: lstm,
            kind: RowKind::Geometric(refine),
        },
    ]
}

/// The rows of the paper's PANGU modality (issue #21) for a scenario whose profile has it
/// (the lunar flash): the RSE CNN-LSTM alone and with the profile's refinement. None for
/// the drone.
pub fn rse_rows(scenario: Scenario) -> Vec<RowSpec> {
    let profile = scenario.profile();
    let Some(model) = profile.rse_model_file() else {
        return Vec::new();
    };
    vec![
        RowSpec {
            label: "RSE CNN-LSTM",
            model,
            kind: RowKind::Network(None),
        },
        RowSpec {
            label: "RSE CNN-LSTM + refinement",
            model,
            kind: RowKind::Network(Some(profile.refine())),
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

/// A row's estimator.
pub enum RowEstimator {
    /// The engine.
    Engine(Box<Engine>),
    /// Frame-to-frame refinement alone.
    Geometric {
        /// The refiner.
        refiner: Box<Refiner<Vec<f32>>>,
        /// W_T_L.
        accumulator: PoseAccumulator,
        /// The last estimate (the next seed).
        last: RelativePose,
        /// Scans seen since reset.
        frames: u64,
    },
}

/// One step's output: the pose, the stage times and the health word (engine only; the
/// geometric baseline reports none).
pub type StepOutput = (Isometry3<f64>, Option<StageTimes>, Option<Health>);

impl RowEstimator {
    /// Forgets the sequence.
    pub fn reset(&mut self) {
        match self {
            RowEstimator::Engine(e) => e.reset(),
            RowEstimator::Geometric {
                refiner,
                accumulator,
                last,
                frames,
            } => {
                refiner.reset();
                accumulator.reset();
                *last = RelativePose::identity();
                *frames = 0;
            }
        }
    }

    /// One scan.
    pub fn step(&mut self, points: &[[f32; 3]], t_ns: u64) -> Result<StepOutput, Error> {
        match self {
            RowEstimator::Engine(e) => e
                .step(points, t_ns)
                .map(|x| (x.pose, Some(x.times), Some(x.health))),
            RowEstimator::Geometric {
                refiner,
                accumulator,
                last,
                frames,
            } => {
                if points.is_empty() {
                    return Err(Error::EmptyScan);
                }
                refiner.prepare(points);
                if *frames > 0 {
                    let r = refiner.refine(last);
                    // Not applied: constant velocity carries on.
                    *last = r.relative;
                    accumulator.push(last);
                    refiner.commit_with(last);
                } else {
                    refiner.commit();
                }
                *frames += 1;
                Ok((accumulator.pose(), None, None))
            }
        }
    }
}

/// The estimators of a scenario's rows, loaded from `models`.
pub fn load_rows(
    models: &Path,
    scenario: Scenario,
    rows: &[RowSpec],
) -> Result<Vec<(RowSpec, RowEstimator)>, RunError> {
    rows.iter()
        .map(|row| {
            let init = |source| RunError::Init {
                model: row.model.to_string(),
                source,
            };
            let estimator = match row.kind {
                RowKind::Network(refine) => {
                    let path = models.join(row.model);
                    // The projection of the modality the model declares (depth or rse).
                    let mut cfg = scenario.profile().engine_config_for(&path).map_err(init)?;
                    cfg.refine = refine.unwrap_or(RefineConfig::off(cfg.refine.sensor));
                    RowEstimator::Engine(Box::new(Engine::from_path(path, cfg).map_err(init)?))
                }
                RowKind::Geometric(refine) => RowEstimator::Geometric {
                    refiner: Box::new(Refiner::with_owned_storage(refine).map_err(|code| {
                        init(InitError {
                            code,
                            detail: format!("refinement configuration {refine:?}"),
                        })
                    })?),
                    accumulator: PoseAccumulator::new(),
                    last: RelativePose::identity(),
                    frames: 0,
                },
            };
            Ok((row.clone(), estimator))
        })
        .collect()
}

/// One estimator's run over one descent.
#[derive(Clone, Debug)]
pub struct RowRun {
    /// The row's label.
    pub label: &'static str,
    /// Its estimate, one pose per accepted scan.
    pub est: PoseTrack,
    /// Wall time of each inference step (every frame but the first), ms.
    pub latency_ms: Vec<f64>,
    /// The engine's stage split of the same frames.
    pub stages: Vec<StageTimes>,
    /// Its health words added up (refused scans for every row; the rest for the engine's
    /// rows, the geometric baseline reporting no health).
    pub health: HealthCounts,
    /// The frame index of each pose of `est`, with its health word (`None` for the
    /// geometric baseline), for the calibration of the reported sigmas.
    pub frames: Vec<(usize, Option<Health>)>,
}

/// Every row over one descent, with its ground truth.
#[derive(Clone, Debug)]
pub struct DescentRun {
    /// The descent.
    pub spec: DescentSpec,
    /// Ground truth at every scan.
    pub gt: PoseTrack,
    /// `Site_T_W`: W in the landing-site frame ([`site_frame`]), for plots of altitude.
    pub site_t_w: Isometry3<f64>,
    /// One run per row.
    pub rows: Vec<RowRun>,
}

impl DescentRun {
    /// The calibration counts of each row's reported sigmas (`None` for a row without
    /// health words, the geometric baseline).
    pub fn calibration(&self) -> Vec<Option<CalibrationCounts>> {
        self.rows
            .iter()
            .map(|r| {
                r.frames
                    .iter()
                    .any(|(_, h)| h.is_some())
                    .then(|| track_counts(&r.est.poses, &r.frames, &self.gt.poses))
            })
            .collect()
    }

    /// The metrics of each row (`None` for a row with fewer than three poses).
    pub fn metrics(&self) -> Vec<(&'static str, Option<Metrics>)> {
        self.rows
            .iter()
            .map(|r| (r.label, metrics(&r.est, &self.gt)))
            .collect()
    }
}

/// `Site_T_W` of a descent: where W = L(0) sits in the landing-site frame, the terrain
/// frame (z up) moved down to the ground at the site (the terrain's origin, where the
/// descents end), so that a position's z there is its altitude above the site.
pub fn site_frame(descent: &Descent) -> Isometry3<f64> {
    let ground = descent.terrain.height(0.0, 0.0).unwrap_or(0.0);
    Translation3::new(0.0, 0.0, -ground) * descent.iter().terrain_t_world()
}

/// Simulates the descent once and steps every engine through its scans (each reset first).
pub fn run_descent(
    spec: DescentSpec,
    engines: &mut [(RowSpec, RowEstimator)],
) -> Result<DescentRun, RunError> {
    let descent = spec.descent()?;
    let mut rows: Vec<RowRun> = engines
        .iter_mut()
        .map(|(row, engine)| {
            engine.reset();
            RowRun {
                label: row.label,
                est: PoseTrack::default(),
                latency_ms: Vec::new(),
                stages: Vec::new(),
                health: HealthCounts::default(),
                frames: Vec::new(),
            }
        })
        .collect();
    let mut gt = PoseTrack::default();
    for frame in descent.iter() {
        let points = frame.xyz();
        gt.push(frame.stamp, frame.w_t_l);
        for ((_, engine), run) in engines.iter_mut().zip(&mut rows) {
            let start = Instant::now();
            let step = engine.step(&points, frame.t_ns);
            let ms = start.elapsed().as_secs_f64() * 1e3;
            match step {
                Ok((pose, times, health)) => {
                    if frame.index > 0 {
                        run.latency_ms.push(ms);
                        run.stages.extend(times);
                    }
                    if let Some(h) = health {
                        run.health.count(&h);
                    }
                    run.est.push(frame.stamp, pose);
                    run.frames.push((frame.index, health));
                }
                Err(_) => run.health.refuse(),
            }
        }
    }
    Ok(DescentRun {
        spec,
        gt,
        site_t_w: site_frame(&descent),
        rows,
    })
}
