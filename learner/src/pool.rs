//! Rollouts on one or more daemons in parallel (`--robot leg0,leg1`): one worker thread per
//! robot, each with its own iceoryx2 client (and the simulated daemon it started when none
//! answered). Jobs are handed out as workers become free; results come back in the order asked,
//! so a session's outcome does not depend on how many daemons ran it (the simulated daemons
//! are deterministic).

use crate::client::{ClientError, DaemonClient};
use crate::metrics::MetricsError;
use crate::spawn::{SpawnError, SpawnedDaemon};
use crate::tasks::{Evaluation, LearningTask};
use shm_schema::{Outcome, Rejection, RolloutRequest, TraceHeader, TraceSample};
use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::mpsc::{Receiver, Sender, TryRecvError, channel};
use std::sync::{Arc, Mutex, TryLockError};
use std::thread::JoinHandle;
use std::time::Duration;

/// Why rollouts could not be run.
#[derive(Debug, thiserror::Error)]
pub enum PoolError {
    /// A daemon could not be reached, or stopped answering.
    #[error("robot `{robot}`: {source}")]
    Client {
        /// The robot.
        robot: String,
        /// What went wrong.
        source: ClientError,
    },
    /// No daemon answers and the command was not asked to simulate one.
    #[error(
        "no daemon answers for robot `{robot}` (no status within {waited:?}): start its daemon (`rt-daemon run --robot {robot}`, on the robot PC its service), check the link to the robot PC if it is remote (`scripts/scarleth-link`, deploy/README.md), or add --sim to run this command on a simulated daemon"
    )]
    NoDaemon {
        /// The robot.
        robot: String,
        /// How long the command waited.
        waited: Duration,
    },
    /// A daemon could not be started.
    #[error("robot `{robot}`: {source}")]
    Spawn {
        /// The robot.
        robot: String,
        /// What went wrong.
        source: SpawnError,
    },
    /// The daemon this learner started exited.
    #[error("the rt-daemon started for `{robot}` exited: {log}")]
    DaemonExited {
        /// The robot.
        robot: String,
        /// What it printed.
        log: String,
    },
    /// The daemon rejected a policy (the learner only sends valid ones: a bug or a mismatch of
    /// versions).
    #[error("robot `{robot}` rejected a rollout: {reason}")]
    Rejected {
        /// The robot.
        robot: String,
        /// Its reason.
        reason: String,
    },
    /// The daemon aborted a rollout for a reason that is not the policy's (its backend failed
    /// or is not ready, an emergency stop): not a cost, an error.
    #[error(
        "robot `{robot}` aborted a rollout for a reason of its own (faults {faults:#x}: backend failure, emergency stop or the robot could not be prepared); see its status and log"
    )]
    DaemonAborted {
        /// The robot.
        robot: String,
        /// The trace header's fault bits.
        faults: u32,
    },
    /// No robot names were given, or the same twice.
    #[error("{0}")]
    Robots(String),
    /// A worker thread ended unexpectedly.
    #[error("a rollout worker stopped")]
    WorkerGone,
    /// Not run: another rollout of the same batch failed first (that error is the batch's).
    #[error("not run: an earlier rollout of the batch failed")]
    Cancelled,
}

/// What a command does where no daemon answers for a robot.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum IfNoDaemon {
    /// Say so and stop: a robot (on this PC or reached through a link) is never replaced by a
    /// simulator the user did not ask for.
    Fail,
    /// Start a simulated daemon for the command, with this model (`None`: the daemon's
    /// default, `models/default.toml`).
    Simulate(Option<PathBuf>),
}

/// How long a command waits for a daemon's status before it starts a simulated one.
const SIM_WAIT: Duration = Duration::from_millis(400);
/// How long it waits for a robot's daemon: a status comes every 100 ms from a daemon on this
/// PC, later through a link tunnel just started (it discovers the services first).
pub const ROBOT_WAIT: Duration = Duration::from_secs(3);

