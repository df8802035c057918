//! The engine (feature `tract`): one scan in, one relative pose out, with the CNN-LSTM's
//! state carried between frames. Everything is sized and validated at init; after init the
//! frame path makes no system allocation when [`arena::FrameArena`] is the global allocator.
//!
//! One frame (DESIGN.md, "The frame path"):
//! 1. checks: scan size against the capacity, timestamp after the previous one;
//! 2. the optional extrinsic rotation E (input sensor frame → the frame the model was
//!    trained in), into a preallocated buffer;
//! 3. the projection (eq. 4–6) into the projector's ring, and the pair I_{k-1,k};
//! 4. the network (tract) on `image`, `h0`, `c0` → `pose` (eq. 3), `h1`, `c1`;
//! 5. `so3`: R onto SO(3), t × s for range-scaled models, E undone
//!    (`R_S = Eᵀ R_M E`, `T_S = Eᵀ T_M`);
//! 6. the optional refinement ([`crate::refine`]): point-to-plane on the full-resolution
//!    scans in the sensor frame, seeded by the network's pose (its rotation replaced by the
//!    caller's rotation prior when one is given), applied only when its integrity figures
//!    hold, and reported in the health word either way;
//! 7. accumulation (`W_T_L(k+1) = W_T_L(k) · [Rᵀ | −Rᵀ T]`, W = L(0)).
//!
//! A failed step returns an [`Error`] and commits nothing: the LSTM state, the accumulated
//! pose and the last timestamp stay as they were, so the next good scan carries on (the
//! projector pairs it with the last good scan).

pub mod arena;
mod model;

use std::path::Path;
use std::string::String;
use std::time::Instant;
use std::vec::Vec;
use std::{format, vec};

use nalgebra::{Isometry3, Matrix3, Rotation3, Vector3};
use tract_onnx::prelude::*;

use crate::error::Error;
use crate::health::{
    Health, HEALTH_ARENA_OFF, HEALTH_DEGENERATE, HEALTH_DISAGREEMENT_DEG,
    HEALTH_DISAGREEMENT_FRACTION, HEALTH_DISAGREEMENT_M, HEALTH_FEW_POINTS, HEALTH_FRAME_GAP,
    HEALTH_MIN_USED_FRACTION, HEALTH_NETWORK_DISAGREES, HEALTH_PRIOR_DISAGREES, HEALTH_REFINED,
    HEALTH_RESET, HEALTH_RESIDUAL_LIMIT, HEALTH_ROTATION_RESIDUAL, HEALTH_SCALE_STEP,
};
use crate::pose::{PoseAccumulator, RelativePose};
use crate::projection::{ProjectionConfig, Projector};
use crate::refine::{angle_between_deg, grid::SensorGrid, RefineConfig, Refiner};
use crate::so3;

pub use model::{ModelInfo, TranslationScale, CONTRACT_VERSION};

/// An init failure: the status code and what exactly was wrong.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct InitError {
    /// The status (`ModelUnreadable`, `ModelMismatch`, `InvalidConfig`, ...).
    pub code: Error,
    /// A sentence naming the field, the value found and the value wanted.
    pub detail: String,
}

impl InitError {
    pub(crate) fn new(code: Error, detail: impl Into<String>) -> Self {
        InitError {
            code,
            detail: detail.into(),
        }
    }
}

impl core::fmt::Display for InitError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{}: {}", self.code, self.detail)
    }
}

impl std::error::Error for InitError {}

/// Everything fixed at init.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct EngineConfig {
    /// The projection the model was trained with; its metadata must match field by field.
    /// Its `max_points` is the scan capacity: a larger scan is refused (`ScanTooLarge`).
    pub projection: ProjectionConfig,
    /// E: rotation from the input's sensor frame to the frame the model was trained in,
    /// applied to the points before projection and undone on the output. `None`: identity.
    pub extrinsic: Option<Rotation3<f32>>,
    /// The sensor's nominal frame period, ns (0: unknown, no gap check).
    pub frame_period_ns: u64,
    /// A gap longer than this many nominal periods raises `HEALTH_FRAME_GAP`.
    pub max_frame_gap: f32,
    /// Bytes of the frame arena reserved at init (see [`arena`]).
    pub arena_bytes: usize,
    /// The geometric refinement ([`crate::refine`]). Its grid describes the input's own
    /// sensor frame (the sensor's native frame, before `extrinsic`), where it runs.
    pub refine: RefineConfig,
}

impl EngineConfig {
    /// The default arena: 32 MiB (the shipped flight model peaks near 4 MiB; see the README).
    pub const DEFAULT_ARENA_BYTES: usize = 32 << 20;

