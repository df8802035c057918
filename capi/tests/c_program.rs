//! Issue #5, must-shows 2 and 3: a real C program (tests/c/main.c), built with
//! `gcc -std=c11 -Wall -Wextra -Werror` against include/lidarpose.h and the flight archive
//! (capi/scripts/flight_archive.sh over liblidarpose.a, here with `--keep-debug`, linked
//! with `-Wl,--fatal-warnings`; issue 17, finding 4, and capi/tests/archive.rs), runs
//! a short simulated sequence from files and matches the Rust engine's poses, and refuses bad
//! input with the documented statuses. It runs again under valgrind's memcheck
//! (`--error-exitcode=1`, leaks checked), which must report no error. The header also
//! compiles as C++17.
//!
//! Without valgrind the memcheck run is skipped with a message, unless
//! `LIDARPOSE_REQUIRE_VALGRIND=1` (set by .ci/run), which makes its absence a failure.

// Linked for its global allocator: the Rust engine here runs with the frame arena, as the C
// library does, so both report the same health flags.
extern crate lidarpose;

use lidarpose_core::profile::Sensor;
use lidarpose_core::refine::{BackEnd, RefineConfig};
use lidarpose_core::{Engine, EngineConfig};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

mod common;
use common::{root, run, write_kitti, write_lunar_kitti};
use lidarpose_std::sim::Scenario;

const FRAMES: usize = 8;
const VALGRIND_FRAMES: usize = 4;
/// Scans of the drone sequence the C program runs through the VLP-16 profile.
const DRONE_FRAMES: usize = 6;
/// Scans of the lunar sequence the C program also runs through the rse model.
const RSE_FRAMES: usize = 4;
// Natively the C library and the Rust engine are the same code on the same CPU: bit-equal
// poses. Under valgrind tract's SIMD kernels differ (see tests/c/main.c) by about 1e-5 in the
// network's output, and the refinement's fixed six iterations, seeded there, end up to about
// 1e-4 m apart on frames that move 15 m: 1e-3 m.

/// The static library built with this test binary. `cargo test` compiles it into
/// target/<profile>/deps/ (beside this binary) and leaves the copy in target/<profile>/ to
/// `cargo build`, so a clean clone has only the one in deps/, which is also the current one.
fn static_library() -> PathBuf {
    let exe = std::env::current_exe().expect("test binary path");
    exe.parent()
        .expect("target/<profile>/deps")
        .join("liblidarpose.a")
}

/// The flight archive, made from the static library by capi/scripts/flight_archive.sh (as
/// integrators make it) into `dir`, with `--keep-debug`: the same object, symbols and stack
/// note as the stripped archive (capi/tests/archive.rs checks that one), plus the line
/// tables, without which valgrind sees no inlined frame and tests/c/tract_init.supp (which
/// names one) no longer matches tract's known init report.
fn flight_archive(dir: &Path) -> PathBuf {
    let lib = static_library();
    assert!(
        lib.exists(),
        "{} missing: cargo test builds it with this crate (crate-type staticlib)",
        lib.display()
    );
    let out = dir.join("liblidarpose_flight_debug.a");
    let (ok, text) = run(Command::new("bash")
        .arg(root().join("capi/scripts/flight_archive.sh"))
        .arg("--keep-debug")
        .arg(&lib)
        .arg(&out));
    assert!(ok, "capi/scripts/flight_archive.sh failed:\n{text}");
    print!("{text}");
    out
}

