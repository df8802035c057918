//! Ground-truth trajectories of the body frame B (x forward, y left, z up) in the terrain
//! frame T, as smooth functions of time, with initial conditions drawn from a seed.
//!
//! * `lunar-descent` (paper Fig. 5): a powered-descent arc from about 1200 m altitude and
//!   1–2 km downrange to a hover about 20 m above the site. The body's z axis follows the
//!   thrust direction (`p̈ − g`, lunar g = 1.62 m/s²), its tilt from vertical capped at 20°;
//!   the heading follows the approach with a slow drift, and a small attitude jitter rides
//!   on top.
//! * `drone-mockup` (paper §4): a descent from 2.5 m to 0.3 m over the mock-up, with lateral
//!   motion, roll and pitch up to 10° and yaw changes.

use nalgebra::{Isometry3, Rotation3, Translation3, UnitQuaternion, Vector3};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::f64::consts::{PI, TAU};

/// Lunar gravity, m/s².
pub const LUNAR_G: f64 = 1.62;

/// The two scenarios.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub enum Scenario {
    /// Powered lunar descent, flash LiDAR.
    LunarDescent,
    /// Drone over the lunar mock-up, VLP-16.
    DroneMockup,
}

impl Scenario {
    /// The CLI name.
    pub fn name(self) -> &'static str {
        match self {
            Scenario::LunarDescent => "lunar-descent",
            Scenario::DroneMockup => "drone-mockup",
        }
    }

    /// The sensor profile the scenario flies (its model, engine configuration and geometry).
    pub fn profile(self) -> lidarpose_core::profile::Sensor {
        match self {
            Scenario::LunarDescent => lidarpose_core::profile::Sensor::FlashLunar,
            Scenario::DroneMockup => lidarpose_core::profile::Sensor::Vlp16Drone,
        }
    }
}

/// A sum of sinusoids `Σ a sin(2π f t + φ)`, for smooth random motion.
#[derive(Clone, Debug, PartialEq)]
struct Wobble(Vec<[f64; 3]>);

impl Wobble {
    fn random(rng: &mut ChaCha8Rng, amplitude: f64, freqs: [f64; 2], terms: usize) -> Self {
        Wobble(
            (0..terms)
                .map(|_| {
                    [
                        amplitude * rng.random_range(0.3..1.0) / terms as f64,
                        rng.random_range(freqs[0]..freqs[1]),
                        rng.random_range(0.0..TAU),
                    ]
                })
                .collect(),
        )
    }

    fn at(&self, t: f64) -> f64 {
        self.0
            .iter()
            .map(|[a, f, p]| a * (TAU * f * t + p).sin())
            .sum()
    }
}

/// A trajectory of the body frame, `T_T_B(t)`.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    scenario: Scenario,
    duration: f64,
    /// Lunar: start altitude, downrange, approach azimuth, final altitude; drone: start and
    /// final altitude, start x, start y.
    shape: [f64; 4],
    lateral: [Wobble; 2],
    attitude: [Wobble; 3],
    yaw_ramp: f64,
    /// Height of the ground at the site, added to every altitude.
    ground: f64,
}

impl Trajectory {
    /// The trajectory of `scenario` drawn from `seed`.
    pub fn random(scenario: Scenario, seed: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        match scenario {
            Scenario::LunarDescent => Trajectory {
                scenario,
                duration: rng.random_range(80.0..110.0),
                shape: [
                    rng.random_range(1100.0..1300.0),
                    rng.random_range(1000.0..2000.0),
                    rng.random_range(0.0..TAU),
                    rng.random_range(18.0..25.0),
                ],
                lateral: [
                    Wobble::random(&mut rng, 60.0, [0.004, 0.012], 2),
                    Wobble::random(&mut rng, 10.0, [0.005, 0.02], 2),
                ],
                // Heading drift (°, slow) and roll/pitch jitter (°, fast) on top of the
                // thrust-following attitude.
                attitude: [
                    Wobble::random(&mut rng, 0.3, [0.2, 1.5], 3),
                    Wobble::random(&mut rng, 0.3, [0.2, 1.5], 3),
                    Wobble::random(&mut rng, 8.0, [0.005, 0.03], 2),
                ],
                yaw_ramp: rng.random_range(-10.0..10.0),
                ground: 0.0,
            },
            Scenario::DroneMockup => Trajectory {
                scenario,
                duration: rng.random_range(12.0..20.0),
                shape: [
                    rng.random_range(2.3..2.7),
                    rng.random_range(0.28..0.35),
                    rng.random_range(-0.3..0.3),
                    rng.random_range(-0.15..0.15),
                ],
                lateral: [
                    Wobble::random(&mut rng, 0.5, [0.03, 0.15], 3),
                    Wobble::random(&mut rng, 0.3, [0.03, 0.15], 3),
                ],
                attitude: [
                    Wobble::random(&mut rng, 10.0, [0.05, 0.4], 3),
                    Wobble::random(&mut rng, 10.0, [0.05, 0.4], 3),
                    Wobble::random(&mut rng, 25.0, [0.02, 0.1], 2),
                ],
                yaw_ramp: rng.random_range(-45.0..45.0),
                ground: 0.0,
            },
        }
    }

