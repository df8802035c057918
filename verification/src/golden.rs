//! The engine (tract) against the goldens (onnxruntime): every shipped model of the
//! manifest runs on its input set's 50 consecutive pairs, frame k with the golden state
//! `h0[k]`, `c0[k]` and, for a contract-2 model, the golden alignment features `align[k]`
//! (onnxruntime's, on the graph the network was trained with). The core's own alignment of
//! the image is compared with those features (output `align`, the manifest's alignment
//! tolerance), and every output (`pose`, `h1`, `c1`) is compared with onnxruntime's,
//! element by element, against the manifest's tolerance (f32: 1e-5 absolute plus 1e-6
//! relative, see [`crate::shipped::Tolerance`]). The worst element is reported with its
//! place and both values. A model whose
//! digest differs from the manifest, or a golden set whose shapes do not fit the model, is an
//! error, never a skip.

use crate::shipped::{read_npz, Array, Manifest, ShippedError};
use lidarpose_core::{Engine, EngineConfig, InitError};
use std::path::Path;

/// What can stop the check (a failed comparison is a report, not an error).
#[derive(Debug, thiserror::Error)]
pub enum GoldenError {
    /// The manifest, a digest or an array.
    #[error(transparent)]
    Shipped(#[from] ShippedError),
    /// The engine refused the model.
    #[error("{model}: {source}")]
    Init {
        /// The model file.
        model: String,
        /// The engine's reason.
        source: InitError,
    },
    /// The engine failed on a golden frame.
    #[error("{model}: frame {frame}: {source}")]
    Run {
        /// The model file.
        model: String,
        /// The frame.
        frame: usize,
        /// The engine's error.
        source: lidarpose_core::Error,
    },
    /// The golden arrays do not fit the model or each other.
    #[error("{model}: {reason}")]
    Shape {
        /// The model file.
        model: String,
        /// What does not fit.
        reason: String,
    },
}

/// The worst element of one output over all frames.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Worst {
    /// `pose`, `h1`, `c1` or `align` (the core's alignment features).
    pub output: &'static str,
    /// Largest |tract − onnxruntime|.
    pub abs_diff: f64,
    /// Largest excess over the tolerance, `|d| − (abs + rel · |golden|)` (≤ 0: pass).
    pub excess: f64,
    /// Where: frame and flat index within the frame's output.
    pub frame: usize,
    /// See `frame`.
    pub index: usize,
    /// tract's value there.
    pub tract: f32,
    /// onnxruntime's value there.
    pub golden: f32,
}

/// One model's comparison.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ModelReport {
    /// The model file name.
    pub model: String,
    /// Frames compared.
    pub frames: usize,
    /// Elements compared, all outputs.
    pub elements: usize,
    /// The tolerance: absolute and relative parts.
    pub tolerance: [f64; 2],
    /// The worst element of each output.
    pub worst: Vec<Worst>,
}

impl ModelReport {
    /// Whether every element is within the tolerance.
    pub fn pass(&self) -> bool {
        self.worst.iter().all(|w| w.excess <= 0.0)
    }
}

/// The shipped engine configuration of the sensor profile of the scenario named `scenario`
/// for `model` (the projection of the modality it declares: depth or rse).
fn engine_config(scenario: &str, model: &Path) -> Option<Result<EngineConfig, InitError>> {
    lidarpose_std::sim::scenario::scenario_named(scenario)
        .map(|s| s.profile().engine_config_for(model))
}

fn frame<'a>(a: &'a Array, k: usize, model: &str, name: &str) -> Result<&'a [f32], GoldenError> {
    let frames = a.shape.first().copied().unwrap_or(0) as usize;
    let per = a.data.len().checked_div(frames).unwrap_or(0);
    a.data
        .get(k * per..(k + 1) * per)
        .ok_or_else(|| GoldenError::Shape {
            model: model.to_string(),
            reason: format!("{name} has no frame {k}"),
        })
}

fn update(w: &mut Worst, got: &[f32], want: &[f32], k: usize, tol: [f64; 2]) {
    for (i, (g, e)) in got.iter().zip(want).enumerate() {
        let d = (f64::from(*g) - f64::from(*e)).abs();
        let d = if d.is_nan() { f64::INFINITY } else { d };
        let excess = d - (tol[0] + tol[1] * f64::from(*e).abs());
        w.abs_diff = w.abs_diff.max(d);
        if excess > w.excess {
            *w = Worst {
                excess,
                frame: k,
                index: i,
                tract: *g,
                golden: *e,
                ..*w
            };
        }
    }
}

/// Runs one model of the manifest against its goldens.
pub fn check_model(
    models: &Path,
    manifest: &Manifest,
    name: &str,
) -> Result<ModelReport, GoldenError> {
    check_model_file(&models.join(name), &models.join("golden"), manifest, name)
}

