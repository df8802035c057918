//! The lunar-landing simulator.

pub mod raycast;
pub mod terrain;

pub use raycast::{Ray, Surface};
