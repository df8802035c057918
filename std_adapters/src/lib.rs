//! `lidarpose-std`: the std side of lidarpose.
//!
//! * [`io`]: file drivers: KITTI folders, TUM poses, MCAP (ROS 2 messages, Foxglove schemas).
//! * [`replay`]: the outputs of an engine run (TUM, MCAP), written frame by frame.
//! * [`sim`]: the lunar-landing simulator (terrain, ray casting, sensors, trajectories) and
//!   the dataset generator.
//!
//! Depends on `lidarpose-core`; never on `lidarpose-verify`.
#![forbid(unsafe_code)]

pub mod io;
pub mod replay;
pub mod sim;
pub mod stats;

pub use lidarpose_core as core;
