//! The engine (feature `tract`): one scan in, one relative pose out, with the CNN-LSTM's
//! state carried between frames. Everything is sized and validated at init; after init the
//! frame path makes no system allocation when [`arena::FrameArena`] is the global allocator.
//!
//! One frame (DESIGN.md, "The frame path"), [`Engine::step`] top to bottom:
//! 1. **validate**: scan size against the capacity, timestamp after the previous one;
//! 2. **extrinsic**: the optional rotation E (input sensor frame → the frame the model was
//!    trained in), into a preallocated buffer;
//! 3. **project**: the projection (eq. 4–6) into the projector's ring, and the pair
//!    I_{k-1,k};
//! 4. **align** ([`crate::align`], contract-2 models): the direct alignment of the pair's
//!    boresight planes, nine features; **network** (tract): `image`, `align`, `h0`, `c0` →
//!    `pose` (eq. 3), `h1`, `c1`;
//! 5. **so3**: R onto SO(3), t × s for range-scaled models;
//! 6. **refine** ([`crate::refine`]): point-to-plane on the full-resolution scans in the
//!    model's frame (the extrinsic's output, where the profile's sensor grid lies), seeded by
//!    the network's pose (its rotation replaced by the caller's rotation prior when one is
//!    given), applied only when its integrity figures hold;
//! 7. **health** ([`crate::health`]): the flags and figures of every stage; E undone on the
//!    final pose (`R_S = Eᵀ R_M E`, `T_S = Eᵀ T_M`);
//! 8. **commit**: the LSTM state, the refiner's grid, the timestamp and the accumulated pose
//!    (`W_T_L(k+1) = W_T_L(k) · [Rᵀ | −Rᵀ T]`, W = L(0)).
//!
//! A failed step returns an [`Error`] and commits nothing: the LSTM state, the accumulated
//! pose and the last timestamp stay as they were, so the next good scan carries on (the
//! projector pairs it with the last good scan).

pub mod arena;
mod budget;
mod config;
mod estimate;
mod model;
mod network;
mod stages;

use std::format;
use std::path::Path;
use std::vec::Vec;

use nalgebra::Rotation3;
use tract_onnx::prelude::*;

use crate::align::Aligner;
use crate::error::Error;
use crate::health::{Health, HEALTH_ARENA_OFF};
use crate::pose::{PoseAccumulator, RawPose, RelativePose};
use crate::projection::Projector;
use crate::refine::Refiner;
use arena::{ArenaStats, HandleArena};
use model::LoadedModel;
use network::State;
use stages::Clock;

pub use config::{EngineConfig, InitError};
pub use estimate::{Estimate, StageTimes};
pub use model::{ModelInfo, TranslationScale, CONTRACT_VERSION, SUPPORTED_CONTRACTS};
pub use network::NetworkOutput;
pub use stages::MAX_SCAN_INTERVAL_NS;

/// The engine. Not `Sync`: one thread drives one engine; several engines may run on
/// several threads.
pub struct Engine {
    cfg: EngineConfig,
    info: ModelInfo,
    state: TypedSimpleState,
    /// The `image` input [1, 1, 6H, W], made at init and overwritten by each pair (see
    /// `run_pair`).
    image: Arc<Tensor>,
    /// `h`, `c` carried between frames (recurrent models).
    carried: Option<State>,
    projector: Projector<Vec<f32>>,
    /// The direct alignment of a contract-2 model.
    aligner: Option<Aligner<Vec<f32>>>,
    refiner: Refiner<Vec<f32>>,
    rotated: Vec<[f32; 3]>,
    accumulator: PoseAccumulator,
    last_t_ns: Option<u64>,
    frames: u64,
    digest: [u8; 32],
    /// Last, so that it is dropped after every runtime block it serves.
    arena: Option<HandleArena>,
}

/// The model file's bytes (`ModelUnreadable` naming the path when it cannot be read).
fn read_model(path: &Path) -> Result<Vec<u8>, InitError> {
    std::fs::read(path).map_err(|e| {
        InitError::new(
            Error::ModelUnreadable,
            format!("cannot read {}: {e}", path.display()),
        )
    })
}

