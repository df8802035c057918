//! PNG pictures of terrains and scans, made with the simulator's own code: shaded relief of
//! a DEM, the three PANGU-style images of a flash frame, and a plan view of a scan.
//!
//! Conventions: north (terrain +y) is up and east (+x) is right in every plan picture;
//! colour scales are stretched between the 1st and 99th percentiles of the values shown, so
//! that a few outliers do not flatten them.

use super::scan::{FlashImages, Scan, SimSensor, Simulator};
use super::sensor::{Flash, Vlp16};
use super::terrain::{Dem, LunarConfig, MockupConfig};
use super::trajectory::{Scenario, Trajectory};
use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::error::{ParameterError, ParameterErrorKind};
use image::{GrayImage, ImageBuffer, ImageError, ImageResult, Luma, PixelWithColorType, RgbImage};
use nalgebra::Point3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Why the README pictures could not be made.
#[derive(Debug, Error)]
pub enum RenderError {
    /// Encoding or writing a PNG failed.
    #[error(transparent)]
    Image(#[from] ImageError),
    /// Creating the output folder failed.
    #[error("creating {path}: {source}")]
    Io {
        /// The folder.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A terrain generator gave no terrain.
    #[error("the {0} terrain could not be generated")]
    Terrain(&'static str),
}

/// Viridis (matplotlib), sampled at nine evenly spaced points.
const VIRIDIS: [[u8; 3]; 9] = [
    [68, 1, 84],
    [71, 45, 123],
    [59, 82, 139],
    [44, 114, 142],
    [33, 145, 140],
    [40, 174, 128],
    [94, 201, 98],
    [173, 220, 48],
    [253, 231, 37],
];

/// Viridis at `t` ∈ [0, 1] (clamped; NaN reads as 0), linearly interpolated.
fn viridis(t: f64) -> [u8; 3] {
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    let x = t * (VIRIDIS.len() - 1) as f64;
    let k = (x.floor() as usize).min(VIRIDIS.len() - 2);
    let f = x - k as f64;
    let (a, b) = (VIRIDIS[k], VIRIDIS[k + 1]);
    [0, 1, 2].map(|c| (a[c] as f64 + f * (b[c] as f64 - a[c] as f64)).round() as u8)
}

/// Turbo (Google), by its published polynomial fit, at `t` ∈ [0, 1] (clamped).
fn turbo(t: f64) -> [u8; 3] {
    let t = if t.is_nan() { 0.0 } else { t.clamp(0.0, 1.0) };
    let poly = |c: [f64; 6]| c.iter().rev().fold(0.0, |acc, k| acc * t + k);
    let r = poly([
        0.135_721_38,
        4.615_392_6,
        -42.660_322_58,
        132.131_082_34,
        -152.942_393_96,
        59.286_379_43,
    ]);
    let g = poly([
        0.091_402_61,
        2.194_188_39,
        4.842_966_58,
        -14.185_033_33,
        4.277_298_57,
        2.829_566_04,
    ]);
    let b = poly([
        0.106_673_3,
        12.641_946_08,
        -60.582_048_36,
        110.362_767_71,
        -89.903_109_12,
        27.348_249_73,
    ]);
    [r, g, b].map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
}

/// The `lo` and `hi` quantiles of the finite values (`None` if there are none).
fn quantiles(values: impl Iterator<Item = f64>, lo: f64, hi: f64) -> Option<(f64, f64)> {
    let mut v: Vec<f64> = values.filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
    Some((at(lo), at(hi)))
}

/// `(v − lo) / (hi − lo)`, 0.5 where the range is empty.
fn normalize(v: f64, (lo, hi): (f64, f64)) -> f64 {
    if hi > lo {
        ((v - lo) / (hi - lo)).clamp(0.0, 1.0)
    } else {
        0.5
    }
}

/// Writes `img` as a PNG, compressed hard (the pictures live in the repository).
fn save_png<P: PixelWithColorType<Subpixel = u8>>(
    img: &ImageBuffer<P, Vec<u8>>,
    path: &Path,
) -> ImageResult<()> {
    let file = File::create(path).map_err(ImageError::IoError)?;
    let encoder = PngEncoder::new_with_quality(
        BufWriter::new(file),
        CompressionType::Best,
        FilterType::Adaptive,
    );
    img.write_with_encoder(encoder)
}

/// Unit vector towards the sun: north-west (azimuth 315°), 45° above the horizon.
const SUN: [f64; 3] = [-0.5, 0.5, std::f64::consts::FRAC_1_SQRT_2];

/// Lambertian shade of the sample (i, j) of `dem` (central differences, one-sided at the
/// edges), in [0, 1].
fn shade(dem: &Dem, i: usize, j: usize) -> f64 {
    let (nx, ny, h) = (dem.nx(), dem.ny(), dem.spacing());
    let z = dem.heights();
    let at = |i: usize, j: usize| z[j * nx + i] as f64;
    let (i0, i1) = (i.saturating_sub(1), (i + 1).min(nx - 1));
    let (j0, j1) = (j.saturating_sub(1), (j + 1).min(ny - 1));
    let dzdx = (at(i1, j) - at(i0, j)) / ((i1 - i0) as f64 * h);
    let dzdy = (at(i, j1) - at(i, j0)) / ((j1 - j0) as f64 * h);
    // n = (−dz/dx, −dz/dy, 1) / |·|.
    let n = (dzdx * dzdx + dzdy * dzdy + 1.0).sqrt();
    ((-dzdx * SUN[0] - dzdy * SUN[1] + SUN[2]) / n).max(0.0)
}

/// Writes a grayscale shaded-relief picture of `dem` to `path`: lit from the north-west at
/// 45° (Lambertian, no cast shadows), north up, contrast stretched between the 1st and 99th
/// percentiles of the shade (unless they are within 5 % of each other: nearly flat ground
/// keeps its absolute shade). Each pixel averages the shade of a `f × f`
/// block of samples, with `f` the smallest integer that brings the longer side to at most
/// `max_side` pixels (`f = 1`: one pixel per sample), so that relief finer than a pixel
/// still shows as texture.
pub fn hillshade(dem: &Dem, path: &Path, max_side: usize) -> ImageResult<()> {
    let (nx, ny) = (dem.nx(), dem.ny());
    let f = nx.max(ny).div_ceil(max_side.max(1)).max(1);
    let (w, h) = (nx.div_ceil(f), ny.div_ceil(f));
    let mut light = vec![0.0f64; w * h];
    let mut count = vec![0u32; w * h];
    for j in 0..ny {
        // Image row 0 is the northern edge (largest y).
        let row = (ny - 1 - j) / f;
        for i in 0..nx {
            let k = row * w + i / f;
            light[k] += shade(dem, i, j);
            count[k] += 1;
        }
    }
    for (l, c) in light.iter_mut().zip(&count) {
        *l /= *c as f64;
    }
    // Contrast: the 1st–99th percentile of the shade spans 6 %–100 % of full scale (the low
    // end leaves slopes facing away from the sun dark, not black).
    let (lo, hi) = quantiles(light.iter().copied(), 0.01, 0.99).unwrap_or((0.0, 1.0));
    let (lo, hi) = if hi - lo > 0.05 { (lo, hi) } else { (0.0, 1.0) };
    let img = GrayImage::from_fn(w as u32, h as u32, |x, y| {
        let v = normalize(light[y as usize * w + x as usize], (lo, hi));
        Luma([(255.0 * (0.06 + 0.94 * v)).round() as u8])
    });
    save_png(&img, path)
}

/// Upscale factor of each flash image.
const FLASH_SCALE: usize = 3;
/// Gap between the flash images, pixels (after upscaling).
const FLASH_GAP: usize = 6;

/// Writes the three PANGU-style images of a flash frame side by side to `path`: range,
/// slope angle and elevation angle, left to right, each colour-mapped with viridis over its
/// own 1st–99th percentile range, upscaled ×3 (nearest neighbour), no-return pixels black,
/// separated by dark grey gaps. Image row 0 is the sensor's top row.
pub fn flash_images(images: &FlashImages, path: &Path) -> ImageResult<()> {
    let [w, h] = images.size;
    let channels = [&images.range, &images.slope_deg, &images.elevation_deg];
    if w == 0 || h == 0 || channels.iter().any(|c| c.len() != w * h) {
        return Err(ImageError::Parameter(ParameterError::from_kind(
            ParameterErrorKind::DimensionMismatch,
        )));
    }
    let (sw, sh) = (w * FLASH_SCALE, h * FLASH_SCALE);
    let total_w = 3 * sw + 2 * FLASH_GAP;
    let mut img = RgbImage::from_pixel(total_w as u32, sh as u32, image::Rgb([48, 48, 48]));
    for (n, values) in channels.into_iter().enumerate() {
        let range = quantiles(values.iter().map(|&v| v as f64), 0.01, 0.99).unwrap_or((0.0, 0.0));
        let x0 = n * (sw + FLASH_GAP);
        for y in 0..sh {
            for x in 0..sw {
                let v = values[(y / FLASH_SCALE) * w + x / FLASH_SCALE];
                let rgb = if v.is_finite() {
                    viridis(normalize(v as f64, range))
                } else {
                    [0, 0, 0]
                };
                img.put_pixel((x0 + x) as u32, y as u32, image::Rgb(rgb));
            }
        }
    }
    save_png(&img, path)
}

/// Writes a `size × size` plan view of `scan` to `path`: every point, moved into the terrain
/// frame with `scan.pose` (the pose at the stamp: motion during the sweep is ignored), seen
/// from above (north up), coloured by terrain-frame height (turbo from 5 %, 1st–99th percentile), on
/// black, lowest drawn first. The view spans the points' 1st–99th percentile extent (and
/// the sensor, marked by a white cross) with a 5 % margin, the same scale on both axes.
pub fn scan_plan_view(scan: &Scan, path: &Path, size: usize) -> ImageResult<()> {
    let size = size.max(1);
    let mut pts: Vec<[f64; 3]> = scan
        .points
        .iter()
        .map(|p| {
            let q = scan.pose * Point3::new(p.xyz[0] as f64, p.xyz[1] as f64, p.xyz[2] as f64);
            [q.x, q.y, q.z]
        })
        .filter(|p| p.iter().all(|v| v.is_finite()))
        .collect();
    let sensor = scan.pose.translation.vector;
    let extent = |a: usize, s: f64| {
        let (lo, hi) = quantiles(pts.iter().map(|p| p[a]), 0.01, 0.99).unwrap_or((s, s));
        (lo.min(s), hi.max(s))
    };
    let ((x0, x1), (y0, y1)) = (extent(0, sensor.x), extent(1, sensor.y));
    let span = (x1 - x0).max(y1 - y0).max(1e-6);
    let scale = 0.9 * size as f64 / span;
    let (cx, cy) = (0.5 * (x0 + x1), 0.5 * (y0 + y1));
    let to_px = |x: f64, y: f64| {
        let (u, v) = (
            0.5 * size as f64 + (x - cx) * scale,
            0.5 * size as f64 - (y - cy) * scale,
        );
        (u.floor() as i64, v.floor() as i64)
    };
    let z_range = quantiles(pts.iter().map(|p| p[2]), 0.01, 0.99).unwrap_or((0.0, 0.0));
    pts.sort_by(|a, b| a[2].total_cmp(&b[2]));
    let mut img = RgbImage::new(size as u32, size as u32);
    let mut plot = |u: i64, v: i64, rgb: [u8; 3]| {
        if u >= 0 && v >= 0 && (u as usize) < size && (v as usize) < size {
            img.put_pixel(u as u32, v as u32, image::Rgb(rgb));
        }
    };
    // Dots of (2r + 1)² pixels, r growing with the picture.
    let r = (size / 600) as i64;
    for p in &pts {
        let (u, v) = to_px(p[0], p[1]);
        // Turbo's first 5 % is near black: start above it, to stand out on the background.
        let rgb = turbo(0.05 + 0.95 * normalize(p[2], z_range));
        for dv in -r..=r {
            for du in -r..=r {
                plot(u + du, v + dv, rgb);
            }
        }
    }
    let (u, v) = to_px(sensor.x, sensor.y);
    let arm = (size / 80).max(2) as i64;
    for d in -arm..=arm {
        plot(u + d, v, [255, 255, 255]);
        plot(u, v + d, [255, 255, 255]);
    }
    save_png(&img, path)
}

/// Writes the README's pictures into `dir` (created if missing) and returns their paths:
///
/// * `terrain_lunar.png`, `terrain_lunar_site.png`: shaded relief of the base (6 km at 2 m)
///   and the finest (64 m at 3.125 cm) level of the default lunar terrain of seed 1;
/// * `terrain_mockup.png`: the mock-up level of the default mock-up of seed 1;
/// * `scan_flash.png`: the range, slope and elevation images of the default flash LiDAR at
///   60 % of the lunar descent of seed 1, noise on;
/// * `scan_vlp16.png`: a plan view of the default VLP-16 scan at mid-flight of the drone
///   trajectory of seed 1 over that mock-up, noise on.
pub fn readme_pictures(dir: &Path) -> Result<Vec<PathBuf>, RenderError> {
    std::fs::create_dir_all(dir).map_err(|source| RenderError::Io {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut written = Vec::new();
    let mut out = |name: &str| {
        let p = dir.join(name);
        written.push(p.clone());
        p
    };

    let lunar = LunarConfig::default()
        .generate(1)
        .ok_or(RenderError::Terrain("lunar"))?;
    let levels = lunar.levels();
    hillshade(levels[0].dem(), &out("terrain_lunar.png"), 512)?;
    if let Some(site) = levels.last() {
        hillshade(site.dem(), &out("terrain_lunar_site.png"), 512)?;
    }

    let descent = Trajectory::random(Scenario::LunarDescent, 1);
    let flash = SimSensor::Flash(Flash::default());
    let sim = Simulator::new(&lunar, flash.clone(), flash.mount(), true, 1);
    let scan = sim.scan(
        &descent,
        0.6 * descent.duration(),
        &mut ChaCha8Rng::seed_from_u64(1),
    );
    if let Some(images) = &scan.images {
        flash_images(images, &out("scan_flash.png"))?;
    }
    drop(lunar);

    let mockup = MockupConfig::default()
        .generate(1)
        .ok_or(RenderError::Terrain("mock-up"))?;
    let slab = mockup
        .levels()
        .get(1)
        .ok_or(RenderError::Terrain("mock-up"))?;
    hillshade(slab.dem(), &out("terrain_mockup.png"), 640)?;

    let flight = Trajectory::random(Scenario::DroneMockup, 1);
    let vlp16 = SimSensor::Vlp16(Vlp16::default());
    let sim = Simulator::new(&mockup, vlp16.clone(), vlp16.mount(), true, 1);
    let scan = sim.scan(
        &flight,
        0.5 * flight.duration(),
        &mut ChaCha8Rng::seed_from_u64(1),
    );
    scan_plan_view(&scan, &out("scan_vlp16.png"), 640)?;
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::scan::ScanPoint;
    use nalgebra::{Isometry3, Vector3};
    use std::collections::HashSet;

    /// A fresh, empty folder under the system temp dir.
    fn temp_dir(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("lidarpose-render-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("temp dir");
        dir
    }

    /// Decodes `path`: its dimensions and number of distinct pixel values.
    fn decode(path: &Path) -> (u32, u32, usize) {
        let img = image::open(path).expect("decodes").to_rgb8();
        let distinct: HashSet<[u8; 3]> = img.pixels().map(|p| p.0).collect();
        (img.width(), img.height(), distinct.len())
    }

    /// A bowl with a raised rim and a bump, on a gentle slope.
    fn crater_dem(nx: usize, ny: usize) -> Dem {
        Dem::from_fn(nx, ny, 0.5, [-5.0, -4.0], |x, y| {
            let r = (x * x + y * y).sqrt();
            let bowl = if r < 3.0 {
                -0.5 * (1.0 - (r / 3.0).powi(2))
            } else {
                0.0
            };
            let rim = 0.3 * (-(r - 3.0).powi(2)).exp();
            let bump = 0.4 * (-((x - 3.5).powi(2) + (y - 2.0).powi(2)) * 4.0).exp();
            0.02 * x + bowl + rim + bump
        })
        .expect("dem")
    }

    #[test]
    fn colormaps_span_their_ends() {
        assert_eq!(viridis(0.0), VIRIDIS[0]);
        assert_eq!(viridis(1.0), VIRIDIS[8]);
        assert_eq!(viridis(2.0), VIRIDIS[8]);
        assert_eq!(viridis(f64::NAN), VIRIDIS[0]);
        // Turbo runs from blue to dark red through a bright middle.
        let (a, m, b) = (turbo(0.1), turbo(0.5), turbo(1.0));
        assert!(a[2] > a[0] && b[0] > b[2]);
        assert!(
            m.iter().map(|&c| c as u32).sum::<u32>()
                > a.iter().chain(&b).map(|&c| c as u32).sum::<u32>() / 2
        );
    }

    #[test]
    fn hillshade_downsamples_to_max_side() {
        let dir = temp_dir("hillshade");
        let dem = crater_dem(41, 30);
        let small = dir.join("small.png");
        hillshade(&dem, &small, 16).expect("writes");
        // f = ⌈41 / 16⌉ = 3: ⌈41 / 3⌉ × ⌈30 / 3⌉.
        let (w, h, distinct) = decode(&small);
        assert_eq!((w, h), (14, 10));
        assert!(distinct > 1);
        let full = dir.join("full.png");
        hillshade(&dem, &full, 1000).expect("writes");
        let (w, h, distinct) = decode(&full);
        assert_eq!((w, h), (41, 30));
        assert!(distinct > 1);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn hillshade_lights_north_west_slopes() {
        // A plane rising to the south-east faces north-west: brighter than flat ground.
        let dir = temp_dir("hillshade-sun");
        let lit = Dem::from_fn(8, 8, 1.0, [0.0, 0.0], |x, y| 0.5 * (x - y)).expect("dem");
        let away = Dem::from_fn(8, 8, 1.0, [0.0, 0.0], |x, y| -0.5 * (x - y)).expect("dem");
        let (pl, pa) = (dir.join("lit.png"), dir.join("away.png"));
        hillshade(&lit, &pl, 8).expect("writes");
        hillshade(&away, &pa, 8).expect("writes");
        let mean = |p: &Path| {
            let img = image::open(p).expect("decodes").to_luma8();
            img.pixels().map(|p| p.0[0] as f64).sum::<f64>() / (img.width() * img.height()) as f64
        };
        assert!(mean(&pl) > mean(&pa) + 50.0);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn flash_images_side_by_side() {
        let dir = temp_dir("flash");
        let (w, h) = (8usize, 6usize);
        let ramp = |s: f32| (0..w * h).map(|k| s * k as f32).collect::<Vec<f32>>();
        let mut images = FlashImages {
            size: [w, h],
            range: ramp(1.0),
            slope_deg: ramp(0.5),
            elevation_deg: ramp(0.1),
        };
        images.range[0] = f32::NAN;
        let path = dir.join("flash.png");
        flash_images(&images, &path).expect("writes");
        let img = image::open(&path).expect("decodes").to_rgb8();
        assert_eq!(
            img.dimensions(),
            (
                (3 * w * FLASH_SCALE + 2 * FLASH_GAP) as u32,
                (h * FLASH_SCALE) as u32
            )
        );
        let distinct: HashSet<[u8; 3]> = img.pixels().map(|p| p.0).collect();
        assert!(distinct.len() > 3);
        // The no-return pixel is black, upscaled; its neighbour is not.
        for (x, y) in [(0, 0), (2, 2)] {
            assert_eq!(img.get_pixel(x, y).0, [0, 0, 0]);
        }
        assert_ne!(img.get_pixel(3, 0).0, [0, 0, 0]);
        // Wrong buffer lengths are refused.
        images.slope_deg.pop();
        assert!(flash_images(&images, &dir.join("bad.png")).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn plan_view_draws_points() {
        let dir = temp_dir("plan");
        let points = (0..400)
            .map(|k| {
                let a = k as f32 * 0.05;
                ScanPoint {
                    xyz: [3.0 * a.cos(), 3.0 * a.sin(), -2.0 + 0.01 * k as f32],
                    intensity: 0.5,
                    ring: 0,
                    column: k as u16,
                    time: 0.0,
                }
            })
            .collect();
        let pose =
            Isometry3::translation(10.0, -4.0, 2.0) * Isometry3::rotation(Vector3::z() * 0.3);
        let scan = Scan {
            stamp: 0.0,
            pose,
            points,
            images: None,
        };
        let path = dir.join("plan.png");
        scan_plan_view(&scan, &path, 120).expect("writes");
        let (w, h, distinct) = decode(&path);
        assert_eq!((w, h), (120, 120));
        assert!(distinct > 3);
        // No points: a black picture with the sensor's cross, still written.
        let empty = Scan {
            points: Vec::new(),
            ..scan
        };
        scan_plan_view(&empty, &path, 50).expect("writes");
        let (w, h, distinct) = decode(&path);
        assert_eq!((w, h, distinct), (50, 50, 2));
        let _ = std::fs::remove_dir_all(&dir);
    }

    /// Regenerates the README's pictures in `std_adapters/docs/`:
    /// `cargo test --release -p lidarpose-std readme_pictures -- --ignored`.
    #[test]
    #[ignore = "slow: generates the full terrains; run by hand to refresh docs/"]
    fn readme_pictures_into_docs() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("docs");
        let written = readme_pictures(&dir).expect("pictures");
        assert_eq!(written.len(), 5);
        for p in &written {
            let (w, h, distinct) = decode(p);
            assert!(w > 0 && h > 0 && distinct > 1, "{}", p.display());
        }
    }
}
