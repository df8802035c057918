//! Link arguments of the shared library alone (`liblidarpose.so`; issue #18, its size): the
//! toolchain's default linker for this target is rust-lld, which folds identical functions
//! (`--icf=safe`: only those whose address is never taken, from LLVM's address-significance
//! tables, so no function-pointer comparison can change) and packs the relative relocations
//! (`-z pack-relative-relocs`, glibc ≥ 2.36). The test binaries, the staticlib and the rlib
//! link as before. Set `LIDARPOSE_PLAIN_LINK=1` to leave them out (a linker without them).

fn main() {
    println!("cargo:rerun-if-env-changed=LIDARPOSE_PLAIN_LINK");
    let target = std::env::var("TARGET").unwrap_or_default();
    let plain = std::env::var_os("LIDARPOSE_PLAIN_LINK").is_some_and(|v| v == "1");
    if target == "x86_64-unknown-linux-gnu" && !plain {
        println!("cargo:rustc-cdylib-link-arg=-Wl,--icf=safe");
        println!("cargo:rustc-cdylib-link-arg=-Wl,-z,pack-relative-relocs");
    }
}