/// What a model file says of its input, read from its metadata without building the
/// network ([`declared_input`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DeclaredInput {
    /// `lidarpose.modality`: `depth` or `rse` (`depth` for a model that has none).
    pub modality: std::string::String,
    /// `lidarpose.plane_h` and `lidarpose.plane_w`, where both are numbers.
    pub planes: Option<(usize, usize)>,
}

/// What the model file at `path` declares of its input, for a caller that picks the
/// projection of a model it is handed ([`crate::profile::Sensor::engine_config_for`]).
pub fn declared_input(path: impl AsRef<Path>) -> Result<DeclaredInput, InitError> {
    let proto = model::decode(&read_model(path.as_ref())?)?;
    let number = |key| model::metadata(&proto, key).and_then(|v| v.trim().parse::<usize>().ok());
    Ok(DeclaredInput {
        modality: model::metadata(&proto, "modality").unwrap_or_else(|| "depth".into()),
        planes: number("plane_h").zip(number("plane_w")),
    })
}

/// The file at `path` checked against `expected` and decoded; its bytes are freed on return.
fn read_and_decode(
    path: &Path,
    expected: Option<[u8; 32]>,
) -> Result<([u8; 32], model::ModelProto), InitError> {
    model::digest_and_decode(&read_model(path)?, expected)
}

impl Drop for Engine {
    /// Gives the arena back whole: see [`budget::release_thread_cache`]. Only when the
    /// arena holds blocks (after frames), so an engine fresh from init drops at no cost.
    fn drop(&mut self) {
        // Never while unwinding: a second panic there would abort the host.
        if !std::thread::panicking() && self.arena_stats().is_some_and(|a| a.in_use > 0) {
            if let Ok(blank) = crate::owned::filled(self.cfg.projection.pair_len(), 0.0f32) {
                budget::release_thread_cache(self, &blank);
            }
        }
    }
}

/// What a successful step changes, applied only once the whole frame has succeeded.
struct Commit {
    t_ns: u64,
    state: Option<State>,
    accumulator: PoseAccumulator,
    /// The final relative pose in the model's frame (the local map adds the scan at it);
    /// `None` on a reset frame.
    model_relative: Option<RelativePose>,
}

impl Engine {
    /// Loads the ONNX model in `bytes`, validates it against `cfg`, optimizes it, makes the
    /// plan and a reused state, reserves the engine's frame arena and proves it by warm-up
    /// inferences (see [`Engine::assemble`]).
    pub fn new(bytes: &[u8], cfg: EngineConfig) -> Result<Engine, InitError> {
        cfg.validate()?;
        let (digest, proto) = model::digest_and_decode(bytes, cfg.expected_sha256)?;
        Engine::with_valid_config(digest, proto, cfg)
    }

    /// [`Engine::new`] once `cfg` has passed [`EngineConfig::validate`]. An arena too small
    /// for the warm-up is refused with the size that would do ([`budget::needed`]).
    fn with_valid_config(
        digest: [u8; 32],
        proto: model::ModelProto,
        cfg: EngineConfig,
    ) -> Result<Engine, InitError> {
        let loaded = model::load(proto, &cfg.projection)?;
        match Engine::assemble(&loaded, digest, cfg) {
            Err(e) if e.code == Error::ArenaExhausted => {
                let needed = budget::needed(&loaded, digest, cfg)?;
                Err(InitError::new(
                    Error::ArenaExhausted,
                    format!(
                        "arena_bytes {} is too small for this model and configuration: its \
                         frames need {needed} bytes (lidarpose_arena_bytes_needed)",
                        cfg.arena_bytes
                    ),
                ))
            }
            other => other,
        }
    }

