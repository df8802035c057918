//! Order statistics shared by every report, benchmark and campaign, so that a p99 means the
//! same thing everywhere.

/// The `p` quantile (0..1) by linear interpolation between order statistics (numpy's default,
/// `numpy.percentile(values, 100 p)`); NaN values are ignored, and no values give NaN.
pub fn percentile(values: &[f64], p: f64) -> f64 {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| !x.is_nan()).collect();
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let pos = p.clamp(0.0, 1.0) * (v.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    match (v.get(lo), v.get(hi)) {
        (Some(a), Some(b)) => a + (b - a) * (pos - lo as f64),
        _ => f64::NAN,
    }
}
