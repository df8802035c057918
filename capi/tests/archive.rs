//! Issue 17, finding 4: the static library is fit to link into a flight binary. The flight
//! archive, `liblidarpose_flight.a`, made from `liblidarpose.a` by
//! `capi/scripts/flight_archive.sh` (which this test runs, into target/<profile>/), is one
//! prelinked object whose only defined global symbols are the C ABI's `lidarpose_*`
//! functions (0 foreign globals; the staticlib has tens of thousands: Rust-mangled names,
//! tract's unprefixed kernels, compiler-rt builtins), with a non-executable `.note.GNU-stack`
//! (40 of tract's assembly objects have none) and no LLVM bitcode (the standard library's
//! objects embed it in `.llvmbc`). A C program linked with it under `-Wl,--fatal-warnings`
//! has a non-executable stack and runs; so does a shared library built over it, which exports
//! the C ABI only. The cdylib, `liblidarpose.so`, exports the same `lidarpose_*` functions only.
//! The test prints the counts and sizes that capi/README.md gives.
//!
//! Uses binutils (readelf, nm, objcopy, ld, ar) and gcc, as the C program test does.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

mod common;
use common::{root, run};

/// target/<profile>/deps/, where `cargo test` builds this crate's staticlib and cdylib (the
/// copies in target/<profile>/ are left to `cargo build` and may be stale).
fn deps_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test binary path");
    exe.parent().expect("target/<profile>/deps").to_path_buf()
}

fn static_library() -> PathBuf {
    let lib = deps_dir().join("liblidarpose.a");
    assert!(
        lib.exists(),
        "{} missing: cargo test builds it with this crate (crate-type staticlib)",
        lib.display()
    );
    lib
}

/// Runs capi/scripts/flight_archive.sh over the staticlib, once per test binary, into
/// target/<profile>/liblidarpose_flight.a (the script replaces it atomically).
fn flight_archive() -> &'static Path {
    static ARCHIVE: OnceLock<PathBuf> = OnceLock::new();
    ARCHIVE.get_or_init(|| {
        let out = deps_dir()
            .parent()
            .expect("target/<profile>")
            .join("liblidarpose_flight.a");
        let (ok, text) = run(Command::new("bash")
            .arg(root().join("capi/scripts/flight_archive.sh"))
            .arg(static_library())
            .arg(&out));
        assert!(ok, "capi/scripts/flight_archive.sh failed:\n{text}");
        print!("{text}");
        out
    })
}

/// Stdout of a command that must succeed and print nothing on stderr.
fn stdout_of(cmd: &mut Command) -> String {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("{cmd:?} does not run: {e}"));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success() && stderr.trim().is_empty(),
        "{cmd:?} failed or complained:\n{stderr}"
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Defined global (GLOBAL, WEAK or GNU UNIQUE binding, any visibility) symbols of every member
/// of an archive, one entry per definition, from `readelf -sW` (which, unlike nm, reads the
/// members that carry bitcode).
fn defined_globals(path: &Path) -> Vec<String> {
    let text = stdout_of(Command::new("readelf").arg("-sW").arg(path));
    text.lines()
        .filter_map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            // Num: Value Size Type Bind Vis Ndx Name
            (f.len() >= 8
                && f[0].ends_with(':')
                && matches!(f[4], "GLOBAL" | "WEAK" | "UNIQUE")
                && f[6] != "UND")
                .then(|| f[f.len() - 1].to_string())
        })
        .collect()
}

fn foreign(globals: &[String]) -> Vec<&String> {
    globals
        .iter()
        .filter(|s| !s.starts_with("lidarpose_"))
        .collect()
}

