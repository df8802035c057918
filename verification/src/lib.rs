//! `lidarpose-verify`: verification of lidarpose against stated numbers. The library holds
//! the logic; the `lidarpose-verify` binary (`src/bin/lidarpose-verify/`) is its command line.
//!
//! * [`shipped`]: the shipped models' golden manifest and arrays; [`golden`]: the engine
//!   (tract) against onnxruntime's outputs for them.
//! * [`timing`]: per-frame latency by stage against a budget, and instruction counts under
//!   callgrind.
//! * [`accuracy`] (the paper's metrics, evo's timestamp association), [`ape`] (evo's APE and
//!   RPE), [`segments`] (KITTI's segment error), all gathered by [`metrics`].
//! * [`run`]: the estimators of the tables stepped over simulated descents, with ground
//!   truth, latency and [`health`] counts; [`report`] (the paper's Tables 5–7) and
//!   [`campaign`] (Monte Carlo of descents) build on it; [`plot`] draws the PNGs.
//!
//! The figures these produce for the shipped models are in verification/README.md and
//! models/MODEL_CARD.md.
#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod accuracy;
pub mod ape;
pub mod calibration;
pub mod calibration_fit;
pub mod campaign;
pub mod golden;
pub mod health;
pub mod metrics;
pub mod plot;
pub mod progress;
pub mod report;
pub mod run;
pub mod segments;
pub mod shipped;
pub mod timing;

pub use lidarpose_std as std_adapters;
