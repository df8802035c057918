//! The C ABI (feature `capi`): the engine behind an opaque handle. `include/lidarpose.h` is
//! generated from this file by cbindgen (`lidarpose-capi`'s header test regenerates and
//! diffs it); the C library is the `lidarpose-capi` crate (staticlib and cdylib), which also
//! installs the frame arena as its global allocator.
//!
//! Rules, repeated in the header:
//! * Every function returns a `lidarpose_status` (0 = `LIDARPOSE_STATUS_OK`); output
//!   arguments are written only on success.
//! * Null pointers are checked and refused with `LIDARPOSE_STATUS_NULL_POINTER`.
//! * No panic crosses the boundary: each entry point runs inside `catch_unwind`. A handle
//!   that caught one answers `LIDARPOSE_STATUS_PANIC` until it is freed.
//! * Ownership: `lidarpose_new` allocates the handle (at init), `lidarpose_free` releases it;
//!   the caller keeps ownership of every buffer it passes, which is only read during the call.
//! * Threads: a handle is used by one thread at a time (calls on one handle must not overlap);
//!   distinct handles may be used concurrently from distinct threads.
#![allow(unsafe_code)]

use core::ffi::{c_char, CStr};
use std::boxed::Box;
use std::cell::RefCell;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

use nalgebra::{Matrix3, Rotation3};

use crate::engine::{Engine, EngineConfig, Estimate, InitError};
use crate::error::Error;
use crate::health::Health;
use crate::profile::Sensor;
use crate::refine::{BackEnd, RefineConfig};

mod memory;
mod status;
pub use memory::{lidarpose_arena_bytes_needed, lidarpose_handle_arena, ArenaStats};
pub use status::Status;

/// The refinement (`lidarpose_config.refine`).
#[repr(u32)]
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum RefineMode {
    /// The sensor profile's shipped setting (`lidarpose_config_default` writes its
    /// iterations and stride into `refine_iterations` and `refine_stride`), with the
    /// profile's solution remapping: on the VLP-16 drone profile each Gauss–Newton step
    /// keeps only the directions whose normalized eigenvalue is at least 0.1, and the
    /// network's pose stands along the others, whose axes the health word then marks
    /// weak (`LIDARPOSE_HEALTH_WEAK_AXIS`, `refine_weak_axes`); the flash and HDL-32E
    /// profiles take the full step. Every profile registers against the older scan.
    ///
    /// Memory, fixed at `lidarpose_new` and never grown: two grids of 48 bytes a cell
    /// (flash 128 × 128: 786,432 bytes; VLP-16 16 × 1800: 1,382,400; HDL-32E 32 × 2170:
    /// 3,333,120). The local map (`refine_back_end`; no profile uses it by default) adds
    /// `slots · (8 + 3 · points_per_voxel) · 4` bytes, 4,194,304 at its defaults.
    Default = 0,
    /// Off: the network's pose is the answer.
    Off = 1,
    /// Projective point-to-plane with `refine_iterations` (1–16) and `refine_stride`
    /// (1–64).
    Projective = 2,
}

/// What the newer scan registers against (`lidarpose_config.refine_back_end`), with
/// `LIDARPOSE_REFINE_MODE_DEFAULT` or `LIDARPOSE_REFINE_MODE_PROJECTIVE`.
#[repr(u32)]
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum RefineBackEnd {
    /// The sensor profile's: the older scan on every profile.
    Default = 0,
    /// The older scan alone (projective association on the sensor grid).
    Pair = 1,
    /// The local map of earlier scans alone (a voxel hash of `slots · points_per_voxel`
    /// points in the handle's memory, 4,194,304 bytes more at the defaults), seeded by the
    /// network's pose; each applied estimate adds its scan to the map.
    LocalMap = 2,
    /// The older scan, then the local map seeded by that result.
    Both = 3,
}

/// Deskew of each newer scan before its grid is built (`lidarpose_config.refine_deskew`):
/// every point moved to the sweep's end with the network's pose of the pair as a constant
/// velocity. Spinning sensors only: `LIDARPOSE_REFINE_DESKEW_ON` on the flash profile is
/// `LIDARPOSE_STATUS_INVALID_CONFIG`.
#[repr(u32)]
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum RefineDeskew {
    /// The sensor profile's: off on every profile.
    Default = 0,
    /// Off.
    Off = 1,
    /// On.
    On = 2,
}

