//! Allocations counted on the measuring thread while a bench turns counting on: a global
//! allocator that forwards to the system one and, when this thread's flag is set, counts each
//! `alloc` and `realloc`. Off (every other thread, every node run by this executable) it costs
//! one thread-local read per allocation.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

pub struct Counting;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
}

#[inline]
fn note() {
    // try_with: no panic during thread teardown, when the thread-locals are gone.
    if COUNTING.try_with(Cell::get).unwrap_or(false) {
        let _ = ALLOCS.try_with(|a| a.set(a.get() + 1));
    }
}

// SAFETY: forwards every call to the system allocator; the thread-locals are const-initialised
// and never allocate.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc(l) }
    }
    unsafe fn alloc_zeroed(&self, l: Layout) -> *mut u8 {
        note();
        unsafe { System.alloc_zeroed(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        note();
        unsafe { System.realloc(p, l, n) }
    }
}

/// Runs `f` with counting on and returns its result and the allocations it made on this thread.
pub fn counted<T>(f: impl FnOnce() -> T) -> (T, u64) {
    ALLOCS.with(|a| a.set(0));
    COUNTING.with(|c| c.set(true));
    let out = f();
    COUNTING.with(|c| c.set(false));
    (out, ALLOCS.with(Cell::get))
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_counter_counts_this_thread_only_while_on() {
        let (_, n) = super::counted(|| drop(std::hint::black_box(vec![1u8; 16])));
        assert_eq!(n, 1);
        let (_, n) = super::counted(|| std::hint::black_box(3 + 4));
        assert_eq!(n, 0);
        // Off: not counted (the next counted() starts from zero and sees none of this).
        drop(std::hint::black_box(vec![2u8; 16]));
        let (_, n) = super::counted(|| ());
        assert_eq!(n, 0);
    }
}
