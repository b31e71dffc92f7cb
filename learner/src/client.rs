//! The client side of a daemon's services: send a rollout request, wait for its trace, read
//! the status, send commands. Every wait has a deadline; a daemon that stops publishing its
//! status while a rollout is pending is reported as gone, not waited for.

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use shm_schema::ipc::{IpcError, Services, TraceService, ipc_err};
use shm_schema::{
    Command, CommandKind, Outcome, RejectReason, Rejection, RolloutRequest, SchemaError, Status,
    TraceHeader, TraceSample,
};
use std::io::Write;
use std::time::{Duration, Instant};

/// The environment variable naming the request journal: a file to which every rollout request
/// sent and its answer are appended, one line each (`EVENT ID WHAT T`: `sent -`, `answered
/// completed|aborted|rejected` or `error timeout|daemon-gone|ipc|schema`, T = `CLOCK_MONOTONIC`
/// ns), for `scripts/soak`. Unset: no journal.
pub const REQUEST_LOG_ENV: &str = "LEARNER_REQUEST_LOG";

/// An opt-in record of every rollout request this process sent and how each was answered, for
/// `scripts/soak`'s accounting of lost rollouts: with `LEARNER_REQUEST_LOG=FILE` each event is
/// one line appended to FILE (`O_APPEND`, one `write` per line, so concurrent learners may share
/// a file and a SIGKILL leaves only whole lines): `EVENT ID WHAT T`, where EVENT WHAT is
/// `sent -`, `answered completed|aborted|rejected` or `error timeout|daemon-gone|ipc|schema`
/// and T is `CLOCK_MONOTONIC` in ns (the clock the daemon's command latencies use).
/// Without the variable nothing is written. A line that cannot be written is dropped with a
/// message once (the journal is a measurement, never a reason to stop learning).
struct RequestJournal {
    file: Option<std::fs::File>,
    warned: bool,
}

impl RequestJournal {
    fn from_env() -> Self {
        Self::at(std::env::var_os(REQUEST_LOG_ENV))
    }

    /// The journal appending to `path`, or none.
    fn at(path: Option<std::ffi::OsString>) -> Self {
        let file = path.and_then(|path| {
            std::fs::OpenOptions::new()
                .create(true)
                .append(true)
                .open(&path)
                .map_err(|e| {
                    eprintln!(
                        "learner: {REQUEST_LOG_ENV}: cannot open {}: {e}; no request journal",
                        std::path::Path::new(&path).display()
                    );
                })
                .ok()
        });
        Self {
            file,
            warned: false,
        }
    }

    fn record(&mut self, event: &str, id: u64, what: &str) {
        let Some(f) = self.file.as_mut() else { return };
        let what = if what.is_empty() { "-" } else { what };
        let line = format!("{event} {id} {what} {}\n", monotonic_ns());
        if let Err(e) = f.write_all(line.as_bytes())
            && !self.warned
        {
            self.warned = true;
            eprintln!("learner: {REQUEST_LOG_ENV}: cannot write: {e}; lines are dropped");
        }
    }
}

/// Why a client call failed.
#[derive(Debug, thiserror::Error)]
pub enum ClientError {
    /// iceoryx2 failed.
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// No daemon published a status within the wait.
    #[error("no daemon answers for robot `{robot}` (no status within {waited:?})")]
    NoDaemon {
        /// The robot.
        robot: String,
        /// How long we waited.
        waited: Duration,
    },
    /// The daemon stopped publishing its status while we waited for a trace.
    #[error(
        "the daemon for `{robot}` stopped answering during rollout {request_id} (no status for {silent:?})"
    )]
    DaemonGone {
        /// The robot.
        robot: String,
        /// The request.
        request_id: u64,
        /// How long it was silent.
        silent: Duration,
    },
    /// No trace within the deadline.
    #[error("no trace for rollout {request_id} within {waited:?}")]
    Timeout {
        /// The request.
        request_id: u64,
        /// How long we waited.
        waited: Duration,
    },
    /// A received message did not validate.
    #[error("a malformed message from the daemon: {0}")]
    Schema(SchemaError),
    /// The daemon's status comes through a link, but nothing sent to this client does.
    #[error(
        "robot `{robot}`: its status comes through the link, but no answer to this client came within {waited:?} (its trace service is not bridged: check scarleth-link on both hosts)"
    )]
    NoRoute {
        /// The robot.
        robot: String,
        /// How long the client probed.
        waited: Duration,
    },
}