/// Connects to the robot's daemon; where none answers, starts a simulated one if `if_none`
/// says so, or fails with [`PoolError::NoDaemon`].
pub fn connect(
    robot: &str,
    if_none: &IfNoDaemon,
) -> Result<(DaemonClient, Option<SpawnedDaemon>), PoolError> {
    let client_err = |source| PoolError::Client {
        robot: robot.into(),
        source,
    };
    let mut client = DaemonClient::connect(robot).map_err(client_err)?;
    let model = match if_none {
        IfNoDaemon::Fail => {
            return match client.wait_for_daemon(ROBOT_WAIT) {
                Ok(_) => Ok((client, None)),
                Err(ClientError::NoDaemon { waited, .. }) => Err(PoolError::NoDaemon {
                    robot: robot.into(),
                    waited,
                }),
                Err(e) => Err(client_err(e)),
            };
        }
        IfNoDaemon::Simulate(model) => model.as_deref(),
    };
    if client.wait_for_daemon(SIM_WAIT).is_ok() {
        if model.is_some() {
            eprintln!(
                "learner: a daemon already serves `{robot}`; --model applies only to a daemon this command starts"
            );
        }
        return Ok((client, None));
    }
    let mut daemon = SpawnedDaemon::start(robot, model).map_err(|source| PoolError::Spawn {
        robot: robot.into(),
        source,
    })?;
    if let Err(e) = client.wait_for_daemon(Duration::from_secs(15)) {
        if !daemon.is_running() {
            return Err(PoolError::DaemonExited {
                robot: robot.into(),
                log: daemon.messages().trim().to_string(),
            });
        }
        return Err(client_err(e));
    }
    Ok((client, Some(daemon)))
}

/// One rollout's result: its evaluation (a failed one for an aborted rollout) and, when asked,
/// its trace.
#[derive(Debug, Clone)]
pub struct RolloutResult {
    /// The cost and metrics.
    pub evaluation: Evaluation,
    /// The samples, when the job asked for them.
    pub trace: Option<Vec<TraceSample>>,
}

struct Job {
    index: usize,
    task: Arc<dyn LearningTask>,
    params: Vec<f64>,
    want_trace: bool,
    reply: Sender<(usize, Result<RolloutResult, PoolError>)>,
    /// Set when a rollout of the same batch failed: the job is answered without running.
    cancelled: Arc<AtomicBool>,
}

/// Worker threads, one per robot.
pub struct RolloutPool {
    jobs: Option<Sender<Job>>,
    workers: Vec<JoinHandle<()>>,
    robots: Vec<String>,
    timeout: Duration,
}

/// The sensor-noise seed of a learning rollout: a hash (FNV-1a) of its parameters, never 0.
/// Exploration makes every rollout's parameters differ, so each meets noise of its own on a
/// model with sensor noise (the hardware twin), while the same run — same parameters in the
/// same order, also after `--resume` — meets the same noise again.
pub fn noise_seed(params: &[f64]) -> u32 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in params.iter().flat_map(|p| p.to_bits().to_le_bytes()) {
        h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
    }
    let folded = (h ^ (h >> 32)) as u32;
    folded.max(1)
}

/// Sends `job`'s rollout request to `client`, without waiting for its trace.
fn send(client: &mut DaemonClient, job: &Job) -> Result<u64, PoolError> {
    let mut request = RolloutRequest::new(job.task.task(), 0, &job.params);
    request.settings = job.task.settings();
    request.noise_seed = noise_seed(&job.params);
    client
        .send_request(request)
        .map_err(|source| PoolError::Client {
            robot: client.robot().into(),
            source,
        })
}

/// Evaluates the trace of `job`'s rollout, in shared memory.
fn evaluate(
    robot: &str,
    job: &Job,
    header: &TraceHeader,
    outcome: Outcome,
    rejection: Option<Rejection>,
    samples: &[TraceSample],
) -> Result<RolloutResult, PoolError> {
    let trace = job.want_trace.then(|| samples.to_vec());
    let task = &job.task;
    match outcome {
        Outcome::Completed => {
            let e: Result<Evaluation, MetricsError> = task.evaluate(samples);
            Ok(RolloutResult {
                evaluation: e.unwrap_or_else(|_| task.failed()),
                trace,
            })
        }
        // the controller's faults (the low 16 bits) and a rollout that ran out of time (no
        // fault bits: it never finished, e.g. hops that died out) are the policy's failure; the
        // daemon's own (backend, e-stop, start: bits 16–18) are not (a stop command also ends
        // the rollout without bits, and the next request is refused)
        Outcome::Aborted if header.faults < (1 << 16) => Ok(RolloutResult {
            evaluation: task.failed(),
            trace,
        }),
        Outcome::Aborted => Err(PoolError::DaemonAborted {
            robot: robot.into(),
            faults: header.faults,
        }),
        Outcome::Rejected => Err(PoolError::Rejected {
            robot: robot.into(),
            reason: rejection.map_or_else(|| "no reason".to_string(), |r| r.to_string()),
        }),
    }
}

