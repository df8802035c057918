//! `PointCloud2Msg::decode` (CDR) on arbitrary bytes, then `to_xyzi` on what it accepts:
//! both must return, never panic, and never allocate beyond libFuzzer's malloc limit.
#![no_main]

use libfuzzer_sys::fuzz_target;
use lidarpose_std::io::PointCloud2Msg;

fuzz_target!(|data: &[u8]| {
    if let Ok(msg) = PointCloud2Msg::decode(data) {
        let _ = msg.to_xyzi();
    }
});