/// The model's input modality (`lidarpose_config.modality`; the paper's §3.1). A model declares
/// its own (`lidarpose.modality` in its metadata); `lidarpose_new` refuses a model whose
/// modality is not the configuration's with `LIDARPOSE_STATUS_MODALITY_MISMATCH`, and
/// `lidarpose_last_error` names both.
#[repr(u32)]
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum InputModality {
    /// The orthographic depth projections onto XY, XZ and YZ (the shipped flight models).
    Depth = 0,
    /// The flash LiDAR's range, slope and elevation images (the paper's PANGU modality,
    /// models/flight_rse.onnx); only `LIDARPOSE_SENSOR_FLASH_LUNAR` has it.
    Rse = 1,
}

/// Init-time configuration. Fill it with `lidarpose_config_default`, then change fields.
#[repr(C)]
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Config {
    /// A `lidarpose_sensor` value.
    pub sensor: u32,
    /// Scan capacity in points, at most 1048576 (2^20); a larger scan is refused. 0: the
    /// profile's (131072).
    pub max_points: u32,
    /// Non-zero: apply `extrinsic`.
    pub has_extrinsic: u32,
    /// E, row-major: rotation from the input's sensor frame to the frame the model was
    /// trained in. Applied to the points, undone on the output. Must be a rotation
    /// (orthonormal to 1e-4, det +1).
    pub extrinsic: [f32; 9],
    /// Nominal frame period, ns, for the frame-gap flag. 0: the profile's.
    pub frame_period_ns: u64,
    /// Frame arena bytes reserved at init, at most 4294967296 (4 GiB). 0: 32 MiB.
    pub arena_bytes: u64,
    /// A `lidarpose_refine_mode` value.
    pub refine: u32,
    /// Gauss–Newton iterations with `LIDARPOSE_REFINE_MODE_PROJECTIVE`.
    pub refine_iterations: u32,
    /// Subsampling stride over the grid cells with `LIDARPOSE_REFINE_MODE_PROJECTIVE`.
    pub refine_stride: u32,
    /// Non-zero: `lidarpose_new` refuses a model file whose SHA-256 is not
    /// `expected_sha256` (`LIDARPOSE_STATUS_MODEL_DIGEST_MISMATCH`). The shipped models'
    /// digests are in models/golden/manifest.json; `lidarpose_model_digest` gives a handle's.
    pub has_expected_sha256: u32,
    /// The expected SHA-256 of the model file, 32 bytes.
    pub expected_sha256: [u8; 32],
    /// A `lidarpose_input_modality` value: what the model reads. The default is the
    /// profile's depth projections.
    pub modality: u32,
    /// A `lidarpose_refine_back_end` value: what the refinement registers against.
    pub refine_back_end: u32,
    /// A `lidarpose_refine_deskew` value.
    pub refine_deskew: u32,
}

/// One estimate. All frames as in `lidarpose-core`'s `pose` module.
#[repr(C)]
#[derive(Copy, Clone, Debug, Default, PartialEq)]
pub struct CEstimate {
    /// R of eq. 1 (`S_{k+1} = R S_k + T`), row-major, from the previous scan's frame into
    /// this one's, in the input's sensor frame.
    pub rotation: [f32; 9],
    /// T of eq. 1, metres.
    pub translation: [f32; 3],
    /// W_T_L(k) position, metres, W = the sensor frame of the sequence's first scan.
    pub position: [f64; 3],
    /// W_T_L(k) orientation as a unit quaternion, `w, x, y, z`.
    pub orientation: [f64; 4],
    /// The network's 12 raw outputs (eq. 3), model frame, before so3 and scaling.
    pub raw: [f32; 12],
    /// The health word.
    pub health: Health,
}

/// The opaque engine handle.
pub struct Handle {
    engine: Engine,
    poisoned: bool,
}

/// What the last failed call on this thread found wrong: a NUL-terminated text in a fixed
/// buffer (written without allocation, so a refused scan stays off the system allocator;
/// longer texts are cut at [`LAST_ERROR_BYTES`] − 1 bytes).
#[repr(C)]
struct LastError {
    text: [u8; LAST_ERROR_BYTES],
    len: usize,
}

