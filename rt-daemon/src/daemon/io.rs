//! The I/O thread: owns every iceoryx2 port, validates what arrives, hands valid requests to
//! the RT thread, publishes traces and status, feeds the systemd watchdog.
//!
//! Traces go out without a copy ([`super::trace_lender`]): the RT thread writes each rollout
//! into the payload of a loaned trace sample, and this thread sets the header and sends it.
//!
//! Commands come on two services: `command` (any client: stop and e-stop) and `operator` (the
//! operator command on the robot PC: also reset and enable, which never come from anywhere
//! else). Each is copied out of shared memory before it is validated; each raises a flag the RT
//! thread takes at its next cycle. A sender's flood fills only its own queue (iceoryx2 keeps a
//! queue per publisher–subscriber pair), so it cannot push out another sender's e-stop.
//!
//! The latched state (mode, reason, faults) goes to the state file's writer on every change
//! ([`super::state_file`]); a write that fails latches a fault.
//!
//! Only one daemon serves a robot: the operator service admits one subscriber, taken first,
//! so a second daemon for the same robot name fails to start with a message saying so. (Not
//! the request service: a link tunnel takes a subscriber on every service it bridges, and it
//! bridges requests but never the operator's service — which, with its one subscriber slot
//! held by the daemon, no tunnel could bridge anyway.) A failed publish is
//! logged and the daemon goes on serving; only losing the ports at start ends it.

use super::daemon_faults;
use super::handoff::CommandFlags;
use super::rt::Shared;
use super::sd_notify::SdNotify;
use super::state_file::{Latched, StateRecord, Writer};
use super::trace_lender::Lender;
use super::trace_outlets::TraceOutlets;
use crate::ctl::report::{BackendFault, DriveErrorHistory};
use iceoryx2::port::subscriber::SubscriberCreateError;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use shm_schema::ipc::{IpcError, Services, ipc_err};
use shm_schema::{
    Command, CommandKind, Mode, ModeReason, Outcome, Rejection, RolloutRequest, SCHEMA_VERSION,
    Status, TraceHeader, ValidRequest,
};
use std::collections::VecDeque;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

/// Messages (rejections, commands, publishing problems) go to stderr, which journald picks
/// up under systemd.
fn log(msg: std::fmt::Arguments<'_>) {
    eprintln!("rt-daemon: {msg}");
}

/// Most requests waiting in the daemon (beyond this they are rejected as not ready).
pub const MAX_QUEUED: usize = shm_schema::ipc::REQUEST_QUEUE;

/// Settings of the I/O thread.
#[derive(Clone)]
pub struct IoSettings {
    /// Robot name.
    pub robot: String,
    /// Status period.
    pub status_period: Duration,
    /// While a rollout runs, how often to look for commands (the RT thread wakes this thread
    /// itself for traces): short on the realtime clock, so that a command reaches the RT
    /// thread within two cycles.
    pub busy_poll: Duration,
    /// Where the latched state goes (`None`: not kept across restarts).
    pub state: Option<std::sync::Arc<Writer>>,
    /// Requests sent longer ago than this when they arrive are rejected (`None`: any age);
    /// by the sender's and this host's `CLOCK_REALTIME`.
    pub max_request_age: Option<Duration>,
    /// Where a calibration goes (`None`: not kept across restarts), with the reference pose
    /// it is taken in, and when the one loaded at start was taken (0: none).
    pub calibration: Option<CalibrationFile>,
}

/// The calibration file the I/O thread writes ([`super::calibration`]).
#[derive(Debug, Clone)]
pub struct CalibrationFile {
    /// The file.
    pub path: std::path::PathBuf,
    /// The reference pose of `[calibration]`.
    pub reference: controller_core::Joints,
    /// When the calibration loaded at start was taken, ms since the Unix epoch (0: none).
    pub loaded_unix_ms: u64,
}

/// After a wake-up that found no request or command, how long the I/O thread looks again at
/// short intervals (a link tunnel carries the wake event apart from the sample)…
const RECHECK_FOR: Duration = Duration::from_millis(20);
/// … and how often.
const RECHECK_POLL: Duration = Duration::from_micros(250);

/// Queued requests remembered to recognise a retransmission (the same client and request id
/// again; a rejected one is judged again). With `rollout.max_request_age_ms = 0` a
/// retransmission that comes after this many others would run again.
const RECENT_REQUESTS: usize = 256;

