//! Issue #18, target 4: the init-footprint example (capi/examples/init_footprint.c), which the
//! model card's init time and peak-RSS figures come from, builds with `-Wall -Wextra -Werror`
//! against the shared library cargo built (linked with `capi/build.rs`'s arguments) and runs
//! five scans to the end, reporting each phase. The figures themselves are measurements, not
//! this test's concern.

use std::path::PathBuf;
use std::process::Command;

mod common;
use common::{root, run, write_lunar_kitti};

#[test]
fn the_init_footprint_example_links_the_shared_library_and_reports_each_phase() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("init_footprint");
    let _ = std::fs::remove_dir_all(&dir);
    write_lunar_kitti(&dir, 5, |_, _| {});
    // The cdylib cargo built beside this test binary (target/release/deps/liblidarpose.so).
    let exe_dir = std::env::current_exe().expect("test binary");
    let deps = exe_dir.parent().expect("deps");
    let exe = dir.join("init_footprint");
    let (ok, text) = run(Command::new("gcc")
        .args(["-std=c11", "-Wall", "-Wextra", "-Werror", "-O2"])
        .arg("-I")
        .arg(root().join("include"))
        .arg(root().join("capi/examples/init_footprint.c"))
        .arg("-L")
        .arg(deps)
        .arg("-llidarpose")
        .arg(format!("-Wl,-rpath,{}", deps.display()))
        .arg("-o")
        .arg(&exe));
    assert!(ok, "the example failed to build:\n{text}");
    let (ok, text) = run(Command::new(&exe)
        .arg(root().join("models/flight.onnx"))
        .arg(&dir));
    println!("{text}");
    assert!(ok, "the example failed:\n{text}");
    for phase in ["start ", "new ", "frames "] {
        let line = text
            .lines()
            .find(|l| l.starts_with(phase))
            .unwrap_or_else(|| panic!("no {phase:?} line:\n{text}"));
        for figure in ["VmHWM", "VmRSS", "RssAnon", "RssFile"] {
            assert!(
                line.contains(figure),
                "{phase:?} line without {figure}: {line}"
            );
        }
    }
    assert!(text.contains("lidarpose_new "), "{text}");
}
