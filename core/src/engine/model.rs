//! Loading an ONNX model once and validating it against the contract (DESIGN.md, "Model
//! contract") and the projection it is asked to serve. Every check happens here, at init;
//! a model that passes cannot fail the frame path on shape or contract grounds.

use std::format;
use std::string::{String, ToString};
use std::vec::Vec;

pub(crate) use tract_onnx::pb::ModelProto;
use tract_onnx::prelude::*;
use tract_onnx::tract_hir::infer::Factoid;
use tract_onnx::tract_hir::internal::DimLike;

use super::InitError;
use crate::align::{AlignConfig, AlignInput, FEATURES as ALIGN_FEATURES};
use crate::error::Error;
use crate::projection::{Modality, Normalization, ProjectionConfig};
use crate::refine::grid::SensorGrid;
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

fn unreadable(detail: impl Into<String>) -> InitError {
    InitError::new(Error::ModelUnreadable, detail)
}

fn mismatch(detail: impl Into<String>) -> InitError {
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
    // metadata_props, as tract names them: onnx.metadata_props.<key>.
    let props: std::collections::BTreeMap<String, String> = model
        .properties
        .iter()
        .filter_map(|(k, v)| {
            let key = k.strip_prefix("onnx.metadata_props.lidarpose.")?;
            let value = v.try_as_plain_ram().ok()?.to_scalar::<String>().ok()?;
            Some((key.to_string(), value.clone()))
        })
        .collect();
    let meta = |key: &str| -> Result<String, InitError> {
        props
            .get(key)
            .cloned()
            .ok_or_else(|| mismatch(format!("metadata_props has no lidarpose.{key}")))
    };

    let contract = meta("contract")?;
    if !SUPPORTED_CONTRACTS.contains(&contract.as_str()) {
        return Err(mismatch(format!(
            "contract version {contract}, this engine loads {SUPPORTED_CONTRACTS:?}"
        )));
    }
    check_modality(&props, projection)?;
    check_projection(&meta, projection)?;
    let translation_scale = match (
        meta("translation_scale")?.as_str(),
        projection.normalization,
    ) {
        ("pair_scale", Normalization::RangeScaled { .. }) => TranslationScale::PairScale,
        ("metres", Normalization::Metric) => TranslationScale::Metres,
        (other, n) => {
            return Err(mismatch(format!(
                "translation_scale {other:?} does not fit normalization {n:?}"
            )))
        }
    };

    // Inputs and outputs by name and order: image[, align][, h0, c0] -> pose[, h1, c1].
    let input_names = names(&model, model.input_outlets(), true)?;
    let output_names = names(&model, model.output_outlets(), false)?;
    let aligned = input_names.get(1).map(String::as_str) == Some("align");
    let recurrent = match (input_names.len() - usize::from(aligned), output_names.len()) {
        (1, 1) => false,
        (3, 3) => true,
        (i, o) => {
            return Err(mismatch(format!(
                "{i} inputs besides align and {o} outputs; the contract has 1 and 1 (CNN-only) or 3 and 3"
            )))
        }
    };
    let mut want_in: Vec<&str> = std::vec!["image"];
    if aligned {
        want_in.push("align");
    }
    if recurrent {
        want_in.extend(["h0", "c0"]);
    }
    let want_out: &[&str] = if recurrent {
        &["pose", "h1", "c1"]
    } else {
        &["pose"]
    };
    if input_names != want_in || output_names != want_out {
        return Err(mismatch(format!(
            "inputs {input_names:?} and outputs {output_names:?}; the contract has {want_in:?} and {want_out:?}"
        )));
    }
    let align = if aligned {
        if contract == "1" {
            return Err(mismatch("an align input in a contract-1 model"));
        }
        check_static_shape(&model, 1, "align", Some(&[1, ALIGN_FEATURES]))?;
        Some(align_config(&meta, projection)?)
    } else {
        None
    };
    let first_state = 1 + usize::from(aligned);

    let image_shape = [1, 1, 6 * projection.plane_h, projection.plane_w];
    check_static_shape(&model, 0, "image", Some(&image_shape))?;
    let state = if recurrent {
        let shape = check_static_shape(&model, first_state, "h0", None)?;
        let c_shape = check_static_shape(&model, first_state + 1, "c0", None)?;
        match shape.as_slice() {
            [layers, 1, hidden] if *layers > 0 && *hidden > 0 && c_shape == shape => {
                Some((*layers, *hidden))
            }
            _ => {
                return Err(mismatch(format!(
                    "h0 {shape:?} and c0 {c_shape:?}: the contract has equal [layers, 1, hidden]"
                )))
            }
        }
    } else {
        None
    };

    let mut typed = model
        .into_typed()
        .map_err(|e| mismatch(format!("the graph does not type-check: {e}")))?;
    let pose_shape = output_shape(&typed, 0)?;
    if pose_shape != [1, 12] {
        return Err(mismatch(format!(
            "pose has shape {pose_shape:?}, the contract has [1, 12]"
        )));
    }
    if let Some((layers, hidden)) = state {
        for ix in [1, 2] {
            let s = output_shape(&typed, ix)?;
            if s != [layers, 1, hidden] {
                return Err(mismatch(format!(
                    "state output {ix} has shape {s:?}, the inputs are [{layers}, 1, {hidden}]"
                )));
            }
        }
    }
    keep_generic_kernels();
    // `into_optimized` declutters first (tract-core's `TypedModel::into_optimized`): a
    // separate `into_decluttered` before it ran the declutter passes twice (0.2 s of init).
    typed = typed
        .into_optimized()
        .map_err(|e| mismatch(format!("the graph does not optimize: {e}")))?;
    let plan =
        TypedSimplePlan::new(typed).map_err(|e| mismatch(format!("no execution plan: {e}")))?;
    Ok(LoadedModel {
        plan,
        info: ModelInfo {
            preset: meta("preset")?,
            recurrent: state,
            translation_scale,
            align,
            seed: meta("seed").unwrap_or_default(),
            epoch: meta("epoch").unwrap_or_default(),
        },
    })
}

