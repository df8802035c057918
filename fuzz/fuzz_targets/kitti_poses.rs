//! `read_kitti_poses` on arbitrary bytes (through a file of this process): it must return,
//! never panic, and never allocate beyond libFuzzer's malloc limit. A pose it accepts must be
//! finite with a unit quaternion, and survive a `format_kitti_pose` write and a read (the
//! translation bit for bit; the rotation to 1e-9 rad, as it goes through a matrix and the
//! nearest-rotation projection again).
#![no_main]

use libfuzzer_sys::fuzz_target;
use lidarpose_std::io::{format_kitti_pose, read_kitti_poses};
use std::path::PathBuf;

fn scratch(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("lidarpose-fuzz-{}-{name}", std::process::id()))
}

fuzz_target!(|data: &[u8]| {
    let input = scratch("poses.txt");
    std::fs::write(&input, data).expect("scratch file");
    let Ok(poses) = read_kitti_poses(&input) else {
        return;
    };
    let mut text = String::new();
    for p in &poses {
        assert!(p.translation.vector.iter().all(|v| v.is_finite()), "{p:?}");
        let n = p.rotation.coords.norm();
        assert!((n - 1.0).abs() < 1e-9, "quaternion norm {n}");
        text.push_str(&format_kitti_pose(p));
        text.push('\n');
    }
    let output = scratch("poses_out.txt");
    std::fs::write(&output, text).expect("scratch file");
    let back = read_kitti_poses(&output).expect("a written pose file must be readable");
    assert_eq!(back.len(), poses.len());
    for (a, b) in poses.iter().zip(&back) {
        assert_eq!(
            a.translation.vector.map(f64::to_bits),
            b.translation.vector.map(f64::to_bits)
        );
        let angle = a.rotation.angle_to(&b.rotation);
        assert!(
            angle < 1e-9,
            "rotation moved by {angle} rad: {a:?} -> {b:?}"
        );
    }
});
