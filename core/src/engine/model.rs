//! Loading an ONNX model once and validating it against the contract (DESIGN.md, "Model
//! contract") and the projection it is asked to serve. Every check happens here, at init;
//! a model that passes cannot fail the frame path on shape or contract grounds.

use std::format;
use std::string::String;

pub(crate) use tract_onnx::pb::ModelProto;
use tract_onnx::prelude::*;

use super::{interface, metadata, InitError};
use crate::align::AlignConfig;
use crate::error::Error;
use crate::projection::ProjectionConfig;
use sha2::{Digest, Sha256};

/// The contract version this engine implements (`lidarpose.contract`): 2 adds the `align`
/// input, the features of the core's direct alignment ([`crate::align`]). Models of
/// contract 1 (no `align` input) load too ([`SUPPORTED_CONTRACTS`]).
pub const CONTRACT_VERSION: &str = "2";

/// The contract versions this engine loads.
pub const SUPPORTED_CONTRACTS: [&str; 2] = ["1", "2"];

/// How the predicted translation becomes metres (`lidarpose.translation_scale`).
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum TranslationScale {
    /// Multiply by the pair's range scale `s` (`RangeScaled` models).
    PairScale,
    /// Already metres (`Metric` models).
    Metres,
}

/// What the model is, read from its graph and metadata.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelInfo {
    /// `lidarpose.preset` (for example `flight`, `cnn-only`).
    pub preset: String,
    /// LSTM layers and hidden size of the `h0`/`c0` state, or `None` for a CNN-only model.
    pub recurrent: Option<(usize, usize)>,
    /// The translation rule.
    pub translation_scale: TranslationScale,
    /// The direct alignment whose features are the `align` input (contract 2), from
    /// `lidarpose.align_plane` and `lidarpose.align_levels`; `None` for a model without it.
    pub align: Option<AlignConfig>,
    /// `lidarpose.seed` and `lidarpose.epoch`, for the record.
    pub seed: String,
    /// See `seed`.
    pub epoch: String,
}

/// A validated, optimized plan and what it is.
pub(crate) struct LoadedModel {
    pub plan: Arc<TypedSimplePlan>,
    pub info: ModelInfo,
}

pub(super) fn unreadable(detail: impl Into<String>) -> InitError {
    InitError::new(Error::ModelUnreadable, detail)
}

pub(super) fn mismatch(detail: impl Into<String>) -> InitError {
    InitError::new(Error::ModelMismatch, detail)
}

/// The model file's protobuf, decoded straight from `bytes`. (tract's `model_for_read`
/// copies the whole file into a buffer of its own first, one model's size more at the peak
/// of init; issue #18.) The caller may drop `bytes` once this returns.
pub(crate) fn decode(bytes: &[u8]) -> Result<ModelProto, InitError> {
    use prost::Message as _;
    ModelProto::decode(bytes).map_err(|e| unreadable(format!("not a readable ONNX model: {e}")))
}

/// The value of `lidarpose.<key>` in the model's metadata_props, if it has one.
pub(crate) fn metadata(proto: &ModelProto, key: &str) -> Option<String> {
    proto
        .metadata_props
        .iter()
        .find(|e| e.key.strip_prefix("lidarpose.") == Some(key))
        .map(|e| e.value.clone())
}

/// Parses, validates and optimizes the decoded model for `projection`. The protobuf is
/// dropped as soon as tract's graph holds its weights, before the graph is typed and
/// optimized (the optimizer's packed weights are the other copy at that peak).
pub(crate) fn load(
    proto: ModelProto,
    projection: &ProjectionConfig,
) -> Result<LoadedModel, InitError> {
    let model = tract_onnx::onnx()
        .model_for_proto_model(&proto)
        .map_err(|e| unreadable(format!("not a readable ONNX model: {e}")))?;
    drop(proto);
    let props = metadata::lidarpose_props(&model);
    let meta = |key: &str| metadata::required(&props, key);

    let contract = meta("contract")?;
    if !SUPPORTED_CONTRACTS.contains(&contract.as_str()) {
        return Err(mismatch(format!(
            "contract version {contract}, this engine loads {SUPPORTED_CONTRACTS:?}"
        )));
    }
    metadata::check_modality(&props, projection)?;
    metadata::check_projection(&meta, projection)?;
    let translation_scale =
        metadata::translation_scale(&meta("translation_scale")?, projection.normalization)?;
    let interface = interface::check_inputs(&model, &contract, &meta, projection)?;

    let typed = model
        .into_typed()
        .map_err(|e| mismatch(format!("the graph does not type-check: {e}")))?;
    interface::check_outputs(&typed, interface.state)?;
    let plan = optimize(typed)?;
    Ok(LoadedModel {
        plan,
        info: ModelInfo {
            preset: meta("preset")?,
            recurrent: interface.state,
            translation_scale,
            align: interface.align,
            seed: meta("seed").unwrap_or_default(),
            epoch: meta("epoch").unwrap_or_default(),
        },
    })
}

/// The typed graph optimized (with the generic kernels kept, [`keep_generic_kernels`]) into
/// its execution plan.
fn optimize(typed: TypedModel) -> Result<Arc<TypedSimplePlan>, InitError> {
    keep_generic_kernels();
    // `into_optimized` declutters first (tract-core's `TypedModel::into_optimized`): a
    // separate `into_decluttered` before it ran the declutter passes twice (0.2 s of init).
    let typed = typed
        .into_optimized()
        .map_err(|e| mismatch(format!("the graph does not optimize: {e}")))?;
    TypedSimplePlan::new(typed).map_err(|e| mismatch(format!("no execution plan: {e}")))
}

/// tract-linalg registers its generic matrix kernels (the only f64 ones, which the direct
/// alignment inside a contract-1 model uses for its normal equations) through `inventory`, from an
/// object file that nothing else references. An ordinary static link of `liblidarpose.a`
/// into a C program then drops that object, and the graph fails to optimize ("running pass
/// codegen"; `capi/tests/c_program.rs` caught it). Touching one of its kernels keeps the
/// object, and the registration with it.
fn keep_generic_kernels() {
    core::hint::black_box(&*tract_onnx::tract_core::tract_linalg::generic::mmm::generic_f64_4x4);
}

/// The SHA-256 of `bytes`, checked against `expected` ([`checked_digest`]), and the protobuf
/// decoded from them ([`decode`]).
pub(super) fn digest_and_decode(
    bytes: &[u8],
    expected: Option<[u8; 32]>,
) -> Result<([u8; 32], ModelProto), InitError> {
    let digest = checked_digest(bytes, expected)?;
    Ok((digest, decode(bytes)?))
}

/// The SHA-256 of the model `bytes`, refused (`ModelDigestMismatch`, both digests named)
/// when an `expected` one differs.
fn checked_digest(bytes: &[u8], expected: Option<[u8; 32]>) -> Result<[u8; 32], InitError> {
    let digest: [u8; 32] = Sha256::digest(bytes).into();
    match expected {
        Some(want) if want != digest => Err(InitError::new(
            Error::ModelDigestMismatch,
            format!(
                "model SHA-256 {} differs from the expected {}",
                hex(&digest),
                hex(&want)
            ),
        )),
        _ => Ok(digest),
    }
}

/// A digest in lower-case hex.
fn hex(digest: &[u8; 32]) -> String {
    use core::fmt::Write as _;
    let mut s = String::with_capacity(64);
    for b in digest {
        let _ = write!(s, "{b:02x}");
    }
    s
}