/// The functions include/lidarpose.h declares (prototypes start at column 0).
fn header_functions() -> BTreeSet<String> {
    let header = std::fs::read_to_string(root().join("include/lidarpose.h")).expect("header");
    header
        .lines()
        .filter(|l| !l.starts_with([' ', '*', '/', '#', '\t']) && l.contains('('))
        .filter_map(|l| {
            let name_end = l.find('(')?;
            let start = l[..name_end].rfind(|c: char| !(c.is_alphanumeric() || c == '_'))?;
            let name = &l[start + 1..name_end];
            name.starts_with("lidarpose_").then(|| name.to_string())
        })
        .collect()
}

/// Defined dynamic symbols of a shared object.
fn dynamic_exports(path: &Path) -> BTreeSet<String> {
    let dynsym = stdout_of(Command::new("nm").args(["-D", "--defined-only"]).arg(path));
    dynsym
        .lines()
        .filter_map(|l| l.split_whitespace().nth(2).map(str::to_string))
        .collect()
}

/// What the cdylib, liblidarpose.so, exports.
fn cdylib_exports() -> BTreeSet<String> {
    dynamic_exports(&deps_dir().join("liblidarpose.so"))
}

fn size(path: &Path) -> u64 {
    std::fs::metadata(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .len()
}

fn mb(bytes: u64) -> String {
    format!("{:.1} MB", bytes as f64 / 1e6)
}

/// The members of a System V / GNU `ar` archive: (name as stored, contents). The symbol
/// table ("/") and the long-name table ("//") are left out.
fn ar_members(path: &Path) -> Vec<(String, Vec<u8>)> {
    let data = std::fs::read(path).expect("archive");
    assert!(
        data.starts_with(b"!<arch>\n"),
        "{}: not an ar archive",
        path.display()
    );
    let mut members = Vec::new();
    let mut at = 8;
    while at + 60 <= data.len() {
        let header = &data[at..at + 60];
        assert_eq!(&header[58..60], b"`\n", "bad member header at {at}");
        let name = String::from_utf8_lossy(&header[..16])
            .trim_end()
            .to_string();
        let len: usize = String::from_utf8_lossy(&header[48..58])
            .trim()
            .parse()
            .expect("member size");
        let body = data[at + 60..at + 60 + len].to_vec();
        if name != "/" && name != "//" {
            members.push((name, body));
        }
        at += 60 + len + len % 2;
    }
    members
}

#[test]
fn flight_archive_defines_only_the_c_abi() {
    let original = static_library();
    let before = defined_globals(&original);
    let flight = flight_archive();
    let after = defined_globals(flight);
    let foreign_before = foreign(&before);
    let foreign_after = foreign(&after);

    // The debug-stripped staticlib, for its size only.
    let stripped = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("liblidarpose_stripped.a");
    let (ok, text) = run(Command::new("objcopy")
        .arg("--strip-debug")
        .arg(&original)
        .arg(&stripped));
    assert!(ok, "objcopy --strip-debug failed:\n{text}");
    let stripped_size = size(&stripped);
    let _ = std::fs::remove_file(&stripped);

    println!(
        "liblidarpose.a (as built): {} bytes ({}), {} defined foreign globals",
        size(&original),
        mb(size(&original)),
        foreign_before.len()
    );
    println!(
        "liblidarpose.a, --strip-debug: {stripped_size} bytes ({})",
        mb(stripped_size)
    );
    println!(
        "liblidarpose_flight.a: {} bytes ({}), {} defined foreign globals (bar: 0), {} lidarpose_*",
        size(flight),
        mb(size(flight)),
        foreign_after.len(),
        after.len() - foreign_after.len()
    );
    assert!(
        foreign_after.is_empty(),
        "the flight archive defines {} globals other than lidarpose_*, e.g. {:?}",
        foreign_after.len(),
        &foreign_after[..foreign_after.len().min(10)]
    );

    // Each defined once; exactly what the cdylib exports, which is the C ABI only; and every
    // function the header declares is there (whether the header declares all of them is the
    // header test's check: cbindgen regenerates it).
    let globals: BTreeSet<String> = after.iter().cloned().collect();
    assert_eq!(
        globals.len(),
        after.len(),
        "a lidarpose_* symbol defined twice"
    );
    let exports = cdylib_exports();
    println!(
        "liblidarpose.so exports {} symbols: {exports:?}",
        exports.len()
    );
    assert!(
        exports.iter().all(|s| s.starts_with("lidarpose_")),
        "liblidarpose.so exports other symbols: {exports:?}"
    );
    assert_eq!(
        globals, exports,
        "the flight archive's globals are not liblidarpose.so's exports"
    );
    let missing: Vec<_> = header_functions().difference(&globals).cloned().collect();
    assert!(
        missing.is_empty(),
        "declared in the header, not defined: {missing:?}"
    );

    // nm reads every member (with bitcode in them it reported "no symbols" and the LLVM
    // plugin's error) and sees the same globals.
    let nm = stdout_of(
        Command::new("nm")
            .args(["-g", "--defined-only"])
            .arg(flight),
    );
    let nm_globals: BTreeSet<String> = nm
        .lines()
        .filter_map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            (f.len() == 3).then(|| f[2].to_string())
        })
        .collect();
    assert_eq!(nm_globals, globals, "nm -g --defined-only disagrees");
}

