//! Running the engine over recorded or simulated scans and writing what it estimates.
//!
//! * [`record`]: the outputs of a run (TUM file, MCAP in Foxglove schemas), flushed per frame.

pub mod record;

pub use record::Recorder;
