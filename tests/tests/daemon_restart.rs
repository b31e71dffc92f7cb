//! A daemon killed with SIGKILL and restarted serves again (the stale iceoryx2 resources of
//! the dead one are cleaned); a learner whose daemon dies mid-rollout gets a clear error
//! within seconds, not a hang; SIGTERM ends a daemon cleanly.

use learner::client::{ClientError, DaemonClient};
use shm_schema::{Mode, Outcome, RolloutRequest, Task};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use tests::{Daemon, unique_robot};

/// RT cycles (1 ms each on the realtime clock) a rollout has run before it is interrupted.
const INTO_THE_ROLLOUT_CYCLES: u64 = 100;

/// A thread that sends `signal` to the daemon `pid` of `robot` once its status shows a rollout
/// [`INTO_THE_ROLLOUT_CYCLES`] cycles under way; it panics (and signals nothing) if that is not
/// seen within 30 s.
fn signal_during_the_rollout(robot: &str, pid: u32, signal: libc::c_int) -> JoinHandle<()> {
    let robot = robot.to_owned();
    std::thread::spawn(move || {
        let mut client = DaemonClient::connect(&robot).expect("iceoryx2 services");
        let start = Instant::now();
        let mut running_since: Option<u64> = None;
        loop {
            assert!(
                start.elapsed() < Duration::from_secs(30),
                "no rollout under way within 30 s"
            );
            if let Some(st) = client.status().expect("a status")
                && Mode::from_code(st.mode) == Some(Mode::Running)
                && st.current_request_id != 0
            {
                let since = *running_since.get_or_insert(st.heartbeat);
                if st.heartbeat >= since + INTO_THE_ROLLOUT_CYCLES {
                    break;
                }
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        // SAFETY: signalling the test's own child.
        unsafe { libc::kill(pid as libc::pid_t, signal) };
    })
}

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
    // twice: the operator service admits one daemon, so without the stale resources of the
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

/// `rt-daemon run --backend sim --clock freerun --robot ROBOT`, expected to exit (refused).
fn run_to_exit(robot: &str) -> std::process::Output {
    std::process::Command::new(tests::bin("rt-daemon"))
        .args([
            "run",
            "--backend",
            "sim",
            "--clock",
            "freerun",
            "--robot",
            robot,
        ])
        .output()
        .expect("runs")
}

#[test]
fn a_second_daemon_for_the_same_robot_is_refused() {
    let robot = unique_robot("two");
    let _first = Daemon::start(&robot, "freerun");
    let out = run_to_exit(&robot);
    assert!(!out.status.success(), "a second daemon started");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("another rt-daemon"), "{err}");
}

#[test]
fn sigterm_during_a_rollout_aborts_it_publishes_its_trace_and_exits_cleanly() {
    let robot = unique_robot("termrun");
    let mut daemon = Daemon::start(&robot, "realtime");
    let mut client = daemon.client();
    let killer = signal_during_the_rollout(&robot, daemon.child.id(), libc::SIGTERM);
    let t = client
        .rollout(jump(), Duration::from_secs(30))
        .expect("the aborted rollout's trace");
    killer.join().expect("the signalling thread");
    assert_eq!(t.outcome, Outcome::Aborted);
    // one sample per cycle: at least the cycles it ran before the signal, fewer than a whole
    // jump's 1.5 s
    assert!(
        t.samples.len() >= INTO_THE_ROLLOUT_CYCLES as usize && t.samples.len() < 1500,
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
    let killer = signal_during_the_rollout(&robot, daemon.child.id(), libc::SIGKILL);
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

/// A robot's services made first by someone else with smaller settings — as a link tunnel's
/// mirror with the robot PC's iceoryx2 defaults (`deploy/link/iceoryx2-robot.toml`): the
/// daemon does not start on them, and says what to do. (A client takes them as they are.)
#[test]
fn the_daemon_refuses_services_made_with_smaller_settings() {
    use iceoryx2::prelude::*;
    let robot = unique_robot("mirror");
    let node = shm_schema::ipc::node("test-mirror-maker").expect("a node");
    let name =
        shm_schema::service_name(&robot, shm_schema::Service::RolloutRequest).expect("a name");
    // what a tunnel's mirror with the robot defaults looks like: 2 publishers, 2
    // subscribers, a queue of 2
    let _mirror = node
        .service_builder(&ServiceName::new(name.as_str()).expect("valid"))
        .publish_subscribe::<shm_schema::RolloutRequest>()
        .max_publishers(2)
        .max_subscribers(2)
        .subscriber_max_buffer_size(2)
        .history_size(0)
        .create()
        .expect("created");
    let out = run_to_exit(&robot);
    assert!(!out.status.success(), "the daemon started on a mirror");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("exist with other settings")
            && err.contains("start the daemon, then the link"),
        "{err}"
    );
    // a client opens them as they are
    learner::client::DaemonClient::connect(&robot).expect("a client takes the mirror");
}
