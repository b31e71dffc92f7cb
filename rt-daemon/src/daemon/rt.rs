//! The RT thread: a fixed 1 ms cycle (or as fast as possible in freerun), running rollouts
//! through the [`Executor`] and holding the robot still between them.
//!
//! Each cycle: (realtime) sleep to the absolute deadline and measure the wake-up latency →
//! take commands → start a waiting request → one executor tick → hand a finished trace to the
//! I/O thread → account the compute time. No allocation (checked by [`crate::alloc_count`]),
//! no lock, no logging, no iceoryx2; the only syscalls are the sleep, the backend's I/O, and a
//! futex wake of the I/O thread when a trace is ready.
//!
//! Overruns follow ros2_control's policy: a cycle that wakes a whole period late counts as one
//! overrun, the periods it missed are skipped (and counted apart), so the loop never drifts
//! and never tries to catch up with a burst of cycles.

use super::executor::{Executor, TickOutcome};
use super::handoff::{CommandFlags, Mailbox, TraceGuard, TraceSlot};
use super::rtsys;
use super::stats::SharedStats;
use crate::alloc_count;
use crate::backend::Backend;
use controller_core::safety::Faults;
use shm_schema::{Mode, Outcome, SCHEMA_VERSION, TraceHeader};
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::sync::{Arc, OnceLock};
use std::thread::Thread;
use std::time::Duration;

/// How the loop keeps time.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Clock {
    /// Absolute 1 ms deadlines, as on the robot.
    Realtime,
    /// No sleeping: as fast as the CPU allows, simulated time in the trace (simulation only).
    Freerun,
}

/// The daemon's own fault bits (above controller-core's).
pub mod daemon_faults {
    /// The backend failed (the simulation diverged, the bus failed).
    pub const BACKEND: u32 = 1 << 16;
    /// An emergency stop was commanded.
    pub const ESTOP: u32 = 1 << 17;
    /// A rollout could not start (unreachable pose, refused policy).
    pub const START: u32 = 1 << 18;
}

/// Control period, ns.
pub const PERIOD_NS: u64 = 1_000_000;

/// What the RT and I/O threads share.
pub struct Shared {
    /// The next request.
    pub mailbox: Mailbox,
    /// The trace buffer.
    pub trace: TraceSlot,
    /// Pending commands.
    pub commands: CommandFlags,
    /// Loop statistics.
    pub stats: SharedStats,
    /// [`Mode`] code.
    pub mode: AtomicU32,
    /// Latched faults.
    pub faults: AtomicU32,
    /// The backend's fault code ([`Backend::fault_code`]), 0 when none.
    pub backend_fault: AtomicU32,
    /// The backend's count of untrusted input ([`Backend::untrusted_input`]).
    pub backend_untrusted: AtomicU32,
    /// The backend's count of lost frames ([`Backend::frames_lost`]).
    pub backend_frames_lost: AtomicU32,
    /// Rollouts completed.
    pub rollouts: AtomicU64,
    /// The running request id (0: none).
    pub current_request: AtomicU64,
    /// Set to end both threads (shared with the signal handlers).
    pub shutdown: Arc<AtomicBool>,
    /// The RT thread runs with SCHED_FIFO.
    pub realtime_priority: AtomicBool,
    /// The RT thread (to wake it in freerun).
    pub rt_thread: OnceLock<Thread>,
    /// The I/O thread (to wake it when a trace is ready).
    pub io_thread: OnceLock<Thread>,
    /// Minor page faults of the RT thread since its loop reached steady state.
    pub steady_minor_faults: AtomicU64,
    /// The RT thread has left its loop (the robot is in its safe state).
    pub rt_done: AtomicBool,
}

impl Shared {
    /// Shared state with a trace buffer of `trace_capacity` samples.
    pub fn new(trace_capacity: usize) -> Self {
        Self {
            mailbox: Mailbox::default(),
            trace: TraceSlot::new(trace_capacity),
            commands: CommandFlags::default(),
            stats: SharedStats::default(),
            mode: AtomicU32::new(Mode::Idle as u32),
            faults: AtomicU32::new(0),
            backend_fault: AtomicU32::new(0),
            backend_untrusted: AtomicU32::new(0),
            backend_frames_lost: AtomicU32::new(0),
            rollouts: AtomicU64::new(0),
            current_request: AtomicU64::new(0),
            shutdown: Arc::new(AtomicBool::new(false)),
            realtime_priority: AtomicBool::new(false),
            rt_thread: OnceLock::new(),
            io_thread: OnceLock::new(),
            steady_minor_faults: AtomicU64::new(0),
            rt_done: AtomicBool::new(false),
        }
    }

