//! Hand-offs between the RT thread and the I/O thread that neither allocate nor lock: a
//! one-slot mailbox for the next request, a trace slot that is owned by one side at a time,
//! and command flags. Each is a small state machine on one atomic; the side that owns a state
//! is the only one touching the data, so the `UnsafeCell`s are never aliased mutably.
//!
//! The trace slot writes its samples into a buffer the I/O thread lends it — the payload of a
//! loaned iceoryx2 sample, so a finished trace goes out without a copy — or, when none is
//! lent, into its own buffer.
//!
//! With the `loom` feature the atomics and cells are loom's, and the tests in `loom_tests`
//! explore the threads' interleavings (`scripts/loom`); the daemon itself is built without it.

use shm_schema::{TraceHeader, TraceSample, ValidRequest};
use std::ptr::NonNull;
use sync::{AtomicU8, AtomicU32, MutPtr, Ordering, UnsafeCell};

/// The primitives of this module: std's, or loom's under the `loom` feature (the subset of
/// loom's API used here, implemented on std's types at no cost).
#[cfg(not(feature = "loom"))]
mod sync {
    use std::ptr::NonNull;
    pub use std::sync::atomic::{AtomicU8, AtomicU32, Ordering};

    /// `std::cell::UnsafeCell` with loom's access API.
    pub struct UnsafeCell<T>(std::cell::UnsafeCell<T>);

    impl<T> UnsafeCell<T> {
        pub fn new(value: T) -> Self {
            Self(std::cell::UnsafeCell::new(value))
        }

        /// A pointer to the value for mutable access (loom tracks such an access for as long
        /// as the pointer lives; here it is only the pointer).
        pub fn get_mut(&self) -> MutPtr<T> {
            MutPtr(NonNull::new(self.0.get()).expect("an UnsafeCell's address is not null"))
        }
    }

    /// A pointer from [`UnsafeCell::get_mut`].
    pub struct MutPtr<T>(NonNull<T>);

    // SAFETY: a `MutPtr` is only made for a `TraceGuard`, of a `SlotData`, and moves with the
    // guard that holds the state giving it access (`SlotData` may be sent: see `TraceSlot`).
    unsafe impl<T> Send for MutPtr<T> {}

    impl<T> MutPtr<T> {
        /// The value.
        ///
        /// # Safety
        /// As dereferencing a `*mut T`: no other access while the reference lives.
        #[allow(clippy::mut_from_ref)]
        pub unsafe fn deref(&self) -> &mut T {
            // SAFETY: the caller's.
            unsafe { &mut *self.0.as_ptr() }
        }
    }
}

#[cfg(feature = "loom")]
mod sync {
    pub use loom::cell::{MutPtr, UnsafeCell};
    pub use loom::sync::atomic::{AtomicU8, AtomicU32, Ordering};
}

const EMPTY: u8 = 0;
const WRITING: u8 = 1;
const FULL: u8 = 2;
const TAKING: u8 = 3;
const LENDING: u8 = 4;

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
        unsafe { *self.slot.get_mut().deref() = Some(*r) };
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
        let r = unsafe { self.slot.get_mut().deref().take() };
        self.state.store(EMPTY, Ordering::Release);
        r
    }

    /// Whether a request is waiting.
    pub fn is_full(&self) -> bool {
        self.state.load(Ordering::Acquire) == FULL
    }
}

/// The trace buffer: written by the RT thread during a rollout, then handed to the I/O thread
/// for publishing, then back. The samples go to the lent buffer when there is one
/// ([`TraceSlot::lend`]), else to the slot's own, preallocated once.
pub struct TraceSlot {
    state: AtomicU8,
    data: UnsafeCell<SlotData>,
}

struct SlotData {
    header: TraceHeader,
    own: Box<[TraceSample]>,
    lent: Option<(NonNull<TraceSample>, usize)>,
}

impl SlotData {
    fn lend(&mut self, buf: &mut [TraceSample]) {
        self.lent = NonNull::new(buf.as_mut_ptr()).map(|p| (p, buf.len()));
    }
}

// SAFETY: access to `data` is serialised by `state`; the lent buffer is only touched by the
// side owning the state, and its lender keeps it alive and untouched while it is lent.
unsafe impl Sync for TraceSlot {}
// SAFETY: as above; the pointer is only an address of memory the lender keeps valid.
unsafe impl Send for TraceSlot {}

