//! `lidarpose-verify`: verification of lidarpose against stated numbers.
//!
//! Planned here, each by its own issue: golden-output checks against onnxruntime, timing
//! budgets (wall time and instruction counts), the paper's accuracy metrics (T_error, e^T,
//! roll/pitch/yaw errors, with evo-compatible definitions), reports and Monte Carlo
//! campaigns, and the `lidarpose-verify` binary. So far: [`shipped`] (the shipped models'
//! golden manifest and arrays), [`golden`] (the engine against them), [`accuracy`] (the
//! paper's metrics, evo's association), [`ape`] (evo's APE and RPE) and [`plot`].
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod accuracy;
pub mod ape;
pub mod args;
pub mod campaign;
pub mod golden;
pub mod metrics;
pub mod plot;
pub mod report;
pub mod run;
pub mod segments;
pub mod shipped;
pub mod timing;

pub use lidarpose_std as std_adapters;
