//! A `#![no_std]` static library over the core's frame path: projection into a ring held in
//! the caller's buffer, the pair, so3, the refinement (its two grids in a second caller's
//! buffer) and pose accumulation; and the `rse` modality's range, slope and elevation images
//! with the alignment on their range image (`lp_noalloc_rse`). It has no global allocator, so
//! if anything on that path used `alloc`, this library would fail to link
//! ("no global memory allocator found"). `check.sh` builds it, inspects its symbols, builds
//! the `with-alloc` negative control (which must fail), and links it into a C program.
#![no_std]

use core::panic::PanicInfo;
use lidarpose_core::align::Aligner;
use lidarpose_core::profile::Sensor;
use lidarpose_core::refine::Refiner;
use lidarpose_core::{so3, Error, PoseAccumulator, ProjectionConfig, Projector, RelativePose};
use nalgebra::Matrix3;

#[cfg(feature = "with-alloc")]
extern crate alloc;

#[panic_handler]
fn panic(_: &PanicInfo) -> ! {
    loop {}
}

/// The precompiled `core` refers to the unwinding personality even under panic = "abort";
/// nothing here unwinds, so an empty one satisfies the linker of a C program.
#[no_mangle]
pub extern "C" fn rust_eh_personality() {}

/// Floats of ring storage for the default configuration (2 slots of 3 · 128 · 32).
pub const STORAGE_LEN: usize = 2 * 3 * 128 * 32;
/// Floats of refinement storage on the 128 × 128 flash grid (2 grids of 6 per cell).
pub const REFINE_STORAGE_LEN: usize = 2 * 6 * 128 * 128;

/// Floats of ring and scratch storage of the flash profile's `rse` projection (3 slots of
/// 3 · 64 · 64, then the organized scan of 6 · 128 · 128).
pub const RSE_STORAGE_LEN: usize = 3 * 3 * 64 * 64 + 6 * 128 * 128;
/// Floats of the `rse` alignment's storage (11 planes of 64 · 64).
pub const RSE_ALIGN_STORAGE_LEN: usize = 11 * 64 * 64;

/// Makes the `rse` images of `n_scans` consecutive scans of `n` points each (as
/// [`lp_noalloc_run`]) with the flash profile's `rse` projection in `storage`
/// (`RSE_STORAGE_LEN` floats) and aligns each pair's range images in `align_storage`
/// (`RSE_ALIGN_STORAGE_LEN` floats). Returns the occupied range pixels of the last pair, or
/// a negative error code.
///
/// # Safety
/// `xyz` must point to `3 · n · n_scans` floats, `storage` to `RSE_STORAGE_LEN` floats and
/// `align_storage` to `RSE_ALIGN_STORAGE_LEN` floats.
#[no_mangle]
pub unsafe extern "C" fn lp_noalloc_rse(
    xyz: *const f32,
    n: usize,
    n_scans: usize,
    storage: *mut f32,
    align_storage: *mut f32,
) -> i64 {
    if xyz.is_null() || storage.is_null() || align_storage.is_null() {
        return -(Error::BufferSize.code() as i64);
    }
    // SAFETY: the caller guarantees the lengths.
    let storage = unsafe { core::slice::from_raw_parts_mut(storage, RSE_STORAGE_LEN) };
    let align_storage =
        unsafe { core::slice::from_raw_parts_mut(align_storage, RSE_ALIGN_STORAGE_LEN) };
    let all = unsafe { core::slice::from_raw_parts(xyz as *const [f32; 3], n * n_scans) };
    match run_rse(all, n, storage, align_storage) {
        Ok(v) => v as i64,
        Err(e) => -(e.code() as i64),
    }
}

fn run_rse(
    all: &[[f32; 3]],
    n: usize,
    storage: &mut [f32],
    align_storage: &mut [f32],
) -> Result<usize, Error> {
    let cfg = Sensor::FlashLunar
        .rse_projection()
        .ok_or(Error::InvalidConfig)?;
    let align = Sensor::FlashLunar
        .rse_alignment(&cfg)
        .ok_or(Error::InvalidConfig)?;
    let mut projector = Projector::new(cfg, storage)?;
    let mut aligner = Aligner::new(align, align_storage)?;
    let mut occupied = 0;
    for scan in all.chunks(n.max(1)) {
        let report = projector.push(scan)?;
        if let (true, Some(pair)) = (report.pair_ready, projector.pair()) {
            // A non-finite fit is an error of its own (`NonFinite`).
            aligner.features(pair.older(), pair.newer())?;
            occupied = pair
                .newer()
                .get(..cfg.plane_len())
                .map_or(0, |range| range.iter().filter(|&&v| v > 0.0).count());
        }
    }
    Ok(occupied)
}

/// Projects `n_scans` consecutive scans of `n` points each (`xyz`, 3n floats per scan, one
/// scan after another) with the default (paper) configuration, using `storage`
/// (`STORAGE_LEN` floats), refines each pair on the flash grid in `refine_storage`
/// (`REFINE_STORAGE_LEN` floats), accumulates the poses, and returns the number of occupied
/// pixels of the last pair, or a negative error code.
///
/// # Safety
/// `xyz` must point to `3 · n · n_scans` floats, `storage` to `STORAGE_LEN` floats and
/// `refine_storage` to `REFINE_STORAGE_LEN` floats.
#[no_mangle]
pub unsafe extern "C" fn lp_noalloc_run(
    xyz: *const f32,
    n: usize,
    n_scans: usize,
    storage: *mut f32,
    refine_storage: *mut f32,
) -> i64 {
    if xyz.is_null() || storage.is_null() || refine_storage.is_null() {
        return -(Error::BufferSize.code() as i64);
    }
    // SAFETY: the caller guarantees the lengths.
    let storage = unsafe { core::slice::from_raw_parts_mut(storage, STORAGE_LEN) };
    let refine_storage =
        unsafe { core::slice::from_raw_parts_mut(refine_storage, REFINE_STORAGE_LEN) };
    let all = unsafe { core::slice::from_raw_parts(xyz as *const [f32; 3], n * n_scans) };
    #[cfg(feature = "with-alloc")]
    let _boxed = alloc::boxed::Box::new(n);
    match run(all, n, storage, refine_storage) {
        Ok(v) => v as i64,
        Err(e) => -(e.code() as i64),
    }
}

fn run(
    all: &[[f32; 3]],
    n: usize,
    storage: &mut [f32],
    refine_storage: &mut [f32],
) -> Result<usize, Error> {
    let mut projector = Projector::new(ProjectionConfig::default(), storage)?;
    let mut refiner = Refiner::new(
        Sensor::FlashLunar.refine(),
        refine_storage,
    )?;
    let mut poses = PoseAccumulator::new();
    let mut occupied = 0;
    for scan in all.chunks(n.max(1)) {
        let report = projector.push(scan)?;
        refiner.prepare(scan);
        if report.pair_ready {
            // Stand-in for the network output: a slightly non-orthonormal identity.
            let raw = Matrix3::new(1.01, 0.02, 0.0, -0.01, 0.99, 0.0, 0.0, 0.0, 1.0);
            let rel = RelativePose {
                rotation: so3::nearest_rotation(&raw)?,
                translation: nalgebra::Vector3::new(0.0, 0.0, 0.1),
            };
            let refined = refiner.refine(&rel);
            poses.push(&refined.relative);
            if let Some(pair) = projector.pair() {
                occupied = pair.newer().iter().filter(|&&v| v > 0.0).count();
            }
        }
        refiner.commit();
    }
    Ok(occupied)
}