#[test]
fn flight_archive_has_no_bitcode_and_a_non_executable_stack_note() {
    let flight = flight_archive();
    let members = ar_members(flight);
    assert!(!members.is_empty(), "empty archive");
    for (name, body) in &members {
        // LLVM IR files (raw bitcode 'BC' 0xC0DE or its wrapper 0x0B17C0DE) are not objects.
        assert!(
            body.starts_with(b"\x7fELF"),
            "member {name} is not an ELF object (LLVM bitcode?)"
        );
    }
    println!("liblidarpose_flight.a: {} member(s)", members.len());

    let sections = stdout_of(Command::new("readelf").arg("-SW").arg(flight));
    let named = |s: &str| {
        sections
            .lines()
            .filter(|l| l.split_whitespace().any(|w| w == s))
            .map(str::to_string)
            .collect::<Vec<_>>()
    };
    for bitcode in [".llvmbc", ".llvmcmd"] {
        assert!(
            named(bitcode).is_empty(),
            "{bitcode} left in the flight archive"
        );
    }
    let notes = named(".note.GNU-stack");
    assert_eq!(
        notes.len(),
        members.len(),
        "every member needs a .note.GNU-stack:\n{sections}"
    );
    for note in &notes {
        // [Nr] Name Type Address Off Size ES Flg Lk Inf Al: Flg is empty for a plain note,
        // "X" asks for an executable stack.
        let f: Vec<&str> = note
            .split(']')
            .nth(1)
            .expect("section line")
            .split_whitespace()
            .collect();
        assert_eq!(f[1], "PROGBITS", "{note}");
        assert_eq!(
            f.len(),
            9,
            ".note.GNU-stack has flags (X: executable stack): {note}"
        );
    }

    // For comparison: the staticlib's members that carry bitcode or lack the note.
    let original = stdout_of(Command::new("readelf").arg("-SW").arg(static_library()));
    let (mut bitcode, mut no_note, mut member) = (0, Vec::new(), None::<String>);
    let mut has_note = false;
    let mut close = |member: &Option<String>, has_note: bool| {
        if let Some(m) = member {
            if !has_note {
                no_note.push(m.clone());
            }
        }
    };
    for l in original.lines() {
        if let Some(m) = l.strip_prefix("File: ") {
            close(&member, has_note);
            member = Some(m.to_string());
            has_note = false;
        } else if l.contains("] .note.GNU-stack ") {
            has_note = true;
        } else if l.contains("] .llvmbc ") {
            bitcode += 1;
        }
    }
    close(&member, has_note);
    println!(
        "liblidarpose.a: {bitcode} members with .llvmbc, {} without .note.GNU-stack",
        no_note.len()
    );
}

