//! What a test needs from outside the repository, and what happens when it is not there.
//!
//! Two kinds of prerequisite: the real fixtures under `../shared/data/` (see its README.md),
//! and the official Python MCAP reader (`std_adapters/tests/python/requirements.txt`). Without
//! one, a test skips with a `SKIPPED:` line, which libtest hides on a pass; so where the gate
//! of that prerequisite is set (`.ci/run` sets both), its absence fails the test instead:
//!
//! * `LIDARPOSE_REQUIRE_FIXTURES`: every fixture under shared/data must be there;
//! * `LIDARPOSE_REQUIRE_MCAP_PYTHON`: a Python with `mcap` and `mcap_protobuf` must be found.
//!
//! `LIDARPOSE_SHARED_DATA` points the tests at another shared/data folder (default:
//! `../shared/data` beside the repository), so the gate can be shown to bite without moving
//! the real one.
//!
//! Test crates take this file with `#[path = "../../tests/support/prerequisites.rs"] mod ...;`
//! (every crate that does is one folder below the root, so `CARGO_MANIFEST_DIR/../..` is the
//! folder that holds the repository and `shared/`).
#![allow(dead_code)]

use std::path::{Path, PathBuf};

/// The gate that makes a missing fixture a failure.
pub const REQUIRE_FIXTURES: &str = "LIDARPOSE_REQUIRE_FIXTURES";
/// The gate that makes a missing Python MCAP reader a failure.
pub const REQUIRE_MCAP_PYTHON: &str = "LIDARPOSE_REQUIRE_MCAP_PYTHON";

/// Whether `gate` is set to anything but empty or `0`.
pub fn required(gate: &str) -> bool {
    std::env::var(gate).is_ok_and(|v| !v.is_empty() && v != "0")
}

/// The shared/data folder: `$LIDARPOSE_SHARED_DATA`, else `../shared/data` beside the repository.
pub fn shared_data() -> PathBuf {
    std::env::var_os("LIDARPOSE_SHARED_DATA").map_or_else(
        || Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data"),
        PathBuf::from,
    )
}

/// The prerequisite `what` is not there: with `gate` set this panics (the test fails), else it
/// prints why the test skips and returns.
pub fn unavailable(gate: &str, what: &str) {
    assert!(
        !required(gate),
        "{what}; {gate} is set, so a missing prerequisite is a failure"
    );
    eprintln!("SKIPPED: {what} (with {gate}=1 this fails)");
}

/// The path of fixture `rel` under shared/data (say `scans/251370668.pcd`), or `None` after
/// [`unavailable`] (so `None` only where [`REQUIRE_FIXTURES`] is not set).
pub fn fixture(rel: &str) -> Option<PathBuf> {
    let path = shared_data().join(rel);
    if path.is_file() {
        return Some(path);
    }
    unavailable(
        REQUIRE_FIXTURES,
        &format!(
            "fixture {} is missing (see shared/data/README.md)",
            path.display()
        ),
    );
    None
}

/// The bytes of fixture `rel`, or `None` as [`fixture`] gives it.
pub fn fixture_bytes(rel: &str) -> Option<Vec<u8>> {
    let path = fixture(rel)?;
    Some(std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display())))
}
