//! Multi-plane depth projection of a LiDAR scan (paper §3.4, eq. 4–6).
//!
//! * [`config`]: the window, q_f, the normalization, and the documented pixel rules;
//! * [`kernel`]: one scan → one stacked frame image I_k;
//! * [`scale`]: the robust range scale of `RangeScaled`;
//! * [`projector`]: the ring of frame images and the pair I_{k-1,k}.

pub mod config;
pub mod kernel;
pub mod projector;
pub mod scale;

pub use config::{Normalization, ProjectionConfig, MAX_POINTS};
pub use kernel::FrameStats;
pub use projector::{FrameReport, PairView, Projector};