    /// The same trajectory with its altitudes measured from a ground at height `z` (the
    /// terrain's height at the site) instead of from z = 0.
    pub fn over_ground(mut self, z: f64) -> Self {
        self.ground = z;
        self
    }

    /// The scenario.
    pub fn scenario(&self) -> Scenario {
        self.scenario
    }

    /// Duration, seconds.
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// Body position in T at time t (clamped to the trajectory).
    pub fn position(&self, t: f64) -> Vector3<f64> {
        self.shape_at(t) + Vector3::z() * self.ground
    }

    fn shape_at(&self, t: f64) -> Vector3<f64> {
        let tau = (t / self.duration).clamp(0.0, 1.0);
        match self.scenario {
            Scenario::LunarDescent => {
                let [h0, d0, az, h1] = self.shape;
                let approach = Vector3::new(az.cos(), az.sin(), 0.0);
                let cross = Vector3::new(-az.sin(), az.cos(), 0.0);
                // Remaining downrange falls as (1 − τ)²: braking to zero at the hover.
                let s = d0 * (1.0 - tau).powi(2);
                let c = self.lateral[0].at(t) * (PI * tau).sin() * (1.0 - tau);
                let alt = h1 + (h0 - h1) * (1.0 - tau).powf(1.6);
                approach * (s + self.lateral[1].at(t) * (1.0 - tau))
                    + cross * c
                    + Vector3::z() * alt
            }
            Scenario::DroneMockup => {
                let [h0, h1, x0, y0] = self.shape;
                let ease = tau * tau * (3.0 - 2.0 * tau);
                let fade = 1.0 - 0.7 * tau;
                Vector3::new(
                    x0 * (1.0 - ease) + self.lateral[0].at(t) * fade,
                    y0 * (1.0 - ease) + self.lateral[1].at(t) * fade,
                    h1 + (h0 - h1) * (1.0 - ease),
                )
            }
        }
    }

    /// `T_T_B(t)`.
    pub fn pose(&self, t: f64) -> Isometry3<f64> {
        let p = self.position(t);
        let rotation = match self.scenario {
            Scenario::LunarDescent => self.lunar_attitude(t),
            Scenario::DroneMockup => {
                let deg = |w: &Wobble| w.at(t).to_radians();
                let tau = (t / self.duration).clamp(0.0, 1.0);
                let yaw = (self.yaw_ramp * tau).to_radians() + deg(&self.attitude[2]);
                UnitQuaternion::from_euler_angles(
                    deg(&self.attitude[0]),
                    deg(&self.attitude[1]),
                    yaw,
                )
            }
        };
        Isometry3::from_parts(Translation3::from(p), rotation)
    }

    fn lunar_attitude(&self, t: f64) -> UnitQuaternion<f64> {
        // Central difference, taken inside the trajectory at its ends (where the clamped
        // position would fake a jump in acceleration).
        let dt = 0.05;
        let tc = t.clamp(dt, self.duration - dt);
        let acc =
            (self.position(tc + dt) - 2.0 * self.position(tc) + self.position(tc - dt)) / (dt * dt);
        let thrust = acc + Vector3::z() * LUNAR_G;
        // Tilt from vertical capped at 20°.
        let max_tilt = 20f64.to_radians();
        let tilt = thrust.angle(&Vector3::z());
        let z_b = if tilt > max_tilt {
            let axis = Vector3::z().cross(&thrust).normalize();
            Rotation3::from_axis_angle(&nalgebra::Unit::new_unchecked(axis), max_tilt)
                * Vector3::z()
        } else {
            thrust.normalize()
        };
        // Heading: towards the site along the approach, with drift.
        let az = self.shape[2] + PI;
        let tau = (t / self.duration).clamp(0.0, 1.0);
        let heading = az + (self.yaw_ramp * tau + self.attitude[2].at(t)).to_radians();
        let h = Vector3::new(heading.cos(), heading.sin(), 0.0);
        let x_b = (h - z_b * h.dot(&z_b)).normalize();
        let y_b = z_b.cross(&x_b);
        let base =
            Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_columns(&[x_b, y_b, z_b]));
        let jitter = Rotation3::from_euler_angles(
            self.attitude[0].at(t).to_radians(),
            self.attitude[1].at(t).to_radians(),
            0.0,
        );
        UnitQuaternion::from_rotation_matrix(&(base * jitter))
    }
}
