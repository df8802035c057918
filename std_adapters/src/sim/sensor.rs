//! The two simulated LiDARs, their native frames and their default mounts.
//!
//! Body frame B (both scenarios): x forward, y left, z up (ROS REP 103).
//!
//! * `vlp16`, Velodyne's frame: x at azimuth 0, y at azimuth 90°, z along the spin axis; a
//!   beam at elevation e and azimuth a points along `(cos e cos a, cos e sin a, sin e)`.
//!   Default drone mount (paper Fig. 17): spin axis along the body's forward axis, azimuth 0
//!   at nadir, so the fan sweeps through nadir across the track: `x_S = −z_B`, `y_S = y_B`,
//!   `z_S = x_B`. An optional forward tilt (≤ 20°) pitches the fan ahead of nadir.
//! * `flash`, the camera optical frame: z along the boresight, x right, y down; pixel (u, v)
//!   (column, row) looks along `((u + ½ − W/2)/f_x, (v + ½ − H/2)/f_y, 1)`. Default mount:
//!   boresight at nadir, image-up forward: `x_S = −y_B`, `y_S = −x_B`, `z_S = −z_B`. An
//!   optional tilt (≤ 15°) pitches the boresight forward.
//!
//! The geometry of each (rings, columns and elevations; image size and field of view) and its
//! rate come from its sensor profile ([`Sensor::geometry`], [`Sensor::frame_period_ns`]), the
//! same geometry the refinement's grid inverts ([`Sensor::grid`]), so that a simulated
//! return falls on the grid cell of the beam that fired it. Noise, dropouts, range limits
//! and tilt are the simulator's own.

use lidarpose_core::profile::{Sensor, SensorGeometry};
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// Frames per second of a frame period in ns.
fn rate_hz(frame_period_ns: u64) -> f64 {
    1e9 / frame_period_ns as f64
}

/// The VLP-16 model.
#[derive(Clone, Debug, PartialEq)]
pub struct Vlp16 {
    /// Beam elevations, degrees (16 channels, −15 to +15 in 2° steps).
    pub elevations_deg: Vec<f64>,
    /// Azimuth step, degrees (0.2° at 10 Hz: 1800 columns).
    pub azimuth_step_deg: f64,
    /// Rotation rate, Hz.
    pub rate_hz: f64,
    /// Range noise σ, metres.
    pub range_sigma: f64,
    /// Valid ranges, metres.
    pub range_limits: [f64; 2],
    /// Probability that any return is lost.
    pub dropout: f64,
    /// Extra loss probability at grazing incidence, times (1 − cos θ)⁴.
    pub incidence_dropout: f64,
    /// Forward tilt of the mount, degrees (0–20).
    pub tilt_deg: f64,
}

impl Default for Vlp16 {
    /// The [`Sensor::Vlp16Drone`] profile's geometry and rate.
    fn default() -> Self {
        let profile = Sensor::Vlp16Drone;
        Vlp16::from_geometry(profile.geometry(), profile.frame_period_ns())
            .expect("the VLP-16 profile has a spinning geometry")
    }
}

impl Vlp16 {
    /// A spinning LiDAR of `geometry`'s rings (elevations `first + i · step`) and columns
    /// (azimuth step `360° / columns`), firing a revolution every `frame_period_ns`, with the
    /// VLP-16's noise, dropouts and range limits and no tilt. `None` for a flash geometry,
    /// no rings or columns, or a zero frame period.
    pub fn from_geometry(geometry: SensorGeometry, frame_period_ns: u64) -> Option<Vlp16> {
        let SensorGeometry::Spinning {
            rings,
            columns,
            first_elevation_deg,
            elevation_step_deg,
        } = geometry
        else {
            return None;
        };
        if rings == 0 || columns == 0 || frame_period_ns == 0 {
            return None;
        }
        let (first, step) = (
            f64::from(first_elevation_deg),
            f64::from(elevation_step_deg),
        );
        Some(Vlp16 {
            elevations_deg: (0..rings).map(|i| first + step * f64::from(i)).collect(),
            azimuth_step_deg: 360.0 / f64::from(columns),
            rate_hz: rate_hz(frame_period_ns),
            range_sigma: 0.03,
            range_limits: [0.2, 100.0],
            dropout: 0.02,
            incidence_dropout: 0.5,
            tilt_deg: 0.0,
        })
    }