/// The fixture: FRAMES scans of the first lunar test-split descent in the KITTI layout, and
/// the Rust engine's estimate of each.
fn write_fixture(dir: &Path) {
    let cfg = EngineConfig {
        projection: lidarpose_core::ProjectionConfig {
            max_points: 20_000,
            ..Sensor::FlashLunar.projection()
        },
        ..Sensor::FlashLunar.engine_config()
    };
    let mut engine =
        Engine::from_path(root().join("models/flight.onnx"), cfg).expect("the flight model loads");
    // The range, slope and elevation model on the same scans (the C program's first frames).
    let rse_cfg = EngineConfig {
        projection: lidarpose_core::ProjectionConfig {
            max_points: 20_000,
            ..Sensor::FlashLunar
                .rse_projection()
                .expect("the flash has the rse modality")
        },
        ..cfg
    };
    let mut rse = Engine::from_path(root().join("models/flight_rse.onnx"), rse_cfg)
        .expect("the rse model loads");
    let (mut expected, mut rse_expected) = (String::new(), String::new());
    let line = |out: &mut String, t_ns: u64, est: &lidarpose_core::Estimate| {
        let (p, q) = (est.pose.translation.vector, est.pose.rotation);
        writeln!(
            out,
            "{t_ns} {:.17e} {:.17e} {:.17e} {:.17e} {:.17e} {:.17e} {:.17e} {}",
            p.x, p.y, p.z, q.w, q.i, q.j, q.k, est.health.flags
        )
        .expect("fmt");
    };
    let mut k = 0;
    write_lunar_kitti(dir, FRAMES, |frame, t_ns| {
        let xyz = frame.xyz();
        let est = engine.step(&xyz, t_ns).expect("the Rust engine steps");
        line(&mut expected, t_ns, &est);
        if k < RSE_FRAMES {
            let est = rse.step(&xyz, t_ns).expect("the rse engine steps");
            line(&mut rse_expected, t_ns, &est);
        }
        k += 1;
    });
    std::fs::write(dir.join("expected.txt"), expected).expect("expected");
    std::fs::write(dir.join("rse_expected.txt"), rse_expected).expect("rse expected");
    // The drone's first test-split descent, for its profile's per-axis trust (`drone/`), and
    // the Rust engine's estimates with each selectable back end and with deskew (the C
    // program's --back-ends run).
    let drone_model = root().join("models/flight_drone.onnx");
    let drone = Sensor::Vlp16Drone.engine_config();
    let with = |back_end: BackEnd, deskew: bool| EngineConfig {
        refine: RefineConfig {
            back_end,
            deskew,
            ..drone.refine
        },
        ..drone
    };
    let settings = [
        ("default", drone),
        ("map", with(BackEnd::LocalMap, false)),
        ("both", with(BackEnd::Both, false)),
        ("deskew", with(BackEnd::FrameToFrame, true)),
    ];
    let mut engines: Vec<(&str, Engine, String)> = settings
        .iter()
        .map(|&(name, cfg)| {
            let engine = Engine::from_path(&drone_model, cfg).expect("the drone model loads");
            (name, engine, String::new())
        })
        .collect();
    write_kitti(
        &dir.join("drone"),
        (Scenario::DroneMockup, 1005, 100500),
        DRONE_FRAMES,
        |frame, t_ns| {
            let xyz = frame.xyz();
            for (_, engine, out) in &mut engines {
                let est = engine.step(&xyz, t_ns).expect("the drone engine steps");
                line(out, t_ns, &est);
            }
        },
    );
    // Each setting reaches the engine: no two of them give the same poses.
    for (i, (a, _, a_text)) in engines.iter().enumerate() {
        for (b, _, b_text) in &engines[i + 1..] {
            assert_ne!(
                a_text, b_text,
                "the {a} and {b} settings gave the same estimates"
            );
        }
    }
    for (name, _, text) in engines.iter().skip(1) {
        std::fs::write(dir.join(format!("drone/{name}_expected.txt")), text)
            .expect("drone expected");
    }
    std::fs::write(
        dir.join("corrupt.onnx"),
        b"\x08\x07garbage, not a protobuf model",
    )
    .expect("corrupt");
}

fn build_c_program(out: &Path) {
    let lib = flight_archive(out.parent().expect("the program's directory"));
    // --fatal-warnings: the link must be clean (no "missing .note.GNU-stack section implies
    // executable stack", no clash with libgcc's builtins).
    let (ok, text) = run(Command::new("gcc")
        .args(["-std=c11", "-Wall", "-Wextra", "-Werror", "-O1", "-g"])
        .arg("-I")
        .arg(root().join("include"))
        .arg(root().join("tests/c/main.c"))
        .arg(&lib)
        .arg("-Wl,--fatal-warnings")
        .args(["-lpthread", "-ldl", "-lm", "-lrt", "-lgcc_s", "-lc"])
        .arg("-o")
        .arg(out));
    assert!(ok, "the C program failed to build:\n{text}");
}

