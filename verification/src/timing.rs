//! Timing budgets: per-frame latency of the engine, split by stage (projection, alignment, inference,
//! so3, refinement), with a pass or fail against a budget, and an instruction-count mode under
//! callgrind whose figures are deterministic, so CI can gate on them where wall time on a
//! shared machine is noise.
//!
//! The scans are those of the first test-split descent of the scenario (terrains the models
//! never saw). When more frames are asked for than it has, it is played forward and back
//! ([`ping_pong`]: the descent, then the same scans in reverse, and again), so that every
//! pair of consecutive scans is a pair of neighbouring scans of the descent, with no reset;
//! timestamps keep the nominal period throughout. Frame 0 of a sequence is the reset frame
//! (projection only, no network): it is reported apart and left out of the statistics and
//! the budget.

use lidarpose_core::{Engine, Error, Estimate};
use lidarpose_std::io::kitti::{read_velodyne_bin, write_velodyne_bin};
use lidarpose_std::sim::dataset::Split;
use lidarpose_std::sim::{Descent, Scenario};
use lidarpose_std::stats::percentile;
use std::path::{Path, PathBuf};
use std::process::Command;

/// What stops a timing run.
#[derive(Debug, thiserror::Error)]
pub enum TimingError {
    /// The simulator, a scan file or the engine.
    #[error("{0}")]
    Setup(String),
    /// Valgrind is missing or failed.
    #[error("callgrind: {0}")]
    Callgrind(String),
}

/// Statistics of one stage over the frames, ms.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct StageStats {
    /// Smallest.
    pub min: f64,
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Largest.
    pub max: f64,
    /// p99 / p50 (jitter).
    pub p99_over_p50: f64,
}

impl StageStats {
    /// The statistics of `ms` (NaN for none).
    pub fn of(ms: &[f64]) -> StageStats {
        let (p50, p99) = (percentile(ms, 0.5), percentile(ms, 0.99));
        StageStats {
            min: ms.iter().copied().fold(f64::NAN, f64::min),
            p50,
            p99,
            max: ms.iter().copied().fold(f64::NAN, f64::max),
            p99_over_p50: p99 / p50,
        }
    }
}

/// A wall-time timing run.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct WallReport {
    /// Frames measured (the reset frame excluded).
    pub frames: usize,
    /// The whole step, wall time around `Engine::step`.
    pub total: StageStats,
    /// The engine's checks, extrinsic and projection.
    pub projection: StageStats,
    /// The direct alignment of the boresight planes (contract-2 models).
    pub align: StageStats,
    /// The network (tract).
    pub inference: StageStats,
    /// so3, scaling and accumulation.
    pub so3: StageStats,
    /// The refinement (grid and Gauss–Newton; 0 when off).
    pub refine: StageStats,
    /// The budget, ms per frame.
    pub budget_ms: f64,
    /// Whether every frame's whole step fits the budget.
    pub pass: bool,
}

/// The first test-split descent of `scenario`, whose scans the timing runs step through.
pub fn timing_descent(scenario: Scenario) -> Result<Descent, TimingError> {
    let spec = crate::run::split_descents(scenario, Split::Test)
        .into_iter()
        .next()
        .ok_or_else(|| TimingError::Setup("no test-split descent".into()))?;
    spec.descent()
        .map_err(|e| TimingError::Setup(e.to_string()))
}

/// The scan of a descent of `n` scans at frame `k` when it is played forward and back:
/// 0, 1, …, n − 1, n − 2, …, 1, 0, 1, … (always 0 for a single scan).
pub fn ping_pong(k: usize, n: usize) -> usize {
    if n < 2 {
        return 0;
    }
    let m = k % (2 * (n - 1));
    if m < n {
        m
    } else {
        2 * (n - 1) - m
    }
}

/// `frames` scans (plus the reset frame) from `descent`, played forward and back
/// ([`ping_pong`]) when it has fewer.
pub fn timing_scans(descent: &Descent, frames: usize) -> Result<Vec<Vec<[f32; 3]>>, TimingError> {
    let scans: Vec<Vec<[f32; 3]>> = descent.iter().take(frames + 1).map(|f| f.xyz()).collect();
    if scans.is_empty() {
        return Err(TimingError::Setup("the descent has no scans".into()));
    }
    Ok((0..=frames)
        .map(|k| scans[ping_pong(k, scans.len())].clone())
        .collect())
}

