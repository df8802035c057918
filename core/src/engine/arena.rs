//! The frame arenas: one bounded, O(1) (TLSF) allocator per engine, over a region the engine
//! allocates at init and gives back when it is dropped. Each serves every allocation the
//! runtime makes inside that engine's frames.
//!
//! tract allocates on every call (about 90 allocations and 3 MiB per frame with a reused
//! state). Flight software must not call the system allocator after init, so the engine
//! runs each frame inside a [`FrameScope`] of its own [`HandleArena`]; while a scope is open
//! on a thread, the global allocator [`FrameArena`] serves that thread's allocations from
//! that arena. Everything else (other threads, init, the host program) goes to the wrapped
//! allocator as usual.
//!
//! * Install it once per program: `#[global_allocator] static A: FrameArena<System> =
//!   FrameArena::new(System);`. The C library (`lidarpose-capi`) does; Rust users may.
//!   Without it the engine reserves no arena, still runs, and sets `HEALTH_ARENA_OFF`.
//! * Per handle: an engine's arena, its budget (`arena_bytes`), its high-water mark and its
//!   overflow count are its own ([`HandleArena::stats`]); at most [`MAX_ARENAS`] engines
//!   hold one at a time (`Error::TooManyHandles` past that).
//! * Frees and reallocations are routed by address, so a block keeps its arena for life,
//!   whichever thread frees it.
//! * Dropping the engine returns its region to the system. A block that outlives the engine
//!   (for example a runtime's thread-local scratch buffer that grew inside a frame) keeps
//!   the region alive, *retired*, until that block is freed; then the region goes back.
//! * Exhaustion is not an abort: the allocation falls back to the wrapped allocator and is
//!   counted; the engine turns that count into `Error::ArenaExhausted` for the frame, and
//!   its init proves the budget by warm-up inferences inside the arena.
//! * TLSF (Masmano et al. 2004, via the `rlsf` crate) gives O(1) allocate and free, so the
//!   frame's cost does not depend on the heap's history.
#![allow(unsafe_code)]

use core::alloc::{GlobalAlloc, Layout};
use core::cell::{Cell, UnsafeCell};
use core::mem::MaybeUninit;
use core::ptr::NonNull;
use core::sync::atomic::{AtomicBool, AtomicU64, AtomicU8, AtomicUsize, Ordering};

use crate::Error;

/// How many engines may hold a frame arena at once, process-wide.
pub const MAX_ARENAS: usize = 64;

/// The alignment of an arena's region.
const REGION_ALIGN: usize = 64;

/// TLSF with 2^28 (256 MiB) as the largest block class and 16 sub-classes per class.
type Pool = rlsf::Tlsf<'static, u32, u16, 28, 16>;

/// A slot's life: free → claimed (an engine is setting it up) → live → free, or live →
/// retired (the engine is gone, some block is not) → free.
const FREE: u8 = 0;
const CLAIMED: u8 = 1;
const LIVE: u8 = 2;
const RETIRED: u8 = 3;

/// No frame scope open on this thread.
const NO_SLOT: usize = usize::MAX;

std::thread_local! {
    /// The slot whose frame scope is open on this thread, or [`NO_SLOT`]. Const-initialized
    /// with no destructor, so reading it from inside the allocator never allocates.
    static CURRENT: Cell<usize> = const { Cell::new(NO_SLOT) };
}

struct Slot {
    lock: AtomicBool,
    pool: UnsafeCell<Pool>,
    state: AtomicU8,
    /// `[start, end)` of the region, written before the slot turns live.
    start: AtomicUsize,
    end: AtomicUsize,
    in_use: AtomicUsize,
    high_water: AtomicUsize,
    /// Allocations this full arena passed to the wrapped allocator.
    overflows: AtomicU64,
    /// Calls that reached the wrapped allocator while this arena's scope was open
    /// (overflows, and frees or reallocations of blocks allocated before the scope).
    system_calls_in_frame: AtomicU64,
}

// SAFETY: `pool` is only touched with `lock` held (see `Slot::with_pool`); every other field
// is atomic.
unsafe impl Sync for Slot {}

