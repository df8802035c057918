//! The engine configurations of a sensor profile ([`Sensor::engine_config`],
//! [`Sensor::engine_config_for`]). Here, not in `profile`, so that the profile is a leaf over
//! the projection, the alignment and the refinement: the engine depends on it, not the
//! other way round.

use std::path::Path;

use super::{declared_input, EngineConfig, InitError};
use crate::error::Error;
use crate::profile::Sensor;
use crate::projection::ProjectionConfig;

impl Sensor {
    /// The engine's configuration: projection, frame period and refinement as shipped.
    pub fn engine_config(self) -> EngineConfig {
        EngineConfig {
            frame_period_ns: self.frame_period_ns(),
            refine: self.refine(),
            ..EngineConfig::new(self.projection())
        }
    }

    /// The engine configuration for the model file at `path`: [`Sensor::engine_config`],
    /// with [`Sensor::rse_projection`] where the model declares the `rse` modality
    /// ([`declared_input`]), on the planes it declares where they bin the flash grid (the
    /// `paper-rse` preset's 128 × 64 images; the flight model's are the profile's 64 × 64).
    /// A depth model and an RSE model then load through the same call; an `rse` model on a
    /// profile without that projection is refused (`ModalityMismatch`, naming both). Every
    /// other field is then checked at init as for any model.
    pub fn engine_config_for(self, path: impl AsRef<Path>) -> Result<EngineConfig, InitError> {
        let mut cfg = self.engine_config();
        let declared = declared_input(path)?;
        if declared.modality == "rse" {
            let mut rse = self.rse_projection().ok_or_else(|| InitError {
                code: Error::ModalityMismatch,
                detail: std::format!(
                    "the model's modality (lidarpose.modality) is rse, and the {} profile has depth only",
                    self.name()
                ),
            })?;
            if let Some((plane_h, plane_w)) = declared.planes {
                let sized = ProjectionConfig {
                    plane_h,
                    plane_w,
                    ..rse
                };
                if sized.validate().is_ok() {
                    rse = sized;
                }
            }
            cfg.projection = rse;
        }
        Ok(cfg)
    }
}