/// A trace slot owned by the RT thread (writing) or the I/O thread (reading); dropping it
/// without [`TraceGuard::publish`] gives it back as free.
pub struct TraceGuard<'a> {
    slot: &'a TraceSlot,
    /// The slot's data, accessed for as long as the guard holds the state (`None` only while
    /// the guard is dropped, so that the access ends before the state is given back).
    access: Option<MutPtr<SlotData>>,
    release_to: u8,
}

impl TraceSlot {
    /// A slot holding up to `capacity` samples (allocated here, before the loop).
    pub fn new(capacity: usize) -> Self {
        let own = vec![TraceSample::default(); capacity].into_boxed_slice();
        Self {
            state: AtomicU8::new(EMPTY),
            data: UnsafeCell::new(SlotData {
                header: TraceHeader::default(),
                own,
                lent: None,
            }),
        }
    }

    /// I/O side: lends `buf` for the next rollout's samples; false (nothing lent) unless the
    /// slot is free. The buffer stays lent until a trace written into it is read
    /// ([`TraceGuard::detach_lent`]) or [`TraceSlot::reclaim`] returns it.
    ///
    /// # Safety
    /// `buf` must stay valid, and untouched by anyone else, until then.
    pub unsafe fn lend(&self, buf: &mut [TraceSample]) -> bool {
        self.while_free(|d| d.lend(buf))
    }

    /// I/O side: takes back a lent buffer no rollout is writing into; false if the slot is
    /// not free (a rollout runs or a trace waits).
    pub fn reclaim(&self) -> bool {
        self.while_free(|d| d.lent = None)
    }

    /// Runs `f` on the data of the free slot, holding it meanwhile; false if it is not free.
    fn while_free(&self, f: impl FnOnce(&mut SlotData)) -> bool {
        if self
            .state
            .compare_exchange(EMPTY, LENDING, Ordering::Acquire, Ordering::Relaxed)
            .is_err()
        {
            return false;
        }
        let access = self.data.get_mut();
        // SAFETY: LENDING is ours alone.
        f(unsafe { access.deref() });
        // the access ends before the state is given back (loom's `MutPtr` has a `Drop`)
        #[cfg_attr(not(feature = "loom"), allow(clippy::drop_non_drop))]
        drop(access);
        self.state.store(EMPTY, Ordering::Release);
        true
    }

    /// RT side: the free slot, to write a rollout into.
    pub fn begin_write(&self) -> Option<TraceGuard<'_>> {
        self.state
            .compare_exchange(EMPTY, WRITING, Ordering::Acquire, Ordering::Relaxed)
            .ok()
            .map(|_| self.guard())
    }

    /// The guard of the state just taken (WRITING or TAKING), given back as free unless
    /// published.
    fn guard(&self) -> TraceGuard<'_> {
        TraceGuard {
            slot: self,
            access: Some(self.data.get_mut()),
            release_to: EMPTY,
        }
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
            .map(|_| self.guard())
    }
}

impl TraceGuard<'_> {
    /// The slot's data.
    fn slot_data(&mut self) -> &mut SlotData {
        let access = self
            .access
            .as_ref()
            .expect("a guard holds its access until dropped");
        // SAFETY: holding the guard means holding the state that owns the data; `&mut self`
        // makes the reference the only one.
        unsafe { access.deref() }
    }

    /// The header and the whole buffer (the lent one if there is one).
    pub fn data(&mut self) -> (&mut TraceHeader, &mut [TraceSample]) {
        let d = self.slot_data();
        let samples = match d.lent {
            // SAFETY: the lender keeps the buffer valid and untouched while it is lent
            // (`TraceSlot::lend`), and the guard's state makes it ours alone.
            Some((p, len)) => unsafe { std::slice::from_raw_parts_mut(p.as_ptr(), len) },
            None => &mut d.own,
        };
        (&mut d.header, samples)
    }

    /// I/O side, reading: the slot lets go of its lent buffer; true if the trace's samples
    /// are in it (then they are the lender's to publish), false if they are in the slot's own.
    pub fn detach_lent(&mut self) -> bool {
        self.slot_data().lent.take().is_some()
    }

    /// I/O side, reading: lends `buf` for the next rollout before the slot is given back (so
    /// that a request already waiting writes into it); as [`TraceSlot::lend`].
    ///
    /// # Safety
    /// As [`TraceSlot::lend`].
    pub unsafe fn lend(&mut self, buf: &mut [TraceSample]) {
        self.slot_data().lend(buf);
    }

    /// RT side: hands the written trace to the I/O thread.
    pub fn publish(mut self) {
        self.release_to = FULL;
    }
}