impl Slot {
    const fn new() -> Slot {
        Slot {
            lock: AtomicBool::new(false),
            pool: UnsafeCell::new(Pool::new()),
            state: AtomicU8::new(FREE),
            start: AtomicUsize::new(0),
            end: AtomicUsize::new(0),
            in_use: AtomicUsize::new(0),
            high_water: AtomicUsize::new(0),
            overflows: AtomicU64::new(0),
            system_calls_in_frame: AtomicU64::new(0),
        }
    }

    fn with_pool<R>(&self, f: impl FnOnce(&mut Pool) -> R) -> R {
        while self
            .lock
            .compare_exchange_weak(false, true, Ordering::Acquire, Ordering::Relaxed)
            .is_err()
        {
            core::hint::spin_loop();
        }
        // SAFETY: the lock is held, so this is the only reference to the pool.
        let r = f(unsafe { &mut *self.pool.get() });
        self.lock.store(false, Ordering::Release);
        r
    }

    fn holds(&self, a: usize) -> bool {
        matches!(self.state.load(Ordering::Acquire), LIVE | RETIRED)
            && a >= self.start.load(Ordering::Relaxed)
            && a < self.end.load(Ordering::Relaxed)
    }

    fn allocate(&self, layout: Layout) -> Option<NonNull<u8>> {
        let p = self.with_pool(|pool| pool.allocate(layout))?;
        let now = self.in_use.fetch_add(layout.size(), Ordering::Relaxed) + layout.size();
        self.high_water.fetch_max(now, Ordering::Relaxed);
        Some(p)
    }

    /// Frees a block of this arena. Returns the region when that was the last block of a
    /// retired arena: the caller gives it back to the system.
    ///
    /// # Safety
    /// `p` is a live block of this arena with `layout`.
    unsafe fn free(&self, p: NonNull<u8>, layout: Layout) -> Option<(usize, usize)> {
        self.with_pool(|pool| {
            // SAFETY: per the contract.
            unsafe { pool.deallocate(p, layout.align()) };
            let left = self.in_use.fetch_sub(layout.size(), Ordering::Relaxed) - layout.size();
            (left == 0 && self.state.load(Ordering::Acquire) == RETIRED).then(|| {
                self.state.store(FREE, Ordering::Release);
                self.region()
            })
        })
    }

    fn region(&self) -> (usize, usize) {
        let start = self.start.load(Ordering::Relaxed);
        (start, self.end.load(Ordering::Relaxed) - start)
    }

    fn stats(&self) -> ArenaStats {
        let (_, capacity) = self.region();
        ArenaStats {
            installed: INSTALLED.load(Ordering::Relaxed),
            arenas: 1,
            capacity,
            in_use: self.in_use.load(Ordering::Relaxed),
            high_water: self.high_water.load(Ordering::Relaxed),
            overflows: self.overflows.load(Ordering::Relaxed),
            system_calls_in_frame: self.system_calls_in_frame.load(Ordering::Relaxed),
        }
    }
}

static SLOTS: [Slot; MAX_ARENAS] = [const { Slot::new() }; MAX_ARENAS];
/// One past the highest slot ever claimed: the address routing scans no further.
static SLOTS_SEEN: AtomicUsize = AtomicUsize::new(0);
static INSTALLED: AtomicBool = AtomicBool::new(false);
/// Process-wide sums of the per-slot counters, kept past a slot's reuse.
static OVERFLOWS: AtomicU64 = AtomicU64::new(0);
static SYSTEM_CALLS_IN_FRAME: AtomicU64 = AtomicU64::new(0);

fn current() -> Option<&'static Slot> {
    let ix = CURRENT.try_with(Cell::get).unwrap_or(NO_SLOT);
    SLOTS.get(ix)
}

fn owner(ptr: *mut u8) -> Option<&'static Slot> {
    let a = ptr as usize;
    let n = SLOTS_SEEN.load(Ordering::Acquire).min(MAX_ARENAS);
    SLOTS.iter().take(n).find(|s| s.holds(a))
}

