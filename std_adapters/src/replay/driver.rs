//! The replay loop: scans from a [`Source`] through an [`Estimator`] into a [`Recorder`],
//! one at a time, so memory stays constant whatever the input size. A refused scan (the
//! estimator's error) is counted and skipped; an input error (a truncated MCAP, an unreadable
//! file) ends the loop after everything before it was recorded; a stop request (Ctrl-C) ends
//! it at the next scan. In every case the caller then finishes the recorder, so the outputs
//! are valid.

use super::record::Recorder;
use super::source::Source;
use crate::io::IoError;
use nalgebra::Isometry3;
use std::sync::atomic::{AtomicBool, Ordering};

/// Something that turns scans into poses: the engine, or a classical baseline.
pub trait Estimator {
    /// The pose `W_T_L(k)` (W = L(0)) after the scan `points` (sensor frame) at `t_ns`, or
    /// why the scan was refused (the estimator's state must then be unchanged).
    fn step(&mut self, points: &[[f32; 3]], t_ns: u64) -> Result<Isometry3<f64>, String>;
}

/// How a replay ended, and what it did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ReplayStats {
    /// Scans read.
    pub scans: usize,
    /// Scans the estimator refused (each reported through `on_refused`).
    pub refused: usize,
    /// The input error that ended the replay early, if any.
    pub input_error: Option<String>,
    /// Whether a stop request ended it.
    pub stopped: bool,
}

/// Runs the replay. `on_scan` is called after each scan (progress), `on_refused` with each
/// refusal. Only a recorder write failure is an `Err` (nothing more can be written then).
pub fn run(
    source: &mut Source,
    estimator: &mut impl Estimator,
    recorder: &mut Recorder,
    stop: &AtomicBool,
    mut on_scan: impl FnMut(usize),
    mut on_refused: impl FnMut(usize, &str),
) -> Result<ReplayStats, IoError> {
    let mut stats = ReplayStats::default();
    while !stop.load(Ordering::Relaxed) {
        let frame = match source.next_scan() {
            None => break,
            Some(Err(e)) => {
                stats.input_error = Some(e.to_string());
                break;
            }
            Some(Ok(f)) => f,
        };
        stats.scans += 1;
        match estimator.step(&frame.points, frame.t_ns) {
            Ok(pose) => recorder.record(
                frame.t_ns,
                frame.t_ns as f64 * 1e-9,
                &pose,
                None,
                &frame.points,
            )?,
            Err(why) => {
                stats.refused += 1;
                on_refused(frame.index, &why);
            }
        }
        on_scan(stats.scans);
    }
    stats.stopped = stop.load(Ordering::Relaxed);
    Ok(stats)
}
