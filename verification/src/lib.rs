//! `lidarpose-verify`: verification of lidarpose against stated numbers.
//!
//! Planned here, each by its own issue: golden-output checks against onnxruntime, timing
//! budgets (wall time and instruction counts), the paper's accuracy metrics (T_error, e^T,
//! roll/pitch/yaw errors, with evo-compatible definitions), reports and Monte Carlo
//! campaigns, and the `lidarpose` / `lidarpose-verify` binaries. Nothing is implemented yet.
#![forbid(unsafe_code)]

pub use lidarpose_std as std_adapters;
