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
mod init;
mod interface;
mod metadata;
mod model;
mod network;
mod sensor_config;
mod stages;

use std::vec::Vec;

use nalgebra::Rotation3;
use tract_onnx::prelude::*;

use crate::align::Aligner;
use crate::error::Error;
use crate::health::{Health, HEALTH_ARENA_OFF};
use crate::pose::{PoseAccumulator, RelativePose};
use crate::projection::Projector;
use crate::refine::{Refined, Refiner};
use arena::{ArenaStats, HandleArena};
use network::State;
use stages::Clock;

pub use config::{EngineConfig, InitError};
pub use estimate::{Estimate, StageTimes};
pub use init::{declared_input, DeclaredInput};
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

        let (raw, raw_pose, state, network) = self.infer_pair(&mut clock, &mut times)?;
        let e = cfg.extrinsic.as_ref();
        let (refined, prior_overruled) = self.refine_pair(points, &network, prior, shared)?;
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

    /// Stage 6 on the scan `points` (the input's sensor frame; the extrinsic's output is
    /// in `rotated`) seeded by the `network` pose and the caller's rotation `prior`: the
    /// refinement, if it ran, and whether the network's seed overruled the prior
    /// ([`stages::refine`]). `shared`: the refiner copies the `rse` images' organized scan.
    fn refine_pair(
        &mut self,
        points: &[[f32; 3]],
        network: &RelativePose,
        prior: Option<&Rotation3<f32>>,
        shared: bool,
    ) -> Result<(Option<Refined>, bool), Error> {
        let e = self.cfg.extrinsic.as_ref();
        let input = stages::model_frame_points(e.is_some(), points, &self.rotated)?;
        let model_prior = prior.map(|p| stages::rotation_to_model_frame(p, e));
        let organized = self.projector.organized().filter(|_| shared);
        let refinement = stages::refine(
            &mut self.refiner,
            input,
            organized,
            network,
            model_prior.as_ref(),
        );
        Ok(match refinement {
            Some((r, overruled)) => (Some(r), overruled),
            None => (None, false),
        })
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
