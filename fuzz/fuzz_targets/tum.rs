//! `read_tum` on arbitrary bytes (the readers take a path, so the bytes go through a file of
//! this process first): it must return, never panic, and never allocate beyond libFuzzer's
//! malloc limit. A trajectory it accepts must be finite with unit quaternions, and survive a
//! `TumWriter` write and a read bit for bit.
#![no_main]

use libfuzzer_sys::fuzz_target;
use lidarpose_std::io::{read_tum, TumWriter};
use std::path::PathBuf;

/// A file of this process (libFuzzer runs one input at a time in it).
fn scratch(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("lidarpose-fuzz-{}-{name}", std::process::id()))
}

fuzz_target!(|data: &[u8]| {
    let input = scratch("in.txt");
    std::fs::write(&input, data).expect("scratch file");
    let Ok(poses) = read_tum(&input) else { return };
    for (t, p) in &poses {
        assert!(t.is_finite(), "time {t}");
        assert!(p.translation.vector.iter().all(|v| v.is_finite()), "{p:?}");
        let n = p.rotation.coords.norm();
        assert!((n - 1.0).abs() < 1e-12, "quaternion norm {n}");
    }
    let output = scratch("out.txt");
    let mut w = TumWriter::create(&output).expect("scratch file");
    for (t, p) in &poses {
        w.push(*t, p).expect("an accepted pose must be writable");
    }
    w.finish().expect("scratch file");
    let back = read_tum(&output).expect("a written trajectory must be readable");
    assert_eq!(back.len(), poses.len());
    for ((ta, a), (tb, b)) in poses.iter().zip(&back) {
        let (ra, qa) = (&a.translation.vector, &a.rotation.coords);
        let (rb, qb) = (&b.translation.vector, &b.rotation.coords);
        let bits = |t: f64, r: &[f64], q: &[f64]| -> Vec<u64> {
            std::iter::once(t)
                .chain(r.iter().copied())
                .chain(q.iter().copied())
                .map(f64::to_bits)
                .collect()
        };
        assert_eq!(
            bits(*tb, rb.as_slice(), qb.as_slice()),
            bits(*ta, ra.as_slice(), qa.as_slice())
        );
    }
});
