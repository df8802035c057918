//! The lidarpose C library. It links the core's C ABI (`lidarpose_core::capi`, declared in
//! `include/lidarpose.h`) into `liblidarpose.a` and `liblidarpose.so`, and installs the frame
//! arena as the library's global allocator, so that after `lidarpose_new` the frame path
//! never calls the system allocator.
//!
//! The allocator counts the calls that reach the system allocator
//! ([`system_allocator_calls`]), which the zero-allocation test reads.

use lidarpose_core::engine::arena::{Counting, FrameArena};
use std::alloc::System;

pub use lidarpose_core::capi::*;

#[global_allocator]
static ALLOCATOR: FrameArena<Counting<System>> = FrameArena::new(Counting::new(System));

/// Calls that reached the system allocator so far, from any thread.
pub fn system_allocator_calls() -> u64 {
    ALLOCATOR.fallback().calls()
}
