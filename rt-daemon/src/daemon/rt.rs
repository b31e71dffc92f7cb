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

use super::calibration::{Calibration, Refusal};
use super::executor::{Executor, TickOutcome};
use super::handoff::{CommandFlags, Mailbox, TraceGuard, TraceSlot};
use super::motion::Goal;
use super::rtsys;
use super::state_file::Latched;
use super::stats::SharedStats;
use crate::alloc_count;
use crate::backend::{Backend, DriveRequest};
use controller_core::safety::Faults;
use shm_schema::{
    CalibrationState, JogJoint, Mode, ModeReason, MotionKind, Outcome, RejectReason, Rejection,
    SCHEMA_VERSION, TraceHeader,
};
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

pub use super::daemon_faults;

/// Control period, ns.
pub const PERIOD_NS: u64 = 1_000_000;

/// Cycles the loop goes on after a shutdown request, holding the robot with the drives in
/// quick stop (on CAN the quick stop goes out in the first, and the drives' statuswords show
/// it within `3 × status_every`).
pub const SHUTDOWN_CYCLES: u32 = 50;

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
    /// [`ModeReason`] code: why the daemon is faulted or stopped.
    pub reason: AtomicU32,
    /// Latched faults.
    pub faults: AtomicU32,
    /// The backend's drives are enabled ([`Backend::drives_enabled`]).
    pub drives_enabled: AtomicBool,
    /// The send time (`CLOCK_MONOTONIC`, ns) of the oldest command raised since the RT thread
    /// last took them; `u64::MAX`: none with a send time.
    pub command_sent_ns: AtomicU64,
    /// Commands raised since the RT thread last took them.
    pub commands_pending: AtomicU64,
    /// When the daemon started.
    pub started: std::time::Instant,
    /// The backend's fault code ([`Backend::fault_code`]), 0 when none; written with its
    /// details by [`Shared::set_backend_fault`], read by [`Shared::backend_fault`].
    backend_fault: AtomicU32,
    /// Its details ([`Backend::fault_detail`]).
    backend_fault_detail: [AtomicU32; 3],
    /// What the faulted device reports about it ([`Backend::fault_history`]: CAN, the drive's
    /// error history 0x1003), which grows over the cycles after the fault; written by
    /// [`Shared::set_backend_fault_history`], read by [`Shared::backend_fault_history`].
    backend_fault_history: [AtomicU32; 6],
    /// What the drives said they are at their last boot ([`Backend::identity`]); written by
    /// [`Shared::follow_backend_identity`] inside `identity_seq`, read by
    /// [`Shared::backend_identity`].
    backend_identity: [AtomicU32; 8],
    /// Odd while [`Shared::backend_identity`]'s words are being written.
    identity_seq: AtomicU32,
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
    /// The last jog's arguments in one word (never read torn): velocity as `f32` bits in bits
    /// 0–31, duration in ms in bits 32–55 (at most 4.6 h; bounded far lower), [`JogJoint`] code
    /// in bits 56–63; written by [`Shared::raise_jog`] before its flag.
    jog: AtomicU64,
    /// The leg's motion outside a rollout: [`MotionKind`] code in bits 0–7, bit 8 set when it
    /// arrived; written by the RT thread every cycle ([`Shared::publish_motion`]).
    motion: AtomicU32,
    /// Joint angles (hip, knee, rad), base (x, z, m), the motion's target (hip, knee, rad), as
    /// `f64` bits; with `motion`.
    pose: [AtomicU64; 6],
    /// [`CalibrationState`] code in bits 0–7, the last calibrate's refusal in bits 8–15;
    /// written by the RT thread every cycle.
    calibration: AtomicU32,
    /// The joint angle of the last range fault as `f64` bits (NaN: none).
    pub range_fault_rad: AtomicU64,
    /// Calibrations taken since start (the I/O thread writes the file when it changes).
    pub calibration_seq: AtomicU32,
    /// The offsets in use as `f64` bits (hip motor, hip joint, knee motor, knee joint),
    /// stored before `calibration_seq` moves on.
    calibration_offsets: [AtomicU64; 4],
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
            reason: AtomicU32::new(ModeReason::None as u32),
            faults: AtomicU32::new(0),
            drives_enabled: AtomicBool::new(false),
            command_sent_ns: AtomicU64::new(u64::MAX),
            commands_pending: AtomicU64::new(0),
            started: std::time::Instant::now(),
            backend_fault: AtomicU32::new(0),
            backend_fault_detail: Default::default(),
            backend_fault_history: Default::default(),
            backend_identity: Default::default(),
            identity_seq: AtomicU32::new(0),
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
            jog: AtomicU64::new(0),
            motion: AtomicU32::new(0),
            pose: std::array::from_fn(|_| AtomicU64::new(f64::NAN.to_bits())),
            calibration: AtomicU32::new(CalibrationState::None as u32),
            range_fault_rad: AtomicU64::new(f64::NAN.to_bits()),
            calibration_seq: AtomicU32::new(0),
            calibration_offsets: Default::default(),
        }
    }

    /// RT side, once a cycle: the calibration in use (its state, the offsets).
    pub fn publish_calibration(&self, c: &Calibration) {
        let words = c.offsets.map_or([0.0; 4], |o| o.words());
        for (w, v) in self.calibration_offsets.iter().zip(words) {
            w.store(v.to_bits(), Ordering::Relaxed);
        }
        let refusal = self.calibration.load(Ordering::Acquire) & 0xFF00;
        self.calibration
            .store(c.state as u32 | refusal, Ordering::Release);
    }

    /// The calibration's state, the last calibrate's refusal (0: none) and the offsets in use.
    pub fn calibration(&self) -> (CalibrationState, u32, [f64; 4]) {
        let c = self.calibration.load(Ordering::Acquire);
        let words = self
            .calibration_offsets
            .each_ref()
            .map(|w| f64::from_bits(w.load(Ordering::Relaxed)));
        (
            CalibrationState::from_code(c & 0xFF).unwrap_or(CalibrationState::None),
            (c >> 8) & 0xFF,
            words,
        )
    }

    /// Whether rollouts and motions may run (calibrated, or a simulation).
    pub fn calibration_usable(&self) -> bool {
        self.calibration().0.usable()
    }

    /// RT side: the calibrate command's result (the offsets already published).
    fn calibrated(&self, result: Result<(), Refusal>) {
        let state = self.calibration.load(Ordering::Acquire) & 0xFF;
        match result {
            Ok(()) => {
                self.calibration.store(state, Ordering::Release);
                self.calibration_seq.fetch_add(1, Ordering::AcqRel);
            }
            Err(r) => self
                .calibration
                .store(state | (r as u32) << 8, Ordering::Release),
        }
    }

    /// I/O side: raises the operator's jog of `joint` at `velocity_radps` for `duration_s`
    /// (validated: finite, the duration not negative; the RT thread bounds them).
    pub fn raise_jog(&self, joint: JogJoint, velocity_radps: f64, duration_s: f64, sent_ns: u64) {
        let ms = (duration_s * 1e3).clamp(0.0, f64::from(0xFF_FFFF)) as u64;
        let word = u64::from((velocity_radps as f32).to_bits()) | ms << 32 | (joint as u64) << 56;
        self.jog.store(word, Ordering::Release);
        self.raise_command(CommandFlags::JOG, sent_ns);
    }

    /// RT side: the last jog's arguments as a goal (`None` if none was raised).
    fn jog_goal(&self) -> Option<Goal> {
        let word = self.jog.load(Ordering::Acquire);
        let joint = match JogJoint::from_code((word >> 56) as u32)? {
            JogJoint::Hip => controller_core::motion::Joint::Hip,
            JogJoint::Knee => controller_core::motion::Joint::Knee,
        };
        Some(Goal::Jog {
            joint,
            velocity_radps: f64::from(f32::from_bits(word as u32)),
            duration_s: ((word >> 32) & 0xFF_FFFF) as f64 * 1e-3,
        })
    }

    /// RT side, once a cycle: the leg's pose and motion for the status (seven stores).
    pub fn publish_motion<B: Backend>(&self, exec: &Executor<B>) {
        let s = exec.last_sensors();
        let (kind, arrived, target) = exec.motion_status();
        let values = [
            s.joint_rad.hip,
            s.joint_rad.knee,
            s.x_m,
            s.z_m,
            target.hip,
            target.knee,
        ];
        for (word, v) in self.pose.iter().zip(values) {
            word.store(v.to_bits(), Ordering::Relaxed);
        }
        self.motion
            .store(kind as u32 | u32::from(arrived) << 8, Ordering::Release);
    }

    /// The leg's motion, whether it arrived, the joint angles, the base, the motion's target
    /// (for the status; each word as last stored).
    pub fn motion(&self) -> (MotionKind, bool, [f64; 2], [f64; 2], [f64; 2]) {
        let m = self.motion.load(Ordering::Acquire);
        let p = self
            .pose
            .each_ref()
            .map(|w| f64::from_bits(w.load(Ordering::Relaxed)));
        (
            MotionKind::from_code(m & 0xFF).unwrap_or(MotionKind::None),
            m & 1 << 8 != 0,
            [p[0], p[1]],
            [p[2], p[3]],
            [p[4], p[5]],
        )
    }

    /// The current mode.
    pub fn mode(&self) -> Mode {
        Mode::from_code(self.mode.load(Ordering::Acquire)).unwrap_or(Mode::Fault)
    }

    fn set_mode(&self, m: Mode) {
        self.mode.store(m as u32, Ordering::Release);
    }

    /// The mode and why. The reason is stored first: a reader may see the new reason beside
    /// the old mode for one read, never a new mode beside a stale reason.
    fn enter(&self, m: Mode, reason: ModeReason) {
        self.reason.store(reason as u32, Ordering::Release);
        self.set_mode(m);
    }

    /// Why the daemon is in its mode.
    pub fn reason(&self) -> ModeReason {
        ModeReason::from_code(self.reason.load(Ordering::Acquire)).unwrap_or(ModeReason::None)
    }

    /// Starts from what the state file kept (before the threads start).
    pub fn restore(&self, latched: &Latched) {
        self.faults.store(latched.faults, Ordering::Release);
        self.set_backend_fault(latched.backend_fault, latched.backend_fault_detail);
        self.set_backend_fault_history(latched.backend_fault_history);
        self.enter(latched.mode, latched.reason);
    }

    /// Before the threads start: into fault for `reason` (a bad calibration file), unless
    /// already in fault for another.
    pub fn fault_at_start(&self, reason: ModeReason) {
        if self.mode() != Mode::Fault {
            self.enter(Mode::Fault, reason);
        }
    }

    /// What is latched now, to keep across a restart.
    pub fn latched(&self) -> Latched {
        let (backend_fault, backend_fault_detail) = self.backend_fault();
        Latched {
            mode: self.mode(),
            reason: self.reason(),
            faults: self.faults.load(Ordering::Acquire),
            backend_fault,
            backend_fault_detail,
            backend_fault_history: self.backend_fault_history(),
        }
    }

    /// Sets the backend's fault code and its details (code 0 and zeros: none). Atomic
    /// stores, no lock: the RT thread calls it. The code goes to 0 first, then the details,
    /// then the new code (all Release): a reader that finds the same code before and after
    /// reading the details ([`Shared::backend_fault`]) has the details of that code — one
    /// that read a new detail word also sees the 0 stored before it, so a change in between
    /// never goes unnoticed (but for the same code latched again with other details inside
    /// one read, which takes a reset and a new fault, at least a cycle).
    ///
    /// The fault's history ([`Shared::backend_fault_history`]) is cleared with it, before the
    /// details: a new fault starts without the last one's, which
    /// [`Shared::follow_backend_fault_history`] then fills in from the backend.
    pub fn set_backend_fault(&self, code: u32, detail: [u32; 3]) {
        self.backend_fault.store(0, Ordering::Release);
        self.set_backend_fault_history([0; 6]);
        for (word, value) in self.backend_fault_detail.iter().zip(detail) {
            word.store(value, Ordering::Release);
        }
        self.backend_fault.store(code, Ordering::Release);
    }

    /// Sets the backend fault's history (zeros: none), as [`Shared::set_backend_fault`] its
    /// details: word 0 (node, count, length, done: never 0 for a history) goes to 0 first,
    /// then the entries, then word 0 (all Release). Seven atomic stores, no lock.
    pub fn set_backend_fault_history(&self, history: [u32; 6]) {
        let [head, entries @ ..] = &self.backend_fault_history;
        head.store(0, Ordering::Release);
        for (word, value) in entries.iter().zip(&history[1..]) {
            word.store(*value, Ordering::Release);
        }
        head.store(history[0], Ordering::Release);
    }

    /// The backend fault's history, read consistently (word 0, the entries, word 0 again: the
    /// same word 0 before and after means the entries are its own — every step of a read
    /// changes word 0's count, length or done bit); zeros when there is none.
    pub fn backend_fault_history(&self) -> [u32; 6] {
        let [head, entries @ ..] = &self.backend_fault_history;
        let mut first = head.load(Ordering::Acquire);
        for _ in 0..16 {
            let mut history = [0; 6];
            for (value, word) in history[1..].iter_mut().zip(entries) {
                *value = word.load(Ordering::Acquire);
            }
            let again = head.load(Ordering::Acquire);
            if again == first {
                if first == 0 {
                    return [0; 6];
                }
                history[0] = first;
                return history;
            }
            first = again;
        }
        // a read that never settles shows none (the next status has it)
        [0; 6]
    }

    /// RT side, once a cycle: the backend's history of the fault latched here, when it
    /// changed (the CAN master reads the faulted drive's 0x1003 one entry a cycle after the
    /// fault). Only while the backend still holds the fault latched here: one restored from
    /// the state file keeps the history kept with it, and after a reset there is none. One
    /// atomic load when there is no fault; stores only on a change.
    pub fn follow_backend_fault_history<B: Backend>(&self, backend: &B) {
        let code = self.backend_fault.load(Ordering::Acquire);
        if code == 0 || backend.fault_code() != code {
            return;
        }
        let history = backend.fault_history();
        let kept = self
            .backend_fault_history
            .each_ref()
            .map(|w| w.load(Ordering::Acquire));
        if history != kept {
            self.set_backend_fault_history(history);
        }
    }

    /// RT side, once a cycle: the drives' identity as the backend read it at their boot,
    /// stored when it changed (eight loads otherwise). The words are written between two
    /// increments of a sequence number (odd while writing), so that a reader never takes
    /// one drive's product with another boot's firmware.
    pub fn follow_backend_identity<B: Backend>(&self, backend: &B) {
        let identity = backend.identity();
        let kept = self
            .backend_identity
            .each_ref()
            .map(|w| w.load(Ordering::Acquire));
        if identity == kept {
            return;
        }
        self.identity_seq.fetch_add(1, Ordering::AcqRel);
        for (word, value) in self.backend_identity.iter().zip(identity) {
            word.store(value, Ordering::Release);
        }
        self.identity_seq.fetch_add(1, Ordering::AcqRel);
    }

    /// The drives' identity ([`Backend::identity`]), read consistently; `None` while the RT
    /// thread is writing it (the next read has it).
    pub fn backend_identity(&self) -> Option<[u32; 8]> {
        let before = self.identity_seq.load(Ordering::Acquire);
        if before % 2 == 1 {
            return None;
        }
        let words = self
            .backend_identity
            .each_ref()
            .map(|w| w.load(Ordering::Acquire));
        (self.identity_seq.load(Ordering::Acquire) == before).then_some(words)
    }

    /// The backend's fault code and its details, read consistently (see
    /// [`Shared::set_backend_fault`]); `(0, [0; 3])` when there is none.
    pub fn backend_fault(&self) -> (u32, [u32; 3]) {
        // a writer is never more than four stores away from done: a few tries are plenty, and
        // a read that never settles shows the code without its details
        let mut code = self.backend_fault.load(Ordering::Acquire);
        for _ in 0..16 {
            let detail = self
                .backend_fault_detail
                .each_ref()
                .map(|w| w.load(Ordering::Acquire));
            let again = self.backend_fault.load(Ordering::Acquire);
            if again == code {
                return (code, if code == 0 { [0; 3] } else { detail });
            }
            code = again;
        }
        (code, [0; 3])
    }

    /// I/O side: raises command `flag`, sent at `sent_ns` (0: unknown), for the RT thread.
    pub fn raise_command(&self, flag: u32, sent_ns: u64) {
        if sent_ns != 0 {
            self.command_sent_ns.fetch_min(sent_ns, Ordering::AcqRel);
        }
        self.commands_pending.fetch_add(1, Ordering::AcqRel);
        self.commands.raise(flag);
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
    let mut requested: Option<DriveRequest> = None;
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
        // a stored calibration trusted or dropped as the backend learns about its counters
        exec.follow_counters();
        shared.publish_calibration(exec.calibration());
        handle_commands(exec, shared, &mut active, t0);
        // what the drives should do in this mode, sent before this tick's bus traffic (so an
        // e-stop's quick stop goes out in the cycle it arrived in)
        let wanted = drive_request(
            shared.mode(),
            shared.reason(),
            shared.faults.load(Ordering::Acquire),
        );
        if requested != Some(wanted) {
            exec.backend.request_drives(wanted);
            requested = Some(wanted);
        }
        let following = wanted == DriveRequest::Enable && exec.backend.drives_enabled();
        shared.drives_enabled.store(following, Ordering::Release);

        if active.is_none()
            && shared.mode() == Mode::Idle
            && shared.mailbox.is_full()
            // a stop raised since `handle_commands` above: nothing starts (the next cycle takes it)
            && !shared.commands.stop_pending()
            && let Some(mut guard) = shared.trace.begin_write()
            && let Some(req) = shared.mailbox.take()
        {
            let (h, _) = guard.data();
            *h = TraceHeader {
                request_id: req.request_id,
                client_id: req.client_id,
                request_flags: req.flags,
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
                Err(super::executor::StartError::NotCalibrated(state)) => finish_rejected(
                    shared,
                    guard,
                    Rejection {
                        reason: RejectReason::NotCalibrated,
                        detail: state as u32,
                    },
                ),
                Err(_) => finish(shared, guard, Outcome::Aborted, daemon_faults::START, 0),
            }
        }

        if let Some(guard) = active.as_mut() {
            let (_, samples) = guard.data();
            match exec.tick(samples) {
                Ok(TickOutcome::Running) => {}
                Ok(TickOutcome::Finished {
                    rejection: Some(rejection),
                    ..
                }) => {
                    // the start-pose gate: nothing was played, the leg is held from the next
                    // cycle on; on the robot it stays held until the operator has looked
                    let guard = active.take().expect("a rollout is active");
                    if !B::SIMULATED && shared.mode() == Mode::Running {
                        shared.enter(Mode::Stopped, ModeReason::StartPoseNotReached);
                    }
                    finish_rejected(shared, guard, rejection);
                }
                Ok(TickOutcome::Finished {
                    outcome,
                    faults,
                    samples,
                    rejection: None,
                }) => {
                    let guard = active.take().expect("a rollout is active");
                    if let Some((_, q)) = exec.range_fault() {
                        shared.range_fault_rad.store(q.to_bits(), Ordering::Release);
                    }
                    if faults.any() && !B::SIMULATED {
                        // the fault first: nobody may see Idle beside a faulted trace
                        shared.faults.fetch_or(faults.0, Ordering::AcqRel);
                        shared.enter(Mode::Fault, ModeReason::Controller);
                    }
                    finish(shared, guard, outcome, faults.0, samples);
                }
                Err(_) => {
                    let n = exec.abort().unwrap_or(0);
                    shared
                        .set_backend_fault(exec.backend.fault_code(), exec.backend.fault_detail());
                    shared
                        .faults
                        .fetch_or(daemon_faults::BACKEND, Ordering::AcqRel);
                    shared.enter(Mode::Fault, ModeReason::Backend);
                    if let Some(guard) = active.take() {
                        finish(shared, guard, Outcome::Aborted, daemon_faults::BACKEND, n);
                    }
                }
            }
        } else if clock == Clock::Realtime {
            match exec.hold_tick(following) {
                Err(_) => {
                    shared
                        .set_backend_fault(exec.backend.fault_code(), exec.backend.fault_detail());
                    shared
                        .faults
                        .fetch_or(daemon_faults::BACKEND, Ordering::AcqRel);
                    shared.enter(Mode::Fault, ModeReason::Backend);
                }
                Ok(f) if f.any() && !B::SIMULATED => {
                    // the held leg tripped the safety limits (over-torque, a non-finite
                    // reading, a joint past its range): latched like a rollout's
                    if let Some((_, q)) = exec.range_fault() {
                        shared.range_fault_rad.store(q.to_bits(), Ordering::Release);
                    }
                    shared.faults.fetch_or(f.0, Ordering::AcqRel);
                    if shared.mode() != Mode::Fault {
                        shared.enter(Mode::Fault, ModeReason::Controller);
                    }
                }
                Ok(f) if f.any() => exec.clear_hold_faults(),
                Ok(_) => {
                    // an operator's motion that arrived: held there
                    if shared.mode() == Mode::Stopped
                        && shared.reason() == ModeReason::Moving
                        && exec.motion_status().1
                    {
                        shared.enter(Mode::Stopped, ModeReason::Holding);
                    }
                }
            }
        }
        shared.publish_motion(exec);
        // the fault's history as the backend has read it so far (after a fault latched above,
        // in this cycle or an earlier one; the held loop's `hold` reads it on)
        shared.follow_backend_fault_history(&exec.backend);
        shared.follow_backend_identity(&exec.backend);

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
    // the safe state: abort, then quick stop and hold for a few more cycles, so that the drives
    // stop on the master's word rather than on their heartbeat consumer's timeout
    if let Some(guard) = active.take() {
        let n = exec.abort().unwrap_or(0);
        finish(shared, guard, Outcome::Aborted, 0, n);
    }
    exec.backend.request_drives(DriveRequest::QuickStop);
    shared.drives_enabled.store(false, Ordering::Release);
    let _ = exec.still();
    if clock == Clock::Realtime {
        for _ in 0..SHUTDOWN_CYCLES {
            rtsys::sleep_until(next);
            next += PERIOD_NS;
            let _ = exec.still();
            // a history still being read goes on into the last state file
            shared.follow_backend_fault_history(&exec.backend);
        }
    }
    // page faults are read once at the end (getrusage is a syscall the loop does not make)
    if let Some(f0) = faults_at_warmup {
        shared
            .steady_minor_faults
            .store(rtsys::minor_faults().saturating_sub(f0), Ordering::Relaxed);
    }
    alloc_count::watch_this_thread(false);
}

