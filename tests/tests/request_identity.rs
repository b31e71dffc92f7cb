//! Who a request is from, and when it was sent: each client receives only the traces of its
//! own requests (its own trace service, schema v6), so several clients on one robot lose none;
//! a request sent twice (the same client and id: a retransmission) runs once; a request older
//! than the daemon's `rollout.max_request_age_ms`, or from the future by more, is rejected.

use learner::client::{ClientError, DaemonClient};
use shm_schema::{Outcome, RejectReason, RolloutRequest, Task};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Barrier};
use std::time::Duration;
use tests::{Daemon, unique_robot};

fn jump() -> RolloutRequest {
    let params = learner::policy_file::PolicyFile::initial(Task::VerticalJump).parameters;
    RolloutRequest::new(Task::VerticalJump, 0, &params)
}

/// Spins on every core until dropped (the load a shared machine adds).
struct BusyLoops {
    stop: Arc<AtomicBool>,
    threads: Vec<std::thread::JoinHandle<()>>,
}

impl BusyLoops {
    fn start(n: usize) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let threads = (0..n)
            .map(|_| {
                let stop = Arc::clone(&stop);
                std::thread::spawn(move || {
                    let mut x = 0u64;
                    while !stop.load(Ordering::Relaxed) {
                        x = std::hint::black_box(
                            x.wrapping_mul(6364136223846793005).wrapping_add(1),
                        );
                    }
                })
            })
            .collect();
        Self { stop, threads }
    }
}