/// After a wake-up that found no trace, how long a client looks again at short intervals
/// (a link tunnel carries events apart from samples: the event may come first).
const RECHECK_FOR: Duration = Duration::from_millis(20);
/// … and how often.
const RECHECK_POLL: Duration = Duration::from_micros(250);
/// How long a client reached through a link probes the way to itself before its first rollout
/// ([`RolloutRequest::PROBE`]; the tunnels discover a new service within 100 ms each) …
pub const ROUTE_WAIT: Duration = Duration::from_secs(3);
/// … and how long it waits for the answer to each probe.
const PROBE_WAIT: Duration = Duration::from_millis(200);

/// `CLOCK_MONOTONIC`, ns (a command's send time, for the daemon's latency figures).
fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid timespec to write into.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// `CLOCK_REALTIME`, ns since the Unix epoch (a request's send time: the daemon rejects one
/// that arrives too late, e.g. after a link held it).
fn unix_now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

/// A random, non-zero client id (the OS's randomness: distinct across processes and hosts).
fn new_client_id() -> u64 {
    loop {
        let id: u64 = rand::random();
        if id != 0 {
            return id;
        }
    }
}

/// A trace as received.
#[derive(Debug, Clone)]
pub struct Trace {
    /// The header.
    pub header: TraceHeader,
    /// How the rollout ended.
    pub outcome: Outcome,
    /// Why it was rejected (if it was).
    pub rejection: Option<Rejection>,
    /// The samples.
    pub samples: Vec<TraceSample>,
}

/// A connection to one robot's daemon.
pub struct DaemonClient {
    robot: String,
    _node: Node<ipc::Service>,
    _services: Services,
    _traces_service: TraceService,
    client_id: u64,
    /// The daemon runs on another host (reached through a link): its traces are asked for at
    /// their own length ([`RolloutRequest::COMPACT_TRACE`]). Known at the first request.
    remote: Option<bool>,
    /// A probe of a remote daemon was answered: the way to this client's trace service works.
    route_checked: bool,
    requests: Publisher<ipc::Service, RolloutRequest, ()>,
    commands: Publisher<ipc::Service, Command, ()>,
    traces: Subscriber<ipc::Service, [TraceSample], TraceHeader>,
    status: Subscriber<ipc::Service, Status, ()>,
    wake_daemon: Notifier<ipc::Service>,
    woken: Listener<ipc::Service>,
    last_status: Option<(Status, Instant)>,
    next_id: u64,
    journal: RequestJournal,
    /// How long the daemon may be silent (no status) during a rollout before it counts as gone.
    pub silence_limit: Duration,
}

impl DaemonClient {
    /// Opens the services of `robot` (they exist once any side has opened them).
    pub fn connect(robot: &str) -> Result<Self, ClientError> {
        shm_schema::ipc::remove_stale_nodes();
        let node = shm_schema::ipc::node(&format!("learner-{robot}-{}", std::process::id()))?;
        let services = Services::open(&node, robot)?;
        let requests = services
            .request
            .publisher_builder()
            .create()
            .map_err(ipc_err("request publisher"))?;
        let commands = services
            .command
            .publisher_builder()
            .create()
            .map_err(ipc_err("command publisher"))?;
        // this client's own trace service: the daemon sends it the traces of its requests only
        let client_id = new_client_id();
        let traces_service = shm_schema::ipc::trace_service(&node, robot, client_id)?;
        let traces = traces_service
            .subscriber_builder()
            .create()
            .map_err(ipc_err("trace subscriber"))?;
        let status = services
            .status
            .subscriber_builder()
            .create()
            .map_err(ipc_err("status subscriber"))?;
        let wake_daemon = services
            .daemon_wake
            .notifier_builder()
            .create()
            .map_err(ipc_err("daemon-wake notifier"))?;
        let woken = services
            .client_wake
            .listener_builder()
            .create()
            .map_err(ipc_err("client-wake listener"))?;
        // distinct ids per client process, so that two learners never confuse their traces
        let next_id = (u64::from(std::process::id()) << 32) | 1;
        Ok(Self {
            robot: robot.into(),
            _node: node,
            _services: services,
            _traces_service: traces_service,
            client_id,
            remote: None,
            route_checked: false,
            requests,
            commands,
            traces,
            status,
            wake_daemon,
            woken,
            last_status: None,
            next_id,
            journal: RequestJournal::from_env(),
            silence_limit: Duration::from_secs(2),
        })
    }

    /// The robot name.
    pub fn robot(&self) -> &str {
        &self.robot
    }

    /// This client's id (its requests carry it; its traces come on its own service).
    pub fn client_id(&self) -> u64 {
        self.client_id
    }

