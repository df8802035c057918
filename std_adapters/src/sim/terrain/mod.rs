//! Terrain: DEMs, nested multi-resolution terrain, the lunar and mock-up generators (with the
//! optional flight room around the mock-up), and loading real heightmaps.

pub mod craters;
pub mod dem;
pub mod load;
pub mod lunar;
pub mod mockup;
pub mod nested;
pub mod room;
pub mod roughness;

pub use dem::{Dem, DemError};
pub use load::{load_heightmap, HeightmapScale, LoadError};
pub use lunar::LunarConfig;
pub use mockup::MockupConfig;
pub use nested::Terrain;
pub use room::RoomConfig;