/// The size of the `lidarpose_last_error` buffer, NUL included.
const LAST_ERROR_BYTES: usize = 512;

impl core::fmt::Write for LastError {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        for &b in s.as_bytes() {
            if self.len + 1 >= LAST_ERROR_BYTES {
                break;
            }
            if let Some(slot) = self.text.get_mut(self.len) {
                *slot = if b == 0 { b' ' } else { b };
                self.len += 1;
            }
        }
        Ok(())
    }
}

std::thread_local! {
    static LAST_ERROR: RefCell<LastError> =
        const { RefCell::new(LastError { text: [0; LAST_ERROR_BYTES], len: 0 }) };
}

/// Replaces this thread's last error with `args`.
fn set_last_error(args: core::fmt::Arguments<'_>) {
    let _ = LAST_ERROR.try_with(|e| {
        if let Ok(mut e) = e.try_borrow_mut() {
            e.len = 0;
            let _ = core::fmt::Write::write_fmt(&mut *e, args);
            let end = e.len;
            if let Some(nul) = e.text.get_mut(end) {
                *nul = 0;
            }
        }
    });
}

/// A refusal (at init or of a scan): its status, with the text for `lidarpose_last_error`.
fn refuse(code: Error, args: core::fmt::Arguments<'_>) -> Status {
    set_last_error(args);
    code.into()
}

/// The library never writes to the host's console: panics (all caught at this boundary and
/// answered `LIDARPOSE_STATUS_PANIC`) print nothing. Installed once, at the first
/// `lidarpose_new` or `lidarpose_arena_bytes_needed` (the calls that can come first and
/// run the engine).
pub(crate) fn silence_panics() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| std::panic::set_hook(Box::new(|_| {})));
}

/// The first null of `args` (each a name and whether that pointer is null), refused: the
/// status, and "`call`: NAME is null" for `lidarpose_last_error`. `None` when none is null.
pub(crate) fn null_argument(call: &str, args: &[(&str, bool)]) -> Option<Status> {
    args.iter()
        .find(|(_, null)| *null)
        .map(|(name, _)| refuse(Error::NullPointer, format_args!("{call}: {name} is null")))
}

/// The arguments `lidarpose_new` and `lidarpose_arena_bytes_needed` share: the model path
/// (UTF-8) and the engine configuration of `config`, or the refusal (a null among them or
/// `out`, a path that is not UTF-8, a configuration out of range), with `last_error` set.
///
/// # Safety
/// `model_path` is null or NUL-terminated; `config` is null or points to a `Config`.
pub(crate) unsafe fn model_and_config<'a>(
    call: &str,
    model_path: *const c_char,
    config: *const Config,
    out_is_null: bool,
) -> Result<(&'a Path, EngineConfig), Status> {
    let args = [
        ("model_path", model_path.is_null()),
        ("config", config.is_null()),
        ("out", out_is_null),
    ];
    if let Some(refused) = null_argument(call, &args) {
        return Err(refused);
    }
    // SAFETY: non-null and NUL-terminated per the contract.
    let Ok(path) = unsafe { CStr::from_ptr(model_path) }.to_str() else {
        return Err(refuse(
            Error::InvalidConfig,
            format_args!("model_path is not UTF-8"),
        ));
    };
    // SAFETY: non-null and valid per the contract.
    let ec = engine_config(unsafe { &*config })
        .map_err(|e| refuse(e.code, format_args!("{}", e.detail)))?;
    Ok((Path::new(path), ec))
}

fn guard(f: impl FnOnce() -> Status) -> Status {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or(Status::Panic)
}

