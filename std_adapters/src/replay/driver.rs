//! The replay loop: scans from a [`Source`] through an [`Estimator`] into a [`Recorder`],
//! one at a time, so memory stays constant whatever the input size. A refused scan (the
//! estimator's error) is counted and skipped. An input error after which the source can go on
//! (an MCAP message that cannot be decoded, a cloud file of a folder that cannot be read) is
//! counted and skipped too, unless [`OnBadInput::Stop`] asks to end there; an input error that
//! ends the source (a truncated or corrupt MCAP container) ends the loop after everything
//! before it was recorded; a stop request (Ctrl-C) ends it at the next scan. In every case the
//! caller then finishes the recorder, so the outputs are valid.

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

/// What the loop does with an input error after which the source could go on.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum OnBadInput {
    /// Count it in [`ReplayStats::skipped`], report it, and go on (the default: one bad
    /// message does not cost the rest of a recording).
    #[default]
    Skip,
    /// End the replay there, as an error that ends the source does
    /// ([`ReplayStats::input_error`]).
    Stop,
}

/// What the loop reports as it goes.
#[derive(Debug)]
pub enum Progress<'a> {
    /// This many scans read so far.
    Scan(usize),
    /// The estimator refused the scan of this index, for this reason.
    Refused {
        /// The scan's index in the input.
        index: usize,
        /// The estimator's reason.
        why: &'a str,
    },
    /// An input error was skipped ([`OnBadInput::Skip`]).
    Skipped(&'a IoError),
}

/// How a replay ended, and what it did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ReplayStats {
    /// Scans read.
    pub scans: usize,
    /// Scans the estimator refused (each reported as [`Progress::Refused`]).
    pub refused: usize,
    /// Input errors skipped: undecodable messages and unreadable files (each reported as
    /// [`Progress::Skipped`]).
    pub skipped: usize,
    /// The input error that ended the replay early, if any.
    pub input_error: Option<String>,
    /// Whether a stop request ended it.
    pub stopped: bool,
}

/// Runs the replay. `report` is called after each scan (progress), with each refusal and
/// with each skipped input error. Only a recorder write failure is an `Err` (nothing more can
/// be written then).
pub fn run(
    source: &mut Source,
    estimator: &mut impl Estimator,
    recorder: &mut Recorder,
    stop: &AtomicBool,
    on_bad_input: OnBadInput,
    mut report: impl FnMut(Progress<'_>),
) -> Result<ReplayStats, IoError> {
    let mut stats = ReplayStats::default();
    while !stop.load(Ordering::Relaxed) {
        let frame = match source.next_scan() {
            None => break,
            Some(Err(e)) => {
                if on_bad_input == OnBadInput::Skip && source.goes_on_after_error() {
                    stats.skipped += 1;
                    report(Progress::Skipped(&e));
                    continue;
                }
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
                report(Progress::Refused {
                    index: frame.index,
                    why: &why,
                });
            }
        }
        report(Progress::Scan(stats.scans));
    }
    stats.stopped = stop.load(Ordering::Relaxed);
    Ok(stats)
}
