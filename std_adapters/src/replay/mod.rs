//! Running an estimator over recorded or simulated scans and writing what it estimates.
//!
//! * [`source`]: the scans of an MCAP file, a KITTI folder or a folder of cloud files, one at
//!   a time, with their ground truth when the input has one.
//! * [`driver`]: the loop ([`run`]), generic over an [`Estimator`] (the engine, in the `lidarpose` binary;
//!   this crate does not depend on tract).
//! * [`record`]: the outputs of a run (TUM file, MCAP in Foxglove schemas), flushed per frame.

pub mod driver;
pub mod record;
pub mod source;

pub use driver::{run, Estimator, OnBadInput, Progress, ReplayStats};
pub use record::Recorder;
pub use source::{ScanFrame, Source, TruthPose};