    /// The engine over a loaded model: the reused state, the projector, the refiner and the
    /// buffers, all allocated here and fallibly; then the frame arena of `cfg.arena_bytes`,
    /// proven by [`budget::WARM_UPS_IN_ARENA`] inferences inside it (`ArenaExhausted` when
    /// they do not fit).
    fn assemble(
        loaded: &LoadedModel,
        digest: [u8; 32],
        cfg: EngineConfig,
    ) -> Result<Engine, InitError> {
        let p = cfg.projection;
        let state = TypedSimpleState::new(&loaded.plan)
            .map_err(|e| InitError::new(Error::ModelMismatch, format!("no state: {e}")))?;
        let carried = network::zero_state(loaded.info.recurrent)
            .map_err(|e| InitError::new(e, "state tensors"))?;
        let mut projector =
            Projector::with_owned_storage(p).map_err(|e| InitError::new(e, "projector storage"))?;
        let refiner = Refiner::with_owned_storage(cfg.refine).map_err(|e| {
            InitError::new(
                e,
                format!("refinement configuration out of range: {:?}", cfg.refine),
            )
        })?;
        let aligner = match &loaded.info.align {
            Some(a) => {
                let storage = crate::owned::filled(a.storage_len(), 0.0f32)
                    .map_err(|e| InitError::new(e, "alignment storage"))?;
                Some(
                    Aligner::new(a.clone(), storage)
                        .map_err(|e| InitError::new(e, "alignment configuration"))?,
                )
            }
            None => None,
        };
        // Every frame does the same work (see `Projector::set_constant_cost`).
        projector.set_constant_cost(true);
        let rotated = crate::owned::filled(p.max_points, [0.0; 3]).map_err(|e| {
            InitError::new(
                e,
                format!("the extrinsic's buffer of {} points", p.max_points),
            )
        })?;
        let image = Tensor::zero::<f32>(&[1, 1, 6 * p.plane_h, p.plane_w])
            .map(Arc::new)
            .map_err(|e| InitError::new(Error::OutOfMemory, format!("the image tensor: {e}")))?;
        let arena = HandleArena::new(cfg.arena_bytes).map_err(|e| {
            let why = match e {
                Error::OutOfMemory => "the system refused it".into(),
                _ => format!(
                    "all {} frame arenas are held by live handles",
                    arena::MAX_ARENAS
                ),
            };
            InitError::new(
                e,
                format!(
                    "frame arena of {} bytes (arena_bytes): {why}",
                    cfg.arena_bytes
                ),
            )
        })?;
        let mut engine = Engine {
            cfg,
            info: loaded.info.clone(),
            state,
            image,
            carried,
            projector,
            aligner,
            refiner,
            rotated,
            accumulator: PoseAccumulator::new(),
            last_t_ns: None,
            frames: 0,
            digest,
            arena,
        };
        budget::warm_up(&mut engine)?;
        Ok(engine)
    }

    /// [`Engine::new`] on the file at `path`. The configuration is checked before the file
    /// is read, so a refusal names the field whatever the file.
    pub fn from_path(path: impl AsRef<Path>, cfg: EngineConfig) -> Result<Engine, InitError> {
        cfg.validate()?;
        // The file's bytes are dropped once decoded, before the graph is built.
        let (digest, proto) = read_and_decode(path.as_ref(), cfg.expected_sha256)?;
        Engine::with_valid_config(digest, proto, cfg)
    }

    /// What the model is.
    pub fn model_info(&self) -> &ModelInfo {
        &self.info
    }

    /// The configuration.
    pub fn config(&self) -> &EngineConfig {
        &self.cfg
    }

    /// The SHA-256 of the model bytes this engine was made from.
    pub fn model_digest(&self) -> [u8; 32] {
        self.digest
    }

    /// This engine's frame arena: its capacity, high-water mark and overflows. `None` when
    /// [`arena::FrameArena`] is not the global allocator.
    pub fn arena_stats(&self) -> Option<ArenaStats> {
        self.arena.as_ref().map(HandleArena::stats)
    }