    /// A configuration for `projection`, identity extrinsic, no gap check.
    pub fn new(projection: ProjectionConfig) -> Self {
        EngineConfig {
            projection,
            extrinsic: None,
            frame_period_ns: 0,
            max_frame_gap: 1.5,
            arena_bytes: Self::DEFAULT_ARENA_BYTES,
            refine: RefineConfig::off(SensorGrid::flash_128()),
        }
    }

    /// The shipped lunar models' configuration: flash LiDAR at 2 Hz, with the refinement
    /// on the simulator's 128 × 128 flash grid (the settings chosen on the validation split;
    /// see models/MODEL_CARD.md).
    pub fn flash_lunar() -> Self {
        EngineConfig {
            frame_period_ns: 500_000_000,
            refine: RefineConfig::projective(SensorGrid::flash_128(), 6, 6),
            ..Self::new(ProjectionConfig::flash_lunar())
        }
    }

    /// The shipped drone models' configuration: VLP-16 at 10 Hz, with the refinement on
    /// its 16 × 1800 ring/azimuth grid.
    pub fn vlp16_drone() -> Self {
        EngineConfig {
            frame_period_ns: 100_000_000,
            refine: RefineConfig::projective(SensorGrid::vlp16(), 6, 6),
            ..Self::new(ProjectionConfig::vlp16_drone())
        }
    }
}

/// Wall time of each stage of one step, ns (`std::time::Instant`; no allocation).
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub struct StageTimes {
    /// Checks, extrinsic and projection.
    pub projection_ns: u64,
    /// The network.
    pub inference_ns: u64,
    /// so3, scaling and accumulation.
    pub so3_ns: u64,
    /// The refinement: the newer scan's grid and the Gauss–Newton iterations (0 when off).
    pub refine_ns: u64,
}

/// The result of one successful step.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Estimate {
    /// (R, T) of eq. 1 from the previous scan's frame into this one's, in the input's sensor
    /// frame, metres. The identity on a reset frame.
    pub relative: RelativePose,
    /// W_T_L(k), W = L(0) of the current sequence.
    pub pose: Isometry3<f64>,
    /// The network's 12 raw outputs (eq. 3, model frame, before so3 and scaling); zeros on a
    /// reset frame.
    pub raw: [f32; 12],
    /// See [`Health`].
    pub health: Health,
    /// See [`StageTimes`].
    pub times: StageTimes,
}

/// The engine. Not `Sync`: one thread drives one engine; several engines may run on
/// several threads.
pub struct Engine {
    cfg: EngineConfig,
    info: ModelInfo,
    state: TypedSimpleState,
    image_shape: [usize; 4],
    /// `h`, `c` carried between frames (recurrent models).
    carried: Option<State>,
    projector: Projector<Vec<f32>>,
    refiner: Refiner<Vec<f32>>,
    rotated: Vec<[f32; 3]>,
    accumulator: PoseAccumulator,
    last_t_ns: Option<u64>,
    frames: u64,
}

fn inference_error<E>(_: E) -> Error {
    Error::Inference
}

impl Engine {
    /// Loads the ONNX model in `bytes`, validates it against `cfg`, optimizes it, makes the
    /// plan and a reused state, reserves the arena and runs one warm-up inference.
    pub fn new(bytes: &[u8], cfg: EngineConfig) -> Result<Engine, InitError> {
        let p = cfg.projection;
        p.validate()
            .map_err(|e| InitError::new(e, "projection configuration out of range"))?;
        if !(cfg.max_frame_gap.is_finite() && cfg.max_frame_gap >= 1.0) {
            return Err(InitError::new(
                Error::InvalidConfig,
                format!("max_frame_gap {} must be ≥ 1", cfg.max_frame_gap),
            ));
        }
        let loaded = model::load(bytes, &p)?;
        let state = TypedSimpleState::new(&loaded.plan)
            .map_err(|e| InitError::new(Error::ModelMismatch, format!("no state: {e}")))?;
        let carried = loaded.info.recurrent.map(|(layers, hidden)| {
            (
                Tensor::zero::<f32>(&[layers, 1, hidden]),
                Tensor::zero::<f32>(&[layers, 1, hidden]),
            )
        });
        let carried = match carried {
            Some((Ok(h), Ok(c))) => Some((h, c)),
            Some(_) => return Err(InitError::new(Error::ModelMismatch, "state tensors")),
            None => None,
        };
        let mut projector =
            Projector::with_owned_storage(p).map_err(|e| InitError::new(e, "projector storage"))?;
        let refiner = Refiner::with_owned_storage(cfg.refine).map_err(|e| {
            InitError::new(
                e,
                format!("refinement configuration out of range: {:?}", cfg.refine),
            )
        })?;
        // Every frame does the same work (see `Projector::set_constant_cost`).
        projector.set_constant_cost(true);
        if arena::reserve(cfg.arena_bytes).is_none() {
            return Err(InitError::new(
                Error::InvalidConfig,
                "the frame arena has no region left to grow into",
            ));
        }
        let mut engine = Engine {
            cfg,
            info: loaded.info,
            state,
            image_shape: [1, 1, 6 * p.plane_h, p.plane_w],
            carried,
            projector,
            refiner,
            rotated: vec![[0.0; 3]; p.max_points],
            accumulator: PoseAccumulator::new(),
            last_t_ns: None,
            frames: 0,
        };
        // One inference on a blank pair: the runtime's lazy set-up happens here, at init,
        // and any failure of the plan on real shapes shows now rather than at frame time.
        let blank = vec![0.0f32; p.pair_len()];
        engine
            .infer(&blank)
            .map_err(|e| InitError::new(e, "the warm-up inference failed"))?;
        Ok(engine)
    }

