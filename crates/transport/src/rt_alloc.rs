//! A global allocator for the real-time loop threads: after start-up they never call the system
//! allocator for small blocks.
//!
//! Why: iceoryx2 0.10 takes one heap block per loaned sample (`Publisher::loan_uninit` wraps
//! the chunk's state in an `Rc`, `ChunkMutSharedState::new`; every publish path of its API goes
//! through it), so a 1 kHz loop that publishes would call `malloc` every tick.
//!
//! How: a thread that calls [`register`] gets one of [`POOLS`] pools of [`BLOCKS`] blocks of
//! [`BLOCK`] bytes, carved from a static arena and touched once at registration (so
//! `mlockall` keeps them resident and the loop never page-faults on them). On that thread an
//! allocation that fits a block pops one from the pool's free list: a few loads and stores,
//! no lock, no syscall. A block freed on its own thread goes back to that list; one freed on
//! another thread is pushed onto the pool's lock-free "remote" stack, which the owner takes
//! whole when its list runs dry. A request that does not fit, or an empty pool, is a *miss*:
//! it is served by the system allocator and counted ([`Registration::misses`], [`misses`]),
//! never a panic. Every other thread, and every block not from the arena, goes straight to the
//! system allocator (one range check on free).
//!
//! The allocator also counts, on a thread that asks for it ([`counted`]), how many allocations
//! went to the system allocator and how many the pool served: the allocation tests and the
//! benches measure with it (one global allocator per executable, so counting lives here too).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::{Cell, UnsafeCell};
use std::marker::PhantomData;
use std::ptr::null_mut;
use std::sync::atomic::{AtomicPtr, AtomicU64, AtomicU8, Ordering};

/// Bytes per block, and the largest alignment served (blocks are `BLOCK`-aligned). iceoryx2's
/// per-loan block is 48 bytes.
pub const BLOCK: usize = 256;
/// Blocks per pool (32 KiB): far more than a loop holds at once (one loan at a time).
pub const BLOCKS: usize = 128;
/// Pools in the arena: threads registered at the same time (a pool is reused once its thread's
/// [`Registration`] is dropped). 512 KiB of address space; only pools in use are touched.
pub const POOLS: usize = 16;
const POOL_BYTES: usize = BLOCK * BLOCKS;

/// The global allocator. Install it once per executable:
/// `#[global_allocator] static ALLOC: transport::rt_alloc::RtAlloc = transport::rt_alloc::RtAlloc;`
pub struct RtAlloc;

#[repr(C, align(4096))]
struct Arena(UnsafeCell<[u8; POOLS * POOL_BYTES]>);
// SAFETY: blocks are handed out to one owner at a time by the free lists below.
unsafe impl Sync for Arena {}
static ARENA: Arena = Arena(UnsafeCell::new([0; POOLS * POOL_BYTES]));

/// A free block's first word: the next free block.
struct Free {
    next: *mut Free,
}

const UNUSED: u8 = 0;
const OWNED: u8 = 1;
const RELEASED: u8 = 2;

struct Pool {
    state: AtomicU8,
    /// The owner's free list. Only the owning thread touches it (Relaxed: plain moves); it is
    /// atomic so a later owner can take it over after a release.
    local: AtomicPtr<Free>,
    /// Blocks freed by other threads (a Treiber stack that the owner takes whole with a swap,
    /// so it is free of ABA).
    remote: AtomicPtr<Free>,
    misses: AtomicU64,
}

#[allow(clippy::declare_interior_mutable_const)]
const POOL_INIT: Pool = Pool {
    state: AtomicU8::new(UNUSED),
    local: AtomicPtr::new(null_mut()),
    remote: AtomicPtr::new(null_mut()),
    misses: AtomicU64::new(0),
};
static POOL: [Pool; POOLS] = [POOL_INIT; POOLS];
/// Misses of pools since released (so [`misses`] stays a process total).
static RELEASED_MISSES: AtomicU64 = AtomicU64::new(0);

