//! The lunar-landing simulator: terrain, exact ray casting, the two sensors, trajectories
//! and scans, the scenario catalogue, and the dataset writer.
//!
//! The modules, each built only on the ones listed before it (no import circle):
//!
//! * [`trajectory`]: the [`Scenario`]s and their ground-truth [`Trajectory`]s;
//! * [`raycast`] and [`terrain`]: DEMs, their max-mip ray caster, and the generated terrains;
//! * [`sensor`]: the simulated VLP-16 and flash LiDAR, built from the sensor profiles'
//!   geometry ([`lidarpose_core::profile::Sensor::geometry`]);
//! * [`scan`]: one scan of a [`SimSensor`] over a terrain;
//! * [`scenario`]: the catalogue, which sensor, terrain and trajectory each scenario flies;
//! * [`descent`]: a scenario's scans in order, in memory;
//! * [`sequence`]: one sequence written to disk (KITTI, TUM, MCAP, training tensors);
//! * [`dataset`]: the split training dataset of many sequences;
//! * [`render`]: pictures of terrains and scans.

pub mod dataset;
pub mod descent;
pub mod raycast;
pub mod render;
pub mod scan;
pub mod scenario;
pub mod sensor;
pub mod sequence;
pub mod terrain;
pub mod trajectory;

pub use descent::{Descent, Frame, Frames};
pub use raycast::{Ray, Surface};
pub use scan::{FlashImages, Scan, ScanPoint, SimSensor, Simulator};
pub use sensor::{Flash, Vlp16};
pub use terrain::{LunarConfig, MockupConfig, RoomConfig, Terrain};
pub use trajectory::{Scenario, Trajectory};