/// The engine configuration of `cfg`; a refusal names the field, its value and its range.
fn engine_config(cfg: &Config) -> Result<EngineConfig, InitError> {
    let bad = |text: String| InitError::new(Error::InvalidConfig, text);
    let profile = Sensor::from_code(cfg.sensor).ok_or_else(|| {
        bad(std::format!(
            "sensor {} is not a lidarpose_sensor (0 to {})",
            cfg.sensor,
            Sensor::all().len() - 1
        ))
    })?;
    let mut ec = profile.engine_config();
    match cfg.modality {
        0 => {}
        1 => {
            let rse = profile.rse_projection().ok_or_else(|| {
                bad(std::format!(
                    "modality {} (rse) is a flash LiDAR's; sensor {} ({}) has none",
                    cfg.modality,
                    cfg.sensor,
                    profile.name()
                ))
            })?;
            ec.projection = rse;
        }
        other => {
            return Err(bad(std::format!(
                "modality {other} is not a lidarpose_input_modality (0 to 1)"
            )))
        }
    }
    if cfg.max_points > 0 {
        ec.projection.max_points = cfg.max_points as usize;
    }
    if cfg.frame_period_ns > 0 {
        ec.frame_period_ns = cfg.frame_period_ns;
    }
    if cfg.arena_bytes > 0 {
        ec.arena_bytes = usize::try_from(cfg.arena_bytes).unwrap_or(usize::MAX);
    }
    if cfg.has_expected_sha256 != 0 {
        ec.expected_sha256 = Some(cfg.expected_sha256);
    }
    if cfg.has_extrinsic != 0 {
        ec.extrinsic = Some(rotation(&cfg.extrinsic).ok_or_else(|| {
            bad("extrinsic is not a rotation (finite, orthonormal to 1e-4, det +1)".into())
        })?);
    }
    ec.refine = refine_config(cfg, profile, ec.refine)?;
    Ok(ec)
}

/// The refinement of `cfg` over the profile's `shipped` one: its mode (the profile's, off,
/// or projective with `refine_iterations` and `refine_stride`), then its back end and its
/// deskew (each the profile's where 0). A refusal names the field, its value and its range.
fn refine_config(
    cfg: &Config,
    profile: Sensor,
    shipped: RefineConfig,
) -> Result<RefineConfig, InitError> {
    let bad = |text: String| InitError::new(Error::InvalidConfig, text);
    let mut refine = match cfg.refine {
        0 => shipped,
        1 => RefineConfig::off(shipped.sensor),
        2 => {
            let (it, st) = (cfg.refine_iterations, cfg.refine_stride);
            let projective = u8::try_from(it)
                .ok()
                .zip(u16::try_from(st).ok())
                .map(|(i, s)| RefineConfig {
                    // The profile's other settings (its deskew, its back end) stay.
                    mode: crate::refine::Refinement::Projective {
                        iterations: i,
                        stride: s,
                    },
                    ..shipped
                })
                .filter(|r| r.validate().is_ok());
            projective.ok_or_else(|| {
                bad(std::format!(
                    "refine_iterations {it} (1 to {}) or refine_stride {st} (1 to {}) out of range",
                    crate::refine::MAX_ITERATIONS,
                    crate::refine::MAX_STRIDE
                ))
            })?
        }
        other => {
            return Err(bad(std::format!(
                "refine {other} is not a lidarpose_refine_mode (0 to 2)"
            )))
        }
    };
    refine.back_end = match cfg.refine_back_end {
        0 => refine.back_end,
        1 => BackEnd::FrameToFrame,
        2 => BackEnd::LocalMap,
        3 => BackEnd::Both,
        other => {
            return Err(bad(std::format!(
                "refine_back_end {other} is not a lidarpose_refine_back_end (0 to 3)"
            )))
        }
    };
    refine.deskew = match cfg.refine_deskew {
        0 => refine.deskew,
        1 => false,
        2 => true,
        other => {
            return Err(bad(std::format!(
                "refine_deskew {other} is not a lidarpose_refine_deskew (0 to 2)"
            )))
        }
    };
    refine.validate().map_err(|_| {
        bad(std::format!(
            "refine_deskew {} (on) deskews a spinning sensor's sweep; sensor {} ({}) has none",
            cfg.refine_deskew,
            cfg.sensor,
            profile.name()
        ))
    })?;
    Ok(refine)
}

/// A rotation from 9 row-major floats: finite, orthonormal to 1e-4, det +1.
fn rotation(m: &[f32; 9]) -> Option<Rotation3<f32>> {
    let m = Matrix3::from_row_slice(m);
    let orthonormal = (m.transpose() * m - Matrix3::identity()).norm() <= 1e-4;
    (m.iter().all(|v| v.is_finite()) && orthonormal && m.determinant() > 0.0)
        .then(|| Rotation3::from_matrix_unchecked(m))
}

