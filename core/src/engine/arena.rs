//! The frame arena: a bounded, O(1) (TLSF) allocator over a region fixed at init, which
//! serves every allocation the runtime makes inside a frame.
//!
//! tract allocates on every call (about 90 allocations and 3 MiB per frame with a reused
//! state). Flight software must not call the system allocator after init, so the engine
//! runs each frame inside a [`FrameScope`]; while a scope is open on a thread, the global
//! allocator [`FrameArena`] serves that thread's allocations from the arena. Everything else
//! (other threads, init, the host program) goes to the wrapped allocator as usual.
//!
//! * Install it once per program: `#[global_allocator] static A: FrameArena<System> =
//!   FrameArena::new(System);`. The C library (`lidarpose-capi`) does; Rust users may.
//!   Without it the engine still runs and sets `HEALTH_ARENA_OFF`.
//! * [`reserve`] sizes the region (the engine calls it at init with its configured size);
//!   a later, larger request adds a region, up to [`MAX_REGIONS`].
//! * Frees and reallocations are routed by address, so a block keeps its allocator for life.
//! * Exhaustion is not an abort: the allocation falls back to the wrapped allocator and is
//!   counted; the engine turns that count into `Error::ArenaExhausted` for the frame.
//! * TLSF (Masmano et al. 2004, via the `rlsf` crate) gives O(1) allocate and free, so the
//!   frame's cost does not depend on the heap's history.
#![allow(unsafe_code)]

use core::alloc::{GlobalAlloc, Layout};
use core::cell::{Cell, UnsafeCell};
use core::mem::MaybeUninit;
use core::ptr::NonNull;
use core::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};

/// How many regions [`reserve`] may add over the life of the program.
pub const MAX_REGIONS: usize = 4;

/// TLSF with 2^28 (256 MiB) as the largest block class and 16 sub-classes per class.
type Pool = rlsf::Tlsf<'static, u32, u16, 28, 16>;

std::thread_local! {
    /// Whether a frame scope is open on this thread. Const-initialized with no destructor,
    /// so reading it from inside the allocator never allocates.
    static IN_FRAME: Cell<bool> = const { Cell::new(false) };
}

struct Shared {
    lock: AtomicBool,
    pool: UnsafeCell<Pool>,
    /// `[start, end)` of each region, written once before the region enters the pool.
    starts: [AtomicUsize; MAX_REGIONS],
    ends: [AtomicUsize; MAX_REGIONS],
    regions: AtomicUsize,
    capacity: AtomicUsize,
    in_use: AtomicUsize,
    high_water: AtomicUsize,
    /// Allocations a full arena passed to the wrapped allocator.
    overflows: AtomicU64,
    /// Calls that reached the wrapped allocator while a frame scope was open (overflows,
    /// and frees or reallocations of blocks allocated before the scope).
    system_calls_in_frame: AtomicU64,
    installed: AtomicBool,
}

// SAFETY: `pool` is only touched with `lock` held (see `with_pool`); every other field is
// atomic.
unsafe impl Sync for Shared {}

#[allow(clippy::declare_interior_mutable_const)]
const ZERO: AtomicUsize = AtomicUsize::new(0);

static SHARED: Shared = Shared {
    lock: AtomicBool::new(false),
    pool: UnsafeCell::new(Pool::new()),
    starts: [ZERO; MAX_REGIONS],
    ends: [ZERO; MAX_REGIONS],
    regions: AtomicUsize::new(0),
    capacity: AtomicUsize::new(0),
    in_use: AtomicUsize::new(0),
    high_water: AtomicUsize::new(0),
    overflows: AtomicU64::new(0),
    system_calls_in_frame: AtomicU64::new(0),
    installed: AtomicBool::new(false),
};

fn with_pool<R>(f: impl FnOnce(&mut Pool) -> R) -> R {
    while SHARED
        .lock
        .compare_exchange_weak(false, true, Ordering::Acquire, Ordering::Relaxed)
        .is_err()
    {
        core::hint::spin_loop();
    }
    // SAFETY: the lock is held, so this is the only reference to the pool.
    let r = f(unsafe { &mut *SHARED.pool.get() });
    SHARED.lock.store(false, Ordering::Release);
    r
}

fn in_frame() -> bool {
    IN_FRAME.try_with(Cell::get).unwrap_or(false)
}

fn in_arena(ptr: *mut u8) -> bool {
    let a = ptr as usize;
    let n = SHARED.regions.load(Ordering::Acquire).min(MAX_REGIONS);
    SHARED
        .starts
        .iter()
        .zip(SHARED.ends.iter())
        .take(n)
        .any(|(s, e)| a >= s.load(Ordering::Relaxed) && a < e.load(Ordering::Relaxed))
}

fn account_alloc(size: usize) {
    let now = SHARED.in_use.fetch_add(size, Ordering::Relaxed) + size;
    SHARED.high_water.fetch_max(now, Ordering::Relaxed);
}

fn account_free(size: usize) {
    SHARED.in_use.fetch_sub(size, Ordering::Relaxed);
}

/// The global allocator that serves frame scopes from the arena and everything else from
/// `A` (usually `std::alloc::System`).
pub struct FrameArena<A> {
    fallback: A,
}

impl<A> FrameArena<A> {
    /// Wraps `fallback`, which serves everything outside frame scopes.
    pub const fn new(fallback: A) -> Self {
        FrameArena { fallback }
    }
}