    /// The current mode.
    pub fn mode(&self) -> Mode {
        Mode::from_code(self.mode.load(Ordering::Acquire)).unwrap_or(Mode::Fault)
    }

    fn set_mode(&self, m: Mode) {
        self.mode.store(m as u32, Ordering::Release);
    }

    /// Wakes the RT thread (a request was posted).
    pub fn wake_rt(&self) {
        if let Some(t) = self.rt_thread.get() {
            t.unpark();
        }
    }

    /// Wakes the I/O thread (a trace is ready, or the RT thread is done).
    pub fn wake_io(&self) {
        if let Some(t) = self.io_thread.get() {
            t.unpark();
        }
    }
}

/// What the loop should do besides serving requests (used by `rt-daemon latency`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LoopLimits {
    /// Stop after this many cycles.
    pub max_cycles: Option<u64>,
    /// Cycles before minor page faults are counted as steady state.
    pub warmup_cycles: u64,
}

impl Default for LoopLimits {
    fn default() -> Self {
        Self {
            max_cycles: None,
            warmup_cycles: 1000,
        }
    }
}

/// The loop. Returns when `shared.shutdown` is set (or the cycle limit is reached), with the
/// robot in the safe state (a running rollout is aborted and its trace handed over).
pub fn rt_loop<B: Backend>(
    exec: &mut Executor<B>,
    shared: &Shared,
    clock: Clock,
    limits: LoopLimits,
) {
    alloc_count::watch_this_thread(true);
    let mut active: Option<TraceGuard<'_>> = None;
    let mut next = rtsys::now_ns() + PERIOD_NS;
    let mut cycles: u64 = 0;
    let mut faults_at_warmup = None;
    loop {
        if shared.shutdown.load(Ordering::Acquire) || limits.max_cycles.is_some_and(|m| cycles >= m)
        {
            break;
        }
        match clock {
            Clock::Realtime => {
                rtsys::sleep_until(next);
                let now = rtsys::now_ns();
                shared.stats.record_latency(now.saturating_sub(next));
                if now >= next + PERIOD_NS {
                    let missed = (now - next) / PERIOD_NS;
                    shared.stats.record_overrun(missed);
                    next += missed * PERIOD_NS;
                }
                next += PERIOD_NS;
            }
            Clock::Freerun => {
                // nothing to simulate unless a rollout runs or one can start now: sleep until
                // the I/O thread posts a request or frees the trace slot (no spinning: a
                // SCHED_FIFO thread that polls starves the I/O thread and the learner)
                let can_start = shared.mode() == Mode::Idle
                    && shared.mailbox.is_full()
                    && shared.trace.is_free();
                if active.is_none() && !can_start && limits.max_cycles.is_none() {
                    std::thread::park_timeout(Duration::from_millis(5));
                }
            }
        }
        let t0 = rtsys::now_ns();
        handle_commands(exec, shared, &mut active);

        if active.is_none()
            && shared.mode() == Mode::Idle
            && shared.mailbox.is_full()
            && let Some(mut guard) = shared.trace.begin_write()
            && let Some(req) = shared.mailbox.take()
        {
            let (h, _) = guard.data();
            *h = TraceHeader {
                request_id: req.request_id,
                task: req.task as u32,
                // the start time for now; `finish` turns it into the duration
                rollout_wall_ns: rtsys::now_ns(),
                ..TraceHeader::default()
            };
            match exec.start(&req) {
                Ok(()) => {
                    shared
                        .current_request
                        .store(req.request_id, Ordering::Release);
                    shared.set_mode(Mode::Running);
                    active = Some(guard);
                }
                Err(_) => finish(shared, guard, Outcome::Aborted, daemon_faults::START, 0),
            }
        }

        if let Some(guard) = active.as_mut() {
            let (_, samples) = guard.data();
            match exec.tick(samples) {
                Ok(TickOutcome::Running) => {}
                Ok(TickOutcome::Finished {
                    outcome,
                    faults,
                    samples,
                }) => {
                    let guard = active.take().expect("a rollout is active");
                    if faults.any() && !B::SIMULATED {
                        // the fault first: nobody may see Idle beside a faulted trace
                        shared.faults.fetch_or(faults.0, Ordering::AcqRel);
                        shared.set_mode(Mode::Fault);
                    }
                    finish(shared, guard, outcome, faults.0, samples);
                }
                Err(_) => {
                    let n = exec.abort().unwrap_or(0);
                    shared
                        .backend_fault
                        .store(exec.backend.fault_code(), Ordering::Release);
                    shared
                        .faults
                        .fetch_or(daemon_faults::BACKEND, Ordering::AcqRel);
                    shared.set_mode(Mode::Fault);
                    if let Some(guard) = active.take() {
                        finish(shared, guard, Outcome::Aborted, daemon_faults::BACKEND, n);
                    }
                }
            }
        } else if clock == Clock::Realtime && exec.hold().is_err() {
            shared
                .backend_fault
                .store(exec.backend.fault_code(), Ordering::Release);
            shared
                .faults
                .fetch_or(daemon_faults::BACKEND, Ordering::AcqRel);
            shared.set_mode(Mode::Fault);
        }

        cycles += 1;
        shared
            .backend_untrusted
            .store(exec.backend.untrusted_input(), Ordering::Relaxed);
        shared
            .backend_frames_lost
            .store(exec.backend.frames_lost(), Ordering::Relaxed);
        shared
            .stats
            .record_cycle(rtsys::now_ns().saturating_sub(t0));
        if cycles == limits.warmup_cycles {
            faults_at_warmup = Some(rtsys::minor_faults());
        }
    }
    // the safe state: abort, hold once
    if let Some(guard) = active.take() {
        let n = exec.abort().unwrap_or(0);
        finish(shared, guard, Outcome::Aborted, 0, n);
    }
    let _ = exec.hold();
    // page faults are read once at the end (getrusage is a syscall the loop does not make)
    if let Some(f0) = faults_at_warmup {
        shared
            .steady_minor_faults
            .store(rtsys::minor_faults().saturating_sub(f0), Ordering::Relaxed);
    }
    alloc_count::watch_this_thread(false);
}

