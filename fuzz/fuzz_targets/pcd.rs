//! `decode_pcd` on arbitrary bytes: it must return, never panic, and never allocate beyond
//! libFuzzer's malloc limit. A cloud it accepts must be consistent and survive a binary
//! write and read bit for bit.
#![no_main]

use libfuzzer_sys::fuzz_target;
use lidarpose_std::io::cloud::{decode_pcd, encode_pcd, PcdEncoding};

fuzz_target!(|data: &[u8]| {
    let Ok(cloud) = decode_pcd(data) else { return };
    assert!(cloud.is_consistent(), "inconsistent shape: {cloud:?}");
    let bytes = encode_pcd(&cloud, PcdEncoding::Binary).expect("a read cloud must be writable");
    let back = decode_pcd(&bytes).expect("a written cloud must be readable");
    let bits = |c: &lidarpose_std::io::cloud::Cloud| -> Vec<[u32; 4]> {
        c.points.iter().map(|p| p.map(f32::to_bits)).collect()
    };
    assert_eq!(bits(&back), bits(&cloud));
    assert_eq!((back.width, back.height), (cloud.width, cloud.height));
});
