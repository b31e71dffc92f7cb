//! What writing a rollout trace costs the learner, per format: one noiseless rollout of each
//! task's initial policy from a freerun daemon (started here when none answers), then, repeated,
//! (a) the MCAP file built in memory (JSON messages, zstd chunks, index), (b) the MCAP file
//! written as a run directory writes it (temporary file, fsync, rename), (c) the same for the
//! CSV. Prints one JSON line per task with the median and the maximum of each, ms, and the
//! sizes. Run with `scripts/bench-trace-write`.
//!
//!   trace_write_cost [--repeat N] [--robot NAME]

use learner::client::DaemonClient;
use learner::policy_file::PolicyFile;
use learner::pool::{IfNoDaemon, connect};
use learner::tasks;
use learner::trace_file::{TraceFormat, TraceInfo, trace_mcap, write_trace};
use shm_schema::{RolloutRequest, Task};
use std::time::{Duration, Instant};

fn arg<'a>(args: &'a [String], name: &str) -> Option<&'a str> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .map(String::as_str)
}

/// Median and maximum of `f`'s wall time over `n` runs, ms.
fn timed(n: usize, mut f: impl FnMut() -> anyhow::Result<()>) -> anyhow::Result<(f64, f64)> {
    let mut t = Vec::with_capacity(n);
    for _ in 0..n {
        let s = Instant::now();
        f()?;
        t.push(s.elapsed().as_secs_f64() * 1e3);
    }
    t.sort_by(f64::total_cmp);
    Ok((t[t.len() / 2], t[t.len() - 1]))
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = arg(&args, "--repeat").unwrap_or("20").parse()?;
    anyhow::ensure!(n > 0, "--repeat must be at least 1");
    let robot = arg(&args, "--robot")
        .map(String::from)
        .unwrap_or_else(|| format!("tracecost{}", std::process::id()));
    let (mut client, _daemon): (DaemonClient, _) = connect(&robot, &IfNoDaemon::Simulate(None))?;
    let dir = tempfile::tempdir()?;
    for task in [Task::VerticalJump, Task::Hop] {
        let t = tasks::for_task(task);
        let policy = PolicyFile::initial(task);
        let mut request = RolloutRequest::new(task, 0, &policy.parameters);
        request.settings = t.settings();
        let trace = client.rollout(request, Duration::from_secs(60))?;
        let info = TraceInfo {
            task,
            settings: request.settings,
            parameters: policy.parameters.clone(),
            policy_source: "initial".into(),
            header: Some(trace.header),
            metrics: t.evaluate(&trace.samples).ok().map(|e| e.metrics.to_json()),
        };
        let geometry = controller_core::kinematics::LegGeometry::default();
        let mut size = 0;
        let encode = timed(n, || {
            size = trace_mcap(&trace.samples, &info, &geometry)?.len();
            Ok(())
        })?;
        let (m, c) = (dir.path().join("t.mcap"), dir.path().join("t.csv"));
        let mcap = timed(n, || {
            Ok(write_trace(&m, TraceFormat::Mcap, &trace.samples, &info)?)
        })?;
        let csv = timed(n, || {
            Ok(write_trace(&c, TraceFormat::Csv, &trace.samples, &info)?)
        })?;
        println!(
            "{}",
            serde_json::json!({
                "task": task.name(),
                "samples": trace.samples.len(),
                "repeat": n,
                "mcap_encode_ms": {"median": encode.0, "max": encode.1},
                "mcap_file_ms": {"median": mcap.0, "max": mcap.1},
                "csv_file_ms": {"median": csv.0, "max": csv.1},
                "mcap_bytes": size,
                "csv_bytes": std::fs::metadata(&c)?.len(),
            })
        );
    }
    Ok(())
}
