//! Registration of the newer scan against the local map ([`super::local_map`], issue #19,
//! item 2): point-to-plane Gauss–Newton, each sampled point of the newer scan's grid moved
//! into the map frame M by the current estimate and matched to its nearest map point, the
//! residual the distance to that point's tangent plane, `r = n · (q − m)`, Huber-weighted
//! as in [`super::gauss_newton`], with the same gates in cell footprints.
//!
//! The estimate is the scan's pose in M, `q = R p + t`, perturbed about the sensor's own
//! position (`R ← exp(ω) R`, `t ← t + v`), so that the Jacobian row is
//! `[((q − t) × n)ᵀ, nᵀ]`: the lever arm is the point's range, as in the pair registration,
//! however far the sensor has travelled from the map's origin.

use super::gauss_newton::{Gates, LowerSums, NormalEquations, Transform};
use super::grid::Planes;
use super::local_map::LocalMap;
use nalgebra::{Vector3, Vector6};

/// Accumulates one pass over every `stride`-th of the `cells` cells of `source` against the
/// map: with `search`, the nearest point among the eight voxels around each point (the
/// first iterations), else in its own voxel. `angular_step` is the sensor grid's, for the
/// footprints of the gates.
#[allow(clippy::too_many_arguments)]
pub fn accumulate(
    map: &LocalMap,
    data: &[f32],
    source: &Planes<'_>,
    cells: usize,
    pose: &Transform,
    stride: usize,
    gates: &Gates,
    angular_step: f32,
    search: bool,
) -> NormalEquations {
    let mut out = NormalEquations::empty();
    let mut h = LowerSums([0.0; 21]);
    let (r_m, t_m) = pose;
    for i in (0..cells).step_by(stride.max(1)) {
        let Some(p) = source.point(i) else {
            continue;
        };
        out.sources += 1;
        let arm = r_m * Vector3::new(p[0], p[1], p[2]);
        let q = arm + t_m;
        let rho = arm.norm();
        let footprint = rho * angular_step;
        let gate = gates.max_distance * footprint;
        let Some(nb) = map.nearest(data, q.into(), search, gate * gate) else {
            continue;
        };
        let n = Vector3::new(nb.normal[0], nb.normal[1], nb.normal[2]);
        let m = Vector3::new(nb.point[0], nb.point[1], nb.point[2]);
        let res = f64::from(n.dot(&(q - m)));
        if res.is_nan() {
            continue;
        }
        out.add_match(&mut h, &arm, &n, res, gates.huber * footprint, rho);
    }
    out.h = h.matrix();
    out
}

/// `R ← exp(ω) R`, `t ← t + v`: the step about the sensor's position.
pub fn apply_about_sensor(pose: &Transform, d: &Vector6<f64>) -> Transform {
    let w = Vector3::new(d[0] as f32, d[1] as f32, d[2] as f32);
    let v = Vector3::new(d[3] as f32, d[4] as f32, d[5] as f32);
    let r = nalgebra::Rotation3::new(w);
    (r.matrix() * pose.0, pose.1 + v)
}

/// `a ∘ b`: the transform that applies `b`, then `a`.
pub fn compose(a: &Transform, b: &Transform) -> Transform {
    (a.0 * b.0, a.0 * b.1 + a.1)
}

/// `a⁻¹ ∘ b` (rotations orthonormal).
pub fn between(a: &Transform, b: &Transform) -> Transform {
    let rt = a.0.transpose();
    (rt * b.0, rt * (b.1 - a.1))
}