    fn poll_status(&mut self) -> Result<(), ClientError> {
        while let Some(s) = self.status.receive().map_err(ipc_err("receive a status"))? {
            let st = *s.payload();
            st.validate().map_err(ClientError::Schema)?;
            self.last_status = Some((st, Instant::now()));
        }
        Ok(())
    }

    /// The latest status seen (polling first).
    pub fn status(&mut self) -> Result<Option<Status>, ClientError> {
        self.poll_status()?;
        Ok(self.last_status.map(|(s, _)| s))
    }

    /// Waits up to `timeout` for a status from a live daemon.
    pub fn wait_for_daemon(&mut self, timeout: Duration) -> Result<Status, ClientError> {
        let start = Instant::now();
        loop {
            self.poll_status()?;
            if let Some((s, at)) = self.last_status
                && at >= start
            {
                return Ok(s);
            }
            if start.elapsed() >= timeout {
                return Err(ClientError::NoDaemon {
                    robot: self.robot.clone(),
                    waited: timeout,
                });
            }
            std::thread::sleep(Duration::from_millis(10));
        }
    }

    /// Sends a stop or an e-stop (a client's only commands: reset, enable, the motions,
    /// disable and calibrate come from the operator command on the robot PC, and the daemon
    /// ignores them from a client). A stop leaves the leg held, drives enabled.
    pub fn command(&self, kind: CommandKind) -> Result<(), ClientError> {
        self.commands
            .send_copy(Command::new(kind, monotonic_ns()))
            .map_err(ipc_err("send a command"))?;
        self.wake_daemon
            .notify()
            .map_err(ipc_err("wake the daemon"))?;
        Ok(())
    }

    /// A fresh request id.
    pub fn next_request_id(&mut self) -> u64 {
        let id = self.next_id;
        self.next_id += 1;
        id
    }

    /// Sends `request` (its id is replaced by a fresh one) and waits up to `timeout` for its
    /// trace, which it copies out. Traces of other requests (another client's) are skipped.
    pub fn rollout(
        &mut self,
        request: RolloutRequest,
        timeout: Duration,
    ) -> Result<Trace, ClientError> {
        self.rollout_with(request, timeout, |header, outcome, rejection, samples| {
            Trace {
                header: *header,
                outcome,
                rejection,
                samples: samples.to_vec(),
            }
        })
    }

    /// As [`DaemonClient::rollout`], but hands the trace to `f` while it is still in shared
    /// memory (no copy): for costs and metrics that need only a pass over the samples.
    pub fn rollout_with<R>(
        &mut self,
        request: RolloutRequest,
        timeout: Duration,
        f: impl FnOnce(&TraceHeader, Outcome, Option<Rejection>, &[TraceSample]) -> R,
    ) -> Result<R, ClientError> {
        let id = self.send_request(request)?;
        self.wait_trace_with(id, timeout, f)
    }

    /// Sends `request` with a fresh id and returns the id, without waiting: a client may have
    /// up to [`shm_schema::ipc::TRACE_QUEUE`] requests outstanding (the daemon runs them in
    /// order; more could push an unread trace out of this client's queue), then waits for their
    /// traces with [`DaemonClient::wait_trace_with`] or [`DaemonClient::wait_any_trace_with`].
    pub fn send_request(&mut self, mut request: RolloutRequest) -> Result<u64, ClientError> {
        if self.is_remote() {
            request.flags |= RolloutRequest::COMPACT_TRACE;
            if !self.route_checked {
                self.check_route(ROUTE_WAIT)?;
                self.route_checked = true;
            }
        }
        // stamped after the probes: their seconds are no part of the request's age
        request.request_id = self.next_request_id();
        request.client_id = self.client_id;
        request.sent_unix_ns = unix_now_ns();
        self.send_as_is(request)
    }

    /// Whether the daemon runs on another host, reached through a link: no daemon's node on
    /// this host, yet its status comes (decided once, when first asked after a status came).
    pub fn is_remote(&mut self) -> bool {
        if self.remote.is_none() && self.last_status.is_some() {
            let no_local_daemon = shm_schema::ipc::daemon_alive(&self.robot) == Some(false);
            self.remote = Some(no_local_daemon);
        }
        self.remote == Some(true)
    }