impl Drop for TraceGuard<'_> {
    fn drop(&mut self) {
        // the access ends before the other side may begin one (loom's `MutPtr` has a `Drop`)
        #[cfg_attr(not(feature = "loom"), allow(clippy::drop_non_drop))]
        drop(self.access.take());
        self.slot.state.store(self.release_to, Ordering::Release);
    }
}

/// Pending commands as bit flags (I/O sets, RT takes).
#[derive(Default)]
pub struct CommandFlags(AtomicU32);

impl CommandFlags {
    /// Stop the rollout and hold the leg.
    pub const STOP: u32 = 1;
    /// Emergency stop.
    pub const ESTOP: u32 = 2;
    /// Clear latched faults.
    pub const RESET: u32 = 4;
    /// Enable.
    pub const ENABLE: u32 = 8;
    /// The state file could not be written (raised by the I/O thread, not a command).
    pub const STATE_FILE: u32 = 16;
    /// The operator's hold.
    pub const HOLD: u32 = 32;
    /// The operator's disable.
    pub const DISABLE: u32 = 64;
    /// The operator's stand.
    pub const STAND: u32 = 128;
    /// The operator's lower.
    pub const LOWER: u32 = 256;
    /// The operator's jog (its arguments in `Shared::jog`).
    pub const JOG: u32 = 512;
    /// The operator's calibrate.
    pub const CALIBRATE: u32 = 1024;
    /// The motions.
    pub const MOTIONS: u32 = Self::HOLD | Self::STAND | Self::LOWER | Self::JOG;

    /// Raises a flag.
    pub fn raise(&self, flag: u32) {
        self.0.fetch_or(flag, Ordering::AcqRel);
    }

    /// Whether a command that keeps a rollout from starting is raised and not yet taken (stop,
    /// e-stop, disable, an operator's motion, the state-file fault).
    pub fn stop_pending(&self) -> bool {
        self.0.load(Ordering::Acquire)
            & (Self::STOP | Self::ESTOP | Self::STATE_FILE | Self::DISABLE | Self::MOTIONS)
            != 0
    }

    /// Takes all raised flags.
    pub fn take(&self) -> u32 {
        self.0.swap(0, Ordering::AcqRel)
    }
}

#[cfg(all(test, not(feature = "loom")))]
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

    /// A lent buffer receives the samples, is detached when the trace is read, and can only
    /// be lent or reclaimed while the slot is free; without one the slot's own buffer is used.
    #[test]
    fn a_lent_buffer_receives_the_trace() {
        let slot = TraceSlot::new(2);
        let mut lent = vec![TraceSample::default(); 5];
        // SAFETY: `lent` outlives every use below and is not touched while lent.
        assert!(unsafe { slot.lend(&mut lent) });
        let mut w = slot.begin_write().expect("free");
        // SAFETY: as above (the slot is not free: nothing is lent)
        assert!(!unsafe { slot.lend(&mut []) }, "not while a rollout writes");
        assert!(!slot.reclaim());
        let (_, samples) = w.data();
        assert_eq!(samples.len(), 5, "the lent buffer");
        samples[4].t_s = 0.004;
        w.publish();
        let mut r = slot.begin_read().expect("ready");
        assert!(r.detach_lent());
        assert!(!r.detach_lent(), "detached once");
        let mut next = vec![TraceSample::default(); 3];
        // SAFETY: `next` outlives its use below and is not touched while lent.
        unsafe { r.lend(&mut next) };
        drop(r);
        assert_eq!(lent[4].t_s, 0.004);
        let mut w = slot.begin_write().expect("free");
        assert_eq!(w.data().1.len(), 3, "lent while the trace was read");
        drop(w);
        assert!(slot.reclaim());
        let mut w = slot.begin_write().expect("free");
        assert_eq!(w.data().1.len(), 2, "the own buffer again");
        drop(w);
        // SAFETY: as above
        assert!(unsafe { slot.lend(&mut lent) });
        assert!(slot.reclaim());
        assert_eq!(slot.begin_write().expect("free").data().1.len(), 2);
    }
}

/// The hand-offs under loom: every interleaving of the RT and the I/O thread (up to
/// `LOOM_MAX_PREEMPTIONS` preemptions, if set), with the atomics' weak orderings, and every
/// access to a slot's data checked against a concurrent one. `scripts/loom` runs them.
///
/// A lent buffer is reached through the raw pointer the slot keeps, which loom cannot see, so
/// [`Lent`] pairs it with a loom cell that is accessed wherever its samples are.
#[cfg(all(test, feature = "loom"))]
mod loom_tests {
    use super::*;
    use loom::sync::Arc;
    use loom::sync::atomic::AtomicBool;
    use loom::thread;
    use shm_schema::{RolloutRequest, Task};

