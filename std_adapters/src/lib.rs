//! `lidarpose-std`: the std side of lidarpose.
//!
//! Planned here, each by its own issue: point-cloud and pose file drivers (PCD, PLY,
//! KITTI .bin, TUM/KITTI poses), MCAP read/write (ROS 2 PointCloud2, foxglove schemas),
//! the lunar-landing simulator, and the dataset replay driver. Nothing is implemented yet;
//! the crate exists so that the workspace has its final shape and its dependency
//! direction (core ← std_adapters ← verification) is fixed from the start.
#![forbid(unsafe_code)]

pub use lidarpose_core as core;
