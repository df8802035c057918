//! The frame-arena budget, proven at init: an engine's arena is sized by the caller
//! (`arena_bytes`), and init runs warm-up inferences inside it, so a budget too small fails
//! there rather than at the second frame. [`needed`] finds the size a model and
//! configuration need.
//!
//! A frame's allocations are the runtime's (tract's per-call tensors); the projection, the
//! refinement and the health use buffers fixed at init. tract's shapes are fixed by the
//! model, so the warm-up on a blank pair allocates what a real frame does; the carried LSTM
//! state (a few KiB that live from one frame to the next) is covered by the margin below.

use std::format;
use std::vec;

use super::model::LoadedModel;
use super::{Engine, EngineConfig, InitError};
use crate::error::Error;

/// Inferences run inside the arena at init, after the first one on the system heap (where
/// the runtime's lazy set-up lands, once per engine). Two, so that what one frame leaves
/// allocated for the next (reused state buffers) is in place when the second runs.
pub(super) const WARM_UPS_IN_ARENA: usize = 2;

/// Inferences run on the system heap first.
const WARM_UPS_ON_THE_HEAP: usize = 2;

/// The first arena [`needed`] measures in (grown ×4 while it overflows).
const PROBE_BYTES: usize = 64 << 20;

/// Headroom over the measured high-water mark: TLSF's block headers and rounding, and the
/// carried state.
fn with_margin(high_water: usize) -> usize {
    round_up(high_water + high_water / 8 + (64 << 10))
}

fn round_up(bytes: usize) -> usize {
    bytes.div_ceil(64 << 10) * (64 << 10)
}

/// The warm-up of [`Engine::assemble`]: one inference outside the arena, then
/// [`WARM_UPS_IN_ARENA`] in it. `ArenaExhausted` when any of those overflowed it.
pub(super) fn warm_up(engine: &mut Engine) -> Result<(), InitError> {
    let blank = vec![0.0f32; engine.cfg.projection.pair_len()];
    // Any failure of the plan on real shapes shows now rather than at frame time.
    for _ in 0..WARM_UPS_ON_THE_HEAP {
        engine
            .infer(&blank)
            .map_err(|e| InitError::new(e, "the warm-up inference failed"))?;
    }
    for _ in 0..WARM_UPS_IN_ARENA {
        let scope = engine.arena.as_ref().map(|a| a.enter());
        let r = engine.infer(&blank);
        drop(scope);
        r.map_err(|e| InitError::new(e, "the warm-up inference failed"))?;
    }
    release_thread_cache(engine, &blank);
    match engine.arena_stats() {
        Some(a) if a.overflows > 0 => Err(InitError::new(
            Error::ArenaExhausted,
            format!(
                "arena_bytes {} is too small for the warm-up inferences",
                engine.cfg.arena_bytes
            ),
        )),
        _ => Ok(()),
    }
}

/// tract keeps the last inference's matrix-product scratch in a cache of the thread that ran
/// it, replaced by that thread's next inference. After a frame that block lives in the
/// engine's arena, so an engine dropped as it stands would leave its region retired (see
/// [`super::arena`]) until the thread infers again or exits. One inference outside the arena
/// moves the cache back to the system heap, and the region can go. Called at the end of the
/// warm-up and when the engine is dropped; the state it runs on is not committed.
pub(super) fn release_thread_cache(engine: &mut Engine, blank: &[f32]) {
    let _ = engine.infer(blank);
}

/// The arena bytes `loaded` needs under `cfg` (its `arena_bytes` aside): an engine in an
/// arena of [`PROBE_BYTES`] or more measures the high-water mark of its warm-up; then the
/// mark plus [`with_margin`]'s headroom is proven by an engine with exactly that arena,
/// grown by a quarter until one passes. Only the address space of the probe is reserved;
/// the pages it touches are the mark's. Needs [`super::arena::FrameArena`] as the global
/// allocator (`InvalidConfig` otherwise: without it no arena serves the frames).
pub(super) fn needed(
    loaded: &LoadedModel,
    digest: [u8; 32],
    cfg: EngineConfig,
) -> Result<usize, InitError> {
    if !super::arena::installed() {
        return Err(InitError::new(
            Error::InvalidConfig,
            "the frame arena is not the global allocator, so no arena serves the frames",
        ));
    }
    let try_with = |bytes: usize| Engine::assemble(loaded, digest, cfg.with_arena(bytes));
    let mut probe = PROBE_BYTES.max(cfg.arena_bytes);
    let high_water = loop {
        match try_with(probe) {
            Ok(engine) => break engine.arena_stats().map_or(0, |a| a.high_water),
            Err(e) if e.code == Error::ArenaExhausted && probe < EngineConfig::MAX_ARENA_BYTES => {
                probe = probe.saturating_mul(4).min(EngineConfig::MAX_ARENA_BYTES);
            }
            Err(e) => return Err(e),
        }
    };
    let mut bytes = with_margin(high_water);
    for _ in 0..8 {
        match try_with(bytes) {
            Ok(_) => return Ok(bytes),
            Err(e) if e.code == Error::ArenaExhausted => bytes = round_up(bytes + bytes / 4),
            Err(e) => return Err(e),
        }
    }
    Err(InitError::new(
        Error::ArenaExhausted,
        format!("no arena up to {bytes} bytes held the warm-up, though {probe} did"),
    ))
}

impl Drop for Engine {
    /// Gives the arena back whole: see [`release_thread_cache`]. Only when the
    /// arena holds blocks (after frames), so an engine fresh from init drops at no cost.
    fn drop(&mut self) {
        // Never while unwinding: a second panic there would abort the host.
        if !std::thread::panicking() && self.arena_stats().is_some_and(|a| a.in_use > 0) {
            if let Ok(blank) = crate::owned::filled(self.cfg.projection.pair_len(), 0.0f32) {
                release_thread_cache(self, &blank);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_margin_covers_the_mark_in_whole_64_kib_steps() {
        for hw in [0usize, 1, 65_535, 2_600_000, 31 << 20] {
            let m = with_margin(hw);
            assert!(m >= hw + hw / 8 + (64 << 10), "{hw} -> {m}");
            assert_eq!(m % (64 << 10), 0);
            assert!(m < hw + hw / 8 + (128 << 10));
        }
    }
}