    /// The slot's own buffer; lent buffers have other lengths, to tell them apart.
    const OWN: usize = 2;

    /// A lender's buffer (a loaned iceoryx2 sample's payload in the daemon).
    struct Lent {
        ptr: NonNull<TraceSample>,
        len: usize,
        /// Accessed wherever the samples are, so that loom checks those accesses.
        access: loom::cell::UnsafeCell<()>,
    }

    // SAFETY: the samples are reached by the side the slot's state gives them to, or by the
    // lender once the slot let go of them: what these tests check.
    unsafe impl Send for Lent {}
    // SAFETY: as above.
    unsafe impl Sync for Lent {}

    impl Lent {
        fn new(len: usize) -> Arc<Self> {
            let b: Box<[TraceSample]> = vec![TraceSample::default(); len].into_boxed_slice();
            let ptr = NonNull::new(Box::into_raw(b).cast::<TraceSample>()).expect("a Box");
            Arc::new(Self {
                ptr,
                len,
                access: loom::cell::UnsafeCell::new(()),
            })
        }

        /// Lends the buffer to `slot`, as [`TraceSlot::lend`].
        fn lend_to(&self, slot: &TraceSlot) -> bool {
            // SAFETY: the buffer lives as long as `self`, which every test keeps beyond the
            // slot's last use; what touches it meanwhile is what the test checks.
            unsafe { slot.lend(std::slice::from_raw_parts_mut(self.ptr.as_ptr(), self.len)) }
        }

        /// Lends the buffer while reading a trace, as [`TraceGuard::lend`].
        fn lend_during_read(&self, guard: &mut TraceGuard<'_>) {
            // SAFETY: as in `lend_to`.
            unsafe { guard.lend(std::slice::from_raw_parts_mut(self.ptr.as_ptr(), self.len)) }
        }

        /// Whether `samples` are this buffer's.
        fn holds(&self, samples: &[TraceSample]) -> bool {
            std::ptr::eq(samples.as_ptr(), self.ptr.as_ptr())
        }

        /// The lender reads its buffer (publishing it) once the slot let go of it: the
        /// samples' times.
        fn read_back(&self) -> Vec<f64> {
            self.access.with(|_| {
                // SAFETY: what loom checks through `access`.
                let s = unsafe { std::slice::from_raw_parts(self.ptr.as_ptr(), self.len) };
                s.iter().map(|x| x.t_s).collect()
            })
        }

        /// The lender has the buffer again and reuses (or drops) it.
        fn reuse(&self) {
            self.access.with_mut(|_| {
                // SAFETY: what loom checks through `access`.
                let s = unsafe { std::slice::from_raw_parts_mut(self.ptr.as_ptr(), self.len) };
                s.fill(TraceSample::default());
            })
        }
    }

    impl Drop for Lent {
        fn drop(&mut self) {
            let raw = std::ptr::slice_from_raw_parts_mut(self.ptr.as_ptr(), self.len);
            // SAFETY: made by `Box::into_raw` of this length in `new`.
            drop(unsafe { Box::from_raw(raw) });
        }
    }

    /// RT side: a rollout marked `mark` (request id, every sample's time) into the guard's
    /// buffer; its length.
    fn write_rollout(guard: &mut TraceGuard<'_>, mark: f64, lents: &[&Lent]) -> usize {
        let (h, samples) = guard.data();
        h.request_id = mark as u64;
        for l in lents.iter().filter(|l| l.holds(samples)) {
            l.access.with_mut(|_| ());
        }
        samples.iter_mut().for_each(|s| s.t_s = mark);
        samples.len()
    }

    /// I/O side: the trace's mark, checked to be in every sample, and its buffer's length.
    fn read_rollout(guard: &mut TraceGuard<'_>, lents: &[&Lent]) -> (f64, usize) {
        let (h, samples) = guard.data();
        let mark = h.request_id as f64;
        for l in lents.iter().filter(|l| l.holds(samples)) {
            l.access.with(|_| ());
        }
        assert!(samples.iter().all(|s| s.t_s == mark), "a torn trace");
        (mark, samples.len())
    }

