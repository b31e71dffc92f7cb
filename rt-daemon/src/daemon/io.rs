//! The I/O thread: owns every iceoryx2 port, validates what arrives, hands valid requests to
//! the RT thread, publishes traces and status, feeds the systemd watchdog.

use super::handoff::CommandFlags;
use super::rt::Shared;
use super::sd_notify::SdNotify;
use iceoryx2::prelude::*;
use shm_schema::ipc::{IpcError, Services, ipc_err};
use shm_schema::{
    CommandKind, Mode, Outcome, RejectReason, Rejection, SCHEMA_VERSION, Status, TraceHeader,
    ValidRequest,
};
use std::collections::VecDeque;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

/// What the I/O thread prints about (rejections, commands), as lines on stderr (journald picks
/// them up under systemd).
fn log(msg: std::fmt::Arguments<'_>) {
    eprintln!("rt-daemon: {msg}");
}

/// Settings of the I/O thread.
#[derive(Debug, Clone)]
pub struct IoSettings {
    /// Robot name.
    pub robot: String,
    /// Status period.
    pub status_period: Duration,
}

/// Runs until `shared.shutdown`; `ready` is called once the ports are up.
pub fn io_loop(
    settings: &IoSettings,
    shared: &Shared,
    ready: impl FnOnce(),
) -> Result<(), IpcError> {
    let cleaned = shm_schema::ipc::remove_stale_nodes();
    if cleaned > 0 {
        log(format_args!(
            "removed the shared-memory resources of {cleaned} dead iceoryx2 node(s)"
        ));
    }
    let node = shm_schema::ipc::node(&format!("rt-daemon-{}", settings.robot))?;
    let services = Services::open(&node, &settings.robot)?;
    let requests = services
        .request
        .subscriber_builder()
        .create()
        .map_err(ipc_err("request subscriber"))?;
    let commands = services
        .command
        .subscriber_builder()
        .create()
        .map_err(ipc_err("command subscriber"))?;
    let traces = services
        .trace
        .publisher_builder()
        .initial_max_slice_len(shm_schema::ipc::TRACE_INITIAL_SLICE)
        .allocation_strategy(AllocationStrategy::PowerOfTwo)
        .max_loaned_samples(2)
        .create()
        .map_err(ipc_err("trace publisher"))?;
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
    let mut queue: VecDeque<ValidRequest> = VecDeque::new();
    let mut rejected: u64 = 0;
    let publish_rejection = |request_id: u64, task: u32, r: Rejection| -> Result<(), IpcError> {
        let mut s = traces
            .loan_slice_uninit(0)
            .map_err(ipc_err("loan a trace"))?;
        *s.user_header_mut() = TraceHeader {
            schema_version: SCHEMA_VERSION,
            outcome: Outcome::Rejected as u32,
            request_id,
            reason: r.reason as u32,
            reason_detail: r.detail,
            task,
            ..TraceHeader::default()
        };
        let s = s.write_from_fn(|_| unreachable!("an empty slice has no element"));
        s.send().map_err(ipc_err("send a trace"))?;
        client_wake
            .notify()
            .map_err(ipc_err("notify the clients"))?;
        Ok(())
    };

    ready();
    let mut first = true;
    while !shared.shutdown.load(Ordering::Acquire) {
        // wait: on the learner's wake-up event, or (while a rollout runs) for the RT thread
        let busy = shared.mode() == Mode::Running || shared.mailbox.is_full() || !queue.is_empty();
        if busy {
            std::thread::park_timeout(Duration::from_millis(2));
            let _ = wake_listener.try_wait(|_| {});
        } else if !first {
            let _ = wake_listener.timed_wait(|_| {}, Duration::from_millis(10));
        }
        first = false;

        while let Some(sample) = commands.receive().map_err(ipc_err("receive a command"))? {
            match sample.payload().validate() {
                Ok(kind) => {
                    log(format_args!("command {kind:?}"));
                    shared.commands.raise(match kind {
                        CommandKind::Stop => CommandFlags::STOP,
                        CommandKind::EStop => CommandFlags::ESTOP,
                        CommandKind::Reset => CommandFlags::RESET,
                        CommandKind::Enable => CommandFlags::ENABLE,
                    });
                    if matches!(kind, CommandKind::Stop | CommandKind::EStop) {
                        for r in queue.drain(..) {
                            rejected += 1;
                            publish_rejection(
                                r.request_id,
                                r.task as u32,
                                Rejection {
                                    reason: RejectReason::NotReady,
                                    detail: 0,
                                },
                            )?;
                        }
                    }
                    shared.wake_rt();
                }
                Err(e) => log(format_args!("ignored a command: {e}")),
            }
        }

        while let Some(sample) = requests.receive().map_err(ipc_err("receive a request"))? {
            let r = *sample.payload();
            drop(sample);
            match r.validate() {
                Ok(valid) if matches!(shared.mode(), Mode::Idle | Mode::Running) => {
                    queue.push_back(valid)
                }
                Ok(valid) => {
                    rejected += 1;
                    log(format_args!(
                        "rejected request {}: the daemon is {:?}",
                        valid.request_id,
                        shared.mode()
                    ));
                    publish_rejection(
                        valid.request_id,
                        r.task,
                        Rejection {
                            reason: RejectReason::NotReady,
                            detail: 0,
                        },
                    )?;
                }
                Err(rej) => {
                    rejected += 1;
                    log(format_args!("rejected request {}: {rej}", r.request_id));
                    publish_rejection(r.request_id, r.task, rej)?;
                }
            }
        }

        if let Some(next) = queue.front()
            && shared.mode() == Mode::Idle
            && shared.mailbox.post(next)
        {
            queue.pop_front();
            shared.wake_rt();
        }

        if let Some(mut guard) = shared.trace.begin_read() {
            let (header, samples) = guard.data();
            let n = (header.sample_count as usize).min(samples.len());
            let mut s = traces
                .loan_slice_uninit(n)
                .map_err(ipc_err("loan a trace"))?;
            *s.user_header_mut() = *header;
            let s = s.write_from_slice(&samples[..n]);
            drop(guard);
            s.send().map_err(ipc_err("send a trace"))?;
            client_wake
                .notify()
                .map_err(ipc_err("notify the clients"))?;
        }

        if last_status.elapsed() >= settings.status_period {
            last_status = Instant::now();
            let st = Status {
                schema_version: SCHEMA_VERSION,
                mode: shared.mode() as u32,
                faults: shared.faults.load(Ordering::Acquire),
                realtime_priority: u32::from(shared.realtime_priority.load(Ordering::Relaxed)),
                heartbeat: shared.stats.cycles(),
                rollouts: shared.rollouts.load(Ordering::Relaxed),
                rejected,
                current_request_id: shared.current_request.load(Ordering::Acquire),
                stats: shared.stats.summary(),
            };
            status.send_copy(st).map_err(ipc_err("send the status"))?;
        }

        // systemd's watchdog only while the RT loop's heartbeat advances (in freerun an idle
        // loop parks; it still cycles every 5 ms)
        if let Some(period) = watchdog
            && last_watchdog.elapsed() >= period
        {
            let beat = shared.stats.cycles();
            if beat != last_heartbeat {
                sd.notify("WATCHDOG=1");
                last_heartbeat = beat;
            }
            last_watchdog = Instant::now();
        }
    }
    Ok(())
}