/// The step under measurement. Not inlined: callgrind collects this function alone and dumps
/// its count after every call, one dump per frame.
#[inline(never)]
pub fn measured_frame(
    engine: &mut Engine,
    points: &[[f32; 3]],
    t_ns: u64,
) -> Result<Estimate, Error> {
    engine.step(points, t_ns)
}

/// Steps `engine` (reset first) through `scans` at the nominal period `period_ns`.
pub fn run_frames(
    engine: &mut Engine,
    scans: &[Vec<[f32; 3]>],
    period_ns: u64,
) -> Result<Vec<(f64, Estimate)>, TimingError> {
    engine.reset();
    let mut out = Vec::with_capacity(scans.len());
    for (k, scan) in scans.iter().enumerate() {
        let t_ns = (k as u64 + 1) * period_ns;
        let start = std::time::Instant::now();
        let e = measured_frame(engine, scan, t_ns)
            .map_err(|e| TimingError::Setup(format!("frame {k}: {e}")))?;
        out.push((start.elapsed().as_secs_f64() * 1e3, e));
    }
    Ok(out)
}

/// The wall-time report of a run of [`run_frames`] against `budget_ms`.
pub fn wall_report(steps: &[(f64, Estimate)], budget_ms: f64) -> WallReport {
    let measured = steps.get(1..).unwrap_or(&[]);
    let col =
        |f: &dyn Fn(&(f64, Estimate)) -> f64| -> Vec<f64> { measured.iter().map(f).collect() };
    let ns = |v: u64| v as f64 * 1e-6;
    let total = col(&|s| s.0);
    WallReport {
        frames: measured.len(),
        total: StageStats::of(&total),
        projection: StageStats::of(&col(&|s| ns(s.1.times.projection_ns))),
        align: StageStats::of(&col(&|s| ns(s.1.times.align_ns))),
        inference: StageStats::of(&col(&|s| ns(s.1.times.inference_ns))),
        so3: StageStats::of(&col(&|s| ns(s.1.times.so3_ns))),
        refine: StageStats::of(&col(&|s| ns(s.1.times.refine_ns))),
        budget_ms,
        pass: !total.is_empty() && total.iter().all(|&t| t <= budget_ms),
    }
}

/// Writes the scans as KITTI .bin files (`000000.bin`, …) for the callgrind child.
pub fn write_scans(dir: &Path, scans: &[Vec<[f32; 3]>]) -> Result<(), TimingError> {
    std::fs::create_dir_all(dir)
        .map_err(|e| TimingError::Setup(format!("{}: {e}", dir.display())))?;
    for (k, scan) in scans.iter().enumerate() {
        let xyzi: Vec<[f32; 4]> = scan.iter().map(|p| [p[0], p[1], p[2], 0.0]).collect();
        write_velodyne_bin(&dir.join(format!("{k:06}.bin")), &xyzi)
            .map_err(|e| TimingError::Setup(e.to_string()))?;
    }
    Ok(())
}

/// Reads the scans [`write_scans`] wrote, in order.
pub fn read_scans(dir: &Path) -> Result<Vec<Vec<[f32; 3]>>, TimingError> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| TimingError::Setup(format!("{}: {e}", dir.display())))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "bin"))
        .collect();
    files.sort();
    files
        .iter()
        .map(|f| {
            read_velodyne_bin(f)
                .map(|v| v.into_iter().map(|p| [p[0], p[1], p[2]]).collect())
                .map_err(|e| TimingError::Setup(e.to_string()))
        })
        .collect()
}

/// Instruction counts per frame.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct InstructionReport {
    /// The reset frame's count (projection only).
    pub reset_frame: u64,
    /// Each inference frame's count, in order.
    pub counts: Vec<u64>,
    /// Smallest of `counts`.
    pub min: u64,
    /// Median of `counts` ([`percentile`], rounded to an instruction).
    pub median: u64,
    /// Largest of `counts`.
    pub max: u64,
    /// (max − min) / median, %.
    pub spread_pct: f64,
    /// The budget, instructions per frame (`None`: report only).
    pub budget: Option<u64>,
    /// Whether the largest count fits the budget (true without one).
    pub pass: bool,
}

