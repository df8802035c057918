//! Poses and frame conventions: the one place they are defined; everything else uses these.
//!
//! # Conventions
//!
//! * **Relative pose** (paper eq. 1–2): `S_{k+1} = R S_k + T`. `(R, T)` carries the
//!   coordinates of a fixed scene point from sensor frame L(k) into L(k+1). This is what the
//!   network regresses (eq. 3: `[r11 r21 r31 r12 r22 r32 r13 r23 r33 t1 t2 t3]`, R column-major).
//! * **Sensor motion** from k to k+1, expressed in L(k): the inverse, `[Rᵀ | −Rᵀ T]`. It is
//!   the pose of L(k+1) in L(k), `L(k)_T_L(k+1)`.
//! * **Accumulated pose**: `W_T_L(k+1) = W_T_L(k) · L(k)_T_L(k+1)`, with the world frame
//!   W = L(0) (the sensor frame of the first scan). It is kept in `f64`, so its rounding
//!   does not grow over a long descent.
//! * A point `p` in L(k) is at `W_T_L(k) · p` in W.

use crate::so3;
use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// The relative pose of eq. (1): `S_{k+1} = R S_k + T`.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct RelativePose {
    /// R, a proper rotation.
    pub rotation: Rotation3<f32>,
    /// T, metres.
    pub translation: Vector3<f32>,
}

impl RelativePose {
    /// No motion.
    pub fn identity() -> Self {
        RelativePose {
            rotation: Rotation3::identity(),
            translation: Vector3::zeros(),
        }
    }

    /// Maps a point of L(k) into L(k+1): `R p + T` (eq. 1).
    pub fn transform_point(&self, p_k: &Point3<f32>) -> Point3<f32> {
        self.rotation * p_k + self.translation
    }

    /// The sensor's motion from k to k+1, in L(k): `[Rᵀ | −Rᵀ T]` = `L(k)_T_L(k+1)`.
    pub fn sensor_motion(&self) -> Isometry3<f64> {
        let q = to_f64_quaternion(&self.rotation).inverse();
        let t = -(q * self.translation.cast::<f64>());
        Isometry3::from_parts(Translation3::from(t), q)
    }

    /// The relative pose between two sensor poses in any common frame W:
    /// `[R | T] = W_T_L(k+1)⁻¹ · W_T_L(k)`.
    pub fn between(w_t_k: &Isometry3<f64>, w_t_k1: &Isometry3<f64>) -> Self {
        let m = w_t_k1.inverse() * w_t_k;
        RelativePose {
            rotation: m.rotation.to_rotation_matrix().cast::<f32>(),
            translation: m.translation.vector.cast::<f32>(),
        }
    }

    /// The 12 values of eq. (3): R column-major, then T.
    pub fn to_eq3(&self) -> [f32; 12] {
        let r = self.rotation.matrix();
        let t = self.translation;
        [
            r.m11, r.m21, r.m31, r.m12, r.m22, r.m32, r.m13, r.m23, r.m33, t.x, t.y, t.z,
        ]
    }

    /// The raw 12 values of eq. (3), with R projected onto SO(3) ([`so3::nearest_rotation`]).
    pub fn from_eq3(v: &[f32; 12]) -> Result<Self, crate::Error> {
        RawPose::from_eq3(v).to_relative()
    }
}

/// The network's raw output of eq. (3), unpacked once: the 3 × 3 rotation block, not yet a
/// rotation, and T.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct RawPose {
    /// The rotation block (from the column-major `r11 r21 r31 r12 … r33`).
    pub rotation_block: Matrix3<f32>,
    /// T.
    pub translation: Vector3<f32>,
}

impl RawPose {
    /// Unpacks `[r11 r21 r31 r12 r22 r32 r13 r23 r33 t1 t2 t3]` (eq. 3, R column-major).
    pub fn from_eq3(v: &[f32; 12]) -> Self {
        let [r11, r21, r31, r12, r22, r32, r13, r23, r33, t1, t2, t3] = *v;
        RawPose {
            rotation_block: Matrix3::new(r11, r12, r13, r21, r22, r23, r31, r32, r33),
            translation: Vector3::new(t1, t2, t3),
        }
    }

    /// The Frobenius norm of `RᵀR − I` of the rotation block ([`so3::orthonormality_residual`]).
    pub fn orthonormality_residual(&self) -> f32 {
        so3::orthonormality_residual(&self.rotation_block)
    }

    /// The relative pose: the rotation block projected onto SO(3), T unchanged.
    pub fn to_relative(&self) -> Result<RelativePose, crate::Error> {
        if !self.translation.iter().all(|t| t.is_finite()) {
            return Err(crate::Error::NonFinite);
        }
        Ok(RelativePose {
            rotation: so3::nearest_rotation(&self.rotation_block)?,
            translation: self.translation,
        })
    }
}

/// The f64 unit quaternion of an f32 rotation, renormalized (f32 rounding leaves a rotation
/// matrix orthonormal only to ~1e-7).
fn to_f64_quaternion(r: &Rotation3<f32>) -> UnitQuaternion<f64> {
    let q = so3::quaternion_from_rotation(r).into_inner().cast::<f64>();
    UnitQuaternion::new_normalize(q)
}

/// Accumulates relative poses into `W_T_L(k)`, with W = L(0).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct PoseAccumulator {
    w_t_l: Isometry3<f64>,
    steps: u64,
}

impl Default for PoseAccumulator {
    fn default() -> Self {
        Self::new()
    }
}

impl PoseAccumulator {
    /// At L(0): the identity.
    pub fn new() -> Self {
        PoseAccumulator {
            w_t_l: Isometry3::identity(),
            steps: 0,
        }
    }

    /// `W_T_L(k+1) = W_T_L(k) · L(k)_T_L(k+1)`; returns the new pose.
    pub fn push(&mut self, relative: &RelativePose) -> Isometry3<f64> {
        let mut next = self.w_t_l * relative.sensor_motion();
        next.rotation.renormalize();
        self.w_t_l = next;
        self.steps = self.steps.saturating_add(1);
        next
    }

    /// `W_T_L(k)`.
    pub fn pose(&self) -> Isometry3<f64> {
        self.w_t_l
    }

    /// Relative poses accumulated since start or reset.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Back to the identity: the next scan defines a new W.
    pub fn reset(&mut self) {
        *self = Self::new();
    }
}
