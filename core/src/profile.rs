//! Sensor profiles: the one place that says, for each supported sensor, which model it flies,
//! how the engine is configured (projection, refinement, frame period) and what the sensor's
//! geometry is. Everything else (the C ABI, the simulator, replay, verification, the CLI)
//! asks the profile; adding a sensor means adding a variant here.
//!
//! [`Sensor`] is the C enum `lidarpose_sensor` (`#[repr(u32)]`, the same values). The
//! simulator's sensors are built from [`Sensor::geometry`], and the refinement's grid from the
//! same geometry ([`SensorGeometry::grid`]), so the two cannot disagree.
//!
//! The settings were chosen on the validation split; what they measure is in
//! models/MODEL_CARD.md, and why, study by study, in models/train/results/.

use crate::align::{AlignConfig, AlignInput, Level};
use crate::projection::{Modality, Normalization, ProjectionConfig};
use crate::refine::grid::SensorGrid;
use crate::refine::{BackEnd, RefineConfig};

/// The sensor profile: the sensor, the models trained for it and the engine's configuration.
#[repr(u32)]
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum Sensor {
    /// Flash LiDAR, lunar descent (models/flight.onnx): range-scaled 64 × 64 planes, 2 Hz.
    FlashLunar = 0,
    /// Velodyne VLP-16, drone (models/flight_drone.onnx): metric 128 × 32 planes, 10 Hz.
    Vlp16Drone = 1,
    /// Velodyne HDL-32E replay (for example KITTI): the drone models and projection, with the
    /// refinement on the HDL-32E's 32 × 2170 grid, 10 Hz.
    Hdl32e = 2,
}

/// A sensor's geometry: what the simulator fires and what the refinement's grid inverts.
#[derive(Copy, Clone, Debug, PartialEq)]
#[cfg_attr(feature = "defmt", derive(defmt::Format))]
pub enum SensorGeometry {
    /// A flash LiDAR (pinhole, principal point at the image centre), camera optical frame.
    Flash {
        /// Columns.
        width: u16,
        /// Rows.
        height: u16,
        /// Full field of view (x, y), degrees.
        fov_deg: [f32; 2],
    },
    /// A spinning LiDAR with uniformly spaced rings and columns, Velodyne's frame.
    Spinning {
        /// Rings (rows).
        rings: u16,
        /// Columns per revolution.
        columns: u16,
        /// Elevation of ring 0, degrees.
        first_elevation_deg: f32,
        /// Elevation step between rings, degrees.
        elevation_step_deg: f32,
    },
}

impl SensorGeometry {
    /// The refinement's grid of this geometry (focal lengths `(W/2) / tan(fov_x/2)`,
    /// `(H/2) / tan(fov_y/2)` for a flash LiDAR).
    pub fn grid(&self) -> SensorGrid {
        match *self {
            SensorGeometry::Flash {
                width,
                height,
                fov_deg,
            } => {
                let focal =
                    |side: u16, fov: f32| 0.5 * side as f32 / libm::tanf((0.5 * fov).to_radians());
                SensorGrid::Pinhole {
                    width,
                    height,
                    focal: [focal(width, fov_deg[0]), focal(height, fov_deg[1])],
                }
            }
            SensorGeometry::Spinning {
                rings,
                columns,
                first_elevation_deg,
                elevation_step_deg,
            } => SensorGrid::Spinning {
                rings,
                columns,
                first_elevation_deg,
                elevation_step_deg,
            },
        }
    }
}

impl Sensor {
    /// Every profile, in code order (a function, not an associated constant, so that the C
    /// header does not carry it).
    pub const fn all() -> [Sensor; 3] {
        [Sensor::FlashLunar, Sensor::Vlp16Drone, Sensor::Hdl32e]
    }

    /// The C value (`lidarpose_sensor`).
    pub const fn code(self) -> u32 {
        self as u32
    }

    /// The profile with this C value, if any.
    pub fn from_code(code: u32) -> Option<Sensor> {
        Sensor::all().iter().copied().find(|s| s.code() == code)
    }