const NONE: usize = usize::MAX;
thread_local! {
    /// This thread's pool, or NONE.
    static MINE: Cell<usize> = const { Cell::new(NONE) };
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static SYSTEM_ALLOCS: Cell<u64> = const { Cell::new(0) };
    static POOL_ALLOCS: Cell<u64> = const { Cell::new(0) };
}

fn arena_base() -> usize {
    ARENA.0.get() as usize
}

/// The pool a pointer belongs to, if it is from the arena.
#[inline]
fn pool_of(p: *mut u8) -> Option<usize> {
    let off = (p as usize).wrapping_sub(arena_base());
    (off < POOLS * POOL_BYTES).then_some(off / POOL_BYTES)
}

#[inline]
fn fits(l: Layout) -> bool {
    l.size() <= BLOCK && l.align() <= BLOCK
}

#[inline]
fn note(counter: &'static std::thread::LocalKey<Cell<u64>>) {
    // try_with: no panic during thread teardown, when the thread-locals are gone.
    if COUNTING.try_with(Cell::get).unwrap_or(false) {
        let _ = counter.try_with(|c| c.set(c.get() + 1));
    }
}

/// Pop a block of this thread's pool `i`, refilling from the remote stack when empty.
#[inline]
fn pop(i: usize) -> *mut u8 {
    let pool = &POOL[i];
    let mut head = pool.local.load(Ordering::Relaxed);
    if head.is_null() {
        head = pool.remote.swap(null_mut(), Ordering::Acquire);
        if head.is_null() {
            return null_mut();
        }
    }
    // SAFETY: `head` is a free block of this pool; its first word is the link.
    let next = unsafe { (*head).next };
    pool.local.store(next, Ordering::Relaxed);
    head.cast()
}

#[inline]
fn push(i: usize, p: *mut u8) {
    let pool = &POOL[i];
    let block = p.cast::<Free>();
    if MINE.try_with(Cell::get).unwrap_or(NONE) == i {
        // SAFETY: the block is free now and BLOCK-aligned, room for the link.
        unsafe { (*block).next = pool.local.load(Ordering::Relaxed) };
        pool.local.store(block, Ordering::Relaxed);
        return;
    }
    let mut head = pool.remote.load(Ordering::Relaxed);
    loop {
        // SAFETY: as above; nobody else holds this block.
        unsafe { (*block).next = head };
        match pool
            .remote
            .compare_exchange_weak(head, block, Ordering::Release, Ordering::Relaxed)
        {
            Ok(_) => return,
            Err(h) => head = h,
        }
    }
}

#[inline]
fn system_alloc(l: Layout, zeroed: bool) -> *mut u8 {
    note(&SYSTEM_ALLOCS);
    // SAFETY: forwarded as the caller gave it.
    unsafe {
        if zeroed {
            System.alloc_zeroed(l)
        } else {
            System.alloc(l)
        }
    }
}

#[inline]
fn alloc_impl(l: Layout, zeroed: bool) -> *mut u8 {
    let mine = MINE.try_with(Cell::get).unwrap_or(NONE);
    if mine == NONE {
        return system_alloc(l, zeroed);
    }
    let p = if fits(l) { pop(mine) } else { null_mut() };
    if p.is_null() {
        POOL[mine].misses.fetch_add(1, Ordering::Relaxed);
        return system_alloc(l, zeroed);
    }
    note(&POOL_ALLOCS);
    if zeroed {
        // SAFETY: the block has BLOCK >= l.size() bytes.
        unsafe { p.write_bytes(0, l.size()) };
    }
    p
}

