//! A daemon in freerun serves `learner eval` for all three tasks over iceoryx2, and the traces
//! arrive complete: the sample count matches, time is monotonic, every value is finite.

use shm_schema::{Outcome, RolloutRequest, Task};
use std::time::Duration;
use tests::{Daemon, learner, unique_robot};

#[test]
fn learner_eval_serves_all_three_tasks() {
    let robot = unique_robot("eval");
    let _daemon = Daemon::start(&robot, "freerun");
    for (task, keys) in [
        (
            "vertical-jump",
            &[
                "jump_height_m",
                "touchdown_offset_m",
                "countermovement_depth_m",
                "lift_off",
                "cost",
            ][..],
        ),
        (
            "long-jump",
            &[
                "jump_height_m",
                "touchdown_offset_m",
                "countermovement_depth_m",
                "lift_off",
                "cost",
            ][..],
        ),
        (
            "hop",
            &[
                "motor_work_per_step_j",
                "min_foot_clearance_m",
                "l_td_m",
                "cost",
            ][..],
        ),
    ] {
        let (ok, stdout, stderr) =
            learner(&["eval", "--sim", "--task", task, "--robot", &robot, "--json"]);
        assert!(ok, "learner eval --task {task} failed: {stderr}");
        let v: serde_json::Value =
            serde_json::from_str(stdout.trim()).unwrap_or_else(|e| panic!("{task}: {e}: {stdout}"));
        for k in keys {
            assert!(!v[*k].is_null(), "{task}: no `{k}` in {v}");
        }
        if task == "vertical-jump" {
            assert!(v["jump_height_m"].as_f64().expect("a number") > 0.02, "{v}");
            assert!(v["t_lift_off_s"].as_f64().expect("a number") > 0.2, "{v}");
        }
        if task == "hop" {
            assert!(
                v["min_foot_clearance_m"].as_f64().expect("a number") > 0.05,
                "{v}"
            );
        }
    }
}

/// One rollout of `task`'s initial policy, completed, with as many samples as its header says.
fn initial_rollout(
    client: &mut learner::client::DaemonClient,
    task: Task,
) -> learner::client::Trace {
    let params = learner::policy_file::PolicyFile::initial(task).parameters;
    let trace = client
        .rollout(
            RolloutRequest::new(task, 0, &params),
            Duration::from_secs(30),
        )
        .expect("a trace");
    assert_eq!(trace.outcome, Outcome::Completed, "{task:?}");
    assert_eq!(trace.header.sample_count as usize, trace.samples.len());
    trace
}

