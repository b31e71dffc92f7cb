//! A global allocator that counts allocations made by threads that asked to be watched: the
//! RT thread marks itself while in its loop, so "no allocation after start" is a number the
//! daemon can report (`rt-daemon latency`) and a test can assert. The binary installs it as
//! `#[global_allocator]`; a library user who does not install it reads zeros.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicU64, Ordering};

thread_local! {
    static WATCHED: Cell<bool> = const { Cell::new(false) };
}

static WATCHED_ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

/// The counting allocator (wraps the system allocator).
pub struct CountingAlloc;

// SAFETY: forwards to `System`; the bookkeeping touches only a const-initialised thread-local
// `Cell` and an atomic, neither of which allocates.
unsafe impl GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        // SAFETY: the caller's contract is passed on unchanged.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as above.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note();
        // SAFETY: as above.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        // SAFETY: as above.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

fn note() {
    if WATCHED.try_with(Cell::get).unwrap_or(false) {
        WATCHED_ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    }
}

/// Marks (or unmarks) the calling thread as watched.
pub fn watch_this_thread(on: bool) {
    let _ = WATCHED.try_with(|w| w.set(on));
}

/// Allocations made by watched threads since start.
pub fn watched_allocations() -> u64 {
    WATCHED_ALLOCATIONS.load(Ordering::Relaxed)
}
