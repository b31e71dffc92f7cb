//! Hand-offs between the RT thread and the I/O thread that neither allocate nor lock: a
//! one-slot mailbox for the next request, a trace slot that is owned by one side at a time,
//! and command flags. Each is a small state machine on one atomic; the side that owns a state
//! is the only one touching the data, so the `UnsafeCell`s are never aliased mutably.

use shm_schema::{TraceHeader, TraceSample, ValidRequest};
use std::cell::UnsafeCell;
use std::sync::atomic::{AtomicU8, AtomicU32, Ordering};

const EMPTY: u8 = 0;
const WRITING: u8 = 1;
const FULL: u8 = 2;
const TAKING: u8 = 3;

/// One request waiting for the RT thread.
pub struct Mailbox {
    state: AtomicU8,
    slot: UnsafeCell<Option<ValidRequest>>,
}

// SAFETY: access to `slot` is serialised by `state` (see the module docs).
unsafe impl Sync for Mailbox {}

impl Default for Mailbox {
    fn default() -> Self {
        Self {
            state: AtomicU8::new(EMPTY),
            slot: UnsafeCell::new(None),
        }
    }
}

impl Mailbox {
    /// I/O side: posts a request if the box is empty; false if it is not (the request stays
    /// with the caller).
    pub fn post(&self, r: &ValidRequest) -> bool {
        if self
            .state
            .compare_exchange(EMPTY, WRITING, Ordering::Acquire, Ordering::Relaxed)
            .is_err()
        {
            return false;
        }
        // SAFETY: WRITING is ours alone.
        unsafe { *self.slot.get() = Some(*r) };
        self.state.store(FULL, Ordering::Release);
        true
    }

    /// RT side: takes the request, if one is there.
    pub fn take(&self) -> Option<ValidRequest> {
        if self
            .state
            .compare_exchange(FULL, TAKING, Ordering::Acquire, Ordering::Relaxed)
            .is_err()
        {
            return None;
        }
        // SAFETY: TAKING is ours alone.
        let r = unsafe { (*self.slot.get()).take() };
        self.state.store(EMPTY, Ordering::Release);
        r
    }

    /// Whether a request is waiting.
    pub fn is_full(&self) -> bool {
        self.state.load(Ordering::Acquire) == FULL
    }
}

/// The trace buffer, preallocated once: written by the RT thread during a rollout, then handed
/// to the I/O thread for publishing, then back.
pub struct TraceSlot {
    state: AtomicU8,
    data: UnsafeCell<(TraceHeader, Box<[TraceSample]>)>,
}

// SAFETY: access to `data` is serialised by `state`.
unsafe impl Sync for TraceSlot {}

/// A trace slot owned by the RT thread (writing) or the I/O thread (reading); dropping it
/// without [`TraceGuard::publish`] gives it back as free.
pub struct TraceGuard<'a> {
    slot: &'a TraceSlot,
    release_to: u8,
}

impl TraceSlot {
    /// A slot holding up to `capacity` samples (allocated here, before the loop).
    pub fn new(capacity: usize) -> Self {
        let samples = vec![TraceSample::default(); capacity].into_boxed_slice();
        Self {
            state: AtomicU8::new(EMPTY),
            data: UnsafeCell::new((TraceHeader::default(), samples)),
        }
    }

    /// RT side: the free slot, to write a rollout into.
    pub fn begin_write(&self) -> Option<TraceGuard<'_>> {
        self.state
            .compare_exchange(EMPTY, WRITING, Ordering::Acquire, Ordering::Relaxed)
            .ok()
            .map(|_| TraceGuard {
                slot: self,
                release_to: EMPTY,
            })
    }

    /// Whether the slot is free (no rollout written into it, no trace waiting or being read).
    pub fn is_free(&self) -> bool {
        self.state.load(Ordering::Acquire) == EMPTY
    }

    /// Whether a finished trace waits to be published.
    pub fn is_ready(&self) -> bool {
        self.state.load(Ordering::Acquire) == FULL
    }

    /// I/O side: a finished trace, to publish.
    pub fn begin_read(&self) -> Option<TraceGuard<'_>> {
        self.state
            .compare_exchange(FULL, TAKING, Ordering::Acquire, Ordering::Relaxed)
            .ok()
            .map(|_| TraceGuard {
                slot: self,
                release_to: EMPTY,
            })
    }
}

impl TraceGuard<'_> {
    /// The header and the whole buffer.
    pub fn data(&mut self) -> (&mut TraceHeader, &mut [TraceSample]) {
        // SAFETY: holding the guard means holding the state that owns the data.
        let d = unsafe { &mut *self.slot.data.get() };
        (&mut d.0, &mut d.1)
    }

    /// RT side: hands the written trace to the I/O thread.
    pub fn publish(mut self) {
        self.release_to = FULL;
    }
}

impl Drop for TraceGuard<'_> {
    fn drop(&mut self) {
        self.slot.state.store(self.release_to, Ordering::Release);
    }
}

/// Pending commands as bit flags (I/O sets, RT takes).
#[derive(Default)]
pub struct CommandFlags(AtomicU32);

impl CommandFlags {
    /// Stop the rollout and disable.
    pub const STOP: u32 = 1;
    /// Emergency stop.
    pub const ESTOP: u32 = 2;
    /// Clear latched faults.
    pub const RESET: u32 = 4;
    /// Enable.
    pub const ENABLE: u32 = 8;

    /// Raises a flag.
    pub fn raise(&self, flag: u32) {
        self.0.fetch_or(flag, Ordering::AcqRel);
    }

    /// Takes all raised flags.
    pub fn take(&self) -> u32 {
        self.0.swap(0, Ordering::AcqRel)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trace_slot_changes_hands() {
        let slot = TraceSlot::new(4);
        assert!(slot.begin_read().is_none());
        let mut w = slot.begin_write().expect("free");
        assert!(slot.begin_write().is_none(), "one writer at a time");
        w.data().0.sample_count = 3;
        w.publish();
        assert!(slot.begin_write().is_none(), "not free until read");
        let mut r = slot.begin_read().expect("ready");
        assert_eq!(r.data().0.sample_count, 3);
        drop(r);
        assert!(slot.begin_write().is_some());
    }
}