/// Fills `out` with the defaults of `sensor` (a `lidarpose_sensor`).
///
/// # Safety
/// `out` is null or points to writable memory for one `lidarpose_config`.
#[no_mangle]
pub unsafe extern "C" fn lidarpose_config_default(sensor: u32, out: *mut Config) -> Status {
    guard(|| {
        if out.is_null() {
            return Status::NullPointer;
        }
        let Some(profile) = Sensor::from_code(sensor) else {
            let last = Sensor::all().len() - 1;
            return refuse(
                Error::InvalidConfig,
                format_args!("sensor {sensor} is not a lidarpose_sensor (0 to {last})"),
            );
        };
        let (refine_iterations, refine_stride) = profile.refine_iterations_stride();
        let cfg = Config {
            sensor,
            max_points: 0,
            has_extrinsic: 0,
            extrinsic: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            frame_period_ns: 0,
            arena_bytes: 0,
            refine: RefineMode::Default as u32,
            refine_iterations: u32::from(refine_iterations),
            refine_stride: u32::from(refine_stride),
            has_expected_sha256: 0,
            expected_sha256: [0; 32],
            modality: InputModality::Depth as u32,
            refine_back_end: RefineBackEnd::Default as u32,
            refine_deskew: RefineDeskew::Default as u32,
        };
        // SAFETY: `out` is non-null and writable per the contract.
        unsafe { out.write(cfg) };
        Status::Ok
    })
}

/// Loads and validates the ONNX model at `model_path` (UTF-8, NUL-terminated) for `config`
/// and writes a new handle to `*out`. All memory is allocated here. On failure `*out` is
/// untouched and `lidarpose_last_error()` says what was wrong.
///
/// # Safety
/// `model_path` is null or a NUL-terminated string; `config` is null or points to a
/// `lidarpose_config`; `out` is null or writable.
#[no_mangle]
pub unsafe extern "C" fn lidarpose_new(
    model_path: *const c_char,
    config: *const Config,
    out: *mut *mut Handle,
) -> Status {
    silence_panics();
    let status = guard(|| {
        // SAFETY: per the contract.
        let (path, ec) =
            match unsafe { model_and_config("lidarpose_new", model_path, config, out.is_null()) } {
                Ok(both) => both,
                Err(refused) => return refused,
            };
        match Engine::from_path(path, ec) {
            Ok(engine) => {
                let handle = Box::new(Handle {
                    engine,
                    poisoned: false,
                });
                // SAFETY: `out` is non-null and writable per the contract.
                unsafe { out.write(Box::into_raw(handle)) };
                Status::Ok
            }
            Err(e) => refuse(e.code, format_args!("{e}")),
        }
    });
    if status == Status::Panic {
        set_last_error(format_args!(
            "an internal panic was caught in lidarpose_new"
        ));
    }
    status
}

/// Frees a handle from `lidarpose_new`. Null is accepted and ignored.
///
/// # Safety
/// `handle` is null or a handle from `lidarpose_new` that is not used again.
#[no_mangle]
pub unsafe extern "C" fn lidarpose_free(handle: *mut Handle) {
    if handle.is_null() {
        return;
    }
    let _ = catch_unwind(AssertUnwindSafe(|| {
        // SAFETY: the handle came from `Box::into_raw` in `lidarpose_new`.
        drop(unsafe { Box::from_raw(handle) });
    }));
}

/// Runs one scan: `n` points of `xyz[3 * i + 0..3]` (x, y, z in metres, in the input's
/// sensor frame), taken at `t_ns`, and writes the estimate to `*out` on success. A failed
/// scan (empty, over capacity, all invalid, time going backwards, ...) changes no state:
/// the next good scan carries on.
///
/// # Safety
/// `handle` is null or live; `xyz` is null or readable for `3 * n` floats; `out` is null or
/// writable.
#[no_mangle]
pub unsafe extern "C" fn lidarpose_push_scan(
    handle: *mut Handle,
    xyz: *const f32,
    n: usize,
    t_ns: u64,
    out: *mut CEstimate,
) -> Status {
    // SAFETY: the caller's contract is this function's.
    unsafe { lidarpose_push_scan_with_prior(handle, xyz, n, t_ns, core::ptr::null(), out) }
}

