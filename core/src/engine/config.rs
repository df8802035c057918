//! What is fixed at init: the engine's configuration and the init error.

use std::string::String;

use nalgebra::Rotation3;

use crate::error::Error;
use crate::profile::Sensor;
use crate::projection::ProjectionConfig;
use crate::refine::RefineConfig;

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

/// Everything fixed at init. A sensor's shipped configuration is
/// [`Sensor::engine_config`](crate::profile::Sensor::engine_config).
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
    /// Bytes of the frame arena reserved at init (see [`super::arena`]), at most
    /// [`EngineConfig::MAX_ARENA_BYTES`].
    pub arena_bytes: usize,
    /// The model file's expected SHA-256: init refuses a model whose digest differs
    /// (`ModelDigestMismatch`). `None`: not checked (the digest is still computed,
    /// [`crate::engine::Engine::model_digest`]). The shipped models' digests are in
    /// models/golden/manifest.json.
    pub expected_sha256: Option<[u8; 32]>,
    /// The geometric refinement ([`crate::refine`]). Its grid describes the model's frame
    /// (the points after `extrinsic`), where it runs; a profile's grid is that frame's.
    pub refine: RefineConfig,
}

impl EngineConfig {
    /// The default arena: 32 MiB (the shipped models' high-water mark is measured by
    /// `lidarpose-capi`'s `frame_alloc` test; see capi/README.md).
    pub const DEFAULT_ARENA_BYTES: usize = 32 << 20;

    /// The largest arena accepted: 4 GiB.
    pub const MAX_ARENA_BYTES: usize = 4 << 30;

    /// A configuration for `projection`, identity extrinsic, no gap check, refinement off.
    pub fn new(projection: ProjectionConfig) -> Self {
        EngineConfig {
            projection,
            extrinsic: None,
            frame_period_ns: 0,
            max_frame_gap: 1.5,
            arena_bytes: Self::DEFAULT_ARENA_BYTES,
            expected_sha256: None,
            refine: RefineConfig::off(Sensor::FlashLunar.grid()),
        }
    }

    /// This configuration with an arena of `bytes`.
    pub fn with_arena(self, bytes: usize) -> Self {
        EngineConfig {
            arena_bytes: bytes,
            ..self
        }
    }

    /// Checks what [`crate::engine::Engine::new`] needs before it touches the model or
    /// allocates: the capacity and arena ceilings, the projection and the gap factor. The
    /// detail names the field and its limit.
    pub fn validate(&self) -> Result<(), InitError> {
        if self.projection.max_points > crate::projection::MAX_POINTS {
            return Err(InitError::new(
                Error::InvalidConfig,
                std::format!(
                    "max_points {} is above the ceiling {}",
                    self.projection.max_points,
                    crate::projection::MAX_POINTS
                ),
            ));
        }
        if self.arena_bytes > Self::MAX_ARENA_BYTES {
            return Err(InitError::new(
                Error::InvalidConfig,
                std::format!(
                    "arena_bytes {} is above the ceiling {}",
                    self.arena_bytes,
                    Self::MAX_ARENA_BYTES
                ),
            ));
        }
        self.projection
            .validate()
            .map_err(|e| InitError::new(e, "projection configuration out of range"))?;
        if !(self.max_frame_gap.is_finite() && self.max_frame_gap >= 1.0) {
            return Err(InitError::new(
                Error::InvalidConfig,
                std::format!("max_frame_gap {} must be ≥ 1", self.max_frame_gap),
            ));
        }
        Ok(())
    }
}