/// Hands over the trace of a rollout the start-pose gate rejected (no samples).
fn finish_rejected(shared: &Shared, mut guard: TraceGuard<'_>, rejection: Rejection) {
    let (h, _) = guard.data();
    h.reason = rejection.reason as u32;
    h.reason_detail = rejection.detail;
    finish(shared, guard, Outcome::Rejected, 0, 0);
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

/// What the drives do in `mode` (for `reason`) with `faults` latched: enabled while idle,
/// running, and stopped holding the leg (a stop, the operator's hold and motions); quick stop
/// while an e-stop is latched and after a fault found while running (a controller, backend or
/// state-file fault: stop now, no ramp that keeps driving an overload); disabled otherwise
/// (the operator's disable, a start in fault or stopped, a reset awaiting enable: ramped to
/// zero, then disable operation).
pub fn drive_request(mode: Mode, reason: ModeReason, faults: u32) -> DriveRequest {
    let found_while_running = matches!(
        reason,
        ModeReason::Controller | ModeReason::Backend | ModeReason::StateFileUnwritable
    );
    if faults & daemon_faults::ESTOP != 0 || (mode == Mode::Fault && found_while_running) {
        DriveRequest::QuickStop
    } else if matches!(mode, Mode::Idle | Mode::Running) || (mode == Mode::Stopped && holds(reason))
    {
        DriveRequest::Enable
    } else {
        DriveRequest::Disable
    }
}

/// Whether the leg is held, drives enabled, in `Stopped` for `reason`.
fn holds(reason: ModeReason) -> bool {
    matches!(
        reason,
        ModeReason::StopCommand
            | ModeReason::Holding
            | ModeReason::Moving
            | ModeReason::StartPoseNotReached
    )
}

/// The operator's commands, in the RT thread (the I/O thread only raises flags), as the
/// architecture's safety state machine:
/// - stop: abort the rollout, `Stopped` holding the pose the leg comes to rest in (the joint
///   position loop, drives enabled; from idle with the drives still walking up, they finish
///   and hold); a fault stays a fault; stopped with the drives not asked to hold (disabled,
///   awaiting enable), they stay so;
/// - disable (operator): abort, `Stopped` disabled (the CAN master ramps the motors to zero
///   and disables operation: the leg is not held);
/// - hold, stand, lower, jog (operator): from idle or stopped with nothing latched, `Stopped`
///   holding or moving (never during a rollout; a stop, e-stop or disable pre-empts them);
/// - e-stop: abort, latch the e-stop fault, quick stop in this very cycle, `Stopped` (or stay
///   `Fault`);
/// - reset: clear every latched fault and the backend's (the CAN master reboots the bus), then
///   `Stopped` awaiting enable — the drives stay disabled;
/// - enable: from `Stopped` with nothing latched, `Idle` (the drives walk to operation enabled).
///
/// An internal flag ([`CommandFlags::STATE_FILE`]) latches the state-file fault.
fn handle_commands<B: Backend>(
    exec: &mut Executor<B>,
    shared: &Shared,
    active: &mut Option<TraceGuard<'_>>,
    now_ns: u64,
) {
    let flags = shared.commands.take();
    if flags == 0 {
        return;
    }
    let sent = shared.command_sent_ns.swap(u64::MAX, Ordering::AcqRel);
    let n = shared.commands_pending.swap(0, Ordering::AcqRel);
    shared
        .stats
        .record_commands(n, if sent == u64::MAX { 0 } else { sent }, now_ns);
    apply_commands(flags, shared);
    // the latch first (above), then the rollout's end: nobody sees Idle beside the aborted
    // trace of an e-stop
    let stopping = flags
        & (CommandFlags::STOP
            | CommandFlags::ESTOP
            | CommandFlags::STATE_FILE
            | CommandFlags::DISABLE)
        != 0;
    if stopping && let Some(guard) = active.take() {
        let n = exec.abort().unwrap_or(0);
        finish(shared, guard, Outcome::Aborted, 0, n);
    }
    // a motion the operator asked for and the drives have not taken yet does not outlive a
    // disable, an e-stop or a fault
    if flags & (CommandFlags::DISABLE | CommandFlags::ESTOP | CommandFlags::STATE_FILE) != 0 {
        exec.forget_goal();
    }
    // the operator's calibrate, with the leg unloaded: the drives not asked to hold it
    if flags & CommandFlags::CALIBRATE != 0 {
        let (mode, reason) = (shared.mode(), shared.reason());
        let faults = shared.faults.load(Ordering::Acquire);
        let result = if mode == Mode::Fault || faults != 0 {
            Err(Refusal::Faulted)
        } else {
            let drives_hold = drive_request(mode, reason, faults) == DriveRequest::Enable;
            exec.calibrate(drives_hold).map(|_| ())
        };
        shared.publish_calibration(exec.calibration());
        shared.calibrated(result);
    }
    // what the held leg does now: a stop holds where the leg is, an accepted motion goes
    let (mode, reason) = (shared.mode(), shared.reason());
    if mode == Mode::Stopped && reason == ModeReason::StopCommand && flags & CommandFlags::STOP != 0
    {
        exec.set_goal(Goal::Hold);
    } else if mode == Mode::Stopped && matches!(reason, ModeReason::Holding | ModeReason::Moving) {
        // several in one cycle: the most cautious
        let goal = if flags & CommandFlags::HOLD != 0 {
            Some(Goal::Hold)
        } else if flags & CommandFlags::LOWER != 0 {
            Some(Goal::Lower)
        } else if flags & CommandFlags::STAND != 0 {
            Some(Goal::Stand)
        } else if flags & CommandFlags::JOG != 0 {
            shared.jog_goal()
        } else {
            None
        };
        if let Some(goal) = goal {
            exec.set_goal(goal);
        }
    }
    // a reset resets the backend only when there is something to reset (on CAN it reboots a
    // faulted bus; under a running rollout it would zero the filtered velocities)
    if flags & CommandFlags::RESET != 0
        && flags & CommandFlags::ESTOP == 0
        && flags & CommandFlags::STATE_FILE == 0
        && shared.mode() == Mode::Stopped
        && shared.reason() == ModeReason::AwaitingEnable
    {
        exec.backend.reset();
        exec.clear_hold_faults();
    }
}

/// The mode and latch changes of a batch of command flags (the RT thread's `handle_commands`); also
/// what the main thread applies to commands that arrived after the RT loop ended.
pub fn apply_commands(flags: u32, shared: &Shared) {
    let fault_now = flags & CommandFlags::STATE_FILE != 0;
    if fault_now {
        shared
            .faults
            .fetch_or(daemon_faults::STATE_FILE, Ordering::AcqRel);
        if shared.mode() != Mode::Fault {
            shared.enter(Mode::Fault, ModeReason::StateFileUnwritable);
        }
    }
    if flags & CommandFlags::ESTOP != 0 {
        shared
            .faults
            .fetch_or(daemon_faults::ESTOP, Ordering::AcqRel);
        if shared.mode() != Mode::Fault {
            shared.enter(Mode::Stopped, ModeReason::EStop);
        }
    } else if flags & CommandFlags::STOP != 0
        && (matches!(shared.mode(), Mode::Idle | Mode::Running)
            || (shared.mode() == Mode::Stopped && holds(shared.reason())))
    {
        shared.enter(Mode::Stopped, ModeReason::StopCommand);
    }
    // the operator's disable: the leg is let go (an e-stop's quick stop and a fault stay)
    if flags & CommandFlags::DISABLE != 0
        && shared.mode() != Mode::Fault
        && shared.reason() != ModeReason::EStop
    {
        shared.enter(Mode::Stopped, ModeReason::Disabled);
    }
    // the operator's motions: from idle or stopped, nothing latched, nothing else in the batch
    // that stops, disables or resets (never during a rollout: the I/O thread says so)
    let others = CommandFlags::STOP
        | CommandFlags::ESTOP
        | CommandFlags::RESET
        | CommandFlags::STATE_FILE
        | CommandFlags::DISABLE;
    if flags & CommandFlags::MOTIONS != 0
        && flags & others == 0
        && matches!(shared.mode(), Mode::Idle | Mode::Stopped)
        && shared.faults.load(Ordering::Acquire) == 0
        && shared.calibration_usable()
    {
        let reason = if flags & CommandFlags::HOLD != 0 {
            ModeReason::Holding
        } else {
            ModeReason::Moving
        };
        shared.enter(Mode::Stopped, reason);
    }
    // a reset in the same batch as a stop still resets (the stop's latch is not a fault); one
    // with an e-stop or a state-file fault does not clear them
    let reset = flags & CommandFlags::RESET != 0 && flags & CommandFlags::ESTOP == 0 && !fault_now;
    // nothing to reset on a leg held with nothing latched: it stays held (a reset there would
    // let it drop)
    let held_clean = shared.mode() == Mode::Stopped
        && holds(shared.reason())
        && shared.faults.load(Ordering::Acquire) == 0;
    if reset
        && !held_clean
        && (matches!(shared.mode(), Mode::Fault | Mode::Stopped)
            || shared.faults.load(Ordering::Acquire) != 0)
    {
        shared.set_backend_fault(0, [0; 3]);
        shared.faults.store(Faults::NONE.0, Ordering::Release);
        shared.enter(Mode::Stopped, ModeReason::AwaitingEnable);
    }
    // an enable in the same batch as a reset or a stop is not taken: the operator enables once
    // the reset is seen to have worked
    if flags & CommandFlags::ENABLE != 0
        && flags
            & (CommandFlags::STOP
                | CommandFlags::ESTOP
                | CommandFlags::RESET
                | CommandFlags::STATE_FILE
                | CommandFlags::DISABLE
                | CommandFlags::MOTIONS)
            == 0
        && shared.mode() == Mode::Stopped
        && shared.faults.load(Ordering::Acquire) == 0
    {
        shared.enter(Mode::Idle, ModeReason::None);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn shared_in(mode: Mode, reason: ModeReason, faults: u32) -> Shared {
        let s = Shared::new(1);
        s.restore(&Latched {
            mode,
            reason,
            faults,
            ..Latched::IDLE
        });
        s
    }

    #[test]
    fn the_backend_fault_keeps_its_details_until_a_reset() {
        let s = shared_in(Mode::Idle, ModeReason::None, 0);
        s.set_backend_fault(5 << 8 | 1, [0x6060 << 8, 0x0609_0030, 0]);
        s.faults.fetch_or(daemon_faults::BACKEND, Ordering::AcqRel);
        s.enter(Mode::Fault, ModeReason::Backend);
        let kept = s.latched();
        assert_eq!(
            (kept.backend_fault, kept.backend_fault_detail),
            (5 << 8 | 1, [0x6060 << 8, 0x0609_0030, 0])
        );
        // across a restart
        let again = Shared::new(1);
        again.restore(&kept);
        assert_eq!(
            again.backend_fault(),
            (5 << 8 | 1, [0x6060 << 8, 0x0609_0030, 0])
        );
        apply_commands(CommandFlags::RESET, &again);
        assert_eq!(again.backend_fault(), (0, [0; 3]));
        assert_eq!(again.latched().backend_fault_detail, [0; 3]);
    }

    /// A reader never sees one fault's code beside another's details while the RT thread
    /// latches and resets faults (each code here always comes with the same details).
    #[test]
    fn a_fault_code_is_never_read_beside_another_faults_details() {
        let s = Arc::new(Shared::new(1));
        let faults = [
            (0x0101, [251, 0, 0]),
            (0x0501, [0x6060 << 8, 0x0609_0030, 0]),
            (0x0202, [0x11 << 16 | 0x8611, 7, 9]),
        ];
        let writer = {
            let s = Arc::clone(&s);
            std::thread::spawn(move || {
                for i in 0..20_000 {
                    let (code, detail) = faults[i % faults.len()];
                    s.set_backend_fault(code, detail);
                    s.set_backend_fault(0, [0; 3]);
                }
            })
        };
        let mut seen = 0;
        while !writer.is_finished() {
            let (code, detail) = s.backend_fault();
            if code != 0 {
                seen += 1;
            }
            let want = faults
                .iter()
                .find(|(c, _)| *c == code)
                .map_or([0; 3], |f| f.1);
            assert_eq!(detail, want, "code {code:#06x}");
        }
        writer.join().expect("the writer ran");
        eprintln!("{seen} reads with a fault");
    }

    /// A backend that holds fault `code` with `history` (what the CAN master reports while
    /// it reads the faulted drive's 0x1003).
    struct Faulted {
        code: u32,
        history: [u32; 6],
    }

    impl Backend for Faulted {
        type Error = std::io::Error;
        const SIMULATED: bool = false;
        type Snapshot = ();
        fn snapshot(&self) -> Option<()> {
            None
        }
        fn restore(&mut self, _: &()) {}
        fn prepare(&mut self, _: &crate::backend::StartPose, _: f64) -> std::io::Result<()> {
            Err(std::io::Error::other("faulted"))
        }
        fn read(&mut self) -> std::io::Result<controller_core::Sensors> {
            Ok(controller_core::Sensors::default())
        }
        fn write(&mut self, _: &controller_core::Command) -> std::io::Result<()> {
            Ok(())
        }
        fn advance(&mut self) -> std::io::Result<()> {
            Ok(())
        }
        fn fault_code(&self) -> u32 {
            self.code
        }
        fn fault_history(&self) -> [u32; 6] {
            self.history
        }
        /// Eight copies of the code: a torn read shows as words that differ.
        fn identity(&self) -> [u32; 8] {
            [self.code; 8]
        }
    }

    /// The drives' identity is read whole or not at all while the RT thread changes it:
    /// never a word of one boot beside a word of another.
    #[test]
    fn the_identity_is_never_read_torn() {
        let s = std::sync::Arc::new(shared_in(Mode::Idle, ModeReason::None, 0));
        let w = std::sync::Arc::clone(&s);
        let writer = std::thread::spawn(move || {
            for k in 0..20_000u32 {
                w.follow_backend_identity(&Faulted {
                    code: k % 3 + 1,
                    history: [0; 6],
                });
            }
        });
        let mut whole = 0;
        while !writer.is_finished() {
            if let Some(words) = s.backend_identity() {
                assert!(words.iter().all(|x| *x == words[0]), "torn: {words:?}");
                whole += 1;
            }
        }
        writer.join().expect("the writer ran");
        // (a writer done before the first read leaves the last read for the count: on a busy
        // host the loop above may not have run at all)
        assert_eq!(
            s.backend_identity(),
            Some([20_000 % 3; 8].map(|_| (19_999 % 3) + 1))
        );
        eprintln!("{whole} whole reads while the writer ran");
    }

    /// The history follows the backend's read of it while the fault latched is the
    /// backend's; it is kept across a restart (where the new backend has none) and cleared
    /// by a reset and by a new fault.
    #[test]
    fn the_fault_history_follows_the_backend_until_a_reset() {
        let emcy = 2 << 8 | 2;
        let s = shared_in(Mode::Idle, ModeReason::None, 0);
        let mut b = Faulted {
            code: emcy,
            history: [2, 0, 0, 0, 0, 0],
        };
        // nothing latched yet: nothing followed
        s.follow_backend_fault_history(&b);
        assert_eq!(s.backend_fault_history(), [0; 6]);
        // as the RT loop latches it
        s.set_backend_fault(emcy, [0x2310, 0, 0]);
        s.faults.fetch_or(daemon_faults::BACKEND, Ordering::AcqRel);
        s.enter(Mode::Fault, ModeReason::Backend);
        s.follow_backend_fault_history(&b);
        assert_eq!(s.backend_fault_history(), [2, 0, 0, 0, 0, 0]);
        // the count, then the entry
        b.history[0] = 2 | 1 << 8 | canopen::master::ErrorHistory::COUNT_READ;
        s.follow_backend_fault_history(&b);
        assert_eq!(s.backend_fault_history(), b.history);
        b.history = [
            b.history[0] | 1 << 16 | canopen::master::ErrorHistory::DONE,
            0x2310,
            0,
            0,
            0,
            0,
        ];
        s.follow_backend_fault_history(&b);
        assert_eq!(s.backend_fault_history(), b.history);
        let kept = s.latched();
        assert_eq!(kept.backend_fault_history, b.history);

        // across a restart: the new backend holds no fault, the kept history stays
        let again = Shared::new(1);
        again.restore(&kept);
        again.follow_backend_fault_history(&Faulted {
            code: 0,
            history: [0; 6],
        });
        assert_eq!(again.backend_fault_history(), b.history);
        // a new fault starts without it
        again.set_backend_fault(1 << 8 | 1, [251, 0, 0]);
        assert_eq!(again.backend_fault_history(), [0; 6]);
        // another fault's history is not taken
        again.follow_backend_fault_history(&b);
        assert_eq!(again.backend_fault_history(), [0; 6]);

        apply_commands(CommandFlags::RESET, &s);
        assert_eq!(s.backend_fault_history(), [0; 6]);
        assert_eq!(s.latched().backend_fault_history, [0; 6]);
    }

    /// A reader never sees one history's entries under another's first word while the RT
    /// thread reads a history on, resets and latches again.
    #[test]
    fn a_history_is_never_read_with_another_ones_entries() {
        let s = Arc::new(Shared::new(1));
        let done = canopen::master::ErrorHistory::DONE;
        let histories = [
            [2, 0, 0, 0, 0, 0],
            [2 | 2 << 8 | 1 << 16, 0x2310, 0, 0, 0, 0],
            [2 | 2 << 8 | 2 << 16 | done, 0x2310, 0x0012_8611, 0, 0, 0],
            [1 | 5 << 8 | 5 << 16 | done, 1, 2, 3, 4, 5],
        ];
        let writer = {
            let s = Arc::clone(&s);
            std::thread::spawn(move || {
                for _ in 0..10_000 {
                    for h in histories {
                        s.set_backend_fault_history(h);
                    }
                    s.set_backend_fault(0, [0; 3]);
                }
            })
        };
        let mut seen = 0;
        while !writer.is_finished() {
            let h = s.backend_fault_history();
            if h[0] != 0 {
                seen += 1;
            }
            let want = histories
                .iter()
                .find(|w| w[0] == h[0])
                .copied()
                .unwrap_or([0; 6]);
            assert_eq!(h, want, "word 0 {:#x}", h[0]);
        }
        writer.join().expect("the writer ran");
        eprintln!("{seen} reads with a history");
    }

    #[test]
    fn an_enable_batched_with_a_reset_is_not_taken() {
        let s = shared_in(Mode::Stopped, ModeReason::EStop, daemon_faults::ESTOP);
        apply_commands(CommandFlags::RESET | CommandFlags::ENABLE, &s);
        assert_eq!(
            (s.mode(), s.reason()),
            (Mode::Stopped, ModeReason::AwaitingEnable)
        );
        apply_commands(CommandFlags::ENABLE, &s);
        assert_eq!(s.mode(), Mode::Idle);
    }

    #[test]
    fn an_enable_with_a_fault_latched_and_a_reset_with_an_estop_change_nothing() {
        let s = shared_in(Mode::Fault, ModeReason::Backend, daemon_faults::BACKEND);
        apply_commands(CommandFlags::ENABLE, &s);
        assert_eq!(s.mode(), Mode::Fault);
        apply_commands(CommandFlags::RESET | CommandFlags::ESTOP, &s);
        assert_eq!(s.mode(), Mode::Fault, "the e-stop in the batch wins");
        assert_ne!(s.faults.load(Ordering::Acquire) & daemon_faults::ESTOP, 0);
        apply_commands(CommandFlags::STATE_FILE, &s);
        assert_eq!(
            s.reason(),
            ModeReason::Backend,
            "a fault keeps its first reason"
        );
    }

    #[test]
    fn a_stop_does_not_leave_a_fault_and_an_estop_latches_from_any_mode() {
        let s = shared_in(Mode::Idle, ModeReason::None, 0);
        apply_commands(CommandFlags::STOP, &s);
        assert_eq!(
            (s.mode(), s.reason()),
            (Mode::Stopped, ModeReason::StopCommand)
        );
        apply_commands(CommandFlags::ESTOP, &s);
        assert_eq!((s.mode(), s.reason()), (Mode::Stopped, ModeReason::EStop));
        let f = shared_in(Mode::Fault, ModeReason::UncleanExit, 0);
        apply_commands(CommandFlags::STOP, &f);
        assert_eq!(f.mode(), Mode::Fault);
    }

    #[test]
    fn what_the_drives_do_in_each_mode() {
        use DriveRequest::*;
        let cases = [
            (Mode::Idle, ModeReason::None, 0, Enable),
            (Mode::Running, ModeReason::None, 0, Enable),
            (Mode::Stopped, ModeReason::StopCommand, 0, Enable),
            (Mode::Stopped, ModeReason::Holding, 0, Enable),
            (Mode::Stopped, ModeReason::Moving, 0, Enable),
            (Mode::Stopped, ModeReason::StartPoseNotReached, 0, Enable),
            (Mode::Stopped, ModeReason::Disabled, 0, Disable),
            (Mode::Stopped, ModeReason::AwaitingEnable, 0, Disable),
            (Mode::Stopped, ModeReason::FirstStart, 0, Disable),
            (
                Mode::Stopped,
                ModeReason::EStop,
                daemon_faults::ESTOP,
                QuickStop,
            ),
            // a fault found while running stops at once; one a start came up with does not
            // drive the motors anywhere: the drives come up to switched on
            (Mode::Fault, ModeReason::Controller, 1 << 1, QuickStop),
            (
                Mode::Fault,
                ModeReason::Backend,
                daemon_faults::BACKEND,
                QuickStop,
            ),
            (Mode::Fault, ModeReason::UncleanExit, 0, Disable),
            (Mode::Fault, ModeReason::StateFileDamaged, 0, Disable),
        ];
        for (mode, reason, faults, want) in cases {
            assert_eq!(
                drive_request(mode, reason, faults),
                want,
                "{mode:?} {reason:?}"
            );
        }
    }
}