// SAFETY: arena blocks are BLOCK-aligned and BLOCK bytes, served only for layouts that fit, and
// owned by exactly one holder (free list, remote stack or caller) at a time; everything else is
// the system allocator's. The thread-locals are const-initialised without destructors: they
// never allocate.
unsafe impl GlobalAlloc for RtAlloc {
    #[inline]
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        alloc_impl(l, false)
    }
    #[inline]
    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        alloc_impl(l, true)
    }
    #[inline]
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        match pool_of(p) {
            Some(i) => push(i, p),
            None => unsafe { System.dealloc(p, l) },
        }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, new_size: usize) -> *mut u8 {
        if pool_of(p).is_none() {
            if MINE.try_with(Cell::get).unwrap_or(NONE) == NONE {
                note(&SYSTEM_ALLOCS);
                return unsafe { System.realloc(p, l, new_size) };
            }
        } else if new_size <= BLOCK {
            // The block already has room (the alignment is unchanged by realloc).
            return p;
        }
        // SAFETY: the caller guarantees a valid non-zero size for `l.align()`.
        let new_l = unsafe { Layout::from_size_align_unchecked(new_size, l.align()) };
        let q = alloc_impl(new_l, false);
        if !q.is_null() {
            // SAFETY: both live, distinct, at least min(old, new) bytes.
            unsafe {
                std::ptr::copy_nonoverlapping(p, q, l.size().min(new_size));
                self.dealloc(p, l);
            }
        }
        q
    }
}

/// Why [`register`] failed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RegisterError {
    /// This thread already has a pool.
    AlreadyRegistered,
    /// All [`POOLS`] pools are held by other threads.
    NoPoolLeft,
}

impl std::fmt::Display for RegisterError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::AlreadyRegistered => write!(f, "this thread already has a real-time allocation pool"),
            Self::NoPoolLeft => write!(f, "all {POOLS} real-time allocation pools are in use"),
        }
    }
}
impl std::error::Error for RegisterError {}

/// This thread's pool; dropping it gives the pool back (blocks still in use elsewhere return
/// to it when they are freed). Not `Send`: it belongs to the thread that registered.
pub struct Registration {
    pool: usize,
    _not_send: PhantomData<*const ()>,
}

impl Registration {
    /// Allocations on this thread the pool could not serve (too large, or the pool empty),
    /// served by the system allocator instead.
    pub fn misses(&self) -> u64 {
        POOL[self.pool].misses.load(Ordering::Relaxed)
    }
    /// Whether [`RtAlloc`] is this executable's global allocator: without it the pool is never
    /// used (a library's tests, an executable that did not install it).
    pub fn active(&self) -> bool {
        let b = std::hint::black_box(Box::new(0u64));
        pool_of((&*b as *const u64).cast_mut().cast()) == Some(self.pool)
    }
}

impl Drop for Registration {
    fn drop(&mut self) {
        let _ = MINE.try_with(|m| m.set(NONE));
        let pool = &POOL[self.pool];
        RELEASED_MISSES.fetch_add(pool.misses.swap(0, Ordering::Relaxed), Ordering::Relaxed);
        // Release: the next owner sees the free list as this thread left it.
        pool.state.store(RELEASED, Ordering::Release);
    }
}

/// Give this thread a pool of its own, filled and touched now (call it before the loop, after
/// `mlockall` if the thread locks memory). Real-time loops call it on their own thread.
pub fn register() -> Result<Registration, RegisterError> {
    if MINE.try_with(Cell::get).unwrap_or(NONE) != NONE {
        return Err(RegisterError::AlreadyRegistered);
    }
    for (i, pool) in POOL.iter().enumerate() {
        let prev = if pool
            .state
            .compare_exchange(RELEASED, OWNED, Ordering::Acquire, Ordering::Relaxed)
            .is_ok()
        {
            RELEASED
        } else if pool
            .state
            .compare_exchange(UNUSED, OWNED, Ordering::Acquire, Ordering::Relaxed)
            .is_ok()
        {
            UNUSED
        } else {
            continue;
        };
        if prev == UNUSED {
            // Link every block (writing each one faults its page in), last to first.
            let base = arena_base() + i * POOL_BYTES;
            let mut head: *mut Free = null_mut();
            for k in (0..BLOCKS).rev() {
                let block = (base + k * BLOCK) as *mut Free;
                // SAFETY: inside the arena, BLOCK-aligned, owned by nobody yet.
                unsafe { block.write(Free { next: head }) };
                head = block;
            }
            pool.local.store(head, Ordering::Relaxed);
        } else {
            // A reused pool: touch its free blocks again (a page may have been swapped out).
            let mut p = pool.local.load(Ordering::Relaxed);
            while !p.is_null() {
                // SAFETY: a free block of this pool.
                p = unsafe { std::ptr::read_volatile(&(*p).next) };
            }
        }
        let _ = MINE.try_with(|m| m.set(i));
        return Ok(Registration {
            pool: i,
            _not_send: PhantomData,
        });
    }
    Err(RegisterError::NoPoolLeft)
}

