//! The training dataset: sequences over both scenarios, split by terrain seed so that the
//! validation and test terrains never appear in training.
//!
//! Layout under the output folder: `<split>/<name>/` per sequence (see
//! [`super::sequence`]) and `index.json` listing every sequence with its split, seeds and
//! counts. Sequence names are `<scenario>-t<terrain>-r<trajectory>`.

use super::scenario::{default_sensor, flight, scenario_named, terrain_in, Scenario, SCENARIOS};
use super::sequence::{run_sequence, SequenceError, SequenceOutputs, SequenceSummary};
use lidarpose_core::ProjectionConfig;
use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

/// Dataset split.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Split {
    /// Training.
    Train,
    /// Validation: model and hyperparameter choices.
    Val,
    /// Test: reported as measured, never tuned on.
    Test,
}

impl Split {
    /// Folder name.
    pub fn name(self) -> &'static str {
        match self {
            Split::Train => "train",
            Split::Val => "val",
            Split::Test => "test",
        }
    }
}

/// One planned sequence.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SequenceSpec {
    /// Scenario name.
    pub scenario: &'static str,
    /// Terrain seed (the split is decided by it).
    pub terrain_seed: u64,
    /// Trajectory and noise seed.
    pub trajectory_seed: u64,
    /// Split.
    pub split: Split,
    /// Folder name.
    pub name: String,
}

/// The dataset plan.
#[derive(Clone, Debug, PartialEq)]
pub struct DatasetConfig {
    /// Trajectories in all (the paper: 120), half per scenario.
    pub trajectories: usize,
    /// Trajectories flown over each terrain.
    pub per_terrain: usize,
    /// Master seed.
    pub seed: u64,
    /// Fractions of each scenario's terrains for validation and test.
    pub val_test: [f64; 2],
    /// Generate only this scenario's sequences (the same ones, with the same splits, as in
    /// the full dataset of this configuration).
    pub only: Option<Scenario>,
    /// Fly the drone's mock-up inside the flight room
    /// ([`MockupConfig::in_room`](super::terrain::MockupConfig::in_room)) instead of on the
    /// open floor the shipped drone models know.
    pub room: bool,
}

impl Default for DatasetConfig {
    fn default() -> Self {
        DatasetConfig {
            trajectories: 120,
            per_terrain: 3,
            seed: 0,
            val_test: [0.15, 0.15],
            only: None,
            room: false,
        }
    }
}

impl DatasetConfig {
    /// The sequences, grouped by terrain (one group per terrain, in order).
    pub fn plan(&self) -> Vec<Vec<SequenceSpec>> {
        let mut groups = Vec::new();
        let per = self.per_terrain.max(1);
        for (si, scenario) in SCENARIOS.into_iter().enumerate() {
            let count = if si == 0 {
                self.trajectories.div_ceil(2)
            } else {
                self.trajectories / 2
            };
            let terrains = count.div_ceil(per);
            let mut order: Vec<usize> = (0..terrains).collect();
            order.shuffle(&mut ChaCha8Rng::seed_from_u64(self.seed ^ (si as u64 + 1)));
            let n_val = (terrains as f64 * self.val_test[0]).round().max(1.0) as usize;
            let n_test = (terrains as f64 * self.val_test[1]).round().max(1.0) as usize;
            let mut made = 0;
            for t in 0..terrains {
                let rank = order.iter().position(|&o| o == t).unwrap_or(0);
                let split = if rank < n_test {
                    Split::Test
                } else if rank < n_test + n_val {
                    Split::Val
                } else {
                    Split::Train
                };
                let terrain_seed = self.seed * 10_000 + (si as u64) * 1000 + t as u64;
                let mut group = Vec::new();
                for r in 0..per {
                    if made == count {
                        break;
                    }
                    made += 1;
                    let trajectory_seed = terrain_seed * 100 + r as u64;
                    group.push(SequenceSpec {
                        scenario: scenario.name(),
                        terrain_seed,
                        trajectory_seed,
                        split,
                        name: format!("{}-t{terrain_seed}-r{r}", scenario.name()),
                    });
                }
                if self.only.is_none_or(|o| o == scenario) {
                    groups.push(group);
                }
            }
        }
        groups
    }
}