    /// [`Engine::new`] on the file at `path`.
    pub fn from_path(path: impl AsRef<Path>, cfg: EngineConfig) -> Result<Engine, InitError> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|e| {
            InitError::new(
                Error::ModelUnreadable,
                format!("cannot read {}: {e}", path.display()),
            )
        })?;
        Engine::new(&bytes, cfg)
    }

    /// What the model is.
    pub fn model_info(&self) -> &ModelInfo {
        &self.info
    }

    /// The configuration.
    pub fn config(&self) -> &EngineConfig {
        &self.cfg
    }

    /// Forgets the sequence: zero LSTM state, empty projector ring, W reset. The next scan
    /// is a reset frame. No allocation.
    pub fn reset(&mut self) {
        if let Some((h, c)) = self.carried.as_mut() {
            for t in [h, c] {
                if let Ok(mut v) = t.try_as_plain_ram_mut() {
                    if let Ok(s) = v.as_slice_mut::<f32>() {
                        s.fill(0.0);
                    }
                }
            }
        }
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
    /// off it is only checked, against the network's.
    pub fn step_with_prior(
        &mut self,
        points: &[[f32; 3]],
        t_ns: u64,
        prior: Option<&Rotation3<f32>>,
    ) -> Result<Estimate, Error> {
        let start = Instant::now();
        let before = arena::stats();
        let scope = arena::FrameScope::enter();
        let result = self.step_in_scope(points, t_ns, start, prior);
        drop(scope);
        let after = arena::stats();
        if after.overflows != before.overflows {
            // Served from the system: the result is good, the memory bound is not. Nothing
            // was committed (see `step_in_scope`), so the caller may retry with a reset.
            return Err(Error::ArenaExhausted);
        }
        let (estimate, commit) = result?;
        if let Some(c) = commit {
            self.commit(c);
        }
        let mut estimate = estimate;
        if !after.installed {
            estimate.health.flags |= HEALTH_ARENA_OFF;
        }
        estimate.health.arena_high_water = after.high_water as u64;
        Ok(estimate)
    }

    fn step_in_scope(
        &mut self,
        points: &[[f32; 3]],
        t_ns: u64,
        start: Instant,
        prior: Option<&Rotation3<f32>>,
    ) -> Result<(Estimate, Option<Commit>), Error> {
        let p = self.cfg.projection;
        if points.is_empty() {
            return Err(Error::EmptyScan);
        }
        if points.len() > p.max_points {
            return Err(Error::ScanTooLarge);
        }
        let dt_ns = match self.last_t_ns {
            Some(last) if t_ns <= last => return Err(Error::TimeBackwards),
            Some(last) => t_ns - last,
            None => 0,
        };
        let input: &[[f32; 3]] = match self.cfg.extrinsic {
            Some(e) => {
                let out = self
                    .rotated
                    .get_mut(..points.len())
                    .ok_or(Error::ScanTooLarge)?;
                let m = e.matrix();
                for (o, q) in out.iter_mut().zip(points) {
                    let v = m * Vector3::new(q[0], q[1], q[2]);
                    *o = [v.x, v.y, v.z];
                }
                out
            }
            None => points,
        };
        let report = self.projector.push(input)?;
        let stats = report.stats;
        let projected = Instant::now();
        // The newer scan's grid, in the spare half: the older one stays until commit.
        self.refiner.prepare(points);
        let prepared = Instant::now();
        let mut health = Health {
            points_in: stats.input,
            points_used: stats.used,
            points_dropped: stats.non_finite.saturating_add(stats.outside_window),
            pair_scale: report.pair_scale,
            dt_ns,
            frames: self.frames.saturating_add(1),
            ..Health::default()
        };
        if (stats.used as f32) < HEALTH_MIN_USED_FRACTION * stats.input as f32 {
            health.flags |= HEALTH_FEW_POINTS;
        }
        if report.reprojected {
            health.flags |= HEALTH_SCALE_STEP;
        }
        let period = self.cfg.frame_period_ns;
        if period > 0 && dt_ns as f64 > self.cfg.max_frame_gap as f64 * period as f64 {
            health.flags |= HEALTH_FRAME_GAP;
        }
        let mut times = StageTimes {
            projection_ns: elapsed_ns(start, projected),
            refine_ns: elapsed_ns(projected, prepared),
            ..StageTimes::default()
        };

        if !report.pair_ready {
            health.flags |= HEALTH_RESET;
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
                relative: None,
            };
            return Ok((estimate, Some(commit)));
        }

        let pair = self.projector.pair().ok_or(Error::NoValidPoints)?;
        let scale = pair.scale();
        let mut image = Tensor::zero::<f32>(&self.image_shape).map_err(inference_error)?;
        {
            let mut view = image.try_as_plain_ram_mut().map_err(inference_error)?;
            pair.copy_to(view.as_slice_mut::<f32>().map_err(inference_error)?)?;
        }
        let (raw, state) = self.run_network(image)?;
        let inferred = Instant::now();
        times.inference_ns = elapsed_ns(prepared, inferred);

        let [r11, r21, r31, r12, r22, r32, r13, r23, r33, ..] = raw;
        let m = Matrix3::new(r11, r12, r13, r21, r22, r23, r31, r32, r33);
        health.orthonormality_residual = so3::orthonormality_residual(&m);
        if health.orthonormality_residual.is_nan()
            || health.orthonormality_residual > HEALTH_RESIDUAL_LIMIT
        {
            health.flags |= HEALTH_ROTATION_RESIDUAL;
        }
        let mut relative = RelativePose::from_eq3(&raw)?;
        if self.info.translation_scale == TranslationScale::PairScale {
            relative.translation *= scale;
        }
        if let Some(e) = self.cfg.extrinsic {
            relative = RelativePose {
                rotation: e.inverse() * relative.rotation * e,
                translation: e.inverse() * relative.translation,
            };
        }
        let so3_done = Instant::now();
        times.so3_ns = elapsed_ns(inferred, so3_done);
        if self.refiner.enabled() {
            relative = self.refined(relative, prior, &mut health);
            times.refine_ns += elapsed_ns(so3_done, Instant::now());
        } else if let Some(p) = prior {
            // No refinement to seed: the prior is still checked against the network.
            if angle_between_deg(p, &relative.rotation) > HEALTH_DISAGREEMENT_DEG {
                health.flags |= HEALTH_PRIOR_DISAGREES;
            }
        }
        let mut next = self.accumulator;
        let pose = next.push(&relative);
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
            relative: Some(next),
        };
        Ok((estimate, Some(commit)))
    }

    /// The refinement of the network's `relative` (sensor frame), its figures written into
    /// `health`; the refined pose when it was applied, else `relative`.
    fn refined(
        &self,
        relative: RelativePose,
        prior: Option<&Rotation3<f32>>,
        health: &mut Health,
    ) -> RelativePose {
        let seed = RelativePose {
            rotation: prior.copied().unwrap_or(relative.rotation),
            translation: relative.translation,
        };
        let r = self.refiner.refine(&seed);
        health.refine_residual_m = r.residual_m;
        health.refine_inlier_fraction = r.inlier_fraction;
        health.refine_min_eigenvalue = r.min_eigenvalue;
        health.refine_status = r.fallback.map_or(0, |f| f as u32 + 1);
        let out = if r.applied() {
            health.flags |= HEALTH_REFINED;
            r.relative
        } else {
            if r.fallback == Some(crate::refine::Fallback::Degenerate) {
                health.flags |= HEALTH_DEGENERATE;
            }
            relative
        };
        if r.applied() {
            let deg = angle_between_deg(&relative.rotation, &r.relative.rotation);
            let m = (relative.translation - r.relative.translation).norm();
            health.refine_correction_deg = deg;
            health.refine_correction_m = m;
            let t = r.relative.translation.norm();
            if deg > HEALTH_DISAGREEMENT_DEG
                || m > HEALTH_DISAGREEMENT_FRACTION * t + HEALTH_DISAGREEMENT_M
            {
                health.flags |= HEALTH_NETWORK_DISAGREES;
            }
        }
        if let Some(p) = prior {
            if angle_between_deg(p, &out.rotation) > HEALTH_DISAGREEMENT_DEG {
                health.flags |= HEALTH_PRIOR_DISAGREES;
            }
        }
        out
    }

    fn commit(&mut self, c: Commit) {
        self.refiner.commit();
        self.last_t_ns = Some(c.t_ns);
        self.frames = self.frames.saturating_add(1);
        if let (Some(carried), Some(state)) = (self.carried.as_mut(), c.state) {
            *carried = state;
        }
        if let Some(acc) = c.relative {
            self.accumulator = acc;
        }
    }

    /// The network on one pair image with the carried state: the raw 12 and the next state.
    fn run_network(&mut self, image: Tensor) -> Result<([f32; 12], Option<State>), Error> {
        let inputs: TVec<TValue> = match &self.carried {
            Some((h, c)) => tvec![
                image.into_tvalue(),
                h.clone().into_tvalue(),
                c.clone().into_tvalue()
            ],
            None => tvec![image.into_tvalue()],
        };
        let outputs = self.state.run(inputs).map_err(inference_error)?;
        let pose_view = outputs
            .first()
            .ok_or(Error::Inference)?
            .try_as_plain_ram()
            .map_err(inference_error)?;
        let pose = pose_view.as_slice::<f32>().map_err(inference_error)?;
        let raw: [f32; 12] = pose.try_into().map_err(inference_error)?;
        if !raw.iter().all(|v| v.is_finite()) {
            return Err(Error::NonFinite);
        }
        let state = match (&self.carried, outputs.get(1), outputs.get(2)) {
            (Some(_), Some(h), Some(c)) => Some((h.clone().into_tensor(), c.clone().into_tensor())),
            (Some(_), _, _) => return Err(Error::Inference),
            (None, _, _) => None,
        };
        Ok((raw, state))
    }

    /// The network alone, for verification against goldens: one pair image (`6H · W` floats,
    /// the contract's `image`) and a state (`h`, `c`, `layers · hidden` floats each; `None`
    /// for zeros, ignored by a CNN-only model) in; the raw 12 outputs (eq. 3) and the next
    /// state out. It neither reads nor changes the engine's own state, and it allocates: it
    /// is not the frame path.
    pub fn network(
        &mut self,
        image: &[f32],
        state: Option<(&[f32], &[f32])>,
    ) -> Result<NetworkOutput, Error> {
        let tensor = Tensor::from_shape(&self.image_shape, image).map_err(inference_error)?;
        let sized = |shape: &[usize], v: &[f32]| {
            Tensor::from_shape(shape, v).map_err(|_| Error::BufferSize)
        };
        let zero = |t: &Tensor| Tensor::zero::<f32>(t.shape()).map_err(inference_error);
        let run_state = match (self.carried.as_ref(), state) {
            (Some((h, c)), Some((sh, sc))) => Some((sized(h.shape(), sh)?, sized(c.shape(), sc)?)),
            (Some((h, c)), None) => Some((zero(h)?, zero(c)?)),
            (None, _) => None,
        };
        let saved = core::mem::replace(&mut self.carried, run_state);
        let result = self.run_network(tensor);
        self.carried = saved;
        let (raw, next) = result?;
        let flat = |t: &Tensor| -> Result<Vec<f32>, Error> {
            let view = t.try_as_plain_ram().map_err(inference_error)?;
            Ok(view.as_slice::<f32>().map_err(inference_error)?.to_vec())
        };
        let next = match next {
            Some((h, c)) => Some((flat(&h)?, flat(&c)?)),
            None => None,
        };
        Ok((raw, next))
    }

    /// One network run on `pair` (6H × W floats) without touching the carried state.
    fn infer(&mut self, pair: &[f32]) -> Result<[f32; 12], Error> {
        let image = Tensor::from_shape(&self.image_shape, pair).map_err(inference_error)?;
        self.run_network(image).map(|(raw, _)| raw)
    }
}

/// The LSTM state `(h, c)`.
type State = (Tensor, Tensor);

/// [`Engine::network`]'s result: the raw 12 outputs and, for a recurrent model, the next
/// state `(h, c)` flattened.
pub type NetworkOutput = ([f32; 12], Option<(Vec<f32>, Vec<f32>)>);

/// What a successful step changes, applied only once the whole frame has succeeded.
struct Commit {
    t_ns: u64,
    state: Option<State>,
    relative: Option<PoseAccumulator>,
}

fn elapsed_ns(a: Instant, b: Instant) -> u64 {
    u64::try_from(b.saturating_duration_since(a).as_nanos()).unwrap_or(u64::MAX)
}