    /// Columns per revolution.
    pub fn columns(&self) -> usize {
        (360.0 / self.azimuth_step_deg).round() as usize
    }

    /// Beam direction of (ring, column) in the sensor frame.
    pub fn direction(&self, ring: usize, column: usize) -> [f64; 3] {
        let e = self
            .elevations_deg
            .get(ring)
            .copied()
            .unwrap_or(0.0)
            .to_radians();
        let a = (column as f64 * self.azimuth_step_deg).to_radians();
        [e.cos() * a.cos(), e.cos() * a.sin(), e.sin()]
    }

    /// Firing time of a column after the scan's start, seconds.
    pub fn column_time(&self, column: usize) -> f64 {
        column as f64 / (self.columns() as f64 * self.rate_hz)
    }

    /// The default drone mount, `B_T_S`, with the configured forward tilt.
    pub fn mount(&self) -> Isometry3<f64> {
        let base = Matrix3::from_columns(&[-Vector3::z(), Vector3::y(), Vector3::x()]);
        mount_with_tilt(base, self.tilt_deg)
    }
}

/// The flash LiDAR model.
#[derive(Clone, Debug, PartialEq)]
pub struct Flash {
    /// Image width and height, pixels.
    pub size: [usize; 2],
    /// Field of view (x, y), degrees.
    pub fov_deg: [f64; 2],
    /// Frame rate, Hz (global shutter).
    pub rate_hz: f64,
    /// Range noise σ = `noise[0] + noise[1] · range / 1000 m`, metres.
    pub noise: [f64; 2],
    /// Maximum range, metres.
    pub max_range: f64,
    /// Fraction of dead pixels (fixed for the sensor).
    pub dead_fraction: f64,
    /// Fraction of returns dropped at random each frame.
    pub drop_fraction: f64,
    /// Forward tilt of the boresight, degrees (0–15).
    pub tilt_deg: f64,
}

impl Default for Flash {
    /// The [`Sensor::FlashLunar`] profile's geometry and rate.
    fn default() -> Self {
        let profile = Sensor::FlashLunar;
        Flash::from_geometry(profile.geometry(), profile.frame_period_ns())
            .expect("the flash profile has a flash geometry")
    }
}

impl Flash {
    /// A flash LiDAR of `geometry`'s image size and field of view, a frame every
    /// `frame_period_ns`, with the lunar flash LiDAR's noise, range, dead and dropped pixels
    /// and no tilt. `None` for a spinning geometry, an empty image or a zero frame period.
    pub fn from_geometry(geometry: SensorGeometry, frame_period_ns: u64) -> Option<Flash> {
        let SensorGeometry::Flash {
            width,
            height,
            fov_deg,
        } = geometry
        else {
            return None;
        };
        if width == 0 || height == 0 || frame_period_ns == 0 {
            return None;
        }
        Some(Flash {
            size: [usize::from(width), usize::from(height)],
            fov_deg: fov_deg.map(f64::from),
            rate_hz: rate_hz(frame_period_ns),
            noise: [0.01, 0.05],
            max_range: 3000.0,
            dead_fraction: 0.001,
            drop_fraction: 0.005,
            tilt_deg: 0.0,
        })
    }

    /// Focal lengths (f_x, f_y), pixels.
    pub fn focal(&self) -> [f64; 2] {
        [
            0.5 * self.size[0] as f64 / (0.5 * self.fov_deg[0].to_radians()).tan(),
            0.5 * self.size[1] as f64 / (0.5 * self.fov_deg[1].to_radians()).tan(),
        ]
    }

