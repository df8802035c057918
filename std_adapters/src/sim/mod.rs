//! The lunar-landing simulator: terrain, exact ray casting, the two sensors, trajectories
//! and scans.

pub mod dataset;
pub mod descent;
pub mod raycast;
pub mod render;
pub mod scan;
pub mod sensor;
pub mod sequence;
pub mod terrain;
pub mod trajectory;

pub use descent::{Descent, Frame, Frames};
pub use raycast::{Ray, Surface};
pub use scan::{FlashImages, Scan, ScanPoint, Sensor, Simulator};
pub use sensor::{Flash, Vlp16};
pub use terrain::{ArenaConfig, LunarConfig, MockupConfig, Terrain};
pub use trajectory::{Scenario, Trajectory};