/// `lidarpose_push_scan` with a rotation prior for this scan (for example from the IMU):
/// `rotation_prior[9]`, row-major, R of eq. 1 from the previous scan's frame into this one's
/// in the input's sensor frame, or null for none. It seeds the refinement and is checked
/// against the estimate (`LIDARPOSE_HEALTH_PRIOR_DISAGREES`). A prior that is not a
/// rotation (non-finite, not orthonormal to 1e-4, det −1) is `LIDARPOSE_STATUS_INVALID_CONFIG`
/// and changes no state.
///
/// # Safety
/// As `lidarpose_push_scan`; `rotation_prior` is null or readable for 9 floats.
#[no_mangle]
pub unsafe extern "C" fn lidarpose_push_scan_with_prior(
    handle: *mut Handle,
    xyz: *const f32,
    n: usize,
    t_ns: u64,
    rotation_prior: *const f32,
    out: *mut CEstimate,
) -> Status {
    guard(|| {
        let args = [
            ("handle", handle.is_null()),
            ("xyz", xyz.is_null()),
            ("out", out.is_null()),
        ];
        if let Some(refused) = null_argument("push_scan", &args) {
            return refused;
        }
        // SAFETY: `rotation_prior` is null or readable for 9 floats per the contract.
        let prior = match unsafe { read_prior(rotation_prior) } {
            Ok(p) => p,
            Err(refused) => return refused,
        };
        // SAFETY: live handle, used by one thread at a time, per the contract.
        let h = unsafe { &mut *handle };
        if h.poisoned {
            return refuse(
                Error::Panic,
                format_args!("push_scan: this handle caught an internal panic; free it"),
            );
        }
        // SAFETY: `xyz` holds 3n floats; `[f32; 3]` has the alignment of `f32`. The engine
        // refuses n = 0 and n above the capacity itself.
        let points = unsafe { core::slice::from_raw_parts(xyz.cast::<[f32; 3]>(), n) };
        let result = catch_unwind(AssertUnwindSafe(|| {
            h.engine.step_with_prior(points, t_ns, prior.as_ref())
        }));
        let estimate = match result {
            Ok(Ok(e)) => e,
            Ok(Err(e)) => return scan_refused(&h.engine, e, n, t_ns),
            Err(_) => {
                h.poisoned = true;
                return refuse(
                    Error::Panic,
                    format_args!("push_scan: an internal panic was caught; free the handle"),
                );
            }
        };
        // SAFETY: `out` is non-null and writable per the contract.
        unsafe { out.write(CEstimate::from(&estimate)) };
        Status::Ok
    })
}

/// The rotation prior at `rotation_prior` (null: none), or its refusal
/// (`InvalidConfig`) when it is not a rotation.
///
/// # Safety
/// `rotation_prior` is null or readable for 9 floats.
unsafe fn read_prior(rotation_prior: *const f32) -> Result<Option<Rotation3<f32>>, Status> {
    if rotation_prior.is_null() {
        return Ok(None);
    }
    // SAFETY: non-null and readable for 9 floats per the contract.
    let m = unsafe { rotation_prior.cast::<[f32; 9]>().read_unaligned() };
    rotation(&m).map(Some).ok_or_else(|| {
        refuse(
            Error::InvalidConfig,
            format_args!(
                "push_scan: rotation_prior is not a rotation (finite, orthonormal to 1e-4, det +1)"
            ),
        )
    })
}

/// A refused scan's status, with the scan, the capacity and the frame arena named for
/// `lidarpose_last_error`.
fn scan_refused(engine: &Engine, e: Error, n: usize, t_ns: u64) -> Status {
    let capacity = engine.config().projection.max_points;
    let a = engine.arena_stats().unwrap_or_default();
    refuse(
        e,
        format_args!(
            "push_scan: scan of {n} points (capacity {capacity}) at t_ns {t_ns}: {e} \
             (frame arena {} bytes, high-water {})",
            a.capacity, a.high_water
        ),
    )
}

impl From<&Estimate> for CEstimate {
    fn from(estimate: &Estimate) -> Self {
        let r = estimate.relative.rotation.matrix();
        let q = estimate.pose.rotation;
        let t = estimate.pose.translation.vector;
        CEstimate {
            rotation: [
                r.m11, r.m12, r.m13, r.m21, r.m22, r.m23, r.m31, r.m32, r.m33,
            ],
            translation: estimate.relative.translation.into(),
            position: [t.x, t.y, t.z],
            orientation: [q.w, q.i, q.j, q.k],
            raw: estimate.raw,
            health: estimate.health,
        }
    }
}

