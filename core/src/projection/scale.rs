//! The robust scale of `RangeScaled`: the median range of a fixed-size, strided sample of a
//! scan's finite points. Fixed cost and memory whatever the scan size.

use crate::error::Error;
use heapless::Vec;

/// How many ranges the median is taken over (at most).
pub const SCALE_SAMPLES: usize = 1024;

/// Scales below this (metres) are degenerate: a scan whose median point is at the sensor.
pub const MIN_SCALE: f64 = 1e-6;

/// Median range of the finite points of `points`, over a fixed-stride sample of at most
/// [`SCALE_SAMPLES`] of them. The stride is first taken over all points, which visits only
/// the sampled ones; if fewer than a quarter of those are finite (a scan made mostly of
/// invalid returns), the stride is taken over the finite points instead, at the cost of
/// one more pass. The squared ranges are formed in `f64`, so no finite `f32` point
/// overflows. For an even sample the upper median is taken.
pub(crate) fn median_range(
    points: &[[f32; 3]],
    samples: &mut Vec<f64, SCALE_SAMPLES>,
) -> Result<f32, Error> {
    let stride = points.len().div_ceil(SCALE_SAMPLES).max(1);
    sample(points.iter().step_by(stride), samples);
    if samples.len() * 4 < points.len().div_ceil(stride) {
        let finite = points.iter().filter(|p| is_finite(p)).count();
        let stride = finite.div_ceil(SCALE_SAMPLES).max(1);
        sample(
            points.iter().filter(|p| is_finite(p)).step_by(stride),
            samples,
        );
    }
    let mid = samples.len() / 2;
    if mid >= samples.len() {
        return Err(Error::NoValidPoints);
    }
    let (_, median_r2, _) = samples.select_nth_unstable_by(mid, f64::total_cmp);
    let s = libm::sqrt(*median_r2);
    let s32 = s as f32;
    if s >= MIN_SCALE && s32.is_finite() {
        Ok(s32)
    } else {
        Err(Error::DegenerateScale)
    }
}

fn is_finite(p: &[f32; 3]) -> bool {
    p.iter().all(|c| c.is_finite())
}

/// Keeps the squared ranges of the finite points of `points`, up to the capacity.
fn sample<'a>(points: impl Iterator<Item = &'a [f32; 3]>, samples: &mut Vec<f64, SCALE_SAMPLES>) {
    samples.clear();
    for p in points.filter(|p| is_finite(p)) {
        let r2 = p.iter().map(|&c| f64::from(c) * f64::from(c)).sum::<f64>();
        if samples.push(r2).is_err() {
            break;
        }
    }
}
