//! Deskew of a rolling sweep (issue #19, item 1): a spinning LiDAR fires its columns one after
//! another over the frame period, each from the pose the sensor has then, and its driver
//! expresses each point in the sensor frame of its own firing instant. With the sensor moving,
//! the sweep is a smeared copy of the scene. Under constant velocity over the sweep, a point
//! fired at the fraction `s ∈ [0, 1)` of the period is brought into the sensor frame at the
//! scan's stamp (the first column's instant) by the fraction `s` of one frame's motion.
//!
//! The firing fraction is read from the point's azimuth, `s = a / 2π` with
//! `a = atan2(y, x) ∈ [0, 2π)`: the first column at azimuth 0, the sweep turning from +x
//! towards +y (the simulator's VLP-16, `lidarpose-std`'s `sim::scan`). The motion is the
//! relative pose of eq. 1 for one frame, `S_{k+1} = R S_k + T`; the sensor moves by its
//! inverse, `(Rᵀ, −Rᵀ T)`, whose rotation vector ω and translation v are interpolated to
//! second order: `p' = p + s v + s ω × p + ½ s² ω × (ω × p)` (third-order terms are under
//! 1e-7 of the range for a degree of rotation per frame).

use crate::pose::RelativePose;
use libm::atan2f;
use nalgebra::{Matrix3, Vector3};

/// One frame's sensor motion, ready to apply at any fraction of the sweep.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct SweepMotion {
    /// Rotation vector of the sensor over one frame, radians (ω of `Rᵀ`).
    omega: [f32; 3],
    /// Translation of the sensor over one frame, metres (`−Rᵀ T`).
    v: [f32; 3],
}

fn cross(a: [f32; 3], b: [f32; 3]) -> [f32; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

impl SweepMotion {
    /// The sensor's motion over one frame of the eq. 1 pose `frame` (None: non-finite).
    pub fn from_frame(frame: &RelativePose) -> Option<SweepMotion> {
        let rt = frame.rotation.inverse();
        let v = -(rt * frame.translation);
        let motion = SweepMotion {
            omega: rotation_vector(rt.matrix()),
            v: [v.x, v.y, v.z],
        };
        (motion
            .omega
            .iter()
            .chain(motion.v.iter())
            .all(|c| c.is_finite()))
        .then_some(motion)
    }

    /// `p` (sensor frame at its firing instant) in the sensor frame at the stamp.
    #[inline]
    pub fn apply(&self, p: [f32; 3]) -> [f32; 3] {
        let a = atan2f(p[1], p[0]);
        let a = if a < 0.0 {
            a + core::f32::consts::TAU
        } else {
            a
        };
        let s = a * (1.0 / core::f32::consts::TAU);
        let wp = cross(self.omega, p);
        let wwp = cross(self.omega, wp);
        let h = 0.5 * s * s;
        [
            p[0] + s * (self.v[0] + wp[0]) + h * wwp[0],
            p[1] + s * (self.v[1] + wp[1]) + h * wwp[1],
            p[2] + s * (self.v[2] + wp[2]) + h * wwp[2],
        ]
    }
}

/// The rotation vector of `r`, from `sin θ · axis = vee(R − Rᵀ) / 2` and
/// `θ = atan2(sin θ, (tr R − 1) / 2)` in f64: well conditioned at the small angles of one
/// frame, where the trace's `acos` (nalgebra's `scaled_axis`) loses a fifth of a per mille
/// in f32 at 1°. A half turn (no sensor makes one within a frame) gives no rotation.
fn rotation_vector(r: &Matrix3<f32>) -> [f32; 3] {
    let m: Matrix3<f64> = r.cast();
    let s = Vector3::new(m.m32 - m.m23, m.m13 - m.m31, m.m21 - m.m12) * 0.5;
    let sin = s.norm();
    let cos = 0.5 * (m.trace() - 1.0);
    let theta = libm::atan2(sin, cos);
    let w = if sin > 1e-12 { s * (theta / sin) } else { s };
    [w.x as f32, w.y as f32, w.z as f32]
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Isometry3, Point3, Rotation3, Translation3, UnitQuaternion};

    /// A point seen at azimuth `a` by a sensor that has moved by `fraction` of `step` (a pose of
    /// the sensor after one frame, in the stamp's sensor frame) is brought back to where the
    /// stamp's sensor sees it.
    #[test]
    fn a_point_fired_late_in_the_sweep_comes_back_to_the_stamp_frame() {
        // The sensor turns 1° about z and moves 3 cm along x and 1 cm along z per frame.
        let step = Isometry3::from_parts(
            Translation3::new(0.03, 0.0, 0.01),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 1f64.to_radians()),
        );
        // eq. 1's pose of that frame is the inverse of the sensor's motion.
        let inv = step.inverse();
        let rotation: Rotation3<f32> = inv.rotation.to_rotation_matrix().cast();
        let translation = inv.translation.vector.cast::<f32>();
        let motion = SweepMotion::from_frame(&RelativePose {
            rotation,
            translation,
        })
        .unwrap();
        for deg in [10.0f64, 95.0, 181.0, 270.0, 359.0] {
            // The world point the sensor sees at this azimuth at its firing instant.
            let s = deg / 360.0;
            let at_fire = Isometry3::from_parts(
                Translation3::from(step.translation.vector * s),
                UnitQuaternion::from_scaled_axis(step.rotation.scaled_axis() * s),
            );
            let a = deg.to_radians();
            let seen = Point3::new(8.0 * a.cos(), 8.0 * a.sin(), -1.2);
            let world = at_fire * seen;
            let got = motion.apply([seen.x as f32, seen.y as f32, seen.z as f32]);
            for i in 0..3 {
                assert!(
                    (f64::from(got[i]) - world[i]).abs() < 2e-5,
                    "{deg}°: {got:?} against {world:?}"
                );
            }
        }
        // At the first column nothing moves.
        let p = motion.apply([5.0, 0.0, 1.0]);
        assert!((p[0] - 5.0).abs() < 1e-6 && p[1].abs() < 1e-6 && (p[2] - 1.0).abs() < 1e-6);
    }

    #[test]
    fn a_non_finite_motion_is_refused() {
        let mut bad = RelativePose::identity();
        bad.translation.x = f32::NAN;
        assert!(SweepMotion::from_frame(&bad).is_none());
    }
}
