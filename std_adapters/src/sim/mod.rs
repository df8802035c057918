//! The lunar-landing simulator.
