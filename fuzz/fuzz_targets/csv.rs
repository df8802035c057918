//! `read_csv` on arbitrary bytes (through a file of this process): it must return, never
//! panic, and never allocate beyond libFuzzer's malloc limit. A cloud it accepts must be
//! consistent and unorganized, and survive a write as whitespace-separated text (Rust's
//! shortest round-trip form of each `f32`) and a read: bit for bit, NaN as NaN.
#![no_main]

use libfuzzer_sys::fuzz_target;
use lidarpose_std::io::cloud::read_csv;
use std::path::PathBuf;

fn scratch(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("lidarpose-fuzz-{}-{name}", std::process::id()))
}

fuzz_target!(|data: &[u8]| {
    let input = scratch("in.csv");
    std::fs::write(&input, data).expect("scratch file");
    let Ok(cloud) = read_csv(&input) else { return };
    assert!(cloud.is_consistent(), "inconsistent shape: {cloud:?}");
    assert_eq!((cloud.width as usize, cloud.height), (cloud.len(), 1));
    let columns = if cloud.has_intensity { 4 } else { 3 };
    let mut text = String::new();
    for p in &cloud.points {
        let fields: Vec<String> = p[..columns].iter().map(f32::to_string).collect();
        text.push_str(&fields.join(" "));
        text.push('\n');
    }
    let output = scratch("out.csv");
    std::fs::write(&output, text).expect("scratch file");
    let back = read_csv(&output).expect("a written cloud must be readable");
    assert_eq!(back.len(), cloud.len());
    if !cloud.is_empty() {
        assert_eq!(back.has_intensity, cloud.has_intensity);
    }
    for (a, b) in cloud.points.iter().zip(&back.points) {
        for k in 0..columns {
            let same = a[k].to_bits() == b[k].to_bits() || (a[k].is_nan() && b[k].is_nan());
            assert!(same, "{a:?} read back as {b:?}");
        }
    }
});
