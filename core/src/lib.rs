//! `lidarpose-core`: the fixed-memory, `#![no_std]` core of lidarpose.
//!
//! LiDAR relative pose estimation for planetary landers after Chekakta et al., "Robust deep
//! learning LiDAR-based pose estimation for autonomous space landers": a scan is projected
//! onto three orthographic depth planes ([`projection`], eq. 4–6), or made into the flash
//! LiDAR's range, slope and elevation images ([`projection::rse`], §3.1), a CNN-LSTM
//! regresses the relative pose of eq. (1)–(3), [`so3`] makes its rotation proper, and
//! [`pose`] accumulates it.
//!
//! * No allocation in the frame path: every buffer is handed in or sized at construction.
//! * No panics: clippy's `unwrap_used`, `expect_used`, `indexing_slicing` and `panic` are
//!   denied in this crate; every failure is an [`Error`], which maps 1:1 onto C codes.
//! * No std unless a feature asks for it (`std`, on by default for host builds).
//! * Math through `libm` (nalgebra's `libm-force`), so std and no_std builds agree bit for bit.
//!
//! # One frame, end to end (the network step comes with the engine)
//!
//! ```
//! use lidarpose_core::{PoseAccumulator, ProjectionConfig, Projector, RelativePose};
//!
//! let cfg = ProjectionConfig::default(); // the paper: 128 × 32 planes, q_f = 20, metric
//! // Storage is the caller's: a static buffer on a flight target, a Vec here.
//! let mut storage = vec![0.0f32; cfg.storage_len()];
//! let mut projector = Projector::new(cfg, storage.as_mut_slice())?;
//! let scan = [[0.5f32, 0.1, 0.2], [0.4, -0.2, 0.1], [f32::NAN, 0.0, 0.0]];
//! projector.push(&scan)?; // first scan: no pair yet
//! let report = projector.push(&scan)?;
//! assert!(report.pair_ready);
//! assert_eq!((report.stats.used, report.stats.non_finite), (2, 1));
//!
//! let mut input = vec![0.0f32; cfg.pair_len()]; // I_{k-1,k}, 6H × W: the network input
//! projector.pair().ok_or(lidarpose_core::Error::NoValidPoints)?.copy_to(&mut input)?;
//!
//! // The network's 12 raw outputs (eq. 3): R column-major, not quite orthonormal, then T.
//! let raw = [1.01, 0.0, 0.0, 0.0, 0.99, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.1];
//! let relative = RelativePose::from_eq3(&raw)?; // R projected onto SO(3)
//! let mut trajectory = PoseAccumulator::new(); // W = L(0)
//! let w_t_l1 = trajectory.push(&relative);
//! // The scene moved +0.1 m along z in the sensor frame: the sensor moved −0.1 m.
//! assert!((w_t_l1.translation.vector.z + 0.1).abs() < 1e-6);
//! # Ok::<(), lidarpose_core::Error>(())
//! ```
#![cfg_attr(not(any(feature = "std", test)), no_std)]
#![deny(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic,
    clippy::too_many_lines,
    unsafe_code,
    missing_docs
)]
#![cfg_attr(
    test,
    allow(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing)
)]

#[cfg(feature = "std")]
extern crate std;

pub mod align;
#[cfg(feature = "capi")]
pub mod capi;
#[cfg(feature = "tract")]
pub mod engine;
pub mod error;
pub mod health;
#[cfg(feature = "std")]
mod owned;
pub mod pose;
pub mod profile;
pub mod projection;
pub mod refine;
pub mod so3;
mod triangle;

#[cfg(feature = "tract")]
pub use engine::{declared_input, DeclaredInput, Engine, EngineConfig, Estimate, InitError};
pub use error::Error;
pub use health::Health;
pub use pose::{PoseAccumulator, RelativePose};
pub use profile::{Sensor, SensorGeometry};
pub use projection::{
    FrameReport, FrameStats, Modality, Normalization, PairView, ProjectionConfig, Projector,
};