/// [`register`] for a node's loop thread: a failure is logged and the loop runs on the system
/// allocator (never a reason not to run). `None` also where [`RtAlloc`] is not installed.
pub fn register_loop() -> Option<Registration> {
    match register() {
        Ok(reg) if reg.active() => Some(reg),
        Ok(_) => {
            tracing::debug!("no real-time allocation pool: RtAlloc is not this executable's global allocator");
            None
        }
        Err(e) => {
            tracing::warn!("the loop runs without a real-time allocation pool: {e}");
            None
        }
    }
}

/// At a loop's end: a line naming how many allocations of the loop thread missed its pool
/// (each a call to the system allocator; iceoryx2 sets up a connection with large blocks when a
/// reader joins); silent when none did.
pub fn report_loop(reg: &Option<Registration>) {
    if let Some(n) = reg.as_ref().map(Registration::misses).filter(|&n| n > 0) {
        tracing::info!(
            "{n} allocation(s) on the loop thread missed its real-time pool ({BLOCKS} blocks of {BLOCK} B) and went to the system allocator"
        );
    }
}

/// Pool misses of the whole process so far, every pool (released ones included).
pub fn misses() -> u64 {
    RELEASED_MISSES.load(Ordering::Relaxed) + POOL.iter().map(|p| p.misses.load(Ordering::Relaxed)).sum::<u64>()
}

/// Allocations counted on one thread by [`counted`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Counts {
    /// Calls that reached the system allocator (`malloc`, `realloc`).
    pub system: u64,
    /// Allocations a registered thread's pool served.
    pub pool: u64,
}

impl Counts {
    pub fn total(&self) -> u64 {
        self.system + self.pool
    }
}