    /// The frame-arena bytes that the model in `bytes` needs under `cfg` (whose
    /// `arena_bytes` is ignored): measured by warm-up inferences in a generous arena, then
    /// proven by an engine with that arena. See [`budget::needed`].
    pub fn arena_bytes_needed(bytes: &[u8], cfg: EngineConfig) -> Result<usize, InitError> {
        cfg.validate()?;
        let (digest, proto) = model::digest_and_decode(bytes, cfg.expected_sha256)?;
        Engine::arena_bytes_needed_valid(digest, proto, cfg)
    }

    /// [`Engine::arena_bytes_needed`] for the file at `path`; the configuration is checked
    /// before the file is read, as by [`Engine::from_path`].
    pub fn arena_bytes_needed_at(
        path: impl AsRef<Path>,
        cfg: EngineConfig,
    ) -> Result<usize, InitError> {
        cfg.validate()?;
        let (digest, proto) = read_and_decode(path.as_ref(), cfg.expected_sha256)?;
        Engine::arena_bytes_needed_valid(digest, proto, cfg)
    }

    fn arena_bytes_needed_valid(
        digest: [u8; 32],
        proto: model::ModelProto,
        cfg: EngineConfig,
    ) -> Result<usize, InitError> {
        let loaded = model::load(proto, &cfg.projection)?;
        budget::needed(&loaded, digest, cfg)
    }

    /// Forgets the sequence: zero LSTM state, empty projector ring, W reset. The next scan
    /// is a reset frame. No allocation.
    pub fn reset(&mut self) {
        network::clear_state(&mut self.carried);
        self.projector.reset();
        self.refiner.reset();
        self.accumulator.reset();
        self.last_t_ns = None;
        self.frames = 0;
    }

    /// Runs one scan (points `[x, y, z]` in the input's sensor frame, metres) taken at
    /// `t_ns`. See the module docs for what a failure leaves behind.
    pub fn step(&mut self, points: &[[f32; 3]], t_ns: u64) -> Result<Estimate, Error> {
        self.step_with_prior(points, t_ns, None)
    }

    /// [`Engine::step`] with a rotation prior for this frame (for example from the IMU): R
    /// of eq. 1 in the input's sensor frame, from the previous scan's frame into this one's.
    /// It seeds the refinement in place of the network's rotation and is checked against
    /// the final estimate ([`crate::health::HEALTH_PRIOR_DISAGREES`]); with the refinement
    /// off the final estimate is the network's.
    pub fn step_with_prior(
        &mut self,
        points: &[[f32; 3]],
        t_ns: u64,
        prior: Option<&Rotation3<f32>>,
    ) -> Result<Estimate, Error> {
        let clock = Clock::starting_at(std::time::Instant::now());
        let before = self.arena_stats();
        let scope = self.arena.as_ref().map(HandleArena::enter);
        let result = self.step_in_scope(points, t_ns, clock, prior);
        drop(scope);
        let after = self.arena_stats();
        if after.map(|a| a.overflows) != before.map(|b| b.overflows) {
            // Served from the system: the result is good, the memory bound is not. Nothing
            // was committed (see `step_in_scope`), so the caller may retry with a reset.
            return Err(Error::ArenaExhausted);
        }
        let (mut estimate, commit) = result?;
        // The local map's insertion and eviction belong to the refinement's time.
        let commit_start = std::time::Instant::now();
        self.commit(commit);
        let commit_ns = u64::try_from(commit_start.elapsed().as_nanos()).unwrap_or(u64::MAX);
        estimate.times.refine_ns = estimate.times.refine_ns.saturating_add(commit_ns);
        match after {
            Some(a) => estimate.health.arena_high_water = a.high_water as u64,
            None => estimate.health.flags |= HEALTH_ARENA_OFF,
        }
        Ok(estimate)
    }