impl RolloutPool {
    /// Connects to every robot in `robots` in parallel (where none answers, as `if_none` says).
    pub fn new(
        robots: &[String],
        if_none: &IfNoDaemon,
        timeout: Duration,
    ) -> Result<Self, PoolError> {
        if robots.is_empty() {
            return Err(PoolError::Robots("no robot name given".into()));
        }
        for (i, r) in robots.iter().enumerate() {
            if robots[..i].contains(r) {
                return Err(PoolError::Robots(format!("robot `{r}` given twice")));
            }
        }
        let (jobs_tx, jobs_rx) = channel::<Job>();
        let jobs_rx = Arc::new(Mutex::new(jobs_rx));
        // workers waiting for a job (one with requests outstanding leaves the next to them)
        let idle = Arc::new(AtomicUsize::new(0));
        let (ready_tx, ready_rx) = channel::<Result<(), PoolError>>();
        let mut workers = Vec::with_capacity(robots.len());
        for robot in robots {
            let (robot, if_none) = (robot.clone(), if_none.clone());
            let rx = Arc::clone(&jobs_rx);
            let idle = Arc::clone(&idle);
            let ready = ready_tx.clone();
            workers.push(std::thread::spawn(move || {
                // the daemon (if started here) lives as long as this thread: it gets SIGTERM
                // when the thread that spawned it ends (PR_SET_PDEATHSIG)
                let (mut client, _daemon) = match connect(&robot, &if_none) {
                    Ok(c) => {
                        let _ = ready.send(Ok(()));
                        c
                    }
                    Err(e) => {
                        let _ = ready.send(Err(e));
                        return;
                    }
                };
                worker(&mut client, &rx, &idle, timeout);
            }));
        }
        drop(ready_tx);
        let mut pool = Self {
            jobs: Some(jobs_tx),
            workers,
            robots: robots.to_vec(),
            timeout,
        };
        for _ in 0..robots.len() {
            match ready_rx.recv() {
                Ok(Ok(())) => {}
                Ok(Err(e)) => return Err(e),
                Err(_) => return Err(PoolError::WorkerGone),
            }
        }
        pool.timeout = timeout;
        Ok(pool)
    }

    /// The robots.
    pub fn robots(&self) -> &[String] {
        &self.robots
    }

    /// Runs every parameter vector of `params` (flat, the daemon's order) as one rollout of
    /// `task`, spread over the robots; results in the order of `params`.
    pub fn run(
        &self,
        task: &Arc<dyn LearningTask>,
        params: &[Vec<f64>],
        want_trace: bool,
    ) -> Result<Vec<RolloutResult>, PoolError> {
        let jobs = self.jobs.as_ref().ok_or(PoolError::WorkerGone)?;
        let (reply, results) = channel();
        let cancelled = Arc::new(AtomicBool::new(false));
        for (index, p) in params.iter().enumerate() {
            jobs.send(Job {
                index,
                task: Arc::clone(task),
                params: p.clone(),
                want_trace,
                reply: reply.clone(),
                cancelled: Arc::clone(&cancelled),
            })
            .map_err(|_| PoolError::WorkerGone)?;
        }
        drop(reply);
        let mut out: Vec<Option<RolloutResult>> = vec![None; params.len()];
        let mut first_error = None;
        for _ in 0..params.len() {
            let (i, r) = results.recv().map_err(|_| PoolError::WorkerGone)?;
            match r {
                Ok(o) => out[i] = Some(o),
                Err(e) => {
                    // the batch fails with its first error: the jobs not yet run are answered
                    // at once, without sending their requests (a robot that stopped answering
                    // would otherwise cost each of them its silence limit)
                    cancelled.store(true, Ordering::Release);
                    if !matches!(e, PoolError::Cancelled) {
                        first_error.get_or_insert(e);
                    }
                }
            }
        }
        if let Some(e) = first_error {
            return Err(e);
        }
        if cancelled.load(Ordering::Acquire) {
            return Err(PoolError::Cancelled);
        }
        out.into_iter()
            .map(|o| o.ok_or(PoolError::WorkerGone))
            .collect()
    }

    /// Evaluations only (no traces copied).
    pub fn evaluate(
        &self,
        task: &Arc<dyn LearningTask>,
        params: &[Vec<f64>],
    ) -> Result<Vec<Evaluation>, PoolError> {
        Ok(self
            .run(task, params, false)?
            .into_iter()
            .map(|o| o.evaluation)
            .collect())
    }

    /// One rollout with its trace.
    pub fn trace(
        &self,
        task: &Arc<dyn LearningTask>,
        params: &[f64],
    ) -> Result<(Evaluation, Vec<TraceSample>), PoolError> {
        let mut r = self.run(task, &[params.to_vec()], true)?;
        let o = r.pop().ok_or(PoolError::WorkerGone)?;
        Ok((o.evaluation, o.trace.unwrap_or_default()))
    }

    /// Longest wait for one trace.
    pub fn timeout(&self) -> Duration {
        self.timeout
    }
}