fn finish(
    shared: &Shared,
    mut guard: TraceGuard<'_>,
    outcome: Outcome,
    faults: u32,
    samples: usize,
) {
    let (h, _) = guard.data();
    h.schema_version = SCHEMA_VERSION;
    h.outcome = outcome as u32;
    h.faults = faults;
    h.sample_count = samples as u32;
    h.dt_s = super::executor::DT_S;
    h.rollout_wall_ns = rtsys::now_ns().saturating_sub(h.rollout_wall_ns);
    guard.publish();
    shared.current_request.store(0, Ordering::Release);
    if outcome == Outcome::Completed {
        shared.rollouts.fetch_add(1, Ordering::Relaxed);
    }
    if shared.mode() == Mode::Running {
        shared.set_mode(Mode::Idle);
    }
    shared.wake_io();
}

fn handle_commands<B: Backend>(
    exec: &mut Executor<B>,
    shared: &Shared,
    active: &mut Option<TraceGuard<'_>>,
) {
    let flags = shared.commands.take();
    if flags == 0 {
        return;
    }
    let stopping = flags & (CommandFlags::STOP | CommandFlags::ESTOP) != 0;
    if stopping {
        if let Some(guard) = active.take() {
            let n = exec.abort().unwrap_or(0);
            finish(shared, guard, Outcome::Aborted, 0, n);
        }
        if flags & CommandFlags::ESTOP != 0 {
            shared
                .faults
                .fetch_or(daemon_faults::ESTOP, Ordering::AcqRel);
        }
        shared.set_mode(Mode::Stopped);
    }
    if flags & CommandFlags::RESET != 0 {
        exec.backend.reset();
        shared.backend_fault.store(0, Ordering::Release);
        shared.faults.store(Faults::NONE.0, Ordering::Release);
        if shared.mode() == Mode::Fault {
            shared.set_mode(Mode::Idle);
        }
    }
    // a stop wins over an enable that arrived in the same batch
    if !stopping
        && flags & CommandFlags::ENABLE != 0
        && shared.mode() == Mode::Stopped
        && shared.faults.load(Ordering::Acquire) == 0
    {
        shared.set_mode(Mode::Idle);
    }
}