/// The callgrind symbol of [`measured_frame`].
pub const MEASURED_SYMBOL: &str = "lidarpose_verify::timing::measured_frame";

/// Runs `child` (a command that calls [`measured_frame`] once per frame) under callgrind,
/// collecting only that function and dumping after each call, and reads each dump's total.
pub fn callgrind_counts(
    child: &[String],
    budget: Option<u64>,
) -> Result<InstructionReport, TimingError> {
    let dir = std::env::temp_dir().join(format!("lidarpose-callgrind-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).map_err(|e| TimingError::Callgrind(e.to_string()))?;
    let out = Command::new("valgrind")
        .arg("--tool=callgrind")
        .arg(format!(
            "--callgrind-out-file={}",
            dir.join("cg.out").display()
        ))
        .arg("--collect-atstart=no")
        .arg(format!("--toggle-collect={MEASURED_SYMBOL}"))
        .arg(format!("--dump-after={MEASURED_SYMBOL}"))
        .args(child)
        .output()
        .map_err(|e| {
            TimingError::Callgrind(format!("valgrind does not run ({e}); install valgrind"))
        })?;
    if !out.status.success() {
        let _ = std::fs::remove_dir_all(&dir);
        return Err(TimingError::Callgrind(format!(
            "the child failed: {}",
            String::from_utf8_lossy(&out.stderr)
                .lines()
                .rev()
                .take(8)
                .collect::<Vec<_>>()
                .join(" / ")
        )));
    }
    // Dumps are cg.out.1, cg.out.2, … in call order; the final cg.out holds what followed.
    let mut dumps: Vec<(u64, u64)> = Vec::new();
    for entry in std::fs::read_dir(&dir).map_err(|e| TimingError::Callgrind(e.to_string()))? {
        let path = entry
            .map_err(|e| TimingError::Callgrind(e.to_string()))?
            .path();
        let Some(n) = path
            .extension()
            .and_then(|x| x.to_str())
            .and_then(|x| x.parse::<u64>().ok())
        else {
            continue;
        };
        let text =
            std::fs::read_to_string(&path).map_err(|e| TimingError::Callgrind(e.to_string()))?;
        let ir = text
            .lines()
            .find_map(|l| l.strip_prefix("summary:"))
            .and_then(|v| v.split_whitespace().next())
            .and_then(|v| v.parse::<u64>().ok())
            .ok_or_else(|| {
                TimingError::Callgrind(format!("{}: no summary line", path.display()))
            })?;
        dumps.push((n, ir));
    }
    let _ = std::fs::remove_dir_all(&dir);
    dumps.sort();
    let all: Vec<u64> = dumps.into_iter().map(|d| d.1).collect();
    let (reset_frame, counts) = match all.split_first() {
        Some((r, rest)) if !rest.is_empty() => (*r, rest.to_vec()),
        _ => {
            return Err(TimingError::Callgrind(format!(
                "{} dumps: no inference frame was measured",
                all.len()
            )))
        }
    };
    let (min, max) = (
        counts.iter().copied().min().unwrap_or(0),
        counts.iter().copied().max().unwrap_or(0),
    );
    let as_f64: Vec<f64> = counts.iter().map(|&c| c as f64).collect();
    let median = percentile(&as_f64, 0.5).round() as u64;
    Ok(InstructionReport {
        reset_frame,
        min,
        median,
        max,
        spread_pct: 100.0 * (max - min) as f64 / median as f64,
        pass: budget.is_none_or(|b| max <= b),
        budget,
        counts,
    })
}

#[cfg(test)]
mod tests {
    use super::ping_pong;

    #[test]
    fn ping_pong_goes_forward_and_back_without_a_jump() {
        let played: Vec<usize> = (0..12).map(|k| ping_pong(k, 4)).collect();
        assert_eq!(played, [0, 1, 2, 3, 2, 1, 0, 1, 2, 3, 2, 1]);
        assert!((0..100).all(|k| ping_pong(k, 1) == 0 && ping_pong(k, 2) == k % 2));
        // Within the descent, frame k is scan k.
        assert!((0..215).all(|k| ping_pong(k, 215) == k));
    }
}
