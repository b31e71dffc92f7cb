//! A daemon killed with SIGKILL and restarted serves again (the stale iceoryx2 resources of
//! the dead one are cleaned); a learner whose daemon dies mid-rollout gets a clear error
//! within seconds, not a hang; SIGTERM ends a daemon cleanly.

use learner::client::ClientError;
use shm_schema::{Outcome, RolloutRequest, Task};
use std::time::{Duration, Instant};
use tests::{Daemon, unique_robot};

fn jump() -> RolloutRequest {
    RolloutRequest::new(
        Task::VerticalJump,
        0,
        &learner::policy_file::PolicyFile::initial(Task::VerticalJump).parameters,
    )
}

#[test]
fn a_daemon_killed_with_sigkill_restarts_and_serves() {
    let robot = unique_robot("kill");
    let mut first = Daemon::start(&robot, "freerun");
    let t = first
        .client()
        .rollout(jump(), Duration::from_secs(30))
        .expect("a trace");
    assert_eq!(t.outcome, Outcome::Completed);
    first.kill();
    // twice: the request service admits one daemon, so without the stale resources of the
    // killed one cleaned, the next could not subscribe
    for _ in 0..2 {
        let mut next = Daemon::start(&robot, "freerun");
        let t = next
            .client()
            .rollout(jump(), Duration::from_secs(30))
            .expect("a trace from the restarted daemon");
        assert_eq!(t.outcome, Outcome::Completed);
        next.kill();
    }
}

#[test]
fn a_second_daemon_for_the_same_robot_is_refused() {
    let robot = unique_robot("two");
    let _first = Daemon::start(&robot, "freerun");
    let out = std::process::Command::new(tests::bin("rt-daemon"))
        .args([
            "run",
            "--backend",
            "sim",
            "--clock",
            "freerun",
            "--robot",
            &robot,
        ])
        .output()
        .expect("runs");
    assert!(!out.status.success(), "a second daemon started");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("another rt-daemon"), "{err}");
}

#[test]
fn sigterm_during_a_rollout_aborts_it_publishes_its_trace_and_exits_cleanly() {
    let robot = unique_robot("termrun");
    let mut daemon = Daemon::start(&robot, "realtime");
    let mut client = daemon.client();
    let pid = daemon.child.id();
    let killer = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(300));
        // SAFETY: signalling the test's own child.
        unsafe { libc::kill(pid as libc::pid_t, libc::SIGTERM) };
    });
    let t = client
        .rollout(jump(), Duration::from_secs(30))
        .expect("the aborted rollout's trace");
    killer.join().expect("the signalling thread");
    assert_eq!(t.outcome, Outcome::Aborted);
    assert!(
        !t.samples.is_empty() && t.samples.len() < 1500,
        "{} samples",
        t.samples.len()
    );
    let status = daemon.terminate(Duration::from_secs(10)).expect("it exits");
    assert!(status.success(), "{status:?}");
}

#[test]
fn a_learner_whose_daemon_dies_mid_rollout_gets_an_error_not_a_hang() {
    let robot = unique_robot("die");
    // realtime clock: the rollout takes about 1.5 s of wall time, so there is time to kill it
    let mut daemon = Daemon::start(&robot, "realtime");
    let mut client = daemon.client();
    let pid = daemon.child.id();
    let killer = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(300));
        // SAFETY: signalling the test's own child.
        unsafe { libc::kill(pid as libc::pid_t, libc::SIGKILL) };
    });
    let start = Instant::now();
    let r = client.rollout(jump(), Duration::from_secs(60));
    killer.join().expect("the killer thread");
    daemon.kill();
    let waited = start.elapsed();
    match r {
        Err(ClientError::DaemonGone { .. }) | Err(ClientError::Timeout { .. }) => {}
        other => panic!("expected a daemon-gone error, got {other:?}"),
    }
    assert!(
        waited < Duration::from_secs(10),
        "took {waited:?} to notice"
    );
    let msg = format!(
        "{}",
        client
            .rollout(jump(), Duration::from_millis(500))
            .expect_err("no daemon")
    );
    assert!(
        msg.contains("stopped answering") || msg.contains("no trace"),
        "{msg}"
    );
}

#[test]
fn sigterm_stops_the_daemon_cleanly() {
    let mut d = Daemon::start(&unique_robot("term"), "realtime");
    let status = d
        .terminate(Duration::from_secs(10))
        .expect("it exits on SIGTERM");
    assert!(status.success(), "exit status {status:?}");
}