fn names(
    model: &InferenceModel,
    outlets: TractResult<&[OutletId]>,
    inputs: bool,
) -> Result<Vec<String>, InitError> {
    let outlets = outlets.map_err(|e| unreadable(format!("graph has no interface: {e}")))?;
    outlets
        .iter()
        .map(|o| {
            let name = if inputs {
                Some(model.node(o.node).name.as_str())
            } else {
                model.outlet_label(*o)
            };
            name.map(ToString::to_string)
                .ok_or_else(|| mismatch("an output has no name"))
        })
        .collect()
}

/// The input's shape, which must be static (and equal to `want` when given).
fn check_static_shape(
    model: &InferenceModel,
    ix: usize,
    name: &str,
    want: Option<&[usize]>,
) -> Result<Vec<usize>, InitError> {
    let fact = model
        .input_fact(ix)
        .map_err(|e| mismatch(format!("{name}: {e}")))?;
    if fact.datum_type.concretize() != Some(f32::datum_type()) {
        return Err(mismatch(format!("{name} is not f32")));
    }
    let shape: Option<Vec<usize>> = fact
        .shape
        .concretize()
        .and_then(|dims| dims.iter().map(|d| d.to_usize().ok()).collect());
    let shape = shape.ok_or_else(|| mismatch(format!("{name} has no static shape")))?;
    if let Some(w) = want {
        if shape != w {
            return Err(mismatch(format!(
                "{name} has shape {shape:?}; the projection needs {w:?}"
            )));
        }
    }
    Ok(shape)
}

fn output_shape(model: &TypedModel, ix: usize) -> Result<Vec<usize>, InitError> {
    let fact = model
        .output_fact(ix)
        .map_err(|e| mismatch(format!("output {ix}: {e}")))?;
    fact.shape
        .as_concrete()
        .map(|s| s.to_vec())
        .ok_or_else(|| mismatch(format!("output {ix} has no static shape")))
}

/// The alignment stage of a contract-2 model: `lidarpose.align_plane` and
/// `lidarpose.align_levels` over the projection's planes, validated.
fn align_config(
    meta: &dyn Fn(&str) -> Result<String, InitError>,
    p: &ProjectionConfig,
) -> Result<AlignConfig, InitError> {
    let plane_text = meta("align_plane")?;
    let levels_text = meta("align_levels")?;
    let plane = plane_text.trim().parse::<usize>().map_err(|_| {
        mismatch(format!(
            "lidarpose.align_plane is {plane_text}, not 0, 1 or 2"
        ))
    })?;
    let levels = AlignConfig::parse_levels(&levels_text).map_err(|_| {
        mismatch(format!(
            "lidarpose.align_levels is {levels_text:?}, not cell x steps per level (\"4x1,2x1,1x2\")"
        ))
    })?;
    // `lidarpose.align_input` (`plane` where a model made before issue #21 has none).
    let input_text = meta("align_input").unwrap_or_else(|_| "plane".into());
    let input = match (input_text.trim(), p.modality) {
        ("plane", _) => AlignInput::Plane,
        ("orthographic_depth", Modality::Rse { sensor }) => AlignInput::OrthographicDepth { sensor },
        (other, m) => {
            return Err(mismatch(format!(
                "lidarpose.align_input is {other:?}: not plane, or orthographic_depth of an rse model (the configuration is {})",
                m.name()
            )))
        }
    };
    let cfg = AlignConfig {
        plane,
        plane_h: p.plane_h,
        plane_w: p.plane_w,
        levels,
        input,
    };
    cfg.validate().map_err(|_| {
        mismatch(format!(
            "the alignment (plane {plane_text}, levels {levels_text:?}) does not fit planes of {} x {}",
            p.plane_h, p.plane_w
        ))
    })?;
    Ok(cfg)
}

