//! One simulated scan: every beam cast on the terrain from the sensor's pose at its firing
//! time, with range noise and dropouts, returned in the sensor's native frame.
//!
//! VLP-16 scans are motion-distorted like a real spinning sensor: column c fires at
//! `stamp + c / (columns · rate)`, from the pose the trajectory has then, and its points are
//! expressed in the sensor frame at that instant (drivers do not de-skew). The flash LiDAR
//! has a global shutter: the whole frame at `stamp`.

use super::raycast::Ray;
use super::sensor::{Flash, Vlp16};
use super::terrain::Terrain;
use super::trajectory::Trajectory;
use nalgebra::{Isometry3, Point3, Vector3};
use rand::{Rng, RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// A simulated sensor model (the engine's side of a sensor is its profile,
/// [`lidarpose_core::profile::Sensor`]).
#[derive(Clone, Debug, PartialEq)]
pub enum SimSensor {
    /// Velodyne VLP-16.
    Vlp16(Vlp16),
    /// Flash LiDAR.
    Flash(Flash),
}

impl SimSensor {
    /// The CLI name.
    pub fn name(&self) -> &'static str {
        match self {
            SimSensor::Vlp16(_) => "vlp16",
            SimSensor::Flash(_) => "flash",
        }
    }

    /// Frames per second.
    pub fn rate_hz(&self) -> f64 {
        match self {
            SimSensor::Vlp16(s) => s.rate_hz,
            SimSensor::Flash(s) => s.rate_hz,
        }
    }

    /// The default mount, `B_T_S`.
    pub fn mount(&self) -> Isometry3<f64> {
        match self {
            SimSensor::Vlp16(s) => s.mount(),
            SimSensor::Flash(s) => s.mount(),
        }
    }

    /// Beams per scan (the organized grid: rings × columns, or rows × columns).
    pub fn beams(&self) -> usize {
        match self {
            SimSensor::Vlp16(s) => s.elevations_deg.len() * s.columns(),
            SimSensor::Flash(s) => s.size[0] * s.size[1],
        }
    }
}

/// One return.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct ScanPoint {
    /// Position in the sensor frame at firing time, metres.
    pub xyz: [f32; 3],
    /// Return intensity, 0–1 (Lambertian: albedo · cos incidence).
    pub intensity: f32,
    /// Ring (VLP-16) or image row (flash).
    pub ring: u16,
    /// Azimuth column (VLP-16) or image column (flash).
    pub column: u16,
    /// Firing time after the scan's stamp, seconds.
    pub time: f32,
}

/// The PANGU-style images of a flash frame (paper §3.1), row-major, NaN where no return:
/// range (m), slope angle (surface normal against the beam, °) and elevation angle (the
/// beam against the boresight inside the emitter, °).
#[derive(Clone, Debug, PartialEq)]
pub struct FlashImages {
    /// Width and height, pixels.
    pub size: [usize; 2],
    /// Range, metres.
    pub range: Vec<f32>,
    /// Slope angle, degrees.
    pub slope_deg: Vec<f32>,
    /// Elevation angle, degrees.
    pub elevation_deg: Vec<f32>,
}

/// A simulated scan.
#[derive(Clone, Debug, PartialEq)]
pub struct Scan {
    /// Stamp, seconds from the start of the trajectory.
    pub stamp: f64,
    /// Ground truth: the sensor's pose `T_T_S` at the stamp.
    pub pose: Isometry3<f64>,
    /// The returns.
    pub points: Vec<ScanPoint>,
    /// Flash only: the range, slope and elevation images.
    pub images: Option<FlashImages>,
}

/// Casts scans of one sensor on one terrain.
#[derive(Clone, Debug)]
pub struct Simulator<'a> {
    terrain: &'a Terrain,
    sensor: SimSensor,
    mount: Isometry3<f64>,
    noise: bool,
    dead: Vec<bool>,
}

