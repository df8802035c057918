//! `lidarpose-core`: the fixed-memory, `#![no_std]` core of lidarpose.
//!
//! LiDAR relative pose estimation for planetary landers after Chekakta et al., "Robust deep
//! learning LiDAR-based pose estimation for autonomous space landers": a scan is projected
//! onto three orthographic depth planes ([`projection`], eq. 4–6), a CNN-LSTM regresses the
//! relative pose of eq. (1)–(3), [`so3`] makes its rotation proper, and [`pose`] accumulates
//! it.
//!
//! * No allocation in the frame path: every buffer is handed in or sized at construction.
//! * No panics: clippy's `unwrap_used`, `expect_used`, `indexing_slicing` and `panic` are
//!   denied in this crate; every failure is an [`Error`], which maps 1:1 onto C codes.
//! * No std unless a feature asks for it (`std`, on by default for host builds).
//! * Math through `libm` (nalgebra's `libm-force`), so std and no_std builds agree bit for bit.
#![cfg_attr(not(any(feature = "std", test)), no_std)]
#![deny(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic,
    unsafe_code,
    missing_docs
)]
#![cfg_attr(
    test,
    allow(clippy::unwrap_used, clippy::expect_used, clippy::indexing_slicing)
)]

#[cfg(feature = "std")]
extern crate std;

pub mod error;
pub mod pose;
pub mod projection;
pub mod so3;

pub use error::Error;
pub use pose::{PoseAccumulator, RelativePose};
pub use projection::{
    FrameReport, FrameStats, Normalization, PairView, ProjectionConfig, Projector,
};