fn count_system_call_in_frame(slot: &Slot) {
    slot.system_calls_in_frame.fetch_add(1, Ordering::Relaxed);
    SYSTEM_CALLS_IN_FRAME.fetch_add(1, Ordering::Relaxed);
}

/// The global allocator that serves frame scopes from their engine's arena and everything
/// else from `A` (usually `std::alloc::System`).
pub struct FrameArena<A> {
    fallback: A,
}

impl<A> FrameArena<A> {
    /// Wraps `fallback`, which serves everything outside frame scopes.
    pub const fn new(fallback: A) -> Self {
        FrameArena { fallback }
    }

    /// The wrapped allocator.
    pub fn fallback(&self) -> &A {
        &self.fallback
    }
}

impl<A: GlobalAlloc> FrameArena<A> {
    /// Frees `ptr` into its arena, or returns false when no arena holds it.
    ///
    /// # Safety
    /// `ptr` is a live block with `layout`.
    unsafe fn free_in_arena(&self, ptr: *mut u8, layout: Layout) -> bool {
        let (Some(slot), Some(p)) = (owner(ptr), NonNull::new(ptr)) else {
            return false;
        };
        // SAFETY: `p` is a live block of `slot`'s pool with `layout`.
        if let Some((start, len)) = unsafe { slot.free(p, layout) } {
            // The last block of a retired arena: its region goes back to the system, which
            // gave it (the region was allocated outside any frame scope).
            if let Ok(l) = Layout::from_size_align(len, REGION_ALIGN) {
                // SAFETY: the region came from `fallback` with this layout, and no slot
                // routes to it any more.
                unsafe { self.fallback.dealloc(start as *mut u8, l) };
            }
        }
        true
    }
}

