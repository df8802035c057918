//! The frame images of a LiDAR scan: multi-plane depth projection (paper §3.4, eq. 4–6),
//! or the flash LiDAR's range, slope and elevation images (§3.1).
//!
//! * [`config`]: the window, q_f, the normalization, and the documented pixel rules;
//! * [`kernel`]: one scan → one stacked frame image I_k;
//! * [`rse`]: the `rse` modality, the flash LiDAR's range, slope and elevation images (§3.1);
//! * [`scale`]: the robust range scale of `RangeScaled`;
//! * [`projector`]: the ring of frame images and the pair I_{k-1,k}.

pub mod config;
pub mod kernel;
pub mod projector;
pub mod rse;
pub mod scale;

pub use config::{Modality, Normalization, ProjectionConfig, MAX_POINTS};
pub use kernel::FrameStats;
pub use projector::{FrameReport, PairView, Projector};
