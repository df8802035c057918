//! The frame arena through the C ABI: what a model and configuration need
//! (`lidarpose_arena_bytes_needed`), and what one handle holds and used
//! (`lidarpose_handle_arena`). Each handle's arena is its own (see the core's
//! `engine::arena`): `lidarpose_new` reserves it and proves it by warm-up inferences, and
//! `lidarpose_free` gives it back.

use core::ffi::c_char;

use super::{
    guard, model_and_config, null_argument, refuse, silence_panics, Config, Handle, Status,
};
use crate::engine::Engine;

/// One handle's frame arena (`lidarpose_handle_arena`).
#[repr(C)]
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub struct ArenaStats {
    /// Bytes reserved for this handle (its `arena_bytes`; 0 when the library's allocator is
    /// not in use, as when the core is linked into a Rust program without it).
    pub capacity: u64,
    /// Bytes allocated from it now (buffers the runtime keeps from one frame to the next).
    pub in_use: u64,
    /// The most bytes ever allocated from it at once, the warm-up at init included.
    pub high_water: u64,
    /// Allocations it could not serve since init (each one failed its frame with
    /// `LIDARPOSE_STATUS_ARENA_EXHAUSTED`). 0 in a sized system.
    pub overflows: u64,
}

/// Writes to `*out` the frame-arena bytes the model at `model_path` needs under `config`
/// (whose `arena_bytes` is ignored): `lidarpose_new` with `arena_bytes` at least this
/// succeeds, and its frames do not exhaust the arena. Measured by warm-up inferences in a
/// generous arena (only the pages it touches are used), then proven by an engine with
/// exactly this arena; it takes about as long as two `lidarpose_new` calls.
///
/// # Safety
/// `model_path` is null or a NUL-terminated string; `config` is null or points to a
/// `lidarpose_config`; `out` is null or writable.
#[no_mangle]
pub unsafe extern "C" fn lidarpose_arena_bytes_needed(
    model_path: *const c_char,
    config: *const Config,
    out: *mut u64,
) -> Status {
    // It may be the first call into the library: panics print nothing from here on too.
    silence_panics();
    guard(|| {
        // SAFETY: per the contract.
        let (path, ec) = match unsafe {
            model_and_config("arena_bytes_needed", model_path, config, out.is_null())
        } {
            Ok(both) => both,
            Err(refused) => return refused,
        };
        match Engine::arena_bytes_needed_at(path, ec) {
            Ok(n) => {
                // SAFETY: non-null and writable per the contract.
                unsafe { out.write(n as u64) };
                Status::Ok
            }
            Err(e) => refuse(e.code, format_args!("{e}")),
        }
    })
}

/// Writes `handle`'s frame-arena figures to `*out` (for telemetry: `high_water` against
/// `capacity` is the margin left).
///
/// # Safety
/// `handle` is null or live; `out` is null or writable.
#[no_mangle]
pub unsafe extern "C" fn lidarpose_handle_arena(
    handle: *const Handle,
    out: *mut ArenaStats,
) -> Status {
    guard(|| {
        let args = [("handle", handle.is_null()), ("out", out.is_null())];
        if let Some(refused) = null_argument("handle_arena", &args) {
            return refused;
        }
        // SAFETY: live handle per the contract.
        let s = unsafe { &*handle }.engine.arena_stats().unwrap_or_default();
        let stats = ArenaStats {
            capacity: s.capacity as u64,
            in_use: s.in_use as u64,
            high_water: s.high_water as u64,
            overflows: s.overflows,
        };
        // SAFETY: non-null and writable per the contract.
        unsafe { out.write(stats) };
        Status::Ok
    })
}