/// How many requests a worker keeps outstanding on a robot reached through a link: the daemon
/// queues them and runs the next as soon as one ends, so the round trip of a trace (through
/// the tunnels, milliseconds) overlaps the next rollout instead of adding to it. At most the
/// client's trace queue: more could push an unread trace out of it. On the robot PC itself a
/// worker sends one at a time (the round trip is microseconds): a second request queued there
/// would still run if the learner died during the first. Through a link that can happen once:
/// a learner that gives up (link cut) leaves its second request queued, and the daemon runs it
/// unless it sees the client gone first (deploy/README.md).
pub const IN_FLIGHT: usize = shm_schema::ipc::TRACE_QUEUE;

fn worker(
    client: &mut DaemonClient,
    jobs: &Mutex<Receiver<Job>>,
    idle: &AtomicUsize,
    timeout: Duration,
) {
    let mut pending: VecDeque<(u64, Job)> = VecDeque::with_capacity(IN_FLIGHT);
    loop {
        let window = if client.is_remote() { IN_FLIGHT } else { 1 };
        // top the window up: wait for a job only while none is outstanding, take another only
        // while no other worker waits for one (a batch no larger than the robots goes one each)
        let mut disconnected = false;
        while pending.len() < window {
            let next = if pending.is_empty() {
                let Ok(rx) = jobs.lock() else { return };
                idle.fetch_add(1, Ordering::AcqRel);
                let job = rx.recv().map_err(|_| true);
                idle.fetch_sub(1, Ordering::AcqRel);
                job
            } else if idle.load(Ordering::Acquire) > 0 {
                Err(false)
            } else {
                // never block on the lock with requests outstanding: another worker may hold
                // it while it waits for a job that only this worker's answer lets come
                match jobs.try_lock() {
                    Ok(rx) => rx
                        .try_recv()
                        .map_err(|e| matches!(e, TryRecvError::Disconnected)),
                    Err(TryLockError::WouldBlock) => Err(false),
                    Err(TryLockError::Poisoned(_)) => return,
                }
            };
            let job = match next {
                Ok(j) => j,
                Err(gone) => {
                    disconnected = gone;
                    break;
                }
            };
            if job.cancelled.load(Ordering::Acquire) {
                let _ = job.reply.send((job.index, Err(PoolError::Cancelled)));
                continue;
            }
            match send(client, &job) {
                Ok(id) => pending.push_back((id, job)),
                Err(e) => {
                    // before the next job is taken: the rest of the batch is not run
                    job.cancelled.store(true, Ordering::Release);
                    let _ = job.reply.send((job.index, Err(e)));
                }
            }
        }
        if pending.is_empty() {
            if disconnected {
                return;
            }
            continue;
        }
        // the next trace of any outstanding request (each sent one is waited for, also after
        // its batch failed: every request is answered or ends in an error, none is left behind)
        let ids: Vec<u64> = pending.iter().map(|(id, _)| *id).collect();
        let robot = client.robot().to_string();
        let got = client.wait_any_trace_with(&ids, timeout, |h, outcome, rejection, samples| {
            let job = pending
                .iter()
                .find(|(id, _)| *id == h.request_id)
                .map(|(_, j)| j);
            job.map(|j| evaluate(&robot, j, h, outcome, rejection, samples))
        });
        match got {
            Ok((id, r)) => {
                let Some(at) = pending.iter().position(|(i, _)| *i == id) else {
                    continue;
                };
                let Some((_, job)) = pending.remove(at) else {
                    continue;
                };
                let r = r.unwrap_or(Err(PoolError::WorkerGone));
                if r.is_err() {
                    job.cancelled.store(true, Ordering::Release);
                }
                let _ = job.reply.send((job.index, r));
            }
            Err(source) => {
                // the daemon is gone, silent or unreadable: every outstanding request fails,
                // the oldest with the error, the rest as not run
                let mut e = Some(PoolError::Client {
                    robot: robot.clone(),
                    source,
                });
                for (_, job) in pending.drain(..) {
                    job.cancelled.store(true, Ordering::Release);
                    let r = e.take().unwrap_or(PoolError::Cancelled);
                    let _ = job.reply.send((job.index, Err(r)));
                }
            }
        }
    }
}

impl Drop for RolloutPool {
    fn drop(&mut self) {
        self.jobs = None;
        for w in self.workers.drain(..) {
            let _ = w.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_seeds_follow_the_parameters() {
        let a = [0.0, -0.3, -0.8, -2.8, -6.0, 0.0, 0.55, 1.65, 5.5, 12.0];
        let mut b = a;
        b[4] += 1e-9;
        assert_eq!(noise_seed(&a), noise_seed(&a));
        assert_ne!(noise_seed(&a), noise_seed(&b));
        assert_ne!(noise_seed(&[]), 0, "0 would mean the model's own noise");
    }
}
