//! The learner's pool answers every request it sent exactly once, in the order asked, with the
//! costs a one-at-a-time client gets. On the robot PC itself it sends one request at a time;
//! through a link it keeps `IN_FLIGHT` outstanding (scripts/two-host-test: a session through
//! the link gives the local result bit for bit; scripts/bench-remote: its rate).

use learner::client::{DaemonClient, REQUEST_LOG_ENV};
use learner::pool::{IN_FLIGHT, IfNoDaemon, RolloutPool, noise_seed};
use shm_schema::{Outcome, RolloutRequest, Task};
use std::collections::HashMap;
use std::sync::Arc;
use std::time::Duration;
use tests::{Daemon, unique_robot};

/// Request ids in the order sent, and the largest number outstanding at once, from a request
/// journal (`sent ID - T`, `answered ID WHAT T`, `error ID WHAT T`).
fn outstanding(journal: &str) -> (Vec<u64>, HashMap<u64, usize>, usize) {
    let (mut sent, mut answers) = (Vec::new(), HashMap::new());
    let (mut open, mut most) = (0usize, 0usize);
    for line in journal.lines() {
        let f: Vec<&str> = line.split_whitespace().collect();
        let id: u64 = f[1].parse().expect("an id");
        match f[0] {
            "sent" => {
                sent.push(id);
                open += 1;
                most = most.max(open);
            }
            _ => {
                *answers.entry(id).or_insert(0) += 1;
                open -= 1;
            }
        }
    }
    (sent, answers, most)
}

#[test]
fn the_pool_answers_each_request_once_in_order_one_at_a_time_on_the_robot_pc() {
    let dir = tempfile::tempdir().expect("a temp dir");
    let journal = dir.path().join("journal");
    // SAFETY: set before any thread of this test process runs (nextest runs each test in a
    // process of its own), read by the clients made below
    unsafe { std::env::set_var(REQUEST_LOG_ENV, &journal) };
    let daemon = Daemon::start(&unique_robot("pipelined"), "freerun");
    let task: Arc<dyn learner::tasks::LearningTask> =
        Arc::from(learner::tasks::for_task(Task::VerticalJump));
    let initial = learner::policy_file::PolicyFile::initial(Task::VerticalJump).parameters;
    // twelve different policies: the thrust scaled by 0.90 … 1.12
    let batch: Vec<Vec<f64>> = (0..12)
        .map(|k| {
            initial
                .iter()
                .map(|p| p * (0.90 + 0.02 * k as f64))
                .collect()
        })
        .collect();

    let pool = RolloutPool::new(
        std::slice::from_ref(&daemon.robot),
        &IfNoDaemon::Fail,
        Duration::from_secs(30),
    )
    .expect("the pool connects");
    let pooled = pool.evaluate(&task, &batch).expect("the batch runs");
    drop(pool);

    let text = std::fs::read_to_string(&journal).expect("the journal");
    let (sent, answers, most) = outstanding(&text);
    assert_eq!(sent.len(), batch.len(), "one request per policy:\n{text}");
    for id in &sent {
        assert_eq!(
            answers.get(id),
            Some(&1),
            "request {id} answered once:\n{text}"
        );
    }
    assert_eq!(
        most, 1,
        "one outstanding at a time on the robot PC (through a link up to {IN_FLIGHT}):\n{text}"
    );

    // the same policies one at a time, with a client of its own
    let mut client: DaemonClient = daemon.client();
    for (k, p) in batch.iter().enumerate() {
        let mut request = RolloutRequest::new(Task::VerticalJump, 0, p);
        request.settings = task.settings();
        request.noise_seed = noise_seed(p);
        let e = client
            .rollout_with(
                request,
                Duration::from_secs(30),
                |_, outcome, _, samples| {
                    assert_eq!(outcome, Outcome::Completed);
                    task.evaluate(samples).expect("metrics")
                },
            )
            .expect("a rollout");
        assert_eq!(
            e.cost().to_bits(),
            pooled[k].cost().to_bits(),
            "policy {k}: the pool's cost {} against one at a time {}",
            pooled[k].cost(),
            e.cost()
        );
    }
}
