//! The live instances of this FMU binary: what makes an `fmi2Component` checkable.
//!
//! FMI 2.0 lets a master pass any `fmi2Component` value; a freed one (a second
//! `fmi2FreeInstance`, a call after it) or another FMU's would be dereferenced as this FMU's
//! instance, and freed memory cannot be inspected for a tag. So the value a master holds is
//! not the instance's address but the address of a **slot** in a static table of this binary
//! ([`MAX_INSTANCES`] slots, never freed): a value is looked up by address arithmetic alone,
//! without reading it, and only a slot that holds a component leads to one.
//!
//! - A freed instance's slot is empty: every call on it is refused (`fmi2Error`; no message,
//!   as the logger was the instance's), a second `fmi2FreeInstance` does nothing.
//! - Another FMU binary's instances are slots of *its* table, outside this one: refused the
//!   same way. Instances of another model type linked into the same binary (tests link
//!   several) are told apart by the model's `TypeId` in the component's header, checked by
//!   [`crate::abi`] before the component is used as its type.
//! - A slot is reused only after the cursor has gone round the whole table, so a stale value
//!   reaches a newer instance (of the same binary, so of a type the header check verifies)
//!   only after [`MAX_INSTANCES`] instantiations.
//!
//! **The busy flag is the slot's bit 0.** Taking it is the one compare-exchange every call
//! made before on the component's own flag, now on the slot word: taking it and finding the
//! instance alive are one atomic step, so a concurrent `fmi2FreeInstance` (which empties the
//! slot only from the idle state) can never free a component a call is using. The slots are
//! cache-line aligned, so instances stepped on different threads do not share a line. A call
//! costs the address check (two compares and a mask) and the `TypeId` compare besides the
//! compare-exchange: no lock, no shared counter.
//!
//! **Visitors.** A call that finds the instance busy (another thread inside a call, which
//! FMI forbids) still logs a refusal through the instance's logger, read from the header
//! while not holding the flag. It registers as a visitor first; [`remove`] empties the slot,
//! then waits until no visitor is left before the component is dropped. A visitor only copies
//! the logger (no callback runs while visiting), so the wait is a few instructions long.
//!
//! This module holds no `unsafe` code: it hands out addresses; [`crate::abi`] dereferences
//! them, with the argument above as its `SAFETY`.
#![forbid(unsafe_code)]

use std::ffi::c_void;
use std::sync::atomic::{AtomicPtr, AtomicUsize, Ordering};

/// At most this many instances of one FMU binary may be alive at the same time (a further
/// `fmi2Instantiate` returns null with a message naming the limit).
pub const MAX_INSTANCES: usize = 1024;

/// The busy bit of a slot word (components are at least 8-byte aligned).
const BUSY: usize = 1;

/// One instance's slot: the component's address (bit 0: a call holds it), or null.
#[derive(Debug)]
#[repr(align(64))]
struct Slot {
    word: AtomicPtr<()>,
    visitors: AtomicUsize,
}

impl Slot {
    const fn new() -> Self {
        Self {
            word: AtomicPtr::new(std::ptr::null_mut()),
            visitors: AtomicUsize::new(0),
        }
    }
}

static SLOTS: [Slot; MAX_INSTANCES] = [const { Slot::new() }; MAX_INSTANCES];
/// Where the next instantiation starts looking for a free slot.
static CURSOR: AtomicUsize = AtomicUsize::new(0);

/// The slot an `fmi2Component` value names, if it is one of this table's (by its address
/// alone: the value is never read).
fn slot_of(handle: *mut c_void) -> Option<&'static Slot> {
    let offset = handle.addr().checked_sub(SLOTS.as_ptr().addr())?;
    let size = std::mem::size_of::<Slot>();
    (offset % size == 0)
        .then(|| SLOTS.get(offset / size))
        .flatten()
}

/// Stores a new component (non-null, 2-aligned) and returns its `fmi2Component` value, or
/// `None` when [`MAX_INSTANCES`] are alive.
pub fn insert(component: *mut ()) -> Option<*mut c_void> {
    debug_assert!(!component.is_null() && component.addr() & BUSY == 0);
    let start = CURSOR.fetch_add(1, Ordering::Relaxed);
    (0..MAX_INSTANCES).find_map(|k| {
        let i = (start + k) % MAX_INSTANCES;
        let slot = &SLOTS[i];
        slot.word
            .compare_exchange(
                std::ptr::null_mut(),
                component,
                Ordering::SeqCst,
                Ordering::Relaxed,
            )
            .ok()
            .map(|_| {
                CURSOR.store(i + 1, Ordering::Relaxed);
                std::ptr::from_ref(slot).cast_mut().cast::<c_void>()
            })
    })
}