/// `CLOCK_REALTIME`, ns since the Unix epoch (a request's age).
fn unix_now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

/// How old a request sent at `sent_unix_ns` is now, ms (negative: from the future).
fn request_age_ms(sent_unix_ns: u64, now_unix_ns: u64) -> i64 {
    (now_unix_ns as i128 - sent_unix_ns as i128).div_euclid(1_000_000) as i64
}

/// Which service a command came on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Source {
    /// `command`: any client.
    Client,
    /// `operator`: the operator command on the robot PC.
    Operator,
}

/// Commands that were not applied, summed and logged at most once a second (a flood must not
/// flood the journal too).
#[derive(Default)]
struct Refusals {
    refused: u64,
    invalid: u64,
    last_log: Option<Instant>,
}

impl Refusals {
    fn log_now(&mut self) {
        if self.refused + self.invalid == 0 {
            return;
        }
        if self
            .last_log
            .is_some_and(|t| t.elapsed() < Duration::from_secs(1))
        {
            return;
        }
        log(format_args!(
            "ignored {} command(s): {} operator commands from a client (only the operator command on the robot PC may send anything but stop and e-stop), {} malformed",
            self.refused + self.invalid,
            self.refused,
            self.invalid
        ));
        self.refused = 0;
        self.invalid = 0;
        self.last_log = Some(Instant::now());
    }
}

/// Applies one command copied out of shared memory: raises its flag for the RT thread.
fn take_command(
    c: Command,
    source: Source,
    shared: &Shared,
    refusals: &mut Refusals,
) -> Option<CommandKind> {
    let kind = match c.validate() {
        Ok(k) => k,
        Err(_) => {
            refusals.invalid += 1;
            return None;
        }
    };
    if kind.operator_only() && source != Source::Operator {
        refusals.refused += 1;
        return None;
    }
    if kind == CommandKind::Enable || kind.moves() {
        let faults = shared.faults.load(Ordering::Acquire);
        if faults != 0 {
            let names: Vec<&str> = daemon_faults::names(faults).collect();
            log(format_args!(
                "{} refused: faults latched ({}); reset first",
                kind.name(),
                names.join(", ")
            ));
            // not raised: a reset that reaches the RT thread in the same cycle must not be
            // followed by this enable (the RT thread checks again besides)
            return None;
        }
    }
    if kind.moves() && !shared.calibration_usable() {
        log(format_args!(
            "{} refused: {}",
            kind.name(),
            shared.calibration().0.text()
        ));
        return None;
    }
    if kind.moves() && matches!(shared.mode(), Mode::Running | Mode::Fault) {
        log(format_args!(
            "{} refused: the daemon is {} (stop first: a motion never interrupts a rollout)",
            kind.name(),
            shared.mode().name()
        ));
        return None;
    }
    let flag = match kind {
        CommandKind::Stop => CommandFlags::STOP,
        CommandKind::EStop => CommandFlags::ESTOP,
        CommandKind::Reset => CommandFlags::RESET,
        CommandKind::Enable => CommandFlags::ENABLE,
        CommandKind::Hold => CommandFlags::HOLD,
        CommandKind::Disable => CommandFlags::DISABLE,
        CommandKind::Stand => CommandFlags::STAND,
        CommandKind::Lower => CommandFlags::LOWER,
        CommandKind::Calibrate => CommandFlags::CALIBRATE,
        CommandKind::Jog => {
            let joint = c.jog_joint()?;
            log(format_args!(
                "operator: jog {} at {:+.3} rad/s for {:.2} s (bounded by [motion])",
                joint.name(),
                c.velocity_radps,
                c.duration_s
            ));
            shared.raise_jog(joint, c.velocity_radps, c.duration_s, c.sent_ns);
            return Some(kind);
        }
    };
    shared.raise_command(flag, c.sent_ns);
    if kind.moves() || matches!(kind, CommandKind::Disable | CommandKind::Calibrate) {
        log(format_args!("operator: {}", kind.name()));
    }
    Some(kind)
}

/// The latched state as it is kept: a running rollout counts as idle.
fn kept(l: Latched) -> Latched {
    Latched {
        mode: match l.mode {
            Mode::Running => Mode::Idle,
            m => m,
        },
        ..l
    }
}

/// What publishes a status at once when it changes: mode, reason, faults, the backend's fault
/// code and details, drives enabled, the faulted drive's error history (each step of its read).
type StatusKey = (
    u32,
    u32,
    u32,
    (u32, [u32; 3]),
    bool,
    [u32; 6],
    (shm_schema::MotionKind, bool),
    (u32, u32, u32),
);