    /// Spins (yielding to loom) until `f` gives something.
    fn spin<T>(mut f: impl FnMut() -> Option<T>) -> T {
        loop {
            if let Some(t) = f() {
                return t;
            }
            thread::yield_now();
        }
    }

    fn request(id: u64) -> ValidRequest {
        let params = [id as f64; 10];
        RolloutRequest::new(Task::VerticalJump, id, &params)
            .validate()
            .expect("a jump request with 10 parameters is valid")
    }

    /// The I/O thread posts two requests while the RT thread takes: each posted request is
    /// taken once, whole and in order; a post is refused only while one waits.
    #[test]
    fn mailbox_post_races_take() {
        loom::model(|| {
            let mb = Arc::new(Mailbox::default());
            let io = {
                let mb = Arc::clone(&mb);
                thread::spawn(move || (1..=2).filter(|&id| mb.post(&request(id))).collect())
            };
            let mut taken: Vec<u64> = (0..2).filter_map(|_| mb.take()).map(check).collect();
            let posted: Vec<u64> = io.join().expect("the I/O thread");
            taken.extend(mb.take().map(check));
            assert!(!mb.is_full());
            assert_eq!(taken, posted);
            assert_eq!(posted[0], 1, "the first post finds the box empty");
        });
        fn check(r: ValidRequest) -> u64 {
            assert!(
                r.params().iter().all(|&p| p == r.request_id as f64),
                "a torn request"
            );
            r.request_id
        }
    }

    /// Lend → write → publish → read → detach, twice: the I/O thread lends a buffer while the
    /// RT thread begins its first rollout, then lends the next one while reading the first
    /// trace (as `Lender::send`). Each trace arrives whole, in the lent buffer exactly when
    /// the lend came first, and the second always in the buffer lent during the read.
    #[test]
    fn lend_write_publish_read_detach() {
        loom::model(|| {
            let slot = Arc::new(TraceSlot::new(OWN));
            let (a, b) = (Lent::new(3), Lent::new(4));
            let rt = {
                let (slot, a, b) = (Arc::clone(&slot), Arc::clone(&a), Arc::clone(&b));
                thread::spawn(move || {
                    for mark in [1.0, 2.0] {
                        let mut g = spin(|| slot.begin_write());
                        write_rollout(&mut g, mark, &[&a, &b]);
                        g.publish();
                    }
                })
            };
            let lent_a = a.lend_to(&slot);
            let mut g = spin(|| slot.begin_read());
            assert_eq!(
                read_rollout(&mut g, &[&a, &b]),
                (1.0, if lent_a { 3 } else { OWN })
            );
            assert_eq!(g.detach_lent(), lent_a);
            b.lend_during_read(&mut g);
            drop(g);
            if lent_a {
                assert_eq!(a.read_back(), [1.0; 3]);
            }
            let mut g = spin(|| slot.begin_read());
            assert_eq!(read_rollout(&mut g, &[&a, &b]), (2.0, 4));
            assert!(g.detach_lent());
            drop(g);
            assert_eq!(b.read_back(), [2.0; 4]);
            rt.join().expect("the RT thread");
            assert!(slot.is_free());
        });
    }

    /// Reclaiming a lent buffer races the RT thread's begin_write: either the reclaim comes
    /// first (the rollout goes to the own buffer, or begin_write found the slot held and the
    /// RT thread tries again next cycle) or the rollout does (the reclaim is refused and the
    /// buffer stays lent until its trace is read).
    #[test]
    fn reclaim_races_begin_write() {
        loom::model(|| {
            let slot = Arc::new(TraceSlot::new(OWN));
            let a = Lent::new(3);
            assert!(a.lend_to(&slot));
            let rt = {
                let (slot, a) = (Arc::clone(&slot), Arc::clone(&a));
                thread::spawn(move || {
                    slot.begin_write().map(|mut g| {
                        let len = write_rollout(&mut g, 1.0, &[&a]);
                        g.publish();
                        len
                    })
                })
            };
            let reclaimed = slot.reclaim();
            if reclaimed {
                a.reuse();
            }
            let wrote = rt.join().expect("the RT thread");
            match (reclaimed, wrote) {
                (true, Some(len)) => assert_eq!(len, OWN),
                (true, None) => assert!(slot.is_free()),
                (false, Some(len)) => assert_eq!(len, 3),
                (false, None) => panic!("the reclaim was refused but no rollout held the slot"),
            }
            if let Some(len) = wrote {
                let mut g = slot.begin_read().expect("the published trace");
                assert_eq!(read_rollout(&mut g, &[&a]), (1.0, len));
                assert_eq!(g.detach_lent(), !reclaimed);
                drop(g);
                if !reclaimed {
                    assert_eq!(a.read_back(), [1.0; 3]);
                }
            }
            assert!(slot.reclaim(), "free again");
            let mut g = slot.begin_write().expect("free");
            assert_eq!(g.data().1.len(), OWN, "nothing lent any more");
        });
    }

