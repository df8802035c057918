//! `read_velodyne_bin` on arbitrary bytes (through a file of this process): it must return,
//! never panic, accept exactly the lengths that are whole 16-byte points, and a scan it
//! accepts must survive `write_velodyne_bin` and a read bit for bit.
#![no_main]

use libfuzzer_sys::fuzz_target;
use lidarpose_std::io::{read_velodyne_bin, write_velodyne_bin, IoError};
use std::path::PathBuf;

fn scratch(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("lidarpose-fuzz-{}-{name}", std::process::id()))
}

fuzz_target!(|data: &[u8]| {
    let input = scratch("in.bin");
    std::fs::write(&input, data).expect("scratch file");
    let points = match read_velodyne_bin(&input) {
        Ok(points) => points,
        Err(IoError::Truncated { len, .. }) => {
            assert_eq!(len, data.len() as u64);
            assert_ne!(data.len() % 16, 0, "a whole number of points was refused");
            return;
        }
        Err(e) => panic!("unexpected error: {e}"),
    };
    assert_eq!(points.len() * 16, data.len());
    let output = scratch("out.bin");
    write_velodyne_bin(&output, &points).expect("scratch file");
    assert_eq!(std::fs::read(&output).expect("scratch file"), data);
    let back = read_velodyne_bin(&output).expect("a written scan must be readable");
    let bits =
        |v: &[[f32; 4]]| -> Vec<[u32; 4]> { v.iter().map(|p| p.map(f32::to_bits)).collect() };
    assert_eq!(bits(&back), bits(&points));
});
