//! Zero-copy traces: the I/O thread loans iceoryx2 trace samples of [`MAX_TRACE_SAMPLES`] and
//! lends their payloads to the trace slot, so the RT thread writes each rollout straight into
//! the shared memory that is sent (plain stores; every iceoryx2 call stays in the I/O thread).
//!
//! Each client has its own trace service ([`super::trace_outlets`]), so a buffer is loaned from
//! the publisher of the client whose request runs next: it is lent while the slot is free and
//! that request is known (waiting in the queue or the mailbox), and again while a finished
//! trace is being read, so a request that already waits runs into shared memory too. A buffer
//! lent for another client than the one whose request then runs is taken back while the slot
//! is free; if the rollout already wrote into it, the trace is copied to the right client. Each chunk of the trace pool is
//! written in full the first time it is lent: its pages are faulted in here rather than in the
//! RT thread (when memory is not locked), and everything sent is initialised memory. A rollout
//! that ran without a lent buffer (none could be loaned) is copied out, and counted.

use super::handoff::{TraceGuard, TraceSlot};
use super::rt::Shared;
use super::trace_outlets::TraceOutlets;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::*;
use iceoryx2::sample_mut_uninit::SampleMutUninit;
use shm_schema::ipc::{IpcError, ipc_err};
use shm_schema::{MAX_TRACE_SAMPLES, TraceHeader, TraceSample};
use std::mem::MaybeUninit;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

/// The daemon's trace publisher.
pub type TracePublisher = Publisher<ipc::Service, [TraceSample], TraceHeader>;
type Loaned = SampleMutUninit<ipc::Service, [MaybeUninit<TraceSample>], TraceHeader>;

/// The loaned sample lent to the trace slot (with the client whose publisher loaned it), and
/// the chunks already written once.
///
/// Dropping it takes the buffer back from the slot first; if a rollout still writes into it
/// (the I/O thread is ending early, e.g. unwinding), the RT thread is stopped before the
/// sample goes (it leaves its loop within a cycle).
pub struct Lender<'a> {
    shared: &'a Shared,
    lent: Option<(u64, Loaned)>,
    /// Chunks written in full once, by client and address (a closed client's segment may be
    /// mapped again at the same address for another client: that one is written again).
    prepared: Vec<(u64, usize)>,
    /// The client whose publisher last failed to loan, and when: not tried again for
    /// [`LOAN_RETRY`] (opening its service may be what fails).
    loan_failed: Option<(u64, Instant)>,
    copied: u64,
}

/// How long a client whose loan failed is not asked again.
const LOAN_RETRY: Duration = Duration::from_secs(1);
/// Chunks remembered as written before the list starts afresh.
const MAX_PREPARED: usize = 64;

impl<'a> Lender<'a> {
    /// A lender for the trace slot of `shared`.
    pub fn new(shared: &'a Shared) -> Self {
        Self {
            shared,
            lent: None,
            prepared: Vec::with_capacity(MAX_PREPARED),
            loan_failed: None,
            copied: 0,
        }
    }

    /// Traces copied out since start (their rollout ran without a lent buffer).
    pub fn copied(&self) -> u64 {
        self.copied
    }

    /// The client whose publisher loaned the lent buffer, if one is lent.
    pub fn lent_client(&self) -> Option<u64> {
        self.lent.as_ref().map(|(c, _)| *c)
    }

    /// Lends a buffer of `next`'s publisher (the client whose request runs next) to the slot
    /// if it is free; one lent for another client is taken back first. True if one was lent
    /// now.
    pub fn lend_to_free_slot(&mut self, next: Option<u64>, outlets: &mut TraceOutlets) -> bool {
        let slot: &TraceSlot = &self.shared.trace;
        let Some(next) = next else {
            // nothing waits: a buffer lent for a client that is gone goes back, so that its
            // publisher can close
            if let Some(c) = self.lent_client()
                && outlets.is_gone(c)
                && slot.reclaim()
            {
                self.lent = None;
            }
            return false;
        };
        if !slot.is_free() || self.lent_client() == Some(next) {
            return false;
        }
        if self.lent.is_some() {
            if !slot.reclaim() {
                return false;
            }
            // the slot no longer points into it: it may go back to its publisher
            self.lent = None;
        }
        let Some(mut sample) = self.loan(next, outlets) else {
            return false;
        };
        // SAFETY: the sample is kept in `self.lent` and not touched until the slot gives the
        // buffer back (`send`, `reclaim` above, or when this lender is dropped).
        if unsafe { slot.lend(samples_of(&mut sample)) } {
            self.lent = Some((next, sample));
            true
        } else {
            false
        }
    }