    /// A rejection while a buffer is lent: the I/O thread lends a second one while the RT
    /// thread begins a rollout into the first. Refused unless the slot was free; then the
    /// refused buffer is the lender's to drop at once, and the rollout goes to the first; if
    /// accepted, the second replaces the first, which is the lender's again at once.
    #[test]
    fn a_lend_refused_while_a_trace_is_lent() {
        loom::model(|| {
            let slot = Arc::new(TraceSlot::new(OWN));
            let (a, b) = (Lent::new(3), Lent::new(4));
            assert!(a.lend_to(&slot));
            let rt = {
                let (slot, a, b) = (Arc::clone(&slot), Arc::clone(&a), Arc::clone(&b));
                thread::spawn(move || {
                    let mut g = spin(|| slot.begin_write());
                    let len = write_rollout(&mut g, 1.0, &[&a, &b]);
                    g.publish();
                    len
                })
            };
            let lent_b = b.lend_to(&slot);
            let (kept, other, len) = if lent_b { (&b, &a, 4) } else { (&a, &b, 3) };
            other.reuse();
            let mut g = spin(|| slot.begin_read());
            assert_eq!(read_rollout(&mut g, &[&a, &b]), (1.0, len));
            assert!(g.detach_lent());
            drop(g);
            assert_eq!(kept.read_back(), vec![1.0; len]);
            assert_eq!(rt.join().expect("the RT thread"), len);
        });
    }

    /// Shutdown as `Lender::drop` does it: the I/O thread reclaims its buffer while the RT
    /// thread finishes a rollout into it (publishing it, or dropping it when it sees the
    /// shutdown). If the reclaim is refused it raises shutdown, waits for the RT thread,
    /// detaches the buffer from a trace nobody will publish and reclaims; then the buffer
    /// is dropped, and the slot points into it no more.
    #[test]
    fn shutdown_reclaims_while_the_rt_thread_finishes() {
        loom::model(|| {
            let slot = Arc::new(TraceSlot::new(OWN));
            let a = Lent::new(3);
            assert!(a.lend_to(&slot));
            let shutdown = Arc::new(AtomicBool::new(false));
            let rt_done = Arc::new(AtomicBool::new(false));
            let rt = {
                let (slot, a) = (Arc::clone(&slot), Arc::clone(&a));
                let (shutdown, rt_done) = (Arc::clone(&shutdown), Arc::clone(&rt_done));
                thread::spawn(move || {
                    if let Some(mut g) = slot.begin_write() {
                        write_rollout(&mut g, 1.0, &[&a]);
                        if !shutdown.load(Ordering::Acquire) {
                            write_rollout(&mut g, 2.0, &[&a]);
                            g.publish();
                        }
                    }
                    rt_done.store(true, Ordering::Release);
                })
            };
            if !slot.reclaim() {
                shutdown.store(true, Ordering::Release);
                while !rt_done.load(Ordering::Acquire) {
                    thread::yield_now();
                }
                if let Some(mut g) = slot.begin_read() {
                    assert!(g.detach_lent());
                }
                assert!(slot.reclaim(), "the RT thread is done");
            }
            a.reuse();
            rt.join().expect("the RT thread");
            let mut g = spin(|| slot.begin_write().or_else(|| slot.begin_read()));
            assert_eq!(g.data().1.len(), OWN, "nothing lent any more");
        });
    }

    /// Commands raised while the RT thread takes them: each is taken exactly once.
    #[test]
    fn command_flags_are_taken_once() {
        loom::model(|| {
            let flags = Arc::new(CommandFlags::default());
            let io = {
                let flags = Arc::clone(&flags);
                thread::spawn(move || {
                    flags.raise(CommandFlags::STOP);
                    flags.raise(CommandFlags::ESTOP);
                })
            };
            let first = flags.take();
            let second = flags.take();
            io.join().expect("the I/O thread");
            let rest = flags.take();
            assert_eq!(first & second, 0);
            assert_eq!((first | second) & rest, 0);
            assert_eq!(
                first | second | rest,
                CommandFlags::STOP | CommandFlags::ESTOP
            );
        });
    }
}
