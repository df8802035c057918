//! Real DEMs load from 16-bit PNG and TIFF heightmaps with the given scales.

use lidarpose_std::sim::terrain::{load_heightmap, HeightmapScale, LoadError};
use std::path::{Path, PathBuf};

fn temp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("lidarpose-load-{}-{name}", std::process::id()))
}

const SCALE: HeightmapScale = HeightmapScale {
    metres_per_pixel: 2.5,
    vertical_scale: 0.01,
    vertical_offset: -100.0,
    origin: [10.0, 20.0],
};

/// A 7 × 5 ramp: sample (column c, row r from the top) = 1000 c + 100 r + 7.
fn raw(c: u32, r: u32) -> u16 {
    (1000 * c + 100 * r + 7) as u16
}

fn check(path: &Path) {
    let dem = load_heightmap(path, SCALE).unwrap();
    assert_eq!(
        (dem.nx(), dem.ny(), dem.spacing(), dem.origin()),
        (7, 5, 2.5, [10.0, 20.0])
    );
    // Top row (r = 0) is the northern edge: DEM row j = 4.
    for (c, r) in [(0, 0), (6, 0), (3, 2), (6, 4)] {
        let expected = raw(c, r) as f64 * 0.01 - 100.0;
        let j = 4 - r as usize;
        assert!((dem.sample(c as usize, j) as f64 - expected).abs() < 1e-4);
        let (x, y) = (10.0 + 2.5 * c as f64, 20.0 + 2.5 * j as f64);
        assert!((dem.height(x, y).unwrap() - expected).abs() < 1e-4);
    }
}

#[test]
fn sixteen_bit_png() {
    let path = temp("dem.png");
    let img = image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::from_fn(7, 5, |c, r| {
        image::Luma([raw(c, r)])
    });
    img.save(&path).unwrap();
    check(&path);
    let _ = std::fs::remove_file(path);
}

#[test]
fn tiff_u16_and_f32() {
    let path = temp("dem.tif");
    let data: Vec<u16> = (0..5)
        .flat_map(|r| (0..7).map(move |c| raw(c, r)))
        .collect();
    let mut enc = tiff::encoder::TiffEncoder::new(std::fs::File::create(&path).unwrap()).unwrap();
    enc.write_image::<tiff::encoder::colortype::Gray16>(7, 5, &data)
        .unwrap();
    drop(enc);
    check(&path);
    let path32 = temp("dem32.tiff");
    let data32: Vec<f32> = data.iter().map(|&v| v as f32).collect();
    let mut enc = tiff::encoder::TiffEncoder::new(std::fs::File::create(&path32).unwrap()).unwrap();
    enc.write_image::<tiff::encoder::colortype::Gray32Float>(7, 5, &data32)
        .unwrap();
    drop(enc);
    check(&path32);
    let _ = (std::fs::remove_file(path), std::fs::remove_file(path32));
}

#[test]
fn bad_heightmaps_are_clear_errors() {
    let rgb = temp("rgb.png");
    image::RgbImage::new(4, 4).save(&rgb).unwrap();
    assert!(matches!(
        load_heightmap(&rgb, SCALE),
        Err(LoadError::Unsupported { .. })
    ));
    let truncated = temp("bad.png");
    let bytes = std::fs::read(&rgb).unwrap();
    std::fs::write(&truncated, &bytes[..bytes.len() / 2]).unwrap();
    assert!(matches!(
        load_heightmap(&truncated, SCALE),
        Err(LoadError::Png { .. })
    ));
    assert!(matches!(
        load_heightmap(&temp("missing.tif"), SCALE),
        Err(LoadError::Io { .. })
    ));
    assert!(matches!(
        load_heightmap(&temp("dem.jpg"), SCALE),
        Err(LoadError::Unsupported { .. })
    ));
    let tiny = temp("tiny.png");
    image::ImageBuffer::<image::Luma<u16>, Vec<u16>>::new(1, 3)
        .save(&tiny)
        .unwrap();
    assert!(matches!(
        load_heightmap(&tiny, SCALE),
        Err(LoadError::Dem { .. })
    ));
    for p in [rgb, truncated, tiny] {
        let _ = std::fs::remove_file(p);
    }
}