#[test]
fn traces_arrive_complete() {
    let robot = unique_robot("trace");
    let daemon = Daemon::start(&robot, "freerun");
    let mut client = daemon.client();
    for task in [Task::VerticalJump, Task::LongJump, Task::Hop] {
        let trace = initial_rollout(&mut client, task);
        assert!(
            trace.samples.len() > 500,
            "{task:?}: only {} samples",
            trace.samples.len()
        );
        assert_eq!(trace.header.task, task as u32);
        assert!(
            trace.samples.windows(2).all(|w| w[1].t_s > w[0].t_s),
            "{task:?}: time not monotonic"
        );
        assert!((trace.samples[1].t_s - trace.samples[0].t_s - trace.header.dt_s).abs() < 1e-9);
        assert!(
            trace.samples.iter().all(|s| s.is_finite()),
            "{task:?}: a non-finite sample"
        );
    }
    // the status (published every 100 ms) comes to count them
    let start = std::time::Instant::now();
    loop {
        let status = client.status().expect("status").expect("a status");
        if status.rollouts >= 3 {
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(5),
            "the status counts {} rollouts",
            status.rollouts
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn learner_starts_a_simulated_daemon_when_none_answers_and_stops_it() {
    let robot = unique_robot("auto");
    let (ok, stdout, stderr) = learner(&[
        "eval",
        "--sim",
        "--task",
        "vertical-jump",
        "--robot",
        &robot,
        "--json",
    ]);
    assert!(ok, "{stderr}");
    let v: serde_json::Value = serde_json::from_str(stdout.trim()).expect("JSON");
    assert!(v["jump_height_m"].as_f64().expect("a number") > 0.02);
    // the daemon it started is gone: no status arrives any more
    let mut client = learner::client::DaemonClient::connect(&robot).expect("services");
    std::thread::sleep(Duration::from_millis(300));
    let _ = client.status();
    assert!(
        client.wait_for_daemon(Duration::from_millis(500)).is_err(),
        "the learner left its daemon running"
    );
}

/// Without `--sim` a robot that does not answer is an error, and nothing is started in its
/// place: no daemon's node appears for the robot while the learner waits, and none is left.
#[test]
fn without_sim_a_robot_that_does_not_answer_is_an_error_and_nothing_is_started() {
    let robot = unique_robot("nosim");
    let learner_run = std::thread::spawn({
        let robot = robot.clone();
        move || {
            learner(&[
                "eval",
                "--task",
                "vertical-jump",
                "--robot",
                &robot,
                "--json",
            ])
        }
    });
    let mut seen_daemon = false;
    while !learner_run.is_finished() {
        seen_daemon |= shm_schema::ipc::daemon_alive(&robot) == Some(true);
        std::thread::sleep(Duration::from_millis(20));
    }
    let (ok, stdout, stderr) = learner_run.join().expect("the learner ran");
    assert!(!ok, "the learner succeeded without a daemon: {stdout}");
    assert!(!seen_daemon, "a daemon was started for {robot}");
    assert!(
        stderr.contains("no daemon answers for robot") && stderr.contains("--sim"),
        "{stderr}"
    );
}

/// The daemon writes each rollout straight into the shared memory it sends (a buffer longer
/// than the rollout): a short trace after a long one carries only its own samples, equal to
/// the same rollout's trace before the long one, and the client sees exactly `sample_count`.
#[test]
fn a_short_trace_after_a_long_one_is_its_own() {
    let robot = unique_robot("zero-copy");
    let daemon = Daemon::start(&robot, "freerun");
    let mut client = daemon.client();
    let mut run = |task: Task| initial_rollout(&mut client, task).samples;
    // the pool's chunks are reused (the most recently freed first)
    let first = run(Task::VerticalJump);
    for _ in 0..6 {
        let hop = run(Task::Hop);
        assert!(
            hop.len() > 2 * first.len(),
            "{} vs {}",
            hop.len(),
            first.len()
        );
        let jump = run(Task::VerticalJump);
        assert_eq!(jump.len(), first.len());
        assert!(jump == first, "the jump's trace changed after a hop");
    }
}

/// Requests that queue up in the daemon (one client with two outstanding, as many as its
/// trace queue holds): every trace is its own rollout's, and none had to be copied (the next
/// buffer is lent before a finished trace is given back).
#[test]
fn queued_requests_are_written_into_shared_memory() {
    let robot = unique_robot("queued");
    let daemon = Daemon::start(&robot, "freerun");
    let mut client = daemon.client();
    let params = learner::policy_file::PolicyFile::initial(Task::VerticalJump).parameters;
    let hop = learner::policy_file::PolicyFile::initial(Task::Hop).parameters;
    let request = |task, p: &[f64]| RolloutRequest::new(task, 0, p);
    let wait = Duration::from_secs(30);
    let samples = |h: &shm_schema::TraceHeader, o, _, s: &[shm_schema::TraceSample]| {
        assert_eq!(o, Outcome::Completed);
        assert_eq!(h.sample_count as usize, s.len());
        s.to_vec()
    };
    let reference = initial_rollout(&mut client, Task::VerticalJump).samples;
    for _ in 0..10 {
        // a hop runs while a jump waits for it, then the jump
        let h = client.send_request(request(Task::Hop, &hop)).expect("sent");
        let j = client
            .send_request(request(Task::VerticalJump, &params))
            .expect("sent");
        let hop_trace = client.wait_trace_with(h, wait, samples).expect("the hop");
        let jump_trace = client.wait_trace_with(j, wait, samples).expect("the jump");
        assert!(hop_trace.len() > 2 * reference.len());
        assert!(jump_trace == reference, "another rollout's samples");
    }
    let start = std::time::Instant::now();
    loop {
        let status = client.status().expect("status").expect("a status");
        if status.rollouts >= 21 {
            assert_eq!(status.traces_copied, 0, "{status:?}");
            break;
        }
        assert!(start.elapsed() < Duration::from_secs(5), "{status:?}");
        std::thread::sleep(Duration::from_millis(20));
    }
}