/// Run `f` with counting on and return its result and the allocations it made on this thread
/// (counted only where [`RtAlloc`] is the global allocator). Off, counting costs one
/// thread-local read per allocation.
pub fn counted<T>(f: impl FnOnce() -> T) -> (T, Counts) {
    SYSTEM_ALLOCS.with(|a| a.set(0));
    POOL_ALLOCS.with(|a| a.set(0));
    COUNTING.with(|c| c.set(true));
    let out = f();
    COUNTING.with(|c| c.set(false));
    let counts = Counts {
        system: SYSTEM_ALLOCS.with(Cell::get),
        pool: POOL_ALLOCS.with(Cell::get),
    };
    (out, counts)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::hint::black_box;

    #[global_allocator]
    static ALLOC: RtAlloc = RtAlloc;

    fn in_arena<T: ?Sized>(b: &T) -> Option<usize> {
        pool_of((b as *const T).cast::<u8>().cast_mut())
    }

    // Each test runs on its own thread (the test harness's), so registrations do not mix; a
    // test that needs more threads spawns them.

    #[test]
    fn an_unregistered_thread_uses_the_system_allocator_and_counts_it() {
        let (b, n) = counted(|| black_box(Box::new([1u8; 48])));
        assert_eq!(in_arena(&*b), None);
        assert_eq!(n, Counts { system: 1, pool: 0 });
        drop(b);
        let (_, n) = counted(|| black_box(3 + 4));
        assert_eq!(n, Counts::default());
    }

    #[test]
    fn a_registered_thread_serves_small_blocks_from_its_pool_and_reuses_them() {
        let reg = register().unwrap();
        assert!(reg.active());
        assert_eq!(register().err(), Some(RegisterError::AlreadyRegistered));
        let (b, n) = counted(|| black_box(Box::new([7u8; 48])));
        assert_eq!(n, Counts { system: 0, pool: 1 });
        assert_eq!(in_arena(&*b), Some(reg.pool));
        assert_eq!(*b, [7u8; 48]);
        let first = &*b as *const _ as usize;
        drop(b);
        // LIFO: the block just freed is the next one out (warm in cache).
        let b = black_box(Box::new([9u8; 100]));
        assert_eq!(&*b as *const _ as usize, first);
        // Zeroed allocations are zeroed even on a reused block.
        drop(b);
        let z = black_box(vec![0u64; 8]);
        assert!(z.iter().all(|&x| x == 0));
        assert_eq!(reg.misses(), 0);
    }

    #[test]
    fn a_large_request_and_an_empty_pool_are_counted_misses_served_by_the_system() {
        let reg = register().unwrap();
        let (big, n) = counted(|| black_box(vec![1u8; BLOCK + 1]));
        assert_eq!(in_arena(&big[0]), None);
        assert_eq!(n, Counts { system: 1, pool: 0 });
        assert_eq!(reg.misses(), 1);
        // Take every block, then one more: the extra one is a miss, not a failure.
        let held: Vec<Box<[u8; 16]>> = (0..BLOCKS).map(|_| black_box(Box::new([2u8; 16]))).collect();
        // The Vec's own buffer (BLOCKS pointers) does not fit a block: it grew via misses.
        let before = reg.misses();
        assert!(held.iter().all(|b| in_arena(&**b) == Some(reg.pool)));
        let extra = black_box(Box::new([3u8; 16]));
        assert_eq!(in_arena(&*extra), None);
        assert_eq!(reg.misses(), before + 1);
        assert!(misses() >= reg.misses());
        drop(held);
        drop(extra);
        // The blocks came back: the next small allocation is from the pool again.
        let b = black_box(Box::new(5u32));
        assert_eq!(in_arena(&*b), Some(reg.pool));
    }

    #[test]
    fn a_block_freed_on_another_thread_returns_to_its_pool() {
        let reg = register().unwrap();
        let blocks: Vec<Box<[u8; 32]>> = (0..BLOCKS).map(|_| black_box(Box::new([4u8; 32]))).collect();
        let ptrs: std::collections::BTreeSet<usize> = blocks.iter().map(|b| &**b as *const _ as usize).collect();
        // Freed elsewhere: onto the pool's remote stack.
        std::thread::spawn(move || drop(blocks)).join().unwrap();
        // The local list is empty; the owner takes the remote stack and reuses those blocks.
        let again: Vec<Box<[u8; 32]>> = (0..BLOCKS).map(|_| black_box(Box::new([5u8; 32]))).collect();
        let reused: std::collections::BTreeSet<usize> = again.iter().map(|b| &**b as *const _ as usize).collect();
        assert_eq!(ptrs, reused);
        drop(again);
        drop(reg);
    }

    #[test]
    fn realloc_within_a_block_keeps_it_and_beyond_moves_the_contents() {
        let _reg = register().unwrap();
        let mut v: Vec<u8> = Vec::with_capacity(8);
        v.extend_from_slice(b"abcdefgh");
        let p = v.as_ptr();
        v.reserve_exact(100); // 108 <= BLOCK: same block
        assert_eq!(v.as_ptr(), p);
        v.reserve_exact(BLOCK * 2);
        assert_eq!(in_arena(&v[0]), None);
        assert_eq!(&v[..], b"abcdefgh");
    }

    #[test]
    fn a_released_pool_is_reused_by_the_next_thread() {
        let used: Vec<usize> = (0..2 * POOLS)
            .map(|_| {
                std::thread::spawn(|| {
                    let reg = register().unwrap();
                    let b = black_box(Box::new(1u8));
                    assert_eq!(in_arena(&*b), Some(reg.pool));
                    reg.pool
                })
                .join()
                .unwrap()
            })
            .collect();
        // More threads over time than pools: possible only because each dropped pool is reused.
        assert_eq!(used.len(), 2 * POOLS);
    }
}
