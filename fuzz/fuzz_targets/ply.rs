//! `decode_ply` on arbitrary bytes: it must return, never panic, and never allocate beyond
//! libFuzzer's malloc limit. A cloud it accepts must survive a binary write and read bit for
//! bit.
#![no_main]

use libfuzzer_sys::fuzz_target;
use lidarpose_std::io::cloud::{decode_ply, encode_ply, PlyEncoding};

fuzz_target!(|data: &[u8]| {
    let Ok(cloud) = decode_ply(data) else { return };
    assert!(cloud.is_consistent(), "inconsistent shape: {cloud:?}");
    let bytes =
        encode_ply(&cloud, PlyEncoding::BinaryBigEndian).expect("a read cloud must be writable");
    let back = decode_ply(&bytes).expect("a written cloud must be readable");
    let bits = |c: &lidarpose_std::io::cloud::Cloud| -> Vec<[u32; 4]> {
        c.points.iter().map(|p| p.map(f32::to_bits)).collect()
    };
    assert_eq!(bits(&back), bits(&cloud));
});