    /// Sends the trace `guard` holds to its client (the header's `client_id`) — the lent sample
    /// itself if the rollout was written into a buffer of that client's publisher, else a copy —
    /// then lends a buffer for `next` (the client whose request runs next) before the slot is
    /// given back.
    pub fn send(
        &mut self,
        guard: &mut TraceGuard<'_>,
        outlets: &mut TraceOutlets,
        next: Option<u64>,
    ) -> Result<TraceHeader, IpcError> {
        let (header, samples) = guard.data();
        let n = (header.sample_count as usize).min(samples.len());
        let h = TraceHeader {
            sample_count: n as u32,
            ..*header
        };
        let sent = if guard.detach_lent() {
            let (client, mut sample) = self.lent.take().ok_or(IpcError::check(
                "send a trace: the slot held a buffer this lender did not lend",
            ))?;
            let compact = h.request_flags & shm_schema::RolloutRequest::COMPACT_TRACE != 0;
            if client == h.client_id && !compact {
                *sample.user_header_mut() = h;
                // SAFETY: the payload was written in full when its chunk was first lent
                // (`loan`) and since then only with `TraceSample`s; the first `n` are this
                // rollout's.
                let sample = unsafe { sample.assume_init() };
                sample.send().map(|_| ()).map_err(ipc_err("send a trace"))
            } else {
                // asked for at its own length (a client on another host), or written into
                // another client's buffer: a copy to its client (only the latter counts: the
                // rollout was to go out without one)
                if !compact {
                    self.copied += 1;
                }
                let written = &samples_of(&mut sample)[..n];
                copy_out(outlets, h, written, Some(client))
            }
        } else {
            self.copied += 1;
            let (_, samples) = guard.data();
            copy_out(outlets, h, &samples[..n], self.lent_client())
        };
        if self.lent.is_none()
            && !self.shared.shutdown.load(Ordering::Acquire)
            && let Some(next) = next
            && let Some(mut sample) = self.loan(next, outlets)
        {
            // SAFETY: as in `lend_to_free_slot`.
            unsafe { guard.lend(samples_of(&mut sample)) };
            self.lent = Some((next, sample));
        }
        sent.map(|()| h)
    }

    /// Loans a sample of [`MAX_TRACE_SAMPLES`] from `client`'s publisher; its chunk is written
    /// in full the first time.
    fn loan(&mut self, client: u64, outlets: &mut TraceOutlets) -> Option<Loaned> {
        if let Some((c, at)) = self.loan_failed
            && c == client
            && at.elapsed() < LOAN_RETRY
        {
            return None;
        }
        let loaned = outlets.publisher(client, self.lent_client()).and_then(|p| {
            p.loan_slice_uninit(MAX_TRACE_SAMPLES)
                .map_err(ipc_err("loan a trace sample"))
        });
        match loaned {
            Ok(mut sample) => {
                let chunk = (client, sample.payload().as_ptr() as usize);
                if !self.prepared.contains(&chunk) {
                    for s in sample.payload_mut() {
                        s.write(TraceSample::default());
                    }
                    if self.prepared.len() >= MAX_PREPARED {
                        self.prepared.clear();
                    }
                    self.prepared.push(chunk);
                }
                self.loan_failed = None;
                Some(sample)
            }
            Err(e) => {
                if self.loan_failed.is_none_or(|(c, _)| c != client) {
                    eprintln!(
                        "rt-daemon: cannot loan a trace sample of client {client:016x} to write \
                         rollouts into ({e:#}); its traces are copied until one can be loaned"
                    );
                }
                self.loan_failed = Some((client, Instant::now()));
                None
            }
        }
    }
}

/// Sends a copy of `samples` with header `h` on the trace service of `h.client_id`; `keep`: the
/// client whose publisher must stay open.
fn copy_out(
    outlets: &mut TraceOutlets,
    h: TraceHeader,
    samples: &[TraceSample],
    keep: Option<u64>,
) -> Result<(), IpcError> {
    let publisher = outlets.publisher(h.client_id, keep)?;
    let s = publisher
        .loan_slice_uninit(samples.len())
        .map_err(ipc_err("loan a trace"))?;
    let mut s = s.write_from_slice(samples);
    *s.user_header_mut() = h;
    s.send().map(|_| ()).map_err(ipc_err("send a trace"))
}

/// The payload of a loaned trace sample as samples.
fn samples_of(sample: &mut Loaned) -> &mut [TraceSample] {
    let payload = sample.payload_mut();
    // SAFETY: `Lender::loan` hands out only samples whose chunk it has written in full once;
    // since then the chunk only ever received `TraceSample`s (plain `f64`/`u32`, `repr(C)`).
    unsafe {
        std::slice::from_raw_parts_mut(payload.as_mut_ptr().cast::<TraceSample>(), payload.len())
    }
}

impl Drop for Lender<'_> {
    fn drop(&mut self) {
        let shared = self.shared;
        if self.lent.is_none() || shared.trace.reclaim() {
            return;
        }
        shared.shutdown.store(true, Ordering::Release);
        let deadline = Instant::now() + Duration::from_secs(2);
        while !shared.rt_done.load(Ordering::Acquire) && Instant::now() < deadline {
            shared.wake_rt();
            std::thread::sleep(Duration::from_millis(1));
        }
        if !shared.rt_done.load(Ordering::Acquire) {
            // the RT thread is stuck: dropping the sample would pull the memory from under it
            eprintln!("rt-daemon: the RT thread does not stop; aborting");
            std::process::abort();
        }
        // a trace nobody will publish now: the slot forgets the buffer it points into
        if let Some(mut guard) = shared.trace.begin_read() {
            guard.detach_lent();
        }
        shared.trace.reclaim();
    }
}