/// Runs the model file `model` against the goldens of the manifest's entry `name` in
/// `golden` (no digest check: [`check_all`] does that first), so that a model changed on
/// purpose can be shown to fail.
pub fn check_model_file(
    model: &Path,
    golden: &Path,
    manifest: &Manifest,
    name: &str,
) -> Result<ModelReport, GoldenError> {
    let shape_err = |reason: String| GoldenError::Shape {
        model: name.to_string(),
        reason,
    };
    let entry = manifest
        .models
        .get(name)
        .ok_or_else(|| shape_err("not in the manifest".into()))?;
    let set = manifest
        .inputs
        .get(&entry.inputs)
        .ok_or_else(|| shape_err(format!("unknown input set {}", entry.inputs)))?;
    let cfg = engine_config(&set.scenario, model)
        .ok_or_else(|| shape_err(format!("unknown scenario {}", set.scenario)))?
        .map_err(|source| GoldenError::Init {
            model: name.to_string(),
            source,
        })?;
    let mut engine = Engine::from_path(model, cfg).map_err(|source| GoldenError::Init {
        model: name.to_string(),
        source,
    })?;
    if engine.model_info().recurrent.is_some() != entry.stateful {
        return Err(shape_err(
            "the manifest and the model disagree on the LSTM state".into(),
        ));
    }
    let images = read_npz(&golden.join(&set.file), "image")?;
    let out_path = golden.join(&entry.outputs);
    let pose = read_npz(&out_path, "pose")?;
    let states = if entry.stateful {
        let r = |n: &str| read_npz(&out_path, n);
        Some((r("h0")?, r("c0")?, r("h1")?, r("c1")?))
    } else {
        None
    };
    let aligned = engine.model_info().align.is_some();
    let align = if aligned {
        Some(read_npz(&golden.join(&set.file), "align")?)
    } else {
        None
    };
    let frames = set.frames;
    if let Some(a) = &align {
        if a.shape != [frames as u64, lidarpose_core::align::FEATURES as u64] {
            return Err(shape_err(format!(
                "align {:?} for {frames} frames",
                a.shape
            )));
        }
    }
    if images.shape.first() != Some(&(frames as u64)) || pose.shape != [frames as u64, 12] {
        return Err(shape_err(format!(
            "image {:?} and pose {:?} for {frames} frames",
            images.shape, pose.shape
        )));
    }
    let blank = |output| Worst {
        output,
        abs_diff: 0.0,
        excess: f64::NEG_INFINITY,
        frame: 0,
        index: 0,
        tract: 0.0,
        golden: 0.0,
    };
    let mut worst = vec![blank("pose")];
    if states.is_some() {
        worst.extend([blank("h1"), blank("c1")]);
    }
    if aligned {
        worst.push(blank("align"));
    }
    let tol = [manifest.tolerance.f32_abs, manifest.tolerance.f32_rel];
    let run_err = |k: usize| {
        move |source| GoldenError::Run {
            model: name.to_string(),
            frame: k,
            source,
        }
    };
    let mut elements = 0;
    for k in 0..frames {
        let image = frame(&images, k, name, "image")?;
        let state = match &states {
            Some((h0, c0, _, _)) => Some((frame(h0, k, name, "h0")?, frame(c0, k, name, "c0")?)),
            None => None,
        };
        let features = match &align {
            Some(a) => {
                let want = frame(a, k, name, "align")?;
                let got = engine.align_features(image).map_err(run_err(k))?;
                let got = got.ok_or_else(|| shape_err("no alignment stage".into()))?;
                if let Some(w) = worst.last_mut() {
                    update(w, &got, want, k, manifest.tolerance.align);
                }
                elements += got.len();
                Some(want)
            }
            None => None,
        };
        let (raw, next) = engine
            .network_with_align(image, features, state)
            .map_err(run_err(k))?;
        let want = frame(&pose, k, name, "pose")?;
        update(&mut worst[0], &raw, want, k, tol);
        elements += 12;
        if let (Some((_, _, h1, c1)), Some((h, c))) = (&states, next) {
            let (wh, wc) = (frame(h1, k, name, "h1")?, frame(c1, k, name, "c1")?);
            if wh.len() != h.len() || wc.len() != c.len() {
                return Err(shape_err(format!(
                    "state of {} values, golden {}",
                    h.len(),
                    wh.len()
                )));
            }
            update(&mut worst[1], &h, wh, k, tol);
            update(&mut worst[2], &c, wc, k, tol);
            elements += h.len() + c.len();
        }
    }
    Ok(ModelReport {
        model: name.to_string(),
        frames,
        elements,
        tolerance: tol,
        worst,
    })
}

/// Checks the digests, then every model of the manifest.
pub fn check_all(models: &Path) -> Result<Vec<ModelReport>, GoldenError> {
    let manifest = Manifest::load(models)?;
    manifest.verify_digests(models)?;
    manifest
        .models
        .keys()
        .map(|name| check_model(models, &manifest, name))
        .collect()
}
