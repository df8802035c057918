//! Fixture helpers shared by the MCAP tests (`io_mcap`, `mcap_in`).

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};

/// A distinct, non-trivial pose for index `i`.
pub fn pose(i: usize) -> Isometry3<f64> {
    let k = i as f64;
    Isometry3::from_parts(
        Translation3::new(10.0 * k, -0.25, 1000.0 + 1e-9 * k),
        UnitQuaternion::from_scaled_axis(Vector3::new(0.1, 0.2 * k, -0.3)),
    )
}

/// `n` points `x y z intensity`, distinct for each `seed`.
pub fn points(n: usize, seed: f32) -> Vec<[f32; 4]> {
    (0..n)
        .map(|i| {
            let k = i as f32 + seed;
            [k, -k * 0.5, k * 1e-3, (k * 0.37).fract()]
        })
        .collect()
}