#[test]
fn programs_linked_with_it_have_a_non_executable_stack_and_run() {
    let flight = flight_archive();
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("archive");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("dir");
    // The application also defines a function named as one of tract's assembly kernels
    // (unprefixed globals in liblidarpose.a, where the application's definition would
    // silently replace tract's): with the flight archive the two stay apart.
    let kernel = defined_globals(&static_library())
        .into_iter()
        .find(|s| s.starts_with("fma_mmm_f32_"))
        .expect("a tract kernel symbol (fma_mmm_f32_*) in liblidarpose.a");
    let src = dir.join("app.c");
    std::fs::write(
        &src,
        format!(
            "#include <stdio.h>\n#include \"lidarpose.h\"\n\
             int {kernel}(void) {{ return 42; }}\n\
             const char *app_version(void) {{ return lidarpose_version(); }}\n\
             int main(void) {{ printf(\"%s %d\\n\", app_version(), {kernel}()); return 0; }}\n"
        ),
    )
    .expect("source");
    let libs = ["-lpthread", "-ldl", "-lm", "-lrt", "-lgcc_s", "-lc"];
    let gcc = |extra: &[&str], out: &Path| {
        let mut cmd = Command::new("gcc");
        cmd.args(["-std=c11", "-Wall", "-Wextra", "-Werror", "-fPIC"])
            .args(extra)
            .arg("-I")
            .arg(root().join("include"))
            .arg(&src)
            .arg(flight)
            .arg("-Wl,--fatal-warnings")
            .args(libs)
            .arg("-o")
            .arg(out);
        let (ok, text) = run(&mut cmd);
        assert!(ok, "{cmd:?} failed:\n{text}");
    };
    let gnu_stack = |path: &Path| {
        let phdrs = stdout_of(Command::new("readelf").arg("-lW").arg(path));
        let line = phdrs
            .lines()
            .find(|l| l.trim_start().starts_with("GNU_STACK"))
            .unwrap_or_else(|| panic!("{}: no GNU_STACK segment:\n{phdrs}", path.display()))
            .to_string();
        // GNU_STACK Offset VirtAddr PhysAddr FileSiz MemSiz Flg Align
        let flags = line.split_whitespace().nth(6).expect("flags").to_string();
        println!("{}: {}", path.display(), line.trim());
        assert!(
            flags.starts_with('R') && !flags.contains('E'),
            "{}: executable stack ({line})",
            path.display()
        );
    };

    let exe = dir.join("app");
    gcc(&[], &exe);
    gnu_stack(&exe);
    let (ok, text) = run(&mut Command::new(&exe));
    assert!(
        ok && text.starts_with("lidarpose ") && text.trim_end().ends_with(" 42"),
        "the program failed:\n{text}"
    );
    // Both definitions are in the program: the application's global one and the library's
    // own, local.
    let symtab = stdout_of(Command::new("nm").arg(&exe));
    let mut kinds: Vec<&str> = symtab
        .lines()
        .filter_map(|l| {
            let f: Vec<&str> = l.split_whitespace().collect();
            (f.len() == 3 && f[2] == kernel).then_some(f[1])
        })
        .collect();
    kinds.sort_unstable();
    println!("{kernel} in the program: {kinds:?} (T: the application's, t: tract's)");
    assert_eq!(
        kinds,
        ["T", "t"],
        "{kernel}: the library's copy is not kept apart"
    );

    // A shared library over the archive: links with -z defs, exports the C ABI and its own
    // function only, and its stack is not executable.
    let so = dir.join("libapp.so");
    gcc(&["-shared", "-Wl,-z,defs"], &so);
    gnu_stack(&so);
    let mut want = cdylib_exports();
    want.extend([
        "app_version".to_string(),
        "main".to_string(),
        kernel.clone(),
    ]);
    assert_eq!(
        dynamic_exports(&so),
        want,
        "libapp.so exports more than the C ABI"
    );

    // The cdylib's stack is not executable either.
    gnu_stack(&deps_dir().join("liblidarpose.so"));
}
