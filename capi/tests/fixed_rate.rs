//! Issue #17, finding 10: the integration guide's example (capi/examples/fixed_rate.c), a
//! fixed-rate host loop that sizes its arena with `lidarpose_arena_bytes_needed`, checks each
//! step against a deadline and maps the status and the health word to telemetry and events,
//! builds against the flight archive with `-Wall -Wextra -Werror` and a clean link, and runs a
//! short simulated descent to the end. Deadline misses are the program's events, not this
//! test's concern (timing is measured in benchmarks): it checks that every cycle ran, each
//! with a telemetry line, and that the arena held.

use std::path::PathBuf;
use std::process::Command;

mod common;
use common::{root, run, write_lunar_kitti};

const CYCLES: usize = 6;

#[test]
fn the_fixed_rate_example_runs_every_cycle_within_its_proven_arena() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("fixed_rate");
    let _ = std::fs::remove_dir_all(&dir);
    write_lunar_kitti(&dir, CYCLES, |_, _| {});
    // The static library cargo built beside this test binary, made into the flight archive.
    let exe_dir = std::env::current_exe().expect("test binary");
    let lib = exe_dir.parent().expect("deps").join("liblidarpose.a");
    let archive = dir.join("liblidarpose_flight.a");
    let (ok, text) = run(Command::new("bash")
        .arg(root().join("capi/scripts/flight_archive.sh"))
        .arg(&lib)
        .arg(&archive));
    assert!(ok, "flight_archive.sh failed:\n{text}");
    let exe = dir.join("fixed_rate");
    let (ok, text) = run(Command::new("gcc")
        .args(["-std=c11", "-Wall", "-Wextra", "-Werror", "-O2"])
        .arg("-I")
        .arg(root().join("include"))
        .arg(root().join("capi/examples/fixed_rate.c"))
        .arg(&archive)
        .arg("-Wl,--fatal-warnings")
        .args(["-lpthread", "-ldl", "-lm", "-lrt", "-lgcc_s", "-lc"])
        .arg("-o")
        .arg(&exe));
    assert!(ok, "the example failed to build:\n{text}");
    // 10 Hz, a 50 ms deadline per step.
    let (ok, text) = run(Command::new(&exe)
        .arg(root().join("models/flight.onnx"))
        .arg(&dir)
        .args(["10", "50"]));
    println!("{text}");
    assert!(ok, "the example failed:\n{text}");
    let tlm = text.lines().filter(|l| l.starts_with("TLM ")).count();
    assert_eq!(tlm, CYCLES, "one telemetry line per cycle");
    assert!(
        text.contains(&format!("cycles {CYCLES}, refused 0")),
        "{text}"
    );
    // Every pair of this cratered descent is refined and trusted: no untrusted event.
    assert!(!text.contains("untrusted (flags"), "{text}");
    assert!(text.contains("overflows 0"), "{text}");
}
