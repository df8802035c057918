//! The model's metadata (`lidarpose.*` in its metadata_props) against the configuration:
//! every projection field the images depend on, the modality and its sensor grid, the
//! translation rule, and a contract-2 model's alignment.

use std::collections::BTreeMap;
use std::format;
use std::string::{String, ToString};
use std::vec::Vec;

use tract_onnx::prelude::*;

use super::model::{mismatch, TranslationScale};
use super::InitError;
use crate::align::{AlignConfig, AlignInput};
use crate::error::Error;
use crate::projection::{Modality, Normalization, ProjectionConfig};
use crate::refine::grid::SensorGrid;

/// The model's `lidarpose.<key>` metadata_props by key (tract names them
/// `onnx.metadata_props.<key>`).
pub(super) fn lidarpose_props(model: &InferenceModel) -> BTreeMap<String, String> {
    model
        .properties
        .iter()
        .filter_map(|(k, v)| {
            let key = k.strip_prefix("onnx.metadata_props.lidarpose.")?;
            let value = v.try_as_plain_ram().ok()?.to_scalar::<String>().ok()?;
            Some((key.to_string(), value.clone()))
        })
        .collect()
}

/// `lidarpose.<key>`, or the refusal naming it.
pub(super) fn required(props: &BTreeMap<String, String>, key: &str) -> Result<String, InitError> {
    props
        .get(key)
        .cloned()
        .ok_or_else(|| mismatch(format!("metadata_props has no lidarpose.{key}")))
}

/// The translation rule `lidarpose.translation_scale`, which must fit the projection's
/// normalization: `pair_scale` with range-scaled images, `metres` with metric ones.
pub(super) fn translation_scale(
    rule: &str,
    normalization: Normalization,
) -> Result<TranslationScale, InitError> {
    match (rule, normalization) {
        ("pair_scale", Normalization::RangeScaled { .. }) => Ok(TranslationScale::PairScale),
        ("metres", Normalization::Metric) => Ok(TranslationScale::Metres),
        (other, n) => Err(mismatch(format!(
            "translation_scale {other:?} does not fit normalization {n:?}"
        ))),
    }
}

/// The alignment stage of a contract-2 model: `lidarpose.align_plane` and
/// `lidarpose.align_levels` over the projection's planes, validated.
pub(super) fn align_config(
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
pub(super) fn check_modality(
    props: &BTreeMap<String, String>,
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
    let get = |key: &str| required(props, key);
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
pub(super) fn check_projection(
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