/// Forgets the sequence: zero LSTM state, empty projector, W reset. The next scan is a
/// reset frame (`LIDARPOSE_HEALTH_RESET`).
///
/// # Safety
/// `handle` is null or live.
#[no_mangle]
pub unsafe extern "C" fn lidarpose_reset(handle: *mut Handle) -> Status {
    guard(|| {
        if handle.is_null() {
            return Status::NullPointer;
        }
        // SAFETY: live handle per the contract.
        let h = unsafe { &mut *handle };
        if h.poisoned {
            return refuse(
                Error::Panic,
                format_args!("reset: this handle caught an internal panic; free it"),
            );
        }
        h.engine.reset();
        Status::Ok
    })
}

/// Writes the SHA-256 of the model file `handle` was made from to `out[0..32]`.
///
/// # Safety
/// `handle` is null or live; `out` is null or writable for 32 bytes.
#[no_mangle]
pub unsafe extern "C" fn lidarpose_model_digest(handle: *const Handle, out: *mut u8) -> Status {
    guard(|| {
        let args = [("handle", handle.is_null()), ("out", out.is_null())];
        if let Some(refused) = null_argument("model_digest", &args) {
            return refused;
        }
        // SAFETY: live handle per the contract.
        let digest = unsafe { &*handle }.engine.model_digest();
        // SAFETY: `out` is writable for 32 bytes per the contract.
        unsafe { core::ptr::copy_nonoverlapping(digest.as_ptr(), out, digest.len()) };
        Status::Ok
    })
}

/// The library version, its tract version and the model contract it implements. Static.
#[no_mangle]
pub extern "C" fn lidarpose_version() -> *const c_char {
    const V: &CStr = c"lidarpose 0.1.0 (tract 0.23.10, model contract 2; loads 1 and 2)";
    V.as_ptr()
}

/// A static description of a status code (unknown codes included). Never null.
#[no_mangle]
pub extern "C" fn lidarpose_status_str(status: u32) -> *const c_char {
    let s: &CStr = match Error::from_code(status) {
        _ if status == Status::Ok as u32 => c"ok",
        Some(e) => e.as_cstr(),
        None => c"unknown status",
    };
    s.as_ptr()
}

