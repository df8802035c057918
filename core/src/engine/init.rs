//! Init: the model file read, checked and decoded; the engine's state, projector,
//! refiner and buffers allocated, all fallibly; its frame arena reserved and proven by
//! warm-up inferences. Everything the frame path needs is made here.

use std::format;
use std::path::Path;
use std::vec::Vec;

use tract_onnx::prelude::*;

use super::arena::{self, HandleArena};
use super::model::{self, LoadedModel};
use super::{budget, network, Engine, EngineConfig, InitError};
use crate::align::Aligner;
use crate::error::Error;
use crate::pose::PoseAccumulator;
use crate::projection::Projector;
use crate::refine::Refiner;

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
    pub(super) fn assemble(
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
        let arena = frame_arena(cfg.arena_bytes)?;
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
}

/// The frame arena of `bytes` (`arena_bytes`), or the refusal saying why there is none.
fn frame_arena(bytes: usize) -> Result<Option<HandleArena>, InitError> {
    HandleArena::new(bytes).map_err(|e| {
        let why = match e {
            Error::OutOfMemory => "the system refused it".into(),
            _ => format!(
                "all {} frame arenas are held by live handles",
                arena::MAX_ARENAS
            ),
        };
        InitError::new(
            e,
            format!("frame arena of {bytes} bytes (arena_bytes): {why}"),
        )
    })
}
