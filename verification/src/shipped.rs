//! The shipped models and their golden set: `models/golden/manifest.json`, written by
//! `models/train/golden.py` from onnxruntime's outputs on consecutive test-split pairs.
//!
//! This module reads the manifest, checks each model's SHA-256 against it (a golden set
//! made from another model is an error, never a skip) and loads the golden arrays.

use serde::Deserialize;
use sha2::{Digest, Sha256};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Largest shipped model file, bytes (the brief's 8 MB).
pub const MAX_MODEL_BYTES: u64 = 8_000_000;

/// Errors reading the shipped models and goldens.
#[derive(Debug, thiserror::Error)]
pub enum ShippedError {
    /// A file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The manifest is not valid.
    #[error("{path}: invalid manifest: {reason}")]
    Manifest {
        /// The manifest file.
        path: String,
        /// What is wrong.
        reason: String,
    },
    /// A model differs from the one the goldens were computed with.
    #[error("{model}: SHA-256 {found} differs from the golden manifest's {expected}")]
    Digest {
        /// The model file.
        model: String,
        /// The manifest's digest.
        expected: String,
        /// The file's digest.
        found: String,
    },
    /// A golden array is missing or has the wrong type.
    #[error("{path}: array `{name}`: {reason}")]
    Array {
        /// The .npz file.
        path: String,
        /// The array.
        name: String,
        /// What is wrong.
        reason: String,
    },
}

/// `models/golden/manifest.json`.
#[derive(Debug, Clone, Deserialize)]
pub struct Manifest {
    /// The runtime that computed the outputs.
    pub runtime: String,
    /// Comparison tolerances.
    pub tolerance: Tolerance,
    /// Input sets by name.
    pub inputs: BTreeMap<String, InputSet>,
    /// Models by file name (in `models/`).
    pub models: BTreeMap<String, ModelEntry>,
}

/// Tolerances per precision.
#[derive(Debug, Clone, Copy, Deserialize)]
pub struct Tolerance {
    /// Absolute part of the f32 tolerance.
    pub f32_abs: f64,
    /// Relative part of the f32 tolerance: an element passes when
    /// `|tract − golden| ≤ f32_abs + f32_rel · |golden|` (numpy's `allclose` rule). The LSTM
    /// cell state grows to tens, where a few f32 ulps of summation order exceed a purely
    /// absolute tolerance (its range is in models/MODEL_CARD.md). Absent in older manifests:
    /// 1e-6.
    #[serde(default = "default_f32_rel")]
    pub f32_rel: f64,
    /// Absolute and relative parts of the tolerance of the core's alignment features
    /// against onnxruntime's run of the graph the network was trained with (contract-2
    /// models, `align` of the input set). Absent in older manifests: 1e-5 and 1e-4.
    #[serde(default = "default_align")]
    pub align: [f64; 2],
}

fn default_align() -> [f64; 2] {
    [1e-5, 1e-4]
}

fn default_f32_rel() -> f64 {
    1e-6
}

/// One set of consecutive network inputs.
#[derive(Debug, Clone, Deserialize)]
pub struct InputSet {
    /// The .npz file (array `image`, `[F, 1, 6H, W]`).
    pub file: String,
    /// The simulated sequence the pairs come from.
    pub sequence: String,
    /// Its scenario (`lunar-descent`, `drone-mockup`).
    pub scenario: String,
    /// Its dataset split.
    pub split: String,
    /// Index of the first pair used.
    pub first_pair: usize,
    /// Number of consecutive pairs.
    pub frames: usize,
    /// The projection configuration that made them (as `projection.json`).
    pub projection: serde_json::Value,
}

/// One shipped model.
#[derive(Debug, Clone, Deserialize)]
pub struct ModelEntry {
    /// SHA-256 of the model file, hex.
    pub sha256: String,
    /// The input set it was run on.
    pub inputs: String,
    /// The .npz file of its outputs (`pose`, and `h0`, `c0`, `h1`, `c1` when stateful).
    pub outputs: String,
    /// Whether it carries LSTM state.
    pub stateful: bool,
}

/// An f32 array read from an .npz file.
#[derive(Debug, Clone, PartialEq)]
pub struct Array {
    /// Shape, C order.
    pub shape: Vec<u64>,
    /// Elements, C order.
    pub data: Vec<f32>,
}

/// The models folder: `$LIDARPOSE_MODELS` when set, else the repository's `models/`.
pub fn models_dir() -> PathBuf {
    match std::env::var_os("LIDARPOSE_MODELS") {
        Some(dir) => PathBuf::from(dir),
        None => Path::new(env!("CARGO_MANIFEST_DIR")).join("../models"),
    }
}

fn io_err(path: &Path) -> impl FnOnce(std::io::Error) -> ShippedError + '_ {
    move |source| ShippedError::Io {
        path: path.display().to_string(),
        source,
    }
}

impl Manifest {
    /// Reads `dir/golden/manifest.json` and checks that every model names a known input set.
    pub fn load(models: &Path) -> Result<Manifest, ShippedError> {
        let path = models.join("golden/manifest.json");
        let text = std::fs::read_to_string(&path).map_err(io_err(&path))?;
        let bad = |reason: String| ShippedError::Manifest {
            path: path.display().to_string(),
            reason,
        };
        let m: Manifest = serde_json::from_str(&text).map_err(|e| bad(e.to_string()))?;
        if m.models.is_empty() {
            return Err(bad("no models".into()));
        }
        for (name, entry) in &m.models {
            if !m.inputs.contains_key(&entry.inputs) {
                return Err(bad(format!(
                    "{name} names unknown input set {}",
                    entry.inputs
                )));
            }
        }
        Ok(m)
    }

    /// Checks every model's SHA-256 against the manifest.
    pub fn verify_digests(&self, models: &Path) -> Result<(), ShippedError> {
        for (name, entry) in &self.models {
            let path = models.join(name);
            let found = sha256_hex(&path)?;
            if found != entry.sha256 {
                return Err(ShippedError::Digest {
                    model: path.display().to_string(),
                    expected: entry.sha256.clone(),
                    found,
                });
            }
        }
        Ok(())
    }
}

/// SHA-256 of a file, lower-case hex.
pub fn sha256_hex(path: &Path) -> Result<String, ShippedError> {
    let bytes = std::fs::read(path).map_err(io_err(path))?;
    Ok(Sha256::digest(&bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect())
}

/// Reads the f32 array `name` of an .npz file.
pub fn read_npz(path: &Path, name: &str) -> Result<Array, ShippedError> {
    let bad = |reason: String| ShippedError::Array {
        path: path.display().to_string(),
        name: name.to_string(),
        reason,
    };
    let mut npz = npyz::npz::NpzArchive::open(path).map_err(io_err(path))?;
    let npy = npz
        .by_name(name)
        .map_err(|e| bad(e.to_string()))?
        .ok_or_else(|| bad("missing".into()))?;
    let shape = npy.shape().to_vec();
    let data = npy.into_vec::<f32>().map_err(|e| bad(e.to_string()))?;
    Ok(Array { shape, data })
}