impl<'a> Simulator<'a> {
    /// A simulator; `noise = false` turns off range noise, dropouts and dead pixels (every
    /// beam that hits returns its exact range). The dead pixels are drawn from `seed`.
    pub fn new(
        terrain: &'a Terrain,
        sensor: SimSensor,
        mount: Isometry3<f64>,
        noise: bool,
        seed: u64,
    ) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xdead_beef);
        let dead = match &sensor {
            SimSensor::Flash(f) if noise => (0..sensor.beams())
                .map(|_| rng.random::<f64>() < f.dead_fraction)
                .collect(),
            _ => vec![false; sensor.beams()],
        };
        Simulator {
            terrain,
            sensor,
            mount,
            noise,
            dead,
        }
    }

    /// The sensor.
    pub fn sensor(&self) -> &SimSensor {
        &self.sensor
    }

    /// `B_T_S`.
    pub fn mount(&self) -> Isometry3<f64> {
        self.mount
    }

    /// The sensor's pose `T_T_S` at time `t`.
    pub fn sensor_pose(&self, trajectory: &Trajectory, t: f64) -> Isometry3<f64> {
        trajectory.pose(t) * self.mount
    }

    /// The scan stamped `stamp`; `rng` draws its noise.
    pub fn scan(&self, trajectory: &Trajectory, stamp: f64, rng: &mut impl Rng) -> Scan {
        match &self.sensor {
            SimSensor::Vlp16(s) => self.vlp16(s, trajectory, stamp, rng),
            SimSensor::Flash(s) => self.flash(s, trajectory, stamp, rng),
        }
    }

    fn vlp16(&self, s: &Vlp16, trajectory: &Trajectory, stamp: f64, rng: &mut impl Rng) -> Scan {
        let mut points = Vec::with_capacity(self.sensor.beams());
        for column in 0..s.columns() {
            let dt = s.column_time(column);
            let pose = self.sensor_pose(trajectory, stamp + dt);
            for ring in 0..s.elevations_deg.len() {
                let dir = s.direction(ring, column);
                let Some((range, cos_inc)) = self.cast(&pose, dir, s.range_limits[1] + 1.0) else {
                    continue;
                };
                if self.noise {
                    let drop = s.dropout + s.incidence_dropout * (1.0 - cos_inc).powi(4);
                    if rng.random::<f64>() < drop {
                        continue;
                    }
                }
                let range = self.noisy(range, s.range_sigma, rng);
                if range < s.range_limits[0] || range > s.range_limits[1] {
                    continue;
                }
                points.push(point(dir, range, cos_inc, ring, column, dt));
            }
        }
        Scan {
            stamp,
            pose: self.sensor_pose(trajectory, stamp),
            points,
            images: None,
        }
    }

    fn flash(&self, s: &Flash, trajectory: &Trajectory, stamp: f64, rng: &mut impl Rng) -> Scan {
        let pose = self.sensor_pose(trajectory, stamp);
        let [w, h] = s.size;
        let mut points = Vec::with_capacity(w * h);
        let nan = vec![f32::NAN; w * h];
        let mut images = FlashImages {
            size: s.size,
            range: nan.clone(),
            slope_deg: nan.clone(),
            elevation_deg: nan,
        };
        for v in 0..h {
            for u in 0..w {
                let k = v * w + u;
                if self.dead.get(k).copied().unwrap_or(false) {
                    continue;
                }
                let dir = s.direction(u, v);
                let Some((range, cos_inc)) = self.cast(&pose, dir, s.max_range) else {
                    continue;
                };
                if self.noise && rng.random::<f64>() < s.drop_fraction {
                    continue;
                }
                let range = self.noisy(range, s.sigma(range), rng);
                if !(range > 0.0 && range <= s.max_range) {
                    continue;
                }
                images.range[k] = range as f32;
                images.slope_deg[k] = cos_inc.clamp(-1.0, 1.0).acos().to_degrees() as f32;
                images.elevation_deg[k] = dir[2].clamp(-1.0, 1.0).acos().to_degrees() as f32;
                points.push(point(dir, range, cos_inc, v, u, 0.0));
            }
        }
        Scan {
            stamp,
            pose,
            points,
            images: Some(images),
        }
    }

    /// Range along `dir` (sensor frame) from `pose`, and the cosine of the incidence angle.
    fn cast(&self, pose: &Isometry3<f64>, dir: [f64; 3], max_range: f64) -> Option<(f64, f64)> {
        let o = pose.translation.vector;
        let d = pose.rotation * Vector3::from(dir);
        let ray = Ray {
            origin: [o.x, o.y, o.z],
            dir: [d.x, d.y, d.z],
        };
        let t = self.terrain.cast(&ray, 0.0, max_range)?;
        let p = ray.at(t);
        let n = self.terrain.normal(p[0], p[1])?;
        let cos_inc = -(d.x * n[0] + d.y * n[1] + d.z * n[2]);
        Some((t, cos_inc.max(0.0)))
    }

    fn noisy(&self, range: f64, sigma: f64, rng: &mut impl Rng) -> f64 {
        if !self.noise || sigma <= 0.0 {
            return range;
        }
        match Normal::new(0.0, sigma) {
            Ok(n) => range + n.sample(rng),
            Err(_) => range,
        }
    }
}

fn point(
    dir: [f64; 3],
    range: f64,
    cos_inc: f64,
    ring: usize,
    column: usize,
    time: f64,
) -> ScanPoint {
    let p = Point3::from(Vector3::from(dir) * range);
    ScanPoint {
        xyz: [p.x as f32, p.y as f32, p.z as f32],
        intensity: (0.9 * cos_inc + 0.05) as f32,
        ring: ring as u16,
        column: column as u16,
        time: time as f32,
    }
}