/// What the last failed call on this thread found wrong, naming the field or argument and
/// its value (for example which metadata field differs, or the scan's size against the
/// capacity), or "" if none failed yet. The text lives in a buffer of this thread's, valid for
/// the thread's life; the next failing call on the thread replaces it.
#[no_mangle]
pub extern "C" fn lidarpose_last_error() -> *const c_char {
    LAST_ERROR
        .try_with(|e| e.as_ptr().cast::<LastError>())
        .ok()
        .and_then(|e| {
            // SAFETY: the thread-local outlives this call; only its address is taken, and the
            // text array is the first field of a `repr(C)` struct.
            let text: *const [u8; LAST_ERROR_BYTES] = unsafe { core::ptr::addr_of!((*e).text) };
            (!text.is_null()).then_some(text.cast::<c_char>())
        })
        .unwrap_or(c"".as_ptr())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn status_codes_are_the_error_codes() {
        for e in Error::ALL {
            assert_eq!(Status::from(e) as u32, e.code());
            // SAFETY: static NUL-terminated strings.
            let s = unsafe { CStr::from_ptr(lidarpose_status_str(e.code())) };
            assert_ne!(s.to_str().unwrap(), "unknown status", "{e:?}");
        }
        let unknown = unsafe { CStr::from_ptr(lidarpose_status_str(99)) };
        assert_eq!(unknown.to_str().unwrap(), "unknown status");
    }

    #[test]
    fn the_limits_the_header_states_are_the_engines() {
        // `lidarpose_config`'s docs and the header's rules give these numbers.
        assert_eq!(crate::projection::MAX_POINTS, 1_048_576);
        assert_eq!(EngineConfig::MAX_ARENA_BYTES, 4_294_967_296);
    }

    #[test]
    fn last_error_names_the_field_without_allocating_and_cuts_long_texts() {
        set_last_error(format_args!("max_points {} is above the ceiling", 7));
        // SAFETY: a NUL-terminated thread-local buffer.
        let text = unsafe { CStr::from_ptr(lidarpose_last_error()) };
        assert_eq!(text.to_str().unwrap(), "max_points 7 is above the ceiling");
        let long = "x".repeat(2 * LAST_ERROR_BYTES);
        set_last_error(format_args!("{long}\0tail"));
        let text = unsafe { CStr::from_ptr(lidarpose_last_error()) };
        assert_eq!(text.to_bytes().len(), LAST_ERROR_BYTES - 1);
    }

    /// `Status` is generated from `Error`'s list (its variants, codes and docs in
    /// core/src/error.rs) into core/src/capi/status.rs, which cbindgen reads. This fails when
    /// the two part; `LIDARPOSE_BLESS=1 cargo test --release -p lidarpose-core --features capi
    /// status_is_generated` rewrites the file.
    #[test]
    fn status_is_generated_from_error() {
        let fresh = status_source(include_str!("error.rs"));
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("src/capi/status.rs");
        if std::env::var_os("LIDARPOSE_BLESS").is_some() {
            std::fs::write(&path, &fresh).unwrap();
            return;
        }
        let committed = std::fs::read_to_string(&path).unwrap_or_default();
        assert!(
            committed == fresh,
            "core/src/capi/status.rs is out of date; regenerate it with LIDARPOSE_BLESS=1 \
             cargo test --release -p lidarpose-core --features capi status_is_generated"
        );
    }

    /// The variants of `pub enum Error` in `error_rs`: (doc lines, name, code).
    fn error_variants(error_rs: &str) -> Vec<(Vec<String>, String, u32)> {
        let body = error_rs
            .split("pub enum Error {")
            .nth(1)
            .and_then(|b| b.split("\n}").next())
            .expect("error.rs holds `pub enum Error { … }`");
        let mut docs = Vec::new();
        let mut out = Vec::new();
        for line in body.lines().map(str::trim) {
            if let Some(d) = line.strip_prefix("///") {
                docs.push(d.trim_start().to_string());
            } else if let Some((name, code)) =
                line.strip_suffix(',').and_then(|l| l.split_once(" = "))
            {
                out.push((
                    std::mem::take(&mut docs),
                    name.to_string(),
                    code.parse().unwrap(),
                ));
            }
        }
        // The parse saw exactly the variants the compiler sees.
        let seen: Vec<(String, u32)> = out.iter().map(|(_, n, c)| (n.clone(), *c)).collect();
        let want: Vec<(String, u32)> = Error::ALL
            .iter()
            .map(|e| (std::format!("{e:?}"), e.code()))
            .collect();
        assert_eq!(seen, want, "error.rs parsed");
        out
    }

    fn status_source(error_rs: &str) -> String {
        use std::fmt::Write as _;
        let variants = error_variants(error_rs);
        let mut s = String::new();
        let _ = writeln!(
            s,
            "//! Generated from `Error`'s list (core/src/error.rs) by the test"
        );
        let _ = writeln!(
            s,
            "//! `capi::tests::status_is_generated_from_error`: do not edit."
        );
        let _ = writeln!(s);
        let _ = writeln!(s, "use crate::error::Error;");
        let _ = writeln!(s);
        let _ = writeln!(s, "/// Status of every call. The numbers are the core's `Error` codes; 0 is success. A code is");
        let _ = writeln!(s, "/// never reused for another meaning.");
        let _ = writeln!(s, "#[repr(u32)]");
        let _ = writeln!(s, "#[derive(Copy, Clone, Debug, PartialEq, Eq)]");
        let _ = writeln!(s, "pub enum Status {{");
        let _ = writeln!(s, "    /// Success.");
        let _ = writeln!(s, "    Ok = 0,");
        for (docs, name, code) in &variants {
            for d in docs {
                let _ = writeln!(s, "    /// {d}");
            }
            let _ = writeln!(s, "    {name} = {code},");
        }
        let _ = writeln!(s, "}}");
        let _ = writeln!(s);
        let _ = writeln!(s, "impl From<Error> for Status {{");
        let _ = writeln!(s, "    fn from(e: Error) -> Status {{");
        let _ = writeln!(s, "        match e {{");
        for (_, name, _) in &variants {
            let _ = writeln!(s, "            Error::{name} => Status::{name},");
        }
        let _ = writeln!(s, "        }}");
        let _ = writeln!(s, "    }}");
        let _ = writeln!(s, "}}");
        s
    }
}