    /// Unit direction of pixel (u, v) in the optical frame.
    pub fn direction(&self, u: usize, v: usize) -> [f64; 3] {
        let [fx, fy] = self.focal();
        let x = (u as f64 + 0.5 - 0.5 * self.size[0] as f64) / fx;
        let y = (v as f64 + 0.5 - 0.5 * self.size[1] as f64) / fy;
        let n = (x * x + y * y + 1.0).sqrt();
        [x / n, y / n, 1.0 / n]
    }

    /// Range noise σ at `range`, metres.
    pub fn sigma(&self, range: f64) -> f64 {
        self.noise[0] + self.noise[1] * range / 1000.0
    }

    /// The default lander mount, `B_T_S`, with the configured tilt.
    pub fn mount(&self) -> Isometry3<f64> {
        let base = Matrix3::from_columns(&[-Vector3::y(), -Vector3::x(), -Vector3::z()]);
        mount_with_tilt(base, self.tilt_deg)
    }
}

/// `B_T_S` from the untilted sensor axes in the body frame, pitched forward by `tilt_deg`
/// (a rotation about body y by −tilt moves the nadir direction towards +x).
fn mount_with_tilt(axes: Matrix3<f64>, tilt_deg: f64) -> Isometry3<f64> {
    let tilt = Rotation3::from_axis_angle(&Vector3::y_axis(), -tilt_deg.to_radians());
    let r = tilt * Rotation3::from_matrix_unchecked(axes);
    Isometry3::from_parts(
        Translation3::identity(),
        UnitQuaternion::from_rotation_matrix(&r),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bits(v: &[f64]) -> Vec<u64> {
        v.iter().map(|x| x.to_bits()).collect()
    }

    /// The profile-built sensors are bit for bit the ones the simulator had before they were
    /// built from the profiles (literals), so every simulated scan is unchanged.
    #[test]
    fn the_profile_built_sensors_are_the_old_literals_bit_for_bit() {
        let v = Vlp16::default();
        let old: Vec<f64> = (0..16).map(|i| -15.0 + 2.0 * i as f64).collect();
        assert_eq!(bits(&v.elevations_deg), bits(&old));
        assert_eq!(v.azimuth_step_deg.to_bits(), 0.2f64.to_bits());
        assert_eq!(v.rate_hz.to_bits(), 10.0f64.to_bits());
        assert_eq!(v.columns(), 1800);
        assert_eq!(
            bits(&[v.range_sigma, v.range_limits[0], v.range_limits[1]]),
            bits(&[0.03, 0.2, 100.0])
        );
        assert_eq!(
            bits(&[v.dropout, v.incidence_dropout, v.tilt_deg]),
            bits(&[0.02, 0.5, 0.0])
        );

        let f = Flash::default();
        assert_eq!(f.size, [128, 128]);
        assert_eq!(bits(&f.fov_deg), bits(&[20.0, 20.0]));
        assert_eq!(f.rate_hz.to_bits(), 2.0f64.to_bits());
        assert_eq!(bits(&f.noise), bits(&[0.01, 0.05]));
        assert_eq!(
            bits(&[f.max_range, f.dead_fraction, f.drop_fraction, f.tilt_deg]),
            bits(&[3000.0, 0.001, 0.005, 0.0])
        );
    }

    #[test]
    fn a_geometry_of_the_other_kind_or_a_zero_period_is_refused() {
        let flash = Sensor::FlashLunar;
        let spinning = Sensor::Vlp16Drone;
        assert_eq!(
            Vlp16::from_geometry(flash.geometry(), flash.frame_period_ns()),
            None
        );
        assert_eq!(
            Flash::from_geometry(spinning.geometry(), spinning.frame_period_ns()),
            None
        );
        assert_eq!(Vlp16::from_geometry(spinning.geometry(), 0), None);
        assert_eq!(Flash::from_geometry(flash.geometry(), 0), None);
    }
}