    /// Stages 1–7 of the module docs; stage 8 is [`Engine::commit`], applied by the caller
    /// once the frame has succeeded.
    fn step_in_scope(
        &mut self,
        points: &[[f32; 3]],
        t_ns: u64,
        mut clock: Clock,
        prior: Option<&Rotation3<f32>>,
    ) -> Result<(Estimate, Commit), Error> {
        let cfg = self.cfg;
        let dt_ns = stages::validate(points, t_ns, cfg.projection.max_points, self.last_t_ns)?;
        let input = stages::to_model_frame(cfg.extrinsic.as_ref(), points, &mut self.rotated)?;
        let report = self.projector.push(input)?;
        let mut times = StageTimes {
            projection_ns: clock.lap(),
            ..StageTimes::default()
        };
        let frames = self.frames.saturating_add(1);
        let mut health = Health::projected(
            &report,
            dt_ns,
            frames,
            cfg.frame_period_ns,
            cfg.max_frame_gap,
        );
        // The rse images' organized scan is the refiner's grid of this scan when they share
        // the sensor grid (the flash profile): copied, not built again.
        let shared = stages::shared_grid(&cfg.projection, &cfg.refine);
        if !report.pair_ready {
            // A reset frame: no pair for the network; the refiner keeps the scan's grid.
            let organized = self.projector.organized().filter(|_| shared);
            stages::prepare(&mut self.refiner, input, organized, None);
            times.refine_ns = clock.lap();
            return Ok(self.reset_frame(t_ns, health, times));
        }

        let align = self.align_pair()?;
        times.align_ns = clock.lap();
        let (raw, state, scale) = self.run_pair(align)?;
        times.inference_ns = clock.lap();

        let raw_pose = RawPose::from_eq3(&raw);
        let rule = self.info.translation_scale;
        let network = stages::to_model_pose(&raw_pose, rule, scale)?;
        times.so3_ns = clock.lap();

        let e = cfg.extrinsic.as_ref();
        let input = stages::model_frame_points(e.is_some(), points, &self.rotated)?;
        let model_prior = prior.map(|p| stages::rotation_to_model_frame(p, e));
        let organized = self.projector.organized().filter(|_| shared);
        let refinement = stages::refine(
            &mut self.refiner,
            input,
            organized,
            &network,
            model_prior.as_ref(),
        );
        let (refined, prior_overruled) = match refinement {
            Some((r, overruled)) => (Some(r), overruled),
            None => (None, false),
        };
        times.refine_ns = clock.lap();

        health.record_rotation_block(raw_pose.orthonormality_residual());
        if let Some(r) = &refined {
            health.record_refinement(&network, r);
            let remap = cfg.refine.remap_eigenvalue;
            health.record_observability(r, e.map(|e| e.inverse()).as_ref(), remap);
        }
        let model_relative = stages::chosen(network, refined.as_ref());
        let relative = stages::to_sensor_frame(model_relative, e);
        health.record_prior(prior, &relative.rotation, prior_overruled);
        times.so3_ns += clock.lap();

        let mut accumulator = self.accumulator;
        let pose = accumulator.push(&relative);
        let estimate = Estimate {
            relative,
            pose,
            raw,
            health,
            times,
        };
        let commit = Commit {
            t_ns,
            state,
            accumulator,
            model_relative: Some(model_relative),
        };
        Ok((estimate, commit))
    }

    /// The estimate and commit of a reset frame: the identity, W unchanged, no new state.
    fn reset_frame(&self, t_ns: u64, health: Health, times: StageTimes) -> (Estimate, Commit) {
        let estimate = Estimate {
            relative: RelativePose::identity(),
            pose: self.accumulator.pose(),
            raw: [0.0; 12],
            health,
            times,
        };
        let commit = Commit {
            t_ns,
            state: None,
            accumulator: self.accumulator,
            model_relative: None,
        };
        (estimate, commit)
    }

    /// Stage 8, commit: what the successful frame changes.
    fn commit(&mut self, c: Commit) {
        match &c.model_relative {
            Some(relative) => self.refiner.commit_with(relative),
            None => self.refiner.commit(),
        }
        self.last_t_ns = Some(c.t_ns);
        self.frames = self.frames.saturating_add(1);
        if let (Some(carried), Some(state)) = (self.carried.as_mut(), c.state) {
            *carried = state;
        }
        self.accumulator = c.accumulator;
    }
}