// SAFETY: arena blocks come from rlsf under their slot's lock and are routed back to it by
// address; every other block is passed to `fallback` unchanged, with the same layout.
unsafe impl<A: GlobalAlloc> GlobalAlloc for FrameArena<A> {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if !INSTALLED.load(Ordering::Relaxed) {
            INSTALLED.store(true, Ordering::Relaxed);
        }
        if let Some(slot) = current() {
            if let Some(p) = slot.allocate(layout) {
                return p.as_ptr();
            }
            slot.overflows.fetch_add(1, Ordering::Relaxed);
            OVERFLOWS.fetch_add(1, Ordering::Relaxed);
            count_system_call_in_frame(slot);
        }
        // SAFETY: forwarded with the caller's layout.
        unsafe { self.fallback.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` is live with `layout` per the caller.
        if unsafe { self.free_in_arena(ptr, layout) } {
            return;
        }
        if let Some(slot) = current() {
            count_system_call_in_frame(slot);
        }
        // SAFETY: `ptr` came from `fallback` with this layout.
        unsafe { self.fallback.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let owner = owner(ptr);
        if let Some(slot) = owner {
            if let (Some(p), Ok(new)) = (
                NonNull::new(ptr),
                Layout::from_size_align(new_size, layout.align()),
            ) {
                // SAFETY: `p` is a live block of this pool with `layout`.
                if let Some(q) = slot.with_pool(|pool| unsafe { pool.reallocate(p, new) }) {
                    slot.in_use.fetch_sub(layout.size(), Ordering::Relaxed);
                    let now = slot.in_use.fetch_add(new_size, Ordering::Relaxed) + new_size;
                    slot.high_water.fetch_max(now, Ordering::Relaxed);
                    return q.as_ptr();
                }
            }
        } else if current().is_none() {
            // SAFETY: `ptr` came from `fallback` with this layout.
            return unsafe { self.fallback.realloc(ptr, layout, new_size) };
        }
        // Move: an arena block that cannot grow in place, or a system block grown in a frame.
        let Ok(new_layout) = Layout::from_size_align(new_size, layout.align()) else {
            return core::ptr::null_mut();
        };
        // SAFETY: a fresh block of `new_layout`; both blocks are valid for the copied length.
        unsafe {
            let q = self.alloc(new_layout);
            if !q.is_null() {
                core::ptr::copy_nonoverlapping(ptr, q, layout.size().min(new_size));
                self.dealloc(ptr, layout);
            }
            q
        }
    }
}

/// An engine's frame arena: a slot of the process's table and the region it serves from.
/// Dropping it gives the region back (see the module docs for a block that outlives it).
pub struct HandleArena {
    slot: usize,
}

impl HandleArena {
    /// Allocates a region of `bytes` (outside any frame scope) and claims a slot for it.
    /// `Ok(None)` when [`FrameArena`] is not the global allocator: there is nothing to
    /// serve frames from, so nothing is reserved. `OutOfMemory` when the system refuses the
    /// region, `TooManyHandles` when [`MAX_ARENAS`] slots are held; nothing is kept then.
    pub fn new(bytes: usize) -> Result<Option<HandleArena>, Error> {
        if !installed() {
            return Ok(None);
        }
        let slot = SLOTS
            .iter()
            .position(|s| {
                s.state
                    .compare_exchange(FREE, CLAIMED, Ordering::AcqRel, Ordering::Relaxed)
                    .is_ok()
            })
            .ok_or(Error::TooManyHandles)?;
        let claimed = HandleArena { slot };
        let s = claimed.slot_ref();
        let (start, len) = match Layout::from_size_align(bytes, REGION_ALIGN) {
            Ok(l) if bytes > 0 => {
                // SAFETY: a non-zero layout. Outside any frame scope the global allocator
                // passes this to the system, which may refuse it (null): no abort.
                let p = unsafe { std::alloc::alloc(l) };
                if p.is_null() {
                    s.state.store(FREE, Ordering::Release);
                    core::mem::forget(claimed);
                    return Err(Error::OutOfMemory);
                }
                (p as usize, bytes)
            }
            _ => (0, 0),
        };
        s.with_pool(|pool| {
            *pool = Pool::new();
            if len > 0 {
                // SAFETY: the region is ours alone for as long as the slot holds it, and no
                // block of it is handed out but through this pool.
                let region: &'static mut [MaybeUninit<u8>] =
                    unsafe { core::slice::from_raw_parts_mut(start as *mut MaybeUninit<u8>, len) };
                pool.insert_free_block(region);
            }
        });
        s.start.store(start, Ordering::Relaxed);
        s.end.store(start + len, Ordering::Relaxed);
        s.in_use.store(0, Ordering::Relaxed);
        s.high_water.store(0, Ordering::Relaxed);
        s.overflows.store(0, Ordering::Relaxed);
        s.system_calls_in_frame.store(0, Ordering::Relaxed);
        s.state.store(LIVE, Ordering::Release);
        SLOTS_SEEN.fetch_max(slot + 1, Ordering::AcqRel);
        Ok(Some(claimed))
    }

    fn slot_ref(&self) -> &'static Slot {
        // The index came from `SLOTS.iter().position`, so it is in range; the fallback is
        // never taken.
        SLOTS.get(self.slot).unwrap_or(&PLACEHOLDER)
    }

    /// While the returned scope is alive, this thread's allocations come from this arena.
    /// Scopes do not nest: an inner scope is a no-op and leaves the outer one open.
    pub fn enter(&self) -> FrameScope {
        let slot = self.slot;
        let opened = CURRENT
            .try_with(|c| {
                if c.get() == NO_SLOT {
                    c.set(slot);
                    true
                } else {
                    false
                }
            })
            .unwrap_or(false);
        FrameScope { opened }
    }

    /// This arena's counters now.
    pub fn stats(&self) -> ArenaStats {
        self.slot_ref().stats()
    }
}

/// Never used: [`HandleArena::slot_ref`]'s answer to an index out of range.
static PLACEHOLDER: Slot = Slot::new();

impl Drop for HandleArena {
    fn drop(&mut self) {
        let s = self.slot_ref();
        let release = s.with_pool(|_| {
            if s.in_use.load(Ordering::Relaxed) == 0 {
                s.state.store(FREE, Ordering::Release);
                true
            } else {
                s.state.store(RETIRED, Ordering::Release);
                false
            }
        });
        let (start, len) = s.region();
        if let (true, Ok(l)) = (release, Layout::from_size_align(len, REGION_ALIGN)) {
            if len > 0 {
                // SAFETY: the region came from `std::alloc::alloc` with this layout in
                // `new`, no block of it is live, and the slot no longer routes to it.
                unsafe { std::alloc::dealloc(start as *mut u8, l) };
            }
        }
    }
}

/// Whether [`FrameArena`] is the global allocator (it has seen an allocation).
pub fn installed() -> bool {
    INSTALLED.load(Ordering::Relaxed)
}

/// A counter snapshot of one arena ([`HandleArena::stats`]) or of all ([`stats`]).
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub struct ArenaStats {
    /// Whether [`FrameArena`] is the global allocator (it has seen an allocation).
    pub installed: bool,
    /// Arenas counted: 1 for one engine's; for the process, the live and retired ones.
    pub arenas: usize,
    /// Bytes of the region(s).
    pub capacity: usize,
    /// Bytes requested and not yet freed.
    pub in_use: usize,
    /// The peak of `in_use` (for the process: the sum of the arenas' peaks).
    pub high_water: usize,
    /// Allocations a full arena passed to the wrapped allocator (for the process: since the
    /// start, over every arena it had).
    pub overflows: u64,
    /// Calls that reached the wrapped allocator while a frame scope was open (for the
    /// process: since the start).
    pub system_calls_in_frame: u64,
}

/// The process's totals over the arenas held now (live engines, and retired regions that a
/// block still holds).
pub fn stats() -> ArenaStats {
    let n = SLOTS_SEEN.load(Ordering::Acquire).min(MAX_ARENAS);
    let mut total = ArenaStats {
        installed: installed(),
        overflows: OVERFLOWS.load(Ordering::Relaxed),
        system_calls_in_frame: SYSTEM_CALLS_IN_FRAME.load(Ordering::Relaxed),
        ..ArenaStats::default()
    };
    for s in SLOTS.iter().take(n) {
        if matches!(s.state.load(Ordering::Acquire), LIVE | RETIRED) {
            let one = s.stats();
            total.arenas += 1;
            total.capacity += one.capacity;
            total.in_use += one.in_use;
            total.high_water += one.high_water;
        }
    }
    total
}

/// While alive, this thread's allocations are served by one engine's arena
/// ([`HandleArena::enter`]).
pub struct FrameScope {
    opened: bool,
}

impl Drop for FrameScope {
    fn drop(&mut self) {
        if self.opened {
            let _ = CURRENT.try_with(|c| c.set(NO_SLOT));
        }
    }
}

/// Counts every call that reaches `A`: wrap the system allocator in it, under
/// [`FrameArena`], and the count is the number of system-allocator calls (the zero-allocation
/// tests read it; flight software may log it).
pub struct Counting<A> {
    inner: A,
    calls: AtomicU64,
}

impl<A> Counting<A> {
    /// Wraps `inner`.
    pub const fn new(inner: A) -> Self {
        Counting {
            inner,
            calls: AtomicU64::new(0),
        }
    }

    /// Calls so far (alloc, dealloc, realloc, alloc_zeroed).
    pub fn calls(&self) -> u64 {
        self.calls.load(Ordering::Relaxed)
    }
}

// SAFETY: every call is forwarded unchanged to `inner`.
unsafe impl<A: GlobalAlloc> GlobalAlloc for Counting<A> {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        self.calls.fetch_add(1, Ordering::Relaxed);
        // SAFETY: forwarded.
        unsafe { self.inner.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        self.calls.fetch_add(1, Ordering::Relaxed);
        // SAFETY: forwarded.
        unsafe { self.inner.alloc_zeroed(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        self.calls.fetch_add(1, Ordering::Relaxed);
        // SAFETY: forwarded.
        unsafe { self.inner.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        self.calls.fetch_add(1, Ordering::Relaxed);
        // SAFETY: forwarded.
        unsafe { self.inner.realloc(ptr, layout, new_size) }
    }
}