/// A finished sequence, as `index.json` lists it.
#[derive(Clone, Debug, serde::Serialize)]
pub struct IndexEntry {
    /// The plan.
    #[serde(flatten)]
    pub spec: SequenceSpec,
    /// What was written.
    #[serde(flatten)]
    pub summary: SequenceSummary,
    /// Folder relative to the dataset root.
    pub path: PathBuf,
}

/// Runs the plan in parallel (rayon, one terrain group per task), writing under `out`, and
/// writes `out/index.json`. `outputs` decides the files per sequence (its `tensors`
/// projection, when set, is replaced by each scenario's profile projection,
/// [`Scenario::profile`], unless `projection` is given). `on_sequence` is called after each
/// finished sequence with (done, total).
pub fn run_dataset(
    cfg: &DatasetConfig,
    out: &Path,
    outputs: &SequenceOutputs,
    projection: Option<ProjectionConfig>,
    on_sequence: impl Fn(usize, usize) + Sync,
) -> Result<Vec<IndexEntry>, SequenceError> {
    let groups = cfg.plan();
    let total: usize = groups.iter().map(Vec::len).sum();
    let done = AtomicUsize::new(0);
    let results: Vec<Result<Vec<IndexEntry>, SequenceError>> = groups
        .par_iter()
        .map(|group| {
            let Some(first) = group.first() else {
                return Ok(Vec::new());
            };
            let scenario = scenario_named(first.scenario).ok_or_else(|| {
                SequenceError::Terrain(format!("unknown scenario {}", first.scenario))
            })?;
            let terrain = terrain_in(scenario, first.terrain_seed, cfg.room).ok_or_else(|| {
                SequenceError::Terrain(format!(
                    "{} terrain {} failed to generate",
                    first.scenario, first.terrain_seed
                ))
            })?;
            let mut entries = Vec::new();
            for spec in group {
                let trajectory = flight(scenario, spec.trajectory_seed, &terrain);
                let path = PathBuf::from(spec.split.name()).join(&spec.name);
                let outputs = SequenceOutputs {
                    tensors: outputs
                        .tensors
                        .map(|_| projection.unwrap_or_else(|| scenario.profile().projection())),
                    // The profile's alignment, on the planes of the projection used.
                    align: outputs.tensors.and(projection_alignment(
                        scenario.profile(),
                        projection.unwrap_or_else(|| scenario.profile().projection()),
                    )),
                    ..outputs.clone()
                };
                let summary = run_sequence(
                    &terrain,
                    default_sensor(scenario),
                    &trajectory,
                    spec.trajectory_seed,
                    &out.join(&path),
                    &outputs,
                    |_, _| {},
                )?;
                entries.push(IndexEntry {
                    spec: spec.clone(),
                    summary,
                    path,
                });
                on_sequence(done.fetch_add(1, Ordering::Relaxed) + 1, total);
            }
            Ok(entries)
        })
        .collect();
    let mut index = Vec::with_capacity(total);
    for r in results {
        index.extend(r?);
    }
    let json = serde_json::to_string_pretty(&index).map_err(|e| {
        SequenceError::Json(out.join("index.json").display().to_string(), e.to_string())
    })?;
    std::fs::write(out.join("index.json"), json)
        .map_err(|e| crate::io::IoError::io(&out.join("index.json"), e))?;
    Ok(index)
}

/// The profile's alignment on the planes of `projection`, if its pyramid fits them.
pub fn projection_alignment(
    profile: lidarpose_core::profile::Sensor,
    projection: lidarpose_core::ProjectionConfig,
) -> Option<lidarpose_core::align::AlignConfig> {
    // An `rse` projection's alignment turns its range image into the boresight depth.
    let a = profile
        .rse_alignment(&projection)
        .unwrap_or(lidarpose_core::align::AlignConfig {
            plane_h: projection.plane_h,
            plane_w: projection.plane_w,
            ..profile.alignment()
        });
    a.validate().is_ok().then_some(a)
}