#[test]
fn c_program_matches_the_rust_engine_and_refuses_bad_input() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("c_program");
    let _ = std::fs::remove_dir_all(&dir);
    write_fixture(&dir);
    let exe = dir.join("lidarpose_c_check");
    build_c_program(&exe);
    let model = root().join("models/flight.onnx");
    let drone = root().join("models/flight_drone.onnx");
    let rse = root().join("models/flight_rse.onnx");
    let args = |frames: usize, tolerance: &str| {
        vec![
            model.display().to_string(),
            drone.display().to_string(),
            rse.display().to_string(),
            dir.display().to_string(),
            frames.to_string(),
            tolerance.to_string(),
        ]
    };

    let (ok, text) = run(Command::new(&exe).args(args(FRAMES, "0")));
    println!("{text}");
    assert!(
        ok && text.contains("all checks passed"),
        "the C program failed:\n{text}"
    );

    // Issue 17, finding 2: with the address space limited to 2 GiB, a 4 GiB arena (within
    // the ceiling) is refused with LIDARPOSE_STATUS_OUT_OF_MEMORY instead of aborting.
    let (ok, text) = run(Command::new("bash")
        .arg("-c")
        .arg("ulimit -v 2097152 && exec \"$0\" --out-of-memory \"$1\"")
        .arg(&exe)
        .arg(&model));
    println!("{text}");
    assert!(
        ok && text.contains("refused with a status, then a handle made"),
        "the out-of-memory run failed:\n{text}"
    );

    // At most 64 handles hold an arena: the 65th is LIDARPOSE_STATUS_TOO_MANY_HANDLES, and a
    // freed slot is taken again (natively only: 64 model loads are slow under valgrind).
    let (ok, text) = run(Command::new(&exe).arg("--handles").arg(&model));
    println!("{text}");
    assert!(
        ok && text.contains("the next refused with TOO_MANY_HANDLES, a freed slot reused"),
        "the handle-limit run failed:\n{text}"
    );

    // The refinement's back ends and deskew through the C configuration (natively only).
    let (ok, text) = run(Command::new(&exe).arg("--back-ends").arg(&drone).arg(&dir));
    println!("{text}");
    assert!(
        ok && text.contains("back ends: map, both and deskew match the Rust engine"),
        "the back-end run failed:\n{text}"
    );

    let have_valgrind = Command::new("valgrind").arg("--version").output().is_ok();
    if !have_valgrind {
        assert!(
            std::env::var_os("LIDARPOSE_REQUIRE_VALGRIND").is_none(),
            "valgrind is required (LIDARPOSE_REQUIRE_VALGRIND) but not installed"
        );
        println!("valgrind not installed: the memcheck run is skipped");
        return;
    }
    let (ok, text) = run(Command::new("valgrind")
        .args([
            "--tool=memcheck",
            "--error-exitcode=1",
            "--leak-check=full",
            "--errors-for-leak-kinds=definite,possible",
            "--show-leak-kinds=definite,possible",
        ])
        // tract's optimizer reads uninitialised padding at model load (see the file).
        .arg(format!(
            "--suppressions={}",
            root().join("tests/c/tract_init.supp").display()
        ))
        .arg(&exe)
        .args(args(VALGRIND_FRAMES, "1e-3")));
    let summary: Vec<&str> = text
        .lines()
        .filter(|l| l.contains("ERROR SUMMARY") || l.contains("lost:") || l.contains("reachable:"))
        .collect();
    println!("valgrind memcheck:\n{}", summary.join("\n"));
    assert!(
        ok && text.contains("all checks passed"),
        "memcheck failed:\n{text}"
    );
    assert!(
        text.contains("ERROR SUMMARY: 0 errors"),
        "memcheck errors:\n{text}"
    );
}

#[test]
fn header_compiles_as_cpp17() {
    let src = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("header_check.cpp");
    std::fs::write(
        &src,
        "#include \"lidarpose.h\"\nint main() { lidarpose_estimate e{}; return (int)e.health.flags; }\n",
    )
    .expect("source");
    let (ok, text) = run(Command::new("g++")
        .args(["-std=c++17", "-Wall", "-Wextra", "-Werror", "-fsyntax-only"])
        .arg("-I")
        .arg(root().join("include"))
        .arg(&src));
    assert!(ok, "the header does not compile as C++17:\n{text}");
}