    /// Sends probes ([`RolloutRequest::PROBE`]: nothing runs) until one is answered, for at
    /// most `within`: a client reached through a link has a new trace service of its own, and
    /// a trace the daemon sends before both tunnels have bridged it reaches nobody.
    fn check_route(&mut self, within: Duration) -> Result<(), ClientError> {
        let start = Instant::now();
        // every probe sent: the answer to an earlier one (a slow link) shows the way as well
        let mut probes = Vec::new();
        loop {
            let mut probe =
                RolloutRequest::new(shm_schema::Task::VerticalJump, self.next_request_id(), &[]);
            probe.client_id = self.client_id;
            probe.sent_unix_ns = unix_now_ns();
            probe.flags = RolloutRequest::PROBE;
            self.publish(probe)?;
            probes.push(probe.request_id);
            match self.wait_trace_inner(&probes, PROBE_WAIT, |_, _, _, _| ()) {
                Ok(_) => return Ok(()),
                Err(ClientError::Timeout { .. }) if start.elapsed() < within => {}
                Err(ClientError::Timeout { .. }) => {
                    return Err(ClientError::NoRoute {
                        robot: self.robot.clone(),
                        waited: start.elapsed(),
                    });
                }
                Err(e) => return Err(e),
            }
        }
    }

    /// Sends `request` exactly as given — its id, client id and send time are not replaced —
    /// and returns its id, without waiting: for tests and tools that check how the daemon
    /// treats such requests (a retransmission, an old one). Its trace comes on this client's
    /// service only if it names this client ([`DaemonClient::client_id`]).
    pub fn send_as_is(&mut self, request: RolloutRequest) -> Result<u64, ClientError> {
        self.publish(request)?;
        self.journal.record("sent", request.request_id, "");
        Ok(request.request_id)
    }

    /// Publishes `request` and wakes the daemon.
    fn publish(&mut self, request: RolloutRequest) -> Result<(), ClientError> {
        self.requests
            .send_copy(request)
            .map_err(ipc_err("send a request"))?;
        self.wake_daemon
            .notify()
            .map_err(ipc_err("wake the daemon"))?;
        Ok(())
    }

    /// The current time as a request's `sent_unix_ns` carries it (`CLOCK_REALTIME`, ns).
    pub fn now_unix_ns() -> u64 {
        unix_now_ns()
    }

    /// Waits up to `timeout` for the trace of request `id` and hands it to `f` in shared
    /// memory; traces of other requests that come first (an earlier one of ours nobody waits
    /// for) are skipped.
    pub fn wait_trace_with<R>(
        &mut self,
        id: u64,
        timeout: Duration,
        f: impl FnOnce(&TraceHeader, Outcome, Option<Rejection>, &[TraceSample]) -> R,
    ) -> Result<R, ClientError> {
        self.wait_any_trace_with(&[id], timeout, f).map(|(_, r)| r)
    }

    /// Waits up to `timeout` for the first trace of any request in `ids` (those outstanding, in
    /// any order: the daemon runs requests in order, but answers one it refuses at once) and
    /// hands it to `f` in shared memory; returns its id with what `f` made of it. Traces of
    /// other requests are skipped. On an error every id in `ids` is journalled with it: each of
    /// them was waiting when it happened.
    pub fn wait_any_trace_with<R>(
        &mut self,
        ids: &[u64],
        timeout: Duration,
        f: impl FnOnce(&TraceHeader, Outcome, Option<Rejection>, &[TraceSample]) -> R,
    ) -> Result<(u64, R), ClientError> {
        let mut answer = None;
        let r = self.wait_trace_inner(ids, timeout, |h, outcome, rejection, samples| {
            answer = Some(outcome);
            f(h, outcome, rejection, samples)
        });
        let what = match (&r, answer) {
            (Ok(_), Some(Outcome::Completed)) => ("answered", "completed"),
            (Ok(_), Some(Outcome::Aborted)) => ("answered", "aborted"),
            (Ok(_), Some(Outcome::Rejected)) => ("answered", "rejected"),
            (Ok(_), None) => ("answered", "unknown"),
            (Err(ClientError::Timeout { .. }), _) => ("error", "timeout"),
            (Err(ClientError::DaemonGone { .. } | ClientError::NoDaemon { .. }), _) => {
                ("error", "daemon-gone")
            }
            (Err(ClientError::Schema(_)), _) => ("error", "schema"),
            (Err(ClientError::Ipc(_)), _) => ("error", "ipc"),
            (Err(ClientError::NoRoute { .. }), _) => ("error", "no-route"),
        };
        if matches!(
            r,
            Err(ClientError::Timeout { .. } | ClientError::DaemonGone { .. })
        ) {
            // the link may have been cut or the daemon restarted: probe again before the next
            self.route_checked = false;
        }
        match &r {
            Ok((id, _)) => self.journal.record(what.0, *id, what.1),
            Err(_) => {
                for id in ids {
                    self.journal.record(what.0, *id, what.1);
                }
            }
        }
        r
    }

