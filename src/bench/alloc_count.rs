//! Allocations counted on the measuring thread while a bench turns counting on. The counting is
//! done by `transport::rt_alloc::RtAlloc`, armctl's global allocator (one per executable: it
//! also gives the real-time loop threads their pre-sized pools); here it is summed to "heap
//! allocations of this thread", whether the system allocator or a pool served them.

/// Runs `f` with counting on and returns its result and the allocations it made on this thread.
pub fn counted<T>(f: impl FnOnce() -> T) -> (T, u64) {
    let (out, n) = transport::rt_alloc::counted(f);
    (out, n.total())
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