impl Drop for BusyLoops {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

/// Two clients on one robot, each sending its rollouts back to back while two busy loops load
/// the machine: every rollout of each is answered with its own trace (before schema v6 every
/// client received every trace into a queue of two, and a slow one lost its own).
#[test]
fn two_clients_on_one_robot_lose_no_trace_under_load() {
    const ROLLOUTS: usize = 60;
    let daemon = Daemon::start(&unique_robot("twoclients"), "freerun");
    let _load = BusyLoops::start(2);
    let start = Arc::new(Barrier::new(2));
    let runs: Vec<_> = (0..2)
        .map(|_| {
            let robot = daemon.robot.clone();
            let start = Arc::clone(&start);
            std::thread::spawn(move || {
                // a client's ports stay in the thread that made them
                let mut client = DaemonClient::connect(&robot).expect("services");
                client
                    .wait_for_daemon(Duration::from_secs(5))
                    .expect("the daemon answers");
                start.wait();
                let mut answered = 0;
                for _ in 0..ROLLOUTS {
                    let t = client
                        .rollout(jump(), Duration::from_secs(20))
                        .expect("every rollout is answered");
                    assert_eq!(t.outcome, Outcome::Completed, "{:?}", t.rejection);
                    assert_eq!(t.header.client_id, client.client_id());
                    answered += 1;
                }
                (client.client_id(), answered)
            })
        })
        .collect();
    let results: Vec<(u64, usize)> = runs
        .into_iter()
        .map(|r| r.join().expect("a client thread"))
        .collect();
    assert_ne!(results[0].0, results[1].0, "two clients, two ids");
    assert!(results.iter().all(|&(_, n)| n == ROLLOUTS), "{results:?}");
    // the count of a status published after the last rollout (one comes every 100 ms)
    let mut c = daemon.client();
    std::thread::sleep(Duration::from_millis(250));
    let status = c
        .wait_for_daemon(Duration::from_secs(2))
        .expect("a fresh status");
    assert_eq!(status.rollouts, 2 * ROLLOUTS as u64);
}

/// The same request (client and id) sent twice runs once: the daemon's rollout count rises by
/// one, and no second trace comes.
#[test]
fn a_retransmitted_request_runs_once() {
    let daemon = Daemon::start(&unique_robot("dup"), "freerun");
    let mut client = daemon.client();
    let before = client
        .status()
        .expect("a status")
        .expect("answers")
        .rollouts;
    let mut r = jump();
    r.request_id = client.next_request_id();
    r.client_id = client.client_id();
    r.sent_unix_ns = DaemonClient::now_unix_ns();
    let id = client.send_as_is(r).expect("sent");
    client.send_as_is(r).expect("sent again");
    let outcome = client
        .wait_trace_with(id, Duration::from_secs(20), |_, o, _, _| o)
        .expect("the first one's trace");
    assert_eq!(outcome, Outcome::Completed);
    match client.wait_trace_with(id, Duration::from_millis(1500), |_, o, _, _| o) {
        Err(ClientError::Timeout { .. }) => {}
        other => panic!("a second answer to one request: {other:?}"),
    }
    // the next request still runs
    let t = client
        .rollout(jump(), Duration::from_secs(20))
        .expect("a trace");
    assert_eq!(t.outcome, Outcome::Completed);
    std::thread::sleep(Duration::from_millis(300));
    let after = client
        .status()
        .expect("a status")
        .expect("answers")
        .rollouts;
    assert_eq!(after - before, 2, "the retransmission ran");
}

/// A request sent `offset_s` from now (negative: in the past) by its send time.
fn sent_at(client: &mut DaemonClient, offset_s: f64) -> (u64, RolloutRequest) {
    let mut r = jump();
    r.request_id = client.next_request_id();
    r.client_id = client.client_id();
    let now = DaemonClient::now_unix_ns() as i128;
    r.sent_unix_ns = (now + (offset_s * 1e9) as i128) as u64;
    (r.request_id, r)
}

/// Older than the default 2 s, or 10 s in the future (clocks apart): rejected with the age;
/// with `max_request_age_ms = 0` in the config, any age runs.
#[test]
fn a_request_older_than_the_configured_age_is_rejected() {
    let daemon = Daemon::start(&unique_robot("stale"), "freerun");
    let mut client = daemon.client();
    for offset_s in [-10.0, 10.0] {
        let (id, r) = sent_at(&mut client, offset_s);
        client.send_as_is(r).expect("sent");
        let (outcome, rejection) = client
            .wait_trace_with(id, Duration::from_secs(20), |_, o, rej, _| (o, rej))
            .expect("an answer");
        assert_eq!(outcome, Outcome::Rejected, "{offset_s} s");
        let rej = rejection.expect("a reason");
        assert_eq!(rej.reason, RejectReason::Stale);
        assert!(
            (9_900..=10_100).contains(&rej.detail),
            "age {} ms for {offset_s} s",
            rej.detail
        );
    }
    // a fresh one runs
    let (id, r) = sent_at(&mut client, -0.1);
    client.send_as_is(r).expect("sent");
    let outcome = client
        .wait_trace_with(id, Duration::from_secs(20), |_, o, _, _| o)
        .expect("an answer");
    assert_eq!(outcome, Outcome::Completed);
    drop(daemon);

    let config = tempfile::NamedTempFile::new().expect("a config file");
    std::fs::write(config.path(), "[rollout]\nmax_request_age_ms = 0\n").expect("written");
    let any_age = Daemon::start_with(
        &unique_robot("anyage"),
        "freerun",
        &["--config", config.path().to_str().expect("UTF-8")],
    );
    let mut client = any_age.client();
    let (id, r) = sent_at(&mut client, -3600.0);
    client.send_as_is(r).expect("sent");
    let outcome = client
        .wait_trace_with(id, Duration::from_secs(20), |_, o, _, _| o)
        .expect("an answer");
    assert_eq!(outcome, Outcome::Completed);
}

/// A request that names no client is not answered (there is no service to answer on) and
/// does not stop the daemon from serving the next.
#[test]
fn a_request_without_a_client_is_ignored() {
    let daemon = Daemon::start(&unique_robot("noclient"), "freerun");
    let mut client = daemon.client();
    let mut r = jump();
    r.request_id = client.next_request_id();
    r.client_id = 0;
    r.sent_unix_ns = DaemonClient::now_unix_ns();
    let id = client.send_as_is(r).expect("sent");
    match client.wait_trace_with(id, Duration::from_millis(1000), |_, o, _, _| o) {
        Err(ClientError::Timeout { .. }) => {}
        other => panic!("an answer to a request without a client: {other:?}"),
    }
    let t = client
        .rollout(jump(), Duration::from_secs(20))
        .expect("a trace");
    assert_eq!(t.outcome, Outcome::Completed);
}

/// A probe (`RolloutRequest::PROBE`, what a client reached through a link sends until one is
/// answered) runs nothing: it is answered at once with an empty trace, reason `Probe`, and the
/// daemon's rollout count does not move.
#[test]
fn a_probe_is_answered_and_runs_nothing() {
    let daemon = Daemon::start(&unique_robot("probe"), "freerun");
    let mut client = daemon.client();
    let rollouts = |c: &mut DaemonClient| c.status().expect("a status").expect("answers").rollouts;
    let before = rollouts(&mut client);
    let mut r = jump();
    r.request_id = client.next_request_id();
    r.client_id = client.client_id();
    r.sent_unix_ns = DaemonClient::now_unix_ns();
    r.flags = RolloutRequest::PROBE;
    let id = client.send_as_is(r).expect("sent");
    let (outcome, reason, samples) = client
        .wait_trace_with(id, Duration::from_secs(5), |_, o, rej, s| {
            (o, rej.map(|r| r.reason), s.len())
        })
        .expect("the probe's answer");
    assert_eq!(
        (outcome, reason, samples),
        (Outcome::Rejected, Some(RejectReason::Probe), 0)
    );
    // a status published after the answer still counts no rollout
    std::thread::sleep(Duration::from_millis(300));
    assert_eq!(rollouts(&mut client), before, "the probe ran a rollout");
}

/// A client may keep two requests queued (through a link, `learner::pool::IN_FLIGHT`): when it
/// is gone before its second one's turn (the learner exited or was killed, its trace service
/// without subscriber), the daemon drops that request instead of running a rollout nobody
/// waits for. Realtime clock: the first jump takes ≈ 1.5 s, the client is gone long before.
#[test]
fn a_queued_request_of_a_client_that_is_gone_does_not_run() {
    let daemon = Daemon::start(&unique_robot("gone"), "realtime");
    let mut watcher = daemon.client();
    let counts = |c: &mut DaemonClient| {
        let s = c.status().expect("a status").expect("answers");
        (s.rollouts, s.rejected)
    };
    let (rollouts, rejected) = counts(&mut watcher);
    let mut client = daemon.client();
    client.send_request(jump()).expect("the first");
    client.send_request(jump()).expect("the second");
    std::thread::sleep(Duration::from_millis(200));
    drop(client);
    // both jumps would take ≈ 3 s: wait until the first is counted, then a second more
    let start = std::time::Instant::now();
    while counts(&mut watcher).0 == rollouts {
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "the first rollout never ran"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    std::thread::sleep(Duration::from_secs(2));
    assert_eq!(
        counts(&mut watcher),
        (rollouts + 1, rejected + 1),
        "the first rollout ran, the second was dropped"
    );
    // the daemon serves the next client as before
    let t = watcher
        .rollout(jump(), Duration::from_secs(20))
        .expect("a trace");
    assert_eq!(t.outcome, Outcome::Completed);
}