    fn wait_trace_inner<R>(
        &mut self,
        ids: &[u64],
        timeout: Duration,
        f: impl FnOnce(&TraceHeader, Outcome, Option<Rejection>, &[TraceSample]) -> R,
    ) -> Result<(u64, R), ClientError> {
        // the id an error names: the oldest outstanding
        let first = ids.first().copied().unwrap_or(0);
        let start = Instant::now();
        // after a wake-up that found no trace, look again every RECHECK_POLL for RECHECK_FOR:
        // through a link tunnel the wake event travels apart from the trace and can come first
        let mut recheck_until: Option<Instant> = None;
        let mut woke = false;
        loop {
            let mut found = false;
            while let Some(s) = self.traces.receive().map_err(ipc_err("receive a trace"))? {
                found = true;
                let h = *s.user_header();
                if !ids.contains(&h.request_id) || h.client_id != self.client_id {
                    continue;
                }
                let (outcome, reason) =
                    h.validate(s.payload().len()).map_err(ClientError::Schema)?;
                let rejection = (reason != RejectReason::None).then_some(Rejection {
                    reason,
                    detail: h.reason_detail,
                });
                // the rollout's samples are the first sample_count (validated above)
                let samples = &s.payload()[..h.sample_count as usize];
                return Ok((h.request_id, f(&h, outcome, rejection, samples)));
            }
            self.poll_status()?;
            if let Some((_, at)) = self.last_status {
                let silent = at.elapsed();
                if silent > self.silence_limit && start.elapsed() > self.silence_limit {
                    return Err(ClientError::DaemonGone {
                        robot: self.robot.clone(),
                        request_id: first,
                        silent,
                    });
                }
            }
            let waited = start.elapsed();
            if waited >= timeout {
                return Err(ClientError::Timeout {
                    request_id: first,
                    waited,
                });
            }
            if woke && !found {
                recheck_until = Some(Instant::now() + RECHECK_FOR);
            }
            woke = false;
            if recheck_until.is_some_and(|t| Instant::now() < t) {
                let _ = self.woken.try_wait(|_| woke = true);
                std::thread::sleep(RECHECK_POLL.min(timeout - waited));
            } else {
                recheck_until = None;
                let _ = self.woken.timed_wait(
                    |_| woke = true,
                    Duration::from_millis(5).min(timeout - waited),
                );
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The lines `scripts/soak` parses: one per event, appended after what the file held (two
    /// journals on one file, as two learners sharing it, interleave whole lines).
    #[test]
    fn the_journal_appends_one_line_per_event() {
        let dir = tempfile::tempdir().expect("a temp dir");
        let path = dir.path().join("journal");
        std::fs::write(&path, "sent 1\n").expect("write");
        let mut a = RequestJournal::at(Some(path.clone().into_os_string()));
        let mut b = RequestJournal::at(Some(path.clone().into_os_string()));
        a.record("answered", 1, "completed");
        b.record("sent", 7, "");
        b.record("error", 7, "timeout");
        let text = std::fs::read_to_string(&path).expect("read");
        let lines: Vec<Vec<&str>> = text.lines().map(|l| l.split(' ').collect()).collect();
        assert_eq!(lines[0], ["sent", "1"]);
        let events: Vec<[&str; 3]> = lines[1..].iter().map(|l| [l[0], l[1], l[2]]).collect();
        assert_eq!(
            events,
            [
                ["answered", "1", "completed"],
                ["sent", "7", "-"],
                ["error", "7", "timeout"]
            ]
        );
        // each line ends with a CLOCK_MONOTONIC time, in order
        let times: Vec<u64> = lines[1..]
            .iter()
            .map(|l| {
                assert_eq!(l.len(), 4, "{l:?}");
                l[3].parse().expect("a time in ns")
            })
            .collect();
        assert!(times.windows(2).all(|w| w[0] <= w[1]), "{times:?}");
        assert!(times[0] > 0);
    }

    /// Without a path nothing is written; an unopenable path leaves no journal, not an error.
    #[test]
    fn no_path_or_a_bad_one_means_no_journal() {
        let mut none = RequestJournal::at(None);
        none.record("sent", 1, "");
        assert!(none.file.is_none());
        let dir = tempfile::tempdir().expect("a temp dir");
        let bad = dir.path().join("missing").join("journal");
        let mut j = RequestJournal::at(Some(bad.clone().into_os_string()));
        j.record("sent", 1, "");
        assert!(j.file.is_none());
        assert!(!bad.exists());
    }
}
