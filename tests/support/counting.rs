//! A counting global allocator for the tests of heap use: it counts the allocation calls
//! (alloc and realloc) and the live bytes of the current thread only (a `const`-initialised
//! thread-local, which itself never allocates), so that other tests running in parallel
//! cannot disturb the count. A test binary installs it with
//! `#[path = "support/counting.rs"] mod counting;`.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    /// Allocation calls and live bytes of this thread.
    static ALLOCATIONS: Cell<(usize, isize)> = const { Cell::new((0, 0)) };
}

fn count(calls: usize, bytes: isize) {
    // `try_with`: the thread-local may already be gone while a thread shuts down.
    let _ = ALLOCATIONS.try_with(|c| {
        let (n, b) = c.get();
        c.set((n + calls, b + bytes));
    });
}

// SAFETY: forwards every request to the system allocator unchanged; counting touches only a
// thread-local `Cell`.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count(1, layout.size() as isize);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        count(0, -(layout.size() as isize));
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count(1, new_size as isize - layout.size() as isize);
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocation calls of this thread so far.
pub fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get).0
}

/// (allocation calls, live bytes) of this thread so far.
#[allow(dead_code)] // not every test binary reads the live bytes
pub fn allocation_counts() -> (usize, isize) {
    ALLOCATIONS.with(Cell::get)
}