/// Why the I/O thread could not serve.
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    /// The operator service's one subscriber slot is taken: another daemon (alive, or dead
    /// with its resources not yet cleaned up) serves this robot name.
    #[error("another rt-daemon is already serving robot `{robot}`")]
    AlreadyServing {
        /// The robot name.
        robot: String,
        /// iceoryx2's refusal.
        #[source]
        source: SubscriberCreateError,
    },
    /// The robot's services exist with settings below the daemon's: made by another side
    /// first, e.g. a link tunnel's mirror with the host's iceoryx2 defaults, or a daemon of
    /// another build.
    #[error(
        "the robot's iceoryx2 services exist with other settings than the daemon's (made first by a link tunnel or another build?): stop the link (scarleth-link@ROBOT), start the daemon, then the link (deploy/README.md)"
    )]
    Services(#[source] IpcError),
    /// Any other iceoryx2 failure.
    #[error("iceoryx2")]
    Ipc(#[from] IpcError),
}

/// Runs until `shared.shutdown` is set and the RT thread has finished (so that the trace of a
/// rollout aborted by the shutdown is still published); `ready` is called once the ports are up.
pub fn io_loop(
    settings: &IoSettings,
    shared: &Shared,
    ready: impl FnOnce(),
) -> Result<(), IoError> {
    let cleaned = shm_schema::ipc::remove_stale_nodes();
    if cleaned > 0 {
        log(format_args!(
            "removed the shared-memory resources of {cleaned} dead iceoryx2 node(s)"
        ));
    }
    let node = shm_schema::ipc::node(&shm_schema::ipc::daemon_node_name(&settings.robot))?;
    let services = Services::open_for_daemon(&node, &settings.robot).map_err(|e| {
        use iceoryx2::service::builder::event::EventOpenError as E;
        use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenError as P;
        let settings_below_ours = matches!(
            e.cause::<P>(),
            Some(
                P::DoesNotSupportRequestedAmountOfPublishers
                    | P::DoesNotSupportRequestedAmountOfSubscribers
                    | P::DoesNotSupportRequestedMinBufferSize
                    | P::DoesNotSupportRequestedMinHistorySize
                    | P::DoesNotSupportRequestedMinSubscriberBorrowedSamples
                    | P::DoesNotSupportRequestedAmountOfNodes
            )
        ) || matches!(
            e.cause::<E>(),
            Some(
                E::DoesNotSupportRequestedAmountOfNotifiers
                    | E::DoesNotSupportRequestedAmountOfListeners
                    | E::DoesNotSupportRequestedAmountOfNodes
            )
        );
        if settings_below_ours {
            IoError::Services(e)
        } else {
            IoError::Ipc(e)
        }
    })?;
    let operator = services
        .operator
        .subscriber_builder()
        .create()
        .map_err(|e| match e {
            SubscriberCreateError::ExceedsMaxSupportedSubscribers => IoError::AlreadyServing {
                robot: settings.robot.clone(),
                source: e,
            },
            e => IoError::Ipc(IpcError::new("operator subscriber", e)),
        })?;
    let requests = services
        .request
        .subscriber_builder()
        .create()
        .map_err(ipc_err("subscribe to rollout requests"))?;
    let commands = services
        .command
        .subscriber_builder()
        .create()
        .map_err(ipc_err("command subscriber"))?;
    // each client's trace publisher, opened with its first request
    let mut outlets = TraceOutlets::new(&node, &settings.robot);
    let status = services
        .status
        .publisher_builder()
        .create()
        .map_err(ipc_err("status publisher"))?;
    let wake_listener = services
        .daemon_wake
        .listener_builder()
        .create()
        .map_err(ipc_err("daemon-wake listener"))?;
    let operator_listener = services
        .operator_wake
        .listener_builder()
        .create()
        .map_err(ipc_err("operator-wake listener"))?;
    // one wait for both wake-up events (the operator's has its own, see shm-schema)
    let waitset = WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(ipc_err("wait set"))?;
    let _wake_guard = waitset
        .attach_notification(&wake_listener)
        .map_err(ipc_err("wait set: daemon-wake"))?;
    let _operator_guard = waitset
        .attach_notification(&operator_listener)
        .map_err(ipc_err("wait set: operator-wake"))?;
    let drain_wakes = || {
        let _ = wake_listener.try_wait(|_| {});
        let _ = operator_listener.try_wait(|_| {});
    };
    let client_wake = services
        .client_wake
        .notifier_builder()
        .create()
        .map_err(ipc_err("client-wake notifier"))?;

    let sd = SdNotify::from_env();
    let watchdog = SdNotify::watchdog_period().map(|p| p / 2);
    let mut last_watchdog = Instant::now();
    let mut last_heartbeat = shared.stats.cycles();
    let mut last_status = Instant::now() - settings.status_period;
    let mut last_backend_fault = (0u32, [0u32; 3]);
    let mut last_history = [0u32; 6];
    let mut last_identity = [0u32; 8];
    let mut queue: VecDeque<ValidRequest> = VecDeque::with_capacity(MAX_QUEUED);
    let mut recent: VecDeque<(u64, u64)> = VecDeque::with_capacity(RECENT_REQUESTS);
    let mut rejected: u64 = 0;
    let mut duplicates: u64 = 0;
    // the client of the request last posted to the mailbox
    let mut posted: Option<u64> = None;
    let publish_rejection = |outlets: &mut TraceOutlets,
                             keep: Option<u64>,
                             client_id: u64,
                             request_id: u64,
                             task: u32,
                             r: Rejection| {
        let sent = outlets
            .publisher(client_id, keep)
            .and_then(|p| p.loan_slice_uninit(0).map_err(ipc_err("loan a trace")))
            .and_then(|mut s| {
                *s.user_header_mut() = TraceHeader {
                    schema_version: SCHEMA_VERSION,
                    outcome: Outcome::Rejected as u32,
                    request_id,
                    reason: r.reason as u32,
                    reason_detail: r.detail,
                    task,
                    client_id,
                    ..TraceHeader::default()
                };
                let s = s.write_from_fn(|_| unreachable!("an empty slice has no element"));
                s.send().map_err(ipc_err("send a trace"))?;
                client_wake
                    .notify()
                    .map_err(ipc_err("notify the clients"))?;
                Ok(())
            });
        if let Err(e) = sent {
            log(format_args!(
                "cannot publish the rejection of request {request_id}: {e}"
            ));
        }
    };
    let not_ready = || Rejection::not_ready(shared.mode(), shared.reason());
    // a request that waited (queue, mailbox) and will not run
    let reject_waiting =
        |outlets: &mut TraceOutlets, keep: Option<u64>, r: &ValidRequest, why: Rejection| {
            publish_rejection(outlets, keep, r.client_id, r.request_id, r.task as u32, why)
        };
    let mut refusals = Refusals::default();
    let mut kept_state = kept(shared.latched());
    let mut last_published: Option<StatusKey> = None;
    let mut calibration_seq = 0;
    let mut calibrated_unix_ms = settings
        .calibration
        .as_ref()
        .map_or(0, |f| f.loaded_unix_ms);
    let mut last_calibration_state = shared.calibration().0;

    // declared after the ports: dropped before them, and it takes its buffer back from the
    // RT thread first
    let mut lender = Lender::new(shared);

    ready();
    let mut first = true;
    let mut recheck_until: Option<Instant> = None;
    loop {
        let rt_done = shared.rt_done.load(Ordering::Acquire);
        if shared.shutdown.load(Ordering::Acquire) && rt_done && !shared.trace.is_ready() {
            break;
        }
        // wait: for the RT thread while a rollout runs or a request waits for it, else for the
        // learner's wake-up event; never while a trace is ready to go out
        // (the RT thread holds the trace slot from before it takes a request until the trace
        // is handed over, so "slot not free" covers the moment between take and Running)
        let busy = shared.mode() == Mode::Running
            || shared.mailbox.is_full()
            || !queue.is_empty()
            || !shared.trace.is_free();
        let mut woke = false;
        if shared.trace.is_ready() || shared.shutdown.load(Ordering::Acquire) {
            // no wait
        } else if busy {
            std::thread::park_timeout(settings.busy_poll);
            drain_wakes();
        } else if recheck_until.is_some_and(|t| Instant::now() < t) {
            std::thread::park_timeout(RECHECK_POLL);
            drain_wakes();
        } else if !first {
            recheck_until = None;
            let _ = waitset.wait_and_process_once_with_timeout(
                |_| {
                    woke = true;
                    CallbackProgression::Continue
                },
                Duration::from_millis(10),
            );
            drain_wakes();
        }
        first = false;
        let mut received = false;

        // the operator's first: an e-stop there is taken before a client's flood is read
        let mut stopped = false;
        let mut raised = false;
        // at most a queue's depth of each per pass (a flooding client cannot keep this thread
        // here: the operator's service is read again on every pass, and status, watchdog and
        // state file go on)
        for (subscriber, source) in [(&operator, Source::Operator), (&commands, Source::Client)] {
            for _ in 0..shm_schema::ipc::COMMAND_QUEUE {
                let Ok(Some(sample)) = subscriber.receive() else {
                    break;
                };
                // copied out of shared memory first: another process may write it meanwhile
                let c: Command = *sample.payload();
                drop(sample);
                if let Some(kind) = take_command(c, source, shared, &mut refusals) {
                    raised = true;
                    stopped |= matches!(kind, CommandKind::Stop | CommandKind::EStop);
                }
            }
        }
        if raised {
            shared.wake_rt();
        }
        refusals.log_now();
        if stopped {
            // nothing waiting may run after a stop
            let r = Rejection::not_ready(Mode::Stopped, ModeReason::StopCommand);
            for q in queue.drain(..).chain(shared.mailbox.take()) {
                rejected += 1;
                reject_waiting(&mut outlets, lender.lent_client(), &q, r);
            }
        }

        while let Ok(Some(sample)) = requests.receive() {
            received = true;
            let r = *sample.payload();
            drop(sample);
            if r.client_id == 0 {
                rejected += 1;
                log(format_args!(
                    "ignored request {}: {} (nobody to answer)",
                    r.request_id,
                    Rejection {
                        reason: shm_schema::RejectReason::NoClient,
                        detail: 0
                    }
                ));
                continue;
            }
            // a probe runs nothing: its answer shows a client reached through a link that its
            // own trace service is bridged (RolloutRequest::PROBE)
            if r.flags & RolloutRequest::PROBE != 0 {
                let why = Rejection {
                    reason: shm_schema::RejectReason::Probe,
                    detail: 0,
                };
                let keep = lender.lent_client();
                publish_rejection(&mut outlets, keep, r.client_id, r.request_id, r.task, why);
                continue;
            }
            // a retransmission (the same client and id again) runs once: the first one's
            // trace answers it
            // (only requests that were queued are remembered: a retransmission of a rejected
            // one is judged, and answered, again)
            let key = (r.client_id, r.request_id);
            if recent.contains(&key) {
                duplicates += 1;
                log(format_args!(
                    "ignored request {} of client {:016x}: a duplicate ({duplicates} so far)",
                    r.request_id, r.client_id
                ));
                continue;
            }
            let age_ms = request_age_ms(r.sent_unix_ns, unix_now_ns());
            let stale = settings
                .max_request_age
                .is_some_and(|max| age_ms.unsigned_abs() > max.as_millis() as u64);
            let keep = lender.lent_client();
            match r.validate() {
                Ok(_) if stale => {
                    rejected += 1;
                    let why = Rejection::stale(age_ms);
                    log(format_args!("rejected request {}: {why}", r.request_id));
                    publish_rejection(&mut outlets, keep, r.client_id, r.request_id, r.task, why);
                }
                Ok(valid) if !shared.calibration_usable() => {
                    rejected += 1;
                    let why = Rejection {
                        reason: shm_schema::RejectReason::NotCalibrated,
                        detail: shared.calibration().0 as u32,
                    };
                    log(format_args!("rejected request {}: {why}", valid.request_id));
                    publish_rejection(&mut outlets, keep, r.client_id, r.request_id, r.task, why);
                }
                Ok(valid)
                    if matches!(shared.mode(), Mode::Idle | Mode::Running)
                        && queue.len() < MAX_QUEUED =>
                {
                    if recent.len() == RECENT_REQUESTS {
                        recent.pop_front();
                    }
                    recent.push_back(key);
                    queue.push_back(valid)
                }
                Ok(valid) => {
                    rejected += 1;
                    let why = not_ready();
                    log(format_args!("rejected request {}: {why}", valid.request_id));
                    publish_rejection(&mut outlets, keep, r.client_id, r.request_id, r.task, why);
                }
                Err(rej) => {
                    rejected += 1;
                    log(format_args!("rejected request {}: {rej}", r.request_id));
                    publish_rejection(&mut outlets, keep, r.client_id, r.request_id, r.task, rej);
                }
            }
        }

        // a wake-up with nothing behind it (yet): through a link tunnel the event travels apart
        // from the request and can come first, so look again soon
        if woke && !received && !raised {
            recheck_until = Some(Instant::now() + RECHECK_FOR);
        }

        // a faulted or stopped daemon runs nothing that was waiting
        if matches!(shared.mode(), Mode::Fault | Mode::Stopped) {
            for r in queue.drain(..).chain(shared.mailbox.take()) {
                rejected += 1;
                reject_waiting(&mut outlets, lender.lent_client(), &r, not_ready());
            }
        }

        // a waiting request whose client is gone (its trace service has no subscriber left: the
        // learner exited or was cleaned up, or its tunnel closed the bridge) runs nothing: a
        // client may keep two requests queued (learner::pool::IN_FLIGHT, through a link). Before
        // a buffer is lent for the next request: never one of a client whose request is dropped
        while let Some(front) = queue.front()
            && outlets.is_gone(front.client_id)
        {
            rejected += 1;
            log(format_args!(
                "dropped request {} of client {:016x}: the client is gone",
                front.request_id, front.client_id
            ));
            queue.pop_front();
        }
        // the client whose request runs next: the one posted to the mailbox while it waits
        // there, else the queue's first (once the RT thread took the posted one, it holds the
        // slot until its trace is read, so nothing is lent for the wrong request meanwhile)
        let next_client = |queue: &VecDeque<ValidRequest>, posted: Option<u64>| {
            if shared.mailbox.is_full() {
                posted
            } else {
                queue.front().map(|q| q.client_id)
            }
        };
        if !shared.shutdown.load(Ordering::Acquire)
            && lender.lend_to_free_slot(next_client(&queue, posted), &mut outlets)
        {
            // a request already in the mailbox may have missed the free slot
            shared.wake_rt();
        }

        if let Some(next) = queue.front()
            && shared.mode() == Mode::Idle
            && !stopped
            && !shared.commands.stop_pending()
            && !shared.shutdown.load(Ordering::Acquire)
            && shared.mailbox.post(next)
        {
            posted = Some(next.client_id);
            queue.pop_front();
            shared.wake_rt();
        }

        // the publishers of clients that are gone (their memory and descriptors go with them)
        let lent = lender.lent_client();
        outlets.close_unused(|c| {
            Some(c) == lent || Some(c) == posted || queue.iter().any(|q| q.client_id == c)
        });

        if let Some(mut guard) = shared.trace.begin_read() {
            let next = next_client(&queue, posted);
            let sent = lender.send(&mut guard, &mut outlets, next).and_then(|h| {
                client_wake
                    .notify()
                    .map(|_| h)
                    .map_err(ipc_err("notify the clients"))
            });
            let request_id = guard.data().0.request_id;
            drop(guard);
            // the posted request has run: its client no longer needs its publisher kept open
            if !shared.mailbox.is_full() {
                posted = None;
            }
            // the slot is free again: a waiting request can start
            shared.wake_rt();
            if let Err(e) = sent {
                log(format_args!(
                    "cannot publish the trace of request {request_id}: {e}"
                ));
            }
        }

        let backend_fault = shared.backend_fault();
        if backend_fault != last_backend_fault {
            last_backend_fault = backend_fault;
            match BackendFault::new(backend_fault.0, backend_fault.1) {
                None => log(format_args!("backend fault cleared (reset)")),
                // the whole fault: the SDO's object and abort code, the EMCY's code, register
                // and bytes, a heartbeat's silence (ctl status shows the same text)
                Some(f) => log(format_args!(
                    "backend fault: {}; the robot is in its safe state until a reset command",
                    f.text
                )),
            }
        }
        // the faulted drive's error history: one line once it is read (ctl status shows it
        // as it grows, with the same text)
        let history = shared.backend_fault_history();
        if history != last_history {
            match DriveErrorHistory::new(history) {
                None => last_history = history,
                Some(h) if h.complete => {
                    last_history = history;
                    if h.journaled() {
                        log(format_args!("{}", h.text));
                    }
                }
                // being read: its line when it is complete
                Some(_) => {}
            }
        }
        // what the drives said they are at their boot: one line per boot that read something
        if let Some(identity) = shared.backend_identity()
            && identity != last_identity
        {
            last_identity = identity;
            if let Some(line) = identity_line(&identity) {
                log(format_args!("{line}"));
            }
        }
        // the latched state: to the state file on every change, and a failed write latches a
        // fault (the RT thread takes it like a command)
        if let Some(w) = &settings.state {
            let now = kept(shared.latched());
            if now != kept_state {
                let range = daemon_faults::RANGE_HIP | daemon_faults::RANGE_KNEE;
                if now.faults & range != 0 && kept_state.faults & range == 0 {
                    log(format_args!(
                        "{} at {:+.3} rad (robot_params' range, its margin included)",
                        daemon_faults::names(now.faults & range)
                            .collect::<Vec<_>>()
                            .join(", "),
                        f64::from_bits(shared.range_fault_rad.load(Ordering::Acquire))
                    ));
                }
                if now.mode != kept_state.mode || now.reason != kept_state.reason {
                    log(format_args!(
                        "mode {}{}",
                        now.mode.name(),
                        match now.reason {
                            ModeReason::None => String::new(),
                            r => format!(": {} ({})", r.text(), r.remedy()),
                        }
                    ));
                }
                w.write(StateRecord::new(&settings.robot, &now, false));
                kept_state = now;
            }
            if w.take_failed() {
                shared.raise_command(CommandFlags::STATE_FILE, 0);
                shared.wake_rt();
            }
        }

        // a calibration taken: to its file (rarely, with the drives disabled: written here,
        // fsync and all); one dropped because the drives lost power: its file moved aside
        let (cal_state, cal_refusal, cal_offsets) = shared.calibration();
        let seq = shared.calibration_seq.load(Ordering::Acquire);
        if seq != calibration_seq {
            calibration_seq = seq;
            let offsets = super::calibration::Offsets::from_words(cal_offsets);
            if let Some(file) = &settings.calibration {
                let record = super::calibration::CalibrationRecord::new(
                    &settings.robot,
                    file.reference,
                    &offsets,
                    shared.backend_identity().unwrap_or([0; 8]),
                );
                calibrated_unix_ms = record.taken_unix_ms;
                match super::calibration::write(&file.path, &record) {
                    Ok(()) => log(format_args!(
                        "calibrated: offsets motor/joint hip {:+.4}/{:+.4} rad, knee {:+.4}/{:+.4} rad, kept in {}",
                        cal_offsets[0],
                        cal_offsets[1],
                        cal_offsets[2],
                        cal_offsets[3],
                        file.path.display()
                    )),
                    Err(e) => log(format_args!(
                        "calibrated, but {e}: the calibration will not survive a restart"
                    )),
                }
            } else {
                calibrated_unix_ms = unix_now_ns() / 1_000_000;
                log(format_args!(
                    "calibrated (no state directory: not kept across restarts)"
                ));
            }
        }
        if cal_state != last_calibration_state {
            if cal_state == shm_schema::CalibrationState::Dropped {
                calibrated_unix_ms = 0;
                let moved = settings.calibration.as_ref().and_then(|f| {
                    let mut stale = f.path.as_os_str().to_owned();
                    stale.push(".stale");
                    std::fs::rename(&f.path, &stale)
                        .ok()
                        .map(|()| std::path::PathBuf::from(stale))
                });
                log(format_args!(
                    "calibration {}{}",
                    cal_state.text(),
                    moved.map_or(String::new(), |p| format!(
                        " (its file moved to {})",
                        p.display()
                    ))
                ));
            } else if cal_state == shm_schema::CalibrationState::Calibrated
                && last_calibration_state == shm_schema::CalibrationState::Checking
            {
                log(format_args!(
                    "the stored calibration is trusted: the drives kept power since it was taken"
                ));
            }
            last_calibration_state = cal_state;
        }

        // a new subscriber (the operator command) gets the last status from the history now,
        // not with the next publish
        let _ = status.update_connections();
        // the status: every period, and at once when the mode, the reason, a fault or the
        // motion changes
        let (motion, arrived, joint_rad, base_m, motion_target_rad) = shared.motion();
        let key = (
            shared.mode.load(Ordering::Acquire),
            shared.reason.load(Ordering::Acquire),
            shared.faults.load(Ordering::Acquire),
            shared.backend_fault(),
            shared.drives_enabled.load(Ordering::Acquire),
            shared.backend_fault_history(),
            (motion, arrived),
            (cal_state as u32, cal_refusal, seq),
        );
        if last_status.elapsed() >= settings.status_period || last_published != Some(key) {
            last_status = Instant::now();
            last_published = Some(key);
            let st = Status {
                schema_version: SCHEMA_VERSION,
                mode: key.0,
                faults: key.2,
                realtime_priority: u32::from(shared.realtime_priority.load(Ordering::Relaxed)),
                heartbeat: shared.stats.cycles(),
                rollouts: shared.rollouts.load(Ordering::Relaxed),
                rejected,
                current_request_id: shared.current_request.load(Ordering::Acquire),
                backend_fault: key.3.0,
                backend_fault_detail: key.3.1,
                backend_fault_history: key.5,
                backend_untrusted: shared.backend_untrusted.load(Ordering::Relaxed),
                backend_frames_lost: shared.backend_frames_lost.load(Ordering::Relaxed),
                reason: key.1,
                traces_copied: lender.copied(),
                uptime_ms: shared.started.elapsed().as_millis() as u64,
                drives_enabled: u32::from(key.4),
                motion: motion as u32,
                motion_arrived: u32::from(arrived),
                joint_rad,
                base_m,
                motion_target_rad,
                calibration: cal_state as u32,
                calibration_refusal: cal_refusal,
                calibration_seq: seq,
                reserved: 0,
                calibrated_unix_ms: if cal_state.usable()
                    || cal_state == shm_schema::CalibrationState::Checking
                {
                    calibrated_unix_ms
                } else {
                    0
                },
                calibration_offsets_rad: cal_offsets,
                range_fault_rad: f64::from_bits(shared.range_fault_rad.load(Ordering::Acquire)),
                stats: shared.stats.summary(),
                commands: shared.stats.command_summary(),
            };
            if let Err(e) = status.send_copy(st) {
                log(format_args!("cannot publish the status: {e}"));
            }
        }

        // systemd's watchdog only while the RT loop's heartbeat advances (in freerun an idle
        // loop parks; it still cycles every 5 ms)
        if let Some(period) = watchdog
            && last_watchdog.elapsed() >= period
        {
            let beat = shared.stats.cycles();
            if beat != last_heartbeat && !rt_done {
                sd.notify("WATCHDOG=1");
                last_heartbeat = beat;
            }
            last_watchdog = Instant::now();
        }
    }
    // commands that came during the shutdown are raised too: the main thread folds them into
    // the last state it writes (an e-stop sent as the daemon stops is kept)
    for (subscriber, source) in [(&operator, Source::Operator), (&commands, Source::Client)] {
        for _ in 0..shm_schema::ipc::COMMAND_QUEUE {
            let Ok(Some(sample)) = subscriber.receive() else {
                break;
            };
            let c: Command = *sample.payload();
            drop(sample);
            take_command(c, source, shared, &mut refusals);
        }
    }
    // whatever still waits is answered, not dropped
    for r in queue.drain(..).chain(shared.mailbox.take()) {
        reject_waiting(&mut outlets, lender.lent_client(), &r, not_ready());
    }
    Ok(())
}

/// The journal's line for the drives' identity ([`crate::backend::Backend::identity`]):
/// `drives at boot: hip (node 1) vendor 0xfb product 0x64200000 revision 0x21220000 firmware
/// 0x2122; knee (node 2) …`; `None` when nothing was read.
pub(crate) fn identity_line(identity: &[u32; 8]) -> Option<String> {
    if identity.iter().all(|w| *w == 0) {
        return None;
    }
    let drive = |name: &str, node: u8, w: &[u32]| {
        let field = |what: &str, v: u32| {
            if v == 0 {
                format!(" {what} -")
            } else {
                format!(" {what} {v:#x}")
            }
        };
        format!(
            "{name} (node {node}){}{}{}{}",
            field("vendor", w[0]),
            field("product", w[1]),
            field("revision", w[2]),
            field("firmware", w[3])
        )
    };
    Some(format!(
        "drives at boot: {}; {}",
        drive("hip", 1, &identity[..4]),
        drive("knee", 2, &identity[4..])
    ))
}

#[cfg(test)]
mod tests {
    use super::identity_line;

    #[test]
    fn the_identity_line_names_each_drive() {
        assert_eq!(identity_line(&[0; 8]), None);
        let line = identity_line(&[0xFB, 0x6420_0000, 0x2122_0000, 0x2122, 0xFB, 0, 0, 0])
            .expect("a line");
        assert_eq!(
            line,
            "drives at boot: hip (node 1) vendor 0xfb product 0x64200000 revision 0x21220000 \
             firmware 0x2122; knee (node 2) vendor 0xfb product - revision - firmware -"
        );
    }
}