// SAFETY: arena blocks come from rlsf under the lock and are routed back to it by address;
// every other block is passed to `fallback` unchanged, with the same layout.
unsafe impl<A: GlobalAlloc> GlobalAlloc for FrameArena<A> {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if !SHARED.installed.load(Ordering::Relaxed) {
            SHARED.installed.store(true, Ordering::Relaxed);
        }
        if in_frame() {
            if let Some(p) = with_pool(|pool| pool.allocate(layout)) {
                account_alloc(layout.size());
                return p.as_ptr();
            }
            SHARED.overflows.fetch_add(1, Ordering::Relaxed);
            SHARED.system_calls_in_frame.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: forwarded with the caller's layout.
        unsafe { self.fallback.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        if in_arena(ptr) {
            if let Some(p) = NonNull::new(ptr) {
                // SAFETY: `p` was allocated by this pool with `layout.align()`.
                with_pool(|pool| unsafe { pool.deallocate(p, layout.align()) });
                account_free(layout.size());
            }
            return;
        }
        if in_frame() {
            SHARED.system_calls_in_frame.fetch_add(1, Ordering::Relaxed);
        }
        // SAFETY: `ptr` came from `fallback` with this layout.
        unsafe { self.fallback.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if in_arena(ptr) {
            if let (Some(p), Ok(new)) = (
                NonNull::new(ptr),
                Layout::from_size_align(new_size, layout.align()),
            ) {
                // SAFETY: `p` is a live block of this pool with `layout`.
                if let Some(q) = with_pool(|pool| unsafe { pool.reallocate(p, new) }) {
                    account_free(layout.size());
                    account_alloc(new_size);
                    return q.as_ptr();
                }
            }
        } else if !in_frame() {
            // SAFETY: `ptr` came from `fallback` with this layout.
            return unsafe { self.fallback.realloc(ptr, layout, new_size) };
        }
        // Move: arena block that cannot grow in place, or a system block grown in a frame.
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

/// Makes the arena at least `bytes` large: the first call creates the region (from the
/// wrapped allocator, at init), later calls add a region only if the capacity is smaller.
/// Returns the capacity; `InvalidConfig` when [`MAX_REGIONS`] are already in use,
/// `OutOfMemory` when the system refuses the region (nothing is added then).
pub fn reserve(bytes: usize) -> Result<usize, crate::Error> {
    static RESERVING: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _one_at_a_time = RESERVING.lock().unwrap_or_else(|e| e.into_inner());
    let have = SHARED.capacity.load(Ordering::Acquire);
    if have >= bytes {
        return Ok(have);
    }
    let add = bytes - have;
    let ix = SHARED.regions.load(Ordering::Acquire);
    let (Some(s), Some(e)) = (SHARED.starts.get(ix), SHARED.ends.get(ix)) else {
        return Err(crate::Error::InvalidConfig);
    };
    // The region is allocated outside any frame scope, from the wrapped allocator, and lives
    // for the rest of the program. A refusal is an error, never an abort.
    let mut bytes_of_region = std::vec::Vec::<MaybeUninit<u8>>::new();
    bytes_of_region
        .try_reserve_exact(add)
        .map_err(|_| crate::Error::OutOfMemory)?;
    bytes_of_region.resize(add, MaybeUninit::uninit());
    let region: &'static mut [MaybeUninit<u8>] =
        std::boxed::Box::leak(bytes_of_region.into_boxed_slice());
    let start = region.as_ptr() as usize;
    s.store(start, Ordering::Relaxed);
    e.store(start + add, Ordering::Relaxed);
    SHARED.regions.store(ix + 1, Ordering::Release);
    with_pool(|pool| {
        pool.insert_free_block(region);
    });
    SHARED.capacity.fetch_add(add, Ordering::AcqRel);
    Ok(have + add)
}

/// A counter snapshot of the arena.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq)]
pub struct ArenaStats {
    /// Whether [`FrameArena`] is the global allocator (it has seen an allocation).
    pub installed: bool,
    /// Bytes in all regions.
    pub capacity: usize,
    /// Bytes requested and not yet freed.
    pub in_use: usize,
    /// The peak of `in_use`.
    pub high_water: usize,
    /// Allocations a full arena passed to the wrapped allocator.
    pub overflows: u64,
    /// Calls that reached the wrapped allocator while a frame scope was open.
    pub system_calls_in_frame: u64,
}

/// The arena's counters now.
pub fn stats() -> ArenaStats {
    ArenaStats {
        installed: SHARED.installed.load(Ordering::Relaxed),
        capacity: SHARED.capacity.load(Ordering::Relaxed),
        in_use: SHARED.in_use.load(Ordering::Relaxed),
        high_water: SHARED.high_water.load(Ordering::Relaxed),
        overflows: SHARED.overflows.load(Ordering::Relaxed),
        system_calls_in_frame: SHARED.system_calls_in_frame.load(Ordering::Relaxed),
    }
}

/// While alive, this thread's allocations are served by the arena. Scopes do not nest: an
/// inner scope is a no-op and leaves the outer one open.
pub struct FrameScope {
    opened: bool,
}

impl FrameScope {
    /// Opens a scope on this thread.
    pub fn enter() -> Self {
        let opened = IN_FRAME.try_with(|f| !f.replace(true)).unwrap_or(false);
        FrameScope { opened }
    }
}

impl Drop for FrameScope {
    fn drop(&mut self) {
        if self.opened {
            let _ = IN_FRAME.try_with(|f| f.set(false));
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

impl<A> FrameArena<A> {
    /// The wrapped allocator.
    pub fn fallback(&self) -> &A {
        &self.fallback
    }
}