/// Why a value does not lead to an instance now.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Refusal {
    /// Null, another binary's, or freed.
    NotLive,
    /// A call on another thread holds it.
    Busy,
}

/// A call's exclusive hold on a live component (the slot's busy bit).
#[derive(Debug)]
pub struct Entry {
    slot: &'static Slot,
    component: *mut (),
}

impl Entry {
    /// The component's address (its allocation, live while the entry is held).
    pub fn component(&self) -> *mut () {
        self.component
    }
}

/// Takes the busy bit of the instance `handle` names.
pub fn enter(handle: *mut c_void) -> Result<Entry, Refusal> {
    let slot = slot_of(handle).ok_or(Refusal::NotLive)?;
    let mut word = slot.word.load(Ordering::Acquire);
    loop {
        if word.is_null() {
            return Err(Refusal::NotLive);
        }
        if word.addr() & BUSY != 0 {
            return Err(Refusal::Busy);
        }
        match slot.word.compare_exchange_weak(
            word,
            word.map_addr(|a| a | BUSY),
            Ordering::SeqCst,
            Ordering::Acquire,
        ) {
            Ok(_) => {
                return Ok(Entry {
                    slot,
                    component: word,
                });
            }
            Err(now) => word = now,
        }
    }
}

/// Releases the busy bit (the component stays alive).
pub fn leave(entry: Entry) {
    entry.slot.word.store(entry.component, Ordering::Release);
}

/// Empties the slot of a held entry and waits until no visitor reads the component: the
/// caller then owns it (to drop). Returns its address.
pub fn remove(entry: Entry) -> *mut () {
    entry
        .slot
        .word
        .store(std::ptr::null_mut(), Ordering::SeqCst);
    while entry.slot.visitors.load(Ordering::SeqCst) != 0 {
        std::thread::yield_now();
    }
    entry.component
}

/// Runs `read` on the address of the component `handle` names (busy or not) while it cannot
/// be freed; `None` when there is none. `read` must not call into this FMU.
pub fn visit<R>(handle: *mut c_void, read: impl FnOnce(*mut ()) -> R) -> Option<R> {
    let slot = slot_of(handle)?;
    slot.visitors.fetch_add(1, Ordering::SeqCst);
    let word = slot.word.load(Ordering::SeqCst);
    let out = (!word.is_null()).then(|| read(word.map_addr(|a| a & !BUSY)));
    slot.visitors.fetch_sub(1, Ordering::SeqCst);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_this_tables_live_slots_lead_to_a_component() {
        let mut a = 0u64;
        let p = std::ptr::from_mut(&mut a).cast::<()>();
        let h = insert(p).unwrap();
        let e = enter(h).unwrap();
        assert_eq!(e.component(), p);
        // Held: a second entry is refused as busy, a visitor still sees the component.
        assert_eq!(enter(h).unwrap_err(), Refusal::Busy);
        assert_eq!(visit(h, |c| c), Some(p));
        leave(e);
        let e = enter(h).unwrap();
        assert_eq!(remove(e), p);
        // Freed: refused, never read.
        assert_eq!(enter(h).unwrap_err(), Refusal::NotLive);
        assert_eq!(visit(h, |c| c), None);
        // Not a slot: an address inside a slot, before the table, any other object.
        let inside = h.map_addr(|x| x + 8);
        assert_eq!(enter(inside).unwrap_err(), Refusal::NotLive);
        assert_eq!(enter(std::ptr::null_mut()).unwrap_err(), Refusal::NotLive);
        assert_eq!(
            enter(std::ptr::from_mut(&mut a).cast()).unwrap_err(),
            Refusal::NotLive
        );
        let past = SLOTS.as_ptr_range().end.cast_mut().cast::<c_void>();
        assert!(slot_of(past).is_none());
    }

    #[test]
    fn a_freed_slot_is_reused_only_after_the_others() {
        let mut a = 0u64;
        let p = std::ptr::from_mut(&mut a).cast::<()>();
        let h = insert(p).unwrap();
        remove(enter(h).unwrap());
        let h2 = insert(p).unwrap();
        assert_ne!(h, h2, "the next slot, not the freed one");
        remove(enter(h2).unwrap());
    }
}
