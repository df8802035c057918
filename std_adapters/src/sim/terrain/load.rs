//! Real DEMs from heightmap files: 8- or 16-bit grayscale PNG, or (Geo)TIFF with integer or
//! float samples. The caller gives the scale: metres per pixel, and metres per sample unit
//! (plus an offset). Image rows run north to south: the top row is the DEM's northern edge.
//! GeoTIFF georeferencing tags are not read; the raster is placed at `origin`.

use super::{Dem, DemError};
use std::path::Path;
use thiserror::Error;

/// How raw samples become a DEM.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct HeightmapScale {
    /// Ground sample distance, metres per pixel.
    pub metres_per_pixel: f64,
    /// Metres per sample unit.
    pub vertical_scale: f64,
    /// Metres added after scaling.
    pub vertical_offset: f64,
    /// Terrain-frame position of the south-west (bottom-left) pixel.
    pub origin: [f64; 2],
}

/// Why a heightmap could not be loaded.
#[derive(Debug, Error)]
pub enum LoadError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The cause.
        source: std::io::Error,
    },
    /// The PNG could not be decoded.
    #[error("{path}: {source}")]
    Png {
        /// The file.
        path: String,
        /// The cause.
        source: image::ImageError,
    },
    /// The TIFF could not be decoded.
    #[error("{path}: {source}")]
    Tiff {
        /// The file.
        path: String,
        /// The cause.
        source: tiff::TiffError,
    },
    /// The file is neither PNG nor TIFF, or holds colour or unsupported samples.
    #[error("{path}: {what}")]
    Unsupported {
        /// The file.
        path: String,
        /// What is wrong.
        what: String,
    },
    /// The samples do not make a DEM.
    #[error("{path}: {source}")]
    Dem {
        /// The file.
        path: String,
        /// The cause.
        source: DemError,
    },
}

/// Loads a heightmap (`.png`, `.tif`, `.tiff`) as a DEM.
pub fn load_heightmap(path: &Path, scale: HeightmapScale) -> Result<Dem, LoadError> {
    let name = path.display().to_string();
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let (w, h, samples) = match ext.as_str() {
        "png" => read_png(path, &name)?,
        "tif" | "tiff" => read_tiff(path, &name)?,
        _ => {
            return Err(LoadError::Unsupported {
                path: name,
                what: "expected a .png, .tif or .tiff heightmap".into(),
            })
        }
    };
    if !(scale.metres_per_pixel.is_finite()
        && scale.metres_per_pixel > 0.0
        && scale.vertical_scale.is_finite())
    {
        return Err(LoadError::Unsupported {
            path: name,
            what: "metres per pixel must be > 0 and scales finite".into(),
        });
    }
    // Flip rows: DEM row j = 0 is the southern edge.
    let mut heights = Vec::with_capacity(w * h);
    for j in 0..h {
        let row = h - 1 - j;
        for i in 0..w {
            let v = samples[row * w + i];
            heights.push((v * scale.vertical_scale + scale.vertical_offset) as f32);
        }
    }
    Dem::new(w, h, scale.metres_per_pixel, scale.origin, heights)
        .map_err(|source| LoadError::Dem { path: name, source })
}

fn read_png(path: &Path, name: &str) -> Result<(usize, usize, Vec<f64>), LoadError> {
    let img = image::open(path).map_err(|source| LoadError::Png {
        path: name.into(),
        source,
    })?;
    let (w, h) = (img.width() as usize, img.height() as usize);
    let samples = match img {
        image::DynamicImage::ImageLuma16(g) => g.into_raw().into_iter().map(f64::from).collect(),
        image::DynamicImage::ImageLuma8(g) => g.into_raw().into_iter().map(f64::from).collect(),
        other => {
            return Err(LoadError::Unsupported {
                path: name.into(),
                what: format!(
                    "a heightmap must be single-channel grayscale, this is {:?}",
                    other.color()
                ),
            })
        }
    };
    Ok((w, h, samples))
}

fn read_tiff(path: &Path, name: &str) -> Result<(usize, usize, Vec<f64>), LoadError> {
    let err = |source| LoadError::Tiff {
        path: name.into(),
        source,
    };
    let file = std::fs::File::open(path).map_err(|source| LoadError::Io {
        path: name.into(),
        source,
    })?;
    let mut decoder = tiff::decoder::Decoder::new(std::io::BufReader::new(file)).map_err(err)?;
    let (w, h) = decoder.dimensions().map_err(err)?;
    let (w, h) = (w as usize, h as usize);
    use tiff::decoder::DecodingResult as D;
    let samples: Vec<f64> = match decoder.read_image().map_err(err)? {
        D::U8(v) => v.into_iter().map(f64::from).collect(),
        D::U16(v) => v.into_iter().map(f64::from).collect(),
        D::U32(v) => v.into_iter().map(f64::from).collect(),
        D::I8(v) => v.into_iter().map(f64::from).collect(),
        D::I16(v) => v.into_iter().map(f64::from).collect(),
        D::I32(v) => v.into_iter().map(f64::from).collect(),
        D::F16(v) => v.into_iter().map(|x| x.to_f64()).collect(),
        D::F32(v) => v.into_iter().map(f64::from).collect(),
        D::F64(v) => v,
        D::U64(_) | D::I64(_) => {
            return Err(LoadError::Unsupported {
                path: name.into(),
                what: "64-bit integer samples".into(),
            })
        }
    };
    if samples.len() != w * h {
        return Err(LoadError::Unsupported {
            path: name.into(),
            what: format!(
                "{} samples for a {w} x {h} raster: only single-band heightmaps are read",
                samples.len()
            ),
        });
    }
    Ok((w, h, samples))
}
