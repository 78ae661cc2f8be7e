//! The checking global allocator of the tests of heap use and of the C boundary, one for every
//! test binary that installs it (`#[path = "support/counting.rs"] mod counting;`, or from
//! another crate's tests `#[path = "../../tests/support/counting.rs"]`).
//!
//! It counts the allocation calls (alloc and realloc) and the live bytes of the current thread
//! only (`const`-initialised thread-locals, which never allocate), so that tests running in
//! parallel cannot disturb each other's counts: FMU calls are synchronous, so what an instance
//! allocates and frees during a test happens on the test's thread. [`quarantined`] adds a
//! quarantine: freed blocks are kept (untouched or poisoned) and never reused, so a use after
//! free reads what was freed and a double free is counted.
#![allow(dead_code)] // not every test binary uses every probe

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::{Cell, RefCell};

/// What happens to a freed block.
#[derive(Clone, Copy, PartialEq)]
pub enum Mode {
    /// Returned to the system allocator.
    Normal,
    /// Kept with its contents and never reused.
    Keep,
    /// Filled with 0xA5 and never reused.
    Poison,
}

/// How many freed blocks a quarantine holds; later ones go back to the system allocator.
const QUARANTINE_SLOTS: usize = 4096;

/// Freed blocks held back: (address, size, alignment).
struct Quarantine {
    blocks: [(usize, usize, usize); QUARANTINE_SLOTS],
    len: usize,
}

thread_local! {
    /// Allocation calls and live bytes of this thread.
    static COUNTS: Cell<(usize, isize)> = const { Cell::new((0, 0)) };
    static MODE: Cell<Mode> = const { Cell::new(Mode::Normal) };
    static DOUBLE_FREES: Cell<usize> = const { Cell::new(0) };
    static QUARANTINE: RefCell<Quarantine> = const {
        RefCell::new(Quarantine { blocks: [(0, 0, 0); QUARANTINE_SLOTS], len: 0 })
    };
}

fn count(calls: usize, bytes: isize) {
    // `try_with`: the thread-local may already be gone while a thread shuts down.
    let _ = COUNTS.try_with(|c| {
        let (n, b) = c.get();
        c.set((n + calls, b + bytes));
    });
}

/// Keeps `ptr` in the quarantine of this thread if `mode` asks for it (counting a second free
/// of a kept block); false when the block must go back to the system allocator.
fn keep(ptr: *mut u8, layout: Layout, mode: Mode) -> bool {
    let kept = QUARANTINE.try_with(|q| {
        let mut q = q.borrow_mut();
        let addr = ptr as usize;
        if q.blocks[..q.len].iter().any(|b| b.0 == addr) {
            let _ = DOUBLE_FREES.try_with(|c| c.set(c.get() + 1));
            return true;
        }
        if q.len == QUARANTINE_SLOTS {
            return false;
        }
        let n = q.len;
        q.blocks[n] = (addr, layout.size(), layout.align());
        q.len += 1;
        if mode == Mode::Poison {
            // SAFETY: the block is `layout.size()` bytes the caller just gave up.
            unsafe { std::ptr::write_bytes(ptr, 0xA5, layout.size()) };
        }
        true
    });
    kept == Ok(true)
}

struct Checking;

// SAFETY: every request is forwarded to the system allocator with the caller's layout;
// quarantined blocks are released to it exactly once (when the quarantine ends) with their
// original layout; counting touches only thread-local `Cell`s.
unsafe impl GlobalAlloc for Checking {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count(1, layout.size() as isize);
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        count(0, -(layout.size() as isize));
        let mode = MODE.try_with(Cell::get).unwrap_or(Mode::Normal);
        if mode != Mode::Normal && keep(ptr, layout, mode) {
            return;
        }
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
static GLOBAL: Checking = Checking;

/// Allocation calls of this thread so far.
pub fn allocations() -> usize {
    COUNTS.with(Cell::get).0
}

/// Live bytes allocated by this thread (allocated minus freed) so far.
pub fn live_bytes() -> isize {
    COUNTS.with(Cell::get).1
}

/// (allocation calls, live bytes) of this thread so far.
pub fn allocation_counts() -> (usize, isize) {
    COUNTS.with(Cell::get)
}

/// Runs `f` with the blocks this thread frees quarantined in `mode`; returns `f`'s value and
/// the number of double frees seen. The quarantined blocks are released afterwards.
pub fn quarantined<T>(mode: Mode, f: impl FnOnce() -> T) -> (T, usize) {
    MODE.with(|m| m.set(mode));
    DOUBLE_FREES.with(|c| c.set(0));
    let out = f();
    MODE.with(|m| m.set(Mode::Normal));
    let blocks: Vec<(usize, usize, usize)> = QUARANTINE.with(|q| {
        let mut q = q.borrow_mut();
        let v = q.blocks[..q.len].to_vec();
        q.len = 0;
        v
    });
    for (addr, size, align) in blocks {
        // SAFETY: each block was allocated with this layout and is released exactly once.
        unsafe {
            System.dealloc(
                addr as *mut u8,
                Layout::from_size_align(size, align).unwrap(),
            )
        };
    }
    (out, DOUBLE_FREES.with(Cell::get))
}
