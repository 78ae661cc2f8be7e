//! Host memory handed to the FMU: 8-byte aligned buffers of a declared length followed by a
//! guard region whose pattern is checked after the call (a write past the declared length is a
//! [`crate::finding::invariant::BUFFER_OVERRUN`]).
//!
//! A buffer is either filled (a canary the FMU must overwrite, or given contents) or left
//! uninitialised; uninitialised contents are only ever read by the C helpers
//! (`fz_count_nonfinite`, `fz_count_not_boolean`), never by Rust.

use std::alloc::{Layout, alloc, dealloc};

/// Bytes of guard after every buffer.
pub const GUARD_BYTES: usize = 64;
/// The guard pattern byte.
pub const GUARD_BYTE: u8 = 0xa5;

/// A heap buffer of `len` usable bytes plus the guard.
#[derive(Debug)]
pub struct Buffer {
    ptr: *mut u8,
    len: usize,
    layout: Layout,
}

impl Buffer {
    /// `len` uninitialised bytes (and the guard).
    pub fn uninit(len: usize) -> Self {
        let layout = Layout::from_size_align(len + GUARD_BYTES, 8).expect("buffer size fits");
        // SAFETY: the layout has a non-zero size (at least GUARD_BYTES).
        let ptr = unsafe { alloc(layout) };
        if ptr.is_null() {
            std::alloc::handle_alloc_error(layout);
        }
        // SAFETY: the guard lies inside the allocation, after the `len` usable bytes.
        unsafe { ptr.add(len).write_bytes(GUARD_BYTE, GUARD_BYTES) };
        Self { ptr, len, layout }
    }

    /// `len` bytes all equal to `byte`.
    pub fn filled(len: usize, byte: u8) -> Self {
        let b = Self::uninit(len);
        // SAFETY: the first `len` bytes belong to the allocation.
        unsafe { b.ptr.write_bytes(byte, len) };
        b
    }

    /// A copy of `bytes`.
    pub fn from_bytes(bytes: &[u8]) -> Self {
        let b = Self::uninit(bytes.len());
        // SAFETY: `len` bytes are available and do not overlap the source.
        unsafe { std::ptr::copy_nonoverlapping(bytes.as_ptr(), b.ptr, bytes.len()) };
        b
    }

    /// `n` copies of `value` (8-aligned, so any FMI scalar type fits).
    pub fn of<T: Copy>(n: usize, value: T) -> Self {
        let b = Self::uninit(n * size_of::<T>());
        for i in 0..n {
            b.write(i, value);
        }
        b
    }

    /// The elements of `values`.
    pub fn from_slice<T: Copy>(values: &[T]) -> Self {
        let b = Self::uninit(std::mem::size_of_val(values));
        for (i, v) in values.iter().enumerate() {
            b.write(i, *v);
        }
        b
    }

    /// The usable length in bytes.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the usable length is zero.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The buffer as a pointer to `T`.
    pub fn ptr<T>(&self) -> *mut T {
        self.ptr.cast()
    }

    /// Writes element `i` of type `T` (must fit in the usable length).
    pub fn write<T: Copy>(&self, i: usize, value: T) {
        assert!(
            (i + 1) * size_of::<T>() <= self.len,
            "Buffer::write out of range"
        );
        // SAFETY: in range (checked) and 8-aligned base, T's alignment is at most 8 for every
        // FMI type; unaligned write used anyway for generality.
        unsafe { self.ptr.cast::<T>().add(i).write_unaligned(value) };
    }

    /// Reads element `i` of type `T`.
    ///
    /// # Safety
    /// The element was initialised: written by the host, or by the FMU in a call that
    /// reported success for this element.
    pub unsafe fn read<T: Copy>(&self, i: usize) -> T {
        assert!(
            (i + 1) * size_of::<T>() <= self.len,
            "Buffer::read out of range"
        );
        // SAFETY: in range; initialised by the caller's contract.
        unsafe { self.ptr.cast::<T>().add(i).read_unaligned() }
    }

    /// The first `n` bytes (`n ≤ len`).
    ///
    /// # Safety
    /// Those bytes were initialised (see [`Buffer::read`]).
    pub unsafe fn bytes(&self, n: usize) -> Vec<u8> {
        assert!(n <= self.len);
        // SAFETY: in range; initialised by the caller's contract.
        unsafe { std::slice::from_raw_parts(self.ptr, n) }.to_vec()
    }

    /// Whether the guard after the usable bytes is untouched.
    pub fn guard_intact(&self) -> bool {
        // SAFETY: the guard was initialised at allocation and lies inside it; the FMU may have
        // overwritten it, which still leaves initialised bytes.
        let guard = unsafe { std::slice::from_raw_parts(self.ptr.add(self.len), GUARD_BYTES) };
        guard.iter().all(|&b| b == GUARD_BYTE)
    }
}

impl Drop for Buffer {
    fn drop(&mut self) {
        // SAFETY: allocated in `uninit` with this layout, freed once.
        unsafe { dealloc(self.ptr, self.layout) };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_write_past_the_length_breaks_the_guard() {
        let b = Buffer::of::<f64>(3, 1.5);
        assert!(b.guard_intact());
        // SAFETY: written just above.
        assert_eq!(unsafe { b.read::<f64>(2) }, 1.5);
        // SAFETY: one byte past the usable length is still inside the allocation (the guard).
        unsafe { b.ptr::<u8>().add(24).write(0) };
        assert!(!b.guard_intact());
    }

    #[test]
    fn zero_length_buffers_are_valid_pointers() {
        let b = Buffer::uninit(0);
        assert!(!b.ptr::<u8>().is_null());
        assert!(b.guard_intact());
        assert!(b.is_empty());
    }
}
