//! Rollout throughput through iceoryx2 against one freerun daemon, and the IPC overhead per
//! rollout: the round trip (request sent → trace in the learner's hands) minus the rollout's
//! own compute time as the daemon's RT thread measured it (`TraceHeader::rollout_wall_ns`).
//! The cost is then computed on the trace in shared memory, as a learner would; that pass is
//! the learner's work, reported apart (`cost_pass_mean_us`), and inside the rollouts per second. Prints one JSON line. Run with `scripts/bench-rollouts` (release build).
//!
//!   rollout_throughput [--task vertical-jump|long-jump|hop] [--rollouts N] [--robot NAME]
//!
//! Then as many again with `learner::pool::IN_FLIGHT` requests outstanding, as the learner's
//! pool keeps them: `pipelined_rollouts_per_s` (a round trip then overlaps other rollouts, so
//! it is no overhead of one; `rollouts_per_s` is the one-at-a-time rate).
//!
//! With `--robot NAME` it measures that robot's running daemon (also one reached through a
//! link); without, it starts a freerun daemon of its own.

use learner::client::DaemonClient;
use learner::policy_file::{PolicyFile, task_from_name};
use learner::spawn::SpawnedDaemon;
use shm_schema::{Outcome, RolloutRequest, Task};
use std::time::{Duration, Instant};

fn arg<'a>(args: &'a [String], name: &str) -> Option<&'a str> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .map(String::as_str)
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let task = task_from_name(arg(&args, "--task").unwrap_or("vertical-jump"))
        .ok_or_else(|| anyhow::anyhow!("unknown --task"))?;
    let n: usize = arg(&args, "--rollouts").unwrap_or("300").parse()?;
    // with --robot, that robot's daemon (on this PC or through a link: scripts/bench-remote),
    // never a simulated one in its place; without, a freerun daemon of its own
    let given = arg(&args, "--robot").map(String::from);
    let robot = given
        .clone()
        .unwrap_or_else(|| format!("bench{}", std::process::id()));
    let mut client = DaemonClient::connect(&robot)?;
    let _daemon = if given.is_some() {
        client.wait_for_daemon(Duration::from_secs(10))?;
        None
    } else {
        let d = SpawnedDaemon::start(&robot, None)?;
        client.wait_for_daemon(Duration::from_secs(15))?;
        Some(d)
    };
    let params = PolicyFile::initial(task).parameters;

    for _ in 0..10 {
        client.rollout(
            RolloutRequest::new(task, 0, &params),
            Duration::from_secs(30),
        )?;
    }
    let mut round_us = Vec::with_capacity(n);
    let mut compute_us = Vec::with_capacity(n);
    let mut cost_us = Vec::with_capacity(n);
    let mut samples = 0usize;
    let t0 = Instant::now();
    for _ in 0..n {
        let start = Instant::now();
        // what a learner does with a trace: one pass for the cost, in shared memory
        let (outcome, wall_ns, len, cost, in_hand, costed) = client.rollout_with(
            RolloutRequest::new(task, 0, &params),
            Duration::from_secs(30),
            |h, o, _, s| {
                let in_hand = Instant::now();
                let cost = match task {
                    Task::Hop => learner::metrics::hop_metrics(s, 10, 4).map(|m| m.cost),
                    _ => learner::metrics::jump_metrics(s, [70.0, 70.0]).map(|m| m.cost),
                };
                (o, h.rollout_wall_ns, s.len(), cost, in_hand, Instant::now())
            },
        )?;
        let rt = (in_hand - start).as_secs_f64() * 1e6;
        cost_us.push((costed - in_hand).as_secs_f64() * 1e6);
        anyhow::ensure!(
            outcome == Outcome::Completed,
            "a rollout did not complete: {outcome:?}"
        );
        std::hint::black_box(cost?);
        round_us.push(rt);
        compute_us.push(wall_ns as f64 / 1e3);
        samples += len;
    }
    let wall = t0.elapsed().as_secs_f64();
    let pipelined = pipelined(&mut client, task, &params, n, learner::pool::IN_FLIGHT)?;
    let mut overhead: Vec<f64> = round_us
        .iter()
        .zip(&compute_us)
        .map(|(r, c)| r - c)
        .collect();
    overhead.sort_by(f64::total_cmp);
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    let pct = |q: f64| overhead[((overhead.len() as f64 * q) as usize).min(overhead.len() - 1)];
    println!(
        "{{\"task\": \"{}\", \"rollouts\": {n}, \"rollouts_per_s\": {:.1}, \"samples_per_rollout\": {:.0}, \
         \"roundtrip_mean_us\": {:.1}, \"compute_mean_us\": {:.1}, \"ipc_overhead_mean_us\": {:.1}, \
         \"ipc_overhead_p50_us\": {:.1}, \"ipc_overhead_p99_us\": {:.1}, \"cost_pass_mean_us\": {:.1}, \
         \"in_flight\": {}, \"pipelined_rollouts_per_s\": {:.1}}}",
        task.name(),
        n as f64 / wall,
        samples as f64 / n as f64,
        mean(&round_us),
        mean(&compute_us),
        mean(&overhead),
        pct(0.5),
        pct(0.99),
        mean(&cost_us),
        learner::pool::IN_FLIGHT,
        pipelined
    );
    Ok(())
}

/// `n` rollouts with `w` outstanding at a time: their rate.
fn pipelined(
    client: &mut DaemonClient,
    task: Task,
    params: &[f64],
    n: usize,
    w: usize,
) -> anyhow::Result<f64> {
    let mut outstanding = std::collections::VecDeque::with_capacity(w);
    let (mut sent, mut done) = (0usize, 0usize);
    let t0 = Instant::now();
    while done < n {
        while sent < n && outstanding.len() < w {
            outstanding.push_back(client.send_request(RolloutRequest::new(task, 0, params))?);
            sent += 1;
        }
        let ids: Vec<u64> = outstanding.iter().copied().collect();
        let (id, (outcome, cost)) =
            client.wait_any_trace_with(&ids, Duration::from_secs(30), |_, o, _, s| {
                let cost = match task {
                    Task::Hop => learner::metrics::hop_metrics(s, 10, 4).map(|m| m.cost),
                    _ => learner::metrics::jump_metrics(s, [70.0, 70.0]).map(|m| m.cost),
                };
                (o, cost)
            })?;
        anyhow::ensure!(
            outcome == Outcome::Completed,
            "a rollout did not complete: {outcome:?}"
        );
        std::hint::black_box(cost?);
        outstanding.retain(|i| *i != id);
        done += 1;
    }
    Ok(n as f64 / t0.elapsed().as_secs_f64())
}