    /// A short name for command lines and reports.
    pub const fn name(self) -> &'static str {
        match self {
            Sensor::FlashLunar => "flash-lunar",
            Sensor::Vlp16Drone => "vlp16-drone",
            Sensor::Hdl32e => "hdl32e",
        }
    }

    /// The profile named `name` ([`Sensor::name`]), if any.
    pub fn from_name(name: &str) -> Option<Sensor> {
        Sensor::all().iter().copied().find(|s| s.name() == name)
    }

    /// The shipped flight model (CNN-LSTM), a file name under models/.
    pub const fn model_file(self) -> &'static str {
        match self {
            Sensor::FlashLunar => "flight.onnx",
            Sensor::Vlp16Drone | Sensor::Hdl32e => "flight_drone.onnx",
        }
    }

    /// The CNN-only model (the paper's Table 5 comparison), a file name under models/.
    pub const fn cnn_only_model_file(self) -> &'static str {
        match self {
            Sensor::FlashLunar => "cnn_only.onnx",
            Sensor::Vlp16Drone | Sensor::Hdl32e => "cnn_only_drone.onnx",
        }
    }

    /// The shipped flight model of the `rse` modality (issue #21; [`Sensor::rse_projection`]),
    /// a file name under models/, for the profiles that have it.
    pub const fn rse_model_file(self) -> Option<&'static str> {
        match self {
            Sensor::FlashLunar => Some("flight_rse.onnx"),
            Sensor::Vlp16Drone | Sensor::Hdl32e => None,
        }
    }

    /// The sensor's geometry.
    pub const fn geometry(self) -> SensorGeometry {
        match self {
            // The simulator's flash LiDAR: 128 × 128 pixels over 20° × 20°.
            Sensor::FlashLunar => SensorGeometry::Flash {
                width: 128,
                height: 128,
                fov_deg: [20.0, 20.0],
            },
            // 16 rings from −15° in 2° steps, 1800 columns (0.2° at 10 Hz).
            Sensor::Vlp16Drone => SensorGeometry::Spinning {
                rings: 16,
                columns: 1800,
                first_elevation_deg: -15.0,
                elevation_step_deg: 2.0,
            },
            // 32 rings from −30.67° in 1.333° steps (to +10.67°), 2170 columns (0.166°, its
            // firing interval at 10 Hz).
            Sensor::Hdl32e => SensorGeometry::Spinning {
                rings: 32,
                columns: 2170,
                first_elevation_deg: -30.67,
                elevation_step_deg: 41.34 / 31.0,
            },
        }
    }

    /// The refinement's grid ([`SensorGeometry::grid`] of [`Sensor::geometry`]).
    pub fn grid(self) -> SensorGrid {
        self.geometry().grid()
    }

    /// The nominal frame period, ns.
    pub const fn frame_period_ns(self) -> u64 {
        match self {
            Sensor::FlashLunar => 500_000_000,
            Sensor::Vlp16Drone | Sensor::Hdl32e => 100_000_000,
        }
    }

    /// The projection the profile's models were trained with (their metadata must match).
    ///
    /// * Flash, lunar: range-scaled square 64 × 64 planes around range 1 along the boresight
    ///   (optical z), q_f = 180 so that the ±10° field of view fills both axes of the
    ///   boresight plane, depth continuous, scale hysteresis 5 %.
    /// * VLP-16 and HDL-32E: metric at q_f = 20 on the paper's 128 × 32 planes, the window
    ///   over the ground below (Velodyne x points down in the drone mount), depth continuous
    ///   (the frame-to-frame descent is under one 5 cm cell).
    pub fn projection(self) -> ProjectionConfig {
        match self {
            Sensor::FlashLunar => ProjectionConfig {
                plane_h: 64,
                plane_w: 64,
                depth_cells: 64,
                q_f: 180.0,
                centre: [0.0, 0.0, 1.0],
                normalization: Normalization::RangeScaled { hysteresis: 0.05 },
                quantize_depth: false,
                ..ProjectionConfig::default()
            },
            Sensor::Vlp16Drone | Sensor::Hdl32e => ProjectionConfig {
                centre: [1.4, 0.0, 0.0],
                quantize_depth: false,
                ..ProjectionConfig::default()
            },
        }
    }

    /// The alignment of the `rse` modality for the planes of `projection` (issue #21): the
    /// profile's pyramid on the range image (plane 0), turned into the boresight depth
    /// first ([`AlignInput::OrthographicDepth`]). `None` for a projection that is not `rse`.
    pub fn rse_alignment(self, projection: &ProjectionConfig) -> Option<AlignConfig> {
        let Modality::Rse { sensor } = projection.modality else {
            return None;
        };
        Some(AlignConfig {
            plane: 0,
            plane_h: projection.plane_h,
            plane_w: projection.plane_w,
            input: AlignInput::OrthographicDepth { sensor },
            ..self.alignment()
        })
    }

    /// The `rse` modality's projection (issue #21; [`crate::projection::rse`]): the flash
    /// LiDAR's range, slope and elevation images on its own 128 × 128 grid, binned 2 × 2 to
    /// the flight networks' 64 × 64 planes and range-scaled as the depth flash projection
    /// (the same hysteresis; its window fields are kept, and do not enter the images). The
    /// paper's 768 × 64 pair input (`paper-rse`) is this with 128 × 64 planes. `None` for the
    /// spinning LiDARs: the paper's modality is the flash LiDAR's.
    pub fn rse_projection(self) -> Option<ProjectionConfig> {
        match self {
            Sensor::FlashLunar => Some(ProjectionConfig {
                modality: Modality::Rse {
                    sensor: self.grid(),
                },
                ..self.projection()
            }),
            Sensor::Vlp16Drone | Sensor::Hdl32e => None,
        }
    }

    /// The shipped direct alignment ([`crate::align`]; the flight models' `align` input,
    /// model contract 2): the boresight plane of the projection's window (XY for the flash,
    /// YZ for the Velodynes, whose window centre is on +x) and the pyramid the network was
    /// trained with. The drone's stops at 2 × 2-pixel cells, which bridge the gaps between
    /// the VLP-16's rings on its boresight plane.
    pub fn alignment(self) -> AlignConfig {
        let p = self.projection();
        let (plane, levels): (usize, &[(usize, usize)]) = match self {
            Sensor::FlashLunar => (0, &[(4, 1), (2, 1), (1, 2)]),
            Sensor::Vlp16Drone | Sensor::Hdl32e => (2, &[(4, 1), (2, 2)]),
        };
        AlignConfig {
            plane,
            plane_h: p.plane_h,
            plane_w: p.plane_w,
            levels: levels
                .iter()
                .map(|&(cell, steps)| Level { cell, steps })
                .collect(),
            input: AlignInput::Plane,
        }
    }

    /// The shipped refinement: Gauss–Newton iterations and the stride over the grid cells.
    /// The flash's (4, 6) matched (6, 6) on the lunar validation split in issue #18, but with
    /// a rotation prior 1° off it let a wrong prior-seeded fit win on one frame of 12
    /// (4.6 m; `verification/tests/refinement.rs`), so (6, 6) stays. The drone takes (4, 6)
    /// (issue #18, third session): with its solution remapping, 4 iterations tied with 6 on
    /// its validation split (10.43 / 9.05 % against 10.45 / 9.09 % mean / median T_error) and
    /// on the 40-descent selection campaign (9.55 / 9.19 against 9.53 / 9.15), at two
    /// settled passes fewer (models/train/results/drone-remapping-and-local-map.md).
    pub const fn refine_iterations_stride(self) -> (u8, u16) {
        match self {
            Sensor::FlashLunar => (6, 6),
            Sensor::Vlp16Drone => (4, 6),
            Sensor::Hdl32e => (16, 2),
        }
    }

    /// Whether the refinement deskews the sweeps ([`crate::refine::deskew`], with the
    /// network's pose of the pair as the velocity). No profile does, chosen on validation
    /// data (issue #19): on the drone's validation split deskew took the CNN-LSTM +
    /// refinement from 12.07 % to 10.43 % mean T_error, but on a 40-descent selection campaign
    /// on terrains no other figure uses (`lidarpose-verify campaign --scenario drone-mockup
    /// --runs 40 --seed 500 [--refine-deskew false]`) from 10.24 % to 10.94 % (median 9.97 to
    /// 10.04): a tie over the 58 descents, so the cheaper setting stays. At the drone's slow,
    /// smooth motion consecutive sweeps are smeared alike, and the network's velocity is
    /// noisy; with the previous final estimate as the velocity instead, the validation
    /// mean was 26.3 %. The flash has a global shutter.
    pub const fn deskew(self) -> bool {
        false
    }

    /// The refinement's solution remapping ([`RefineConfig::remap_eigenvalue`]): each
    /// Gauss–Newton step keeps only the directions of normalized eigenvalue ≥ this, and the
    /// network's pose stands along the others (their axes are then weak in the health word).
    ///
    /// * The drone takes 0.1, chosen on its validation split (CNN-LSTM + refinement mean /
    ///   median T_error, `lidarpose-verify report --scenario drone-mockup --split val
    ///   [--refine-remap R]`): 12.07 / 11.44 % at 0 (the full step), 10.91 / 9.89 at 0.02,
    ///   10.57 / 9.35 at 0.05, 10.45 / 9.09 at 0.1 and at 0.2, 10.56 / 9.06 at 0.3; the
    ///   network alone 10.85 / 9.48. Seeded with the truth, the full step walks 13 mm and
    ///   0.33° per frame off it along the track (Velodyne z) and about x; at 0.1 it stays
    ///   within 0.06 mm and 0.001° there (the minimum of the pair's cost is not at the truth
    ///   along those axes, and the Hessian shows them as its weakest).
    /// * The flash and the HDL-32E take 0 (the full step): the lunar figures are unchanged,
    ///   and there are no HDL-32E sequences to choose on.
    pub const fn remap_eigenvalue(self) -> f32 {
        match self {
            Sensor::Vlp16Drone => 0.1,
            Sensor::FlashLunar | Sensor::Hdl32e => 0.0,
        }
    }

    /// What the refinement registers against ([`BackEnd`]): the older scan, for every
    /// profile. The drone's local map ([`crate::refine::DEFAULT_LOCAL_MAP`]) lost on its
    /// validation split (mean / median T_error, `--refine-back-end map|both`: the map alone
    /// 18.87 / 19.14 %, 13.22 / 10.68 with remapping at 0.1, the pair then the map 13.04 /
    /// 10.41, against 10.45 / 9.09 for the pair with remapping), at over twice the
    /// refinement's time. The VLP-16's 3 cm range noise is five times a frame's motion:
    /// the map's nearest points and voxel normals are noisier than the pair's grid normals
    /// (models/train/results/drone-remapping-and-local-map.md).
    pub const fn back_end(self) -> BackEnd {
        BackEnd::FrameToFrame
    }

    /// The shipped refinement on the profile's grid ([`Sensor::refine_iterations_stride`],
    /// [`Sensor::deskew`], [`Sensor::remap_eigenvalue`], [`Sensor::back_end`]).
    pub fn refine(self) -> RefineConfig {
        let (iterations, stride) = self.refine_iterations_stride();
        RefineConfig {
            deskew: self.deskew(),
            remap_eigenvalue: self.remap_eigenvalue(),
            back_end: self.back_end(),
            ..RefineConfig::projective(self.grid(), iterations, stride)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_round_trip_and_names_are_unique() {
        for (i, s) in Sensor::all().iter().enumerate() {
            assert_eq!(s.code() as usize, i);
            assert_eq!(Sensor::from_code(s.code()), Some(*s));
            assert_eq!(Sensor::from_name(s.name()), Some(*s));
        }
        assert_eq!(Sensor::from_code(Sensor::all().len() as u32), None);
        assert_eq!(Sensor::from_name("kinect"), None);
    }

    #[test]
    fn every_profile_is_valid() {
        for s in Sensor::all() {
            assert!(s.projection().validate().is_ok(), "{s:?}");
            if let Some(p) = s.rse_projection() {
                assert!(p.validate().is_ok(), "{s:?}");
            }
            assert!(s.grid().is_valid(), "{s:?}");
            assert!(s.refine().validate().is_ok(), "{s:?}");
            assert!(s.frame_period_ns() > 0);
        }
    }

    #[test]
    fn flash_focal_is_half_width_over_tan_half_fov() {
        let focal = match Sensor::FlashLunar.grid() {
            SensorGrid::Pinhole { focal, .. } => Some(focal),
            SensorGrid::Spinning { .. } => None,
        };
        let want = 64.0 / libm::tanf(10.0f32.to_radians());
        assert_eq!(focal, Some([want, want]));
    }
}