/// The model's input modality, `lidarpose.modality` (`depth` where a model made before
/// issue #21 has none), must be the configuration's, and an `rse` model's sensor grid
/// (`lidarpose.rse_sensor`, columns x rows, and `lidarpose.rse_focal`, pixels) its grid.
fn check_modality(
    props: &std::collections::BTreeMap<String, String>,
    p: &ProjectionConfig,
) -> Result<(), InitError> {
    let model = props.get("modality").map_or("depth", String::as_str);
    if model != p.modality.name() {
        return Err(InitError::new(
            Error::ModalityMismatch,
            format!(
                "the model's modality (lidarpose.modality) is {model}, the configuration's is {}",
                p.modality.name()
            ),
        ));
    }
    let Modality::Rse {
        sensor:
            SensorGrid::Pinhole {
                width,
                height,
                focal,
            },
    } = p.modality
    else {
        return Ok(());
    };
    let get = |key: &str| {
        props
            .get(key)
            .cloned()
            .ok_or_else(|| mismatch(format!("metadata_props has no lidarpose.{key}")))
    };
    let sensor = get("rse_sensor")?;
    if sensor.trim() != format!("{width}x{height}") {
        return Err(mismatch(format!(
            "lidarpose.rse_sensor is {sensor}, the configuration's flash grid is {width}x{height}"
        )));
    }
    let focal_text = get("rse_focal")?;
    let parsed: Option<Vec<f32>> = parse_list(&focal_text);
    if parsed.as_deref() != Some(&focal[..]) {
        return Err(mismatch(format!(
            "lidarpose.rse_focal is {focal_text}, the configuration's flash grid has {focal:?}"
        )));
    }
    Ok(())
}

/// A list of numbers written `[a, b, ...]`, each read at f32 precision (metadata is written
/// from f32 values).
fn parse_list(text: &str) -> Option<Vec<f32>> {
    text.trim()
        .trim_start_matches('[')
        .trim_end_matches(']')
        .split(',')
        .map(|c| c.trim().parse::<f64>().ok().map(|v| v as f32))
        .collect()
}

/// Every projection field the images depend on must equal the model's metadata.
fn check_projection(
    meta: &dyn Fn(&str) -> Result<String, InitError>,
    p: &ProjectionConfig,
) -> Result<(), InitError> {
    let int = |key: &str, want: usize| -> Result<(), InitError> {
        let v = meta(key)?;
        match v.trim().parse::<usize>() {
            Ok(got) if got == want => Ok(()),
            _ => Err(mismatch(format!(
                "lidarpose.{key} is {v}, the projection has {want}"
            ))),
        }
    };
    let real = |key: &str, want: f32| -> Result<(), InitError> {
        let v = meta(key)?;
        match v.trim().parse::<f64>() {
            // Metadata is written from f32 values; compare at f32 precision.
            Ok(got) if (got as f32) == want => Ok(()),
            _ => Err(mismatch(format!(
                "lidarpose.{key} is {v}, the projection has {want}"
            ))),
        }
    };
    int("plane_h", p.plane_h)?;
    int("plane_w", p.plane_w)?;
    int("depth_cells", p.depth_cells)?;
    real("q_f", p.q_f)?;
    let centre = meta("centre")?;
    let parsed = parse_list(&centre);
    if parsed.as_deref() != Some(&p.centre[..]) {
        return Err(mismatch(format!(
            "lidarpose.centre is {centre}, the projection has {:?}",
            p.centre
        )));
    }
    let (norm, hysteresis) = match p.normalization {
        Normalization::Metric => ("metric", None),
        Normalization::RangeScaled { hysteresis } => ("range_scaled", Some(hysteresis)),
    };
    let got = meta("normalization")?;
    if got != norm {
        return Err(mismatch(format!(
            "lidarpose.normalization is {got}, the projection is {norm}"
        )));
    }
    if let Some(h) = hysteresis {
        real("hysteresis", h)?;
    }
    let qd = meta("quantize_depth")?;
    if qd != if p.quantize_depth { "true" } else { "false" } {
        return Err(mismatch(format!(
            "lidarpose.quantize_depth is {qd}, the projection has {}",
            p.quantize_depth
        )));
    }
    Ok(())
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
