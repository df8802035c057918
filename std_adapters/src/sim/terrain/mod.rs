//! Terrain: DEMs, the lunar generator, and loading real heightmaps.

pub mod dem;

pub use dem::{Dem, DemError};
