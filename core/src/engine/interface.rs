//! The model's interface against the contract (DESIGN.md, "Model contract"): its inputs and
//! outputs by name, order and shape, `image[, align][, h0, c0] -> pose[, h1, c1]`.

use std::format;
use std::string::{String, ToString};
use std::vec::Vec;

use tract_onnx::prelude::*;
use tract_onnx::tract_hir::infer::Factoid;
use tract_onnx::tract_hir::internal::DimLike;

use super::metadata::align_config;
use super::model::{mismatch, unreadable};
use super::InitError;
use crate::align::{AlignConfig, FEATURES as ALIGN_FEATURES};
use crate::projection::ProjectionConfig;

/// What the inputs say the model is.
pub(super) struct Interface {
    /// The direct alignment of a model with the `align` input (contract 2).
    pub align: Option<AlignConfig>,
    /// LSTM layers and hidden size of `h0`/`c0`; `None` for a CNN-only model.
    pub state: Option<(usize, usize)>,
}

/// The inputs checked against the contract and `projection`: their names and order, the
/// `align` input only in a contract-2 model (its alignment read from the metadata `meta`),
/// `image` of the projection's shape, and `h0`, `c0` of equal `[layers, 1, hidden]`.
pub(super) fn check_inputs(
    model: &InferenceModel,
    contract: &str,
    meta: &dyn Fn(&str) -> Result<String, InitError>,
    projection: &ProjectionConfig,
) -> Result<Interface, InitError> {
    let (aligned, recurrent) = check_names(model)?;
    let align = if aligned {
        if contract == "1" {
            return Err(mismatch("an align input in a contract-1 model"));
        }
        check_static_shape(model, 1, "align", Some(&[1, ALIGN_FEATURES]))?;
        Some(align_config(meta, projection)?)
    } else {
        None
    };
    let first_state = 1 + usize::from(aligned);

    let image_shape = [1, 1, 6 * projection.plane_h, projection.plane_w];
    check_static_shape(model, 0, "image", Some(&image_shape))?;
    let state = if recurrent {
        Some(state_shape(model, first_state)?)
    } else {
        None
    };
    Ok(Interface { align, state })
}

/// Inputs and outputs by name and order: `image[, align][, h0, c0] -> pose[, h1, c1]`.
/// Whether the model has the `align` input, and whether it is recurrent.
fn check_names(model: &InferenceModel) -> Result<(bool, bool), InitError> {
    let input_names = names(model, model.input_outlets(), true)?;
    let output_names = names(model, model.output_outlets(), false)?;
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
    Ok((aligned, recurrent))
}

/// `h0` (input `first`) and `c0` (the next): equal static `[layers, 1, hidden]`.
fn state_shape(model: &InferenceModel, first: usize) -> Result<(usize, usize), InitError> {
    let shape = check_static_shape(model, first, "h0", None)?;
    let c_shape = check_static_shape(model, first + 1, "c0", None)?;
    match shape.as_slice() {
        [layers, 1, hidden] if *layers > 0 && *hidden > 0 && c_shape == shape => {
            Ok((*layers, *hidden))
        }
        _ => Err(mismatch(format!(
            "h0 {shape:?} and c0 {c_shape:?}: the contract has equal [layers, 1, hidden]"
        ))),
    }
}

/// The typed graph's outputs: `pose` of `[1, 12]`, and `h1`, `c1` of the inputs' `state`
/// shape in a recurrent model.
pub(super) fn check_outputs(
    typed: &TypedModel,
    state: Option<(usize, usize)>,
) -> Result<(), InitError> {
    let pose_shape = output_shape(typed, 0)?;
    if pose_shape != [1, 12] {
        return Err(mismatch(format!(
            "pose has shape {pose_shape:?}, the contract has [1, 12]"
        )));
    }
    if let Some((layers, hidden)) = state {
        for ix in [1, 2] {
            let s = output_shape(typed, ix)?;
            if s != [layers, 1, hidden] {
                return Err(mismatch(format!(
                    "state output {ix} has shape {s:?}, the inputs are [{layers}, 1, {hidden}]"
                )));
            }
        }
    }
    Ok(())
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
