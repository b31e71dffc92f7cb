//! `learner`: learns the paper's tasks with PI² against rt-daemons (`learner vertical-jump`
//! so far), and evaluates policies: `learner eval` sends one noiseless rollout and prints its
//! metrics. For `--task long-jump` the reported cost is still eq. 8 (the targets of eq. 9–10
//! come with the long-jump library).

use anyhow::{Context, bail};
use clap::{Parser, Subcommand};
use learner::client::DaemonClient;
use learner::metrics::{hop_metrics, jump_metrics};
use learner::policy_file::{PolicyFile, PolicyFileError, task_from_name};
use learner::spawn::SpawnedDaemon;
use shm_schema::{Outcome, RolloutRequest, Task};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

#[derive(Parser)]
#[command(
    version,
    about = "Reinforcement learning of single-legged locomotion (PI²)"
)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Learn the vertical jump with PI² in simulation (section IV-A); writes a run directory.
    VerticalJump {
        /// PI² updates.
        #[arg(long, default_value_t = 30)]
        updates: usize,
        /// New rollouts per update (K).
        #[arg(long, default_value_t = 10)]
        rollouts: usize,
        /// Best rollouts of the previous update reused.
        #[arg(long, default_value_t = 5)]
        reuse: usize,
        /// Exploration noise σ, rad/s (paper: 1.2 in simulation, 0.7 on the robot).
        #[arg(long, default_value_t = 1.2)]
        noise: f64,
        /// Seed of the exploration noise (session k uses seed + k).
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Independent sessions (reported as mean ± std, like the paper's figures).
        #[arg(long, default_value_t = 1)]
        sessions: usize,
        /// Start from this policy file instead of the hand-made initial policy.
        #[arg(long)]
        init: Option<PathBuf>,
        /// Robot (daemon) name.
        #[arg(long, default_value = "leg0")]
        robot: String,
        /// Model for a daemon this command starts itself.
        #[arg(long)]
        model: Option<PathBuf>,
        /// The run directory.
        #[arg(long, default_value = "runs/vertical-jump")]
        out: PathBuf,
        /// Print the summary as JSON (and no progress).
        #[arg(long)]
        json: bool,
    },
    /// Run one noiseless rollout of a policy and print its metrics.
    Eval {
        /// The task: vertical-jump, long-jump or hop.
        #[arg(long)]
        task: String,
        /// Policy file (TOML or JSON); default: the task's hand-made initial policy.
        #[arg(long)]
        policy: Option<PathBuf>,
        /// Robot (daemon) name.
        #[arg(long, default_value = "leg0")]
        robot: String,
        /// Model for a daemon this command starts itself (when none answers).
        #[arg(long)]
        model: Option<PathBuf>,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
        /// Longest wait for the trace, s.
        #[arg(long, default_value_t = 60.0)]
        timeout_s: f64,
    },
}

/// Connects to the robot's daemon, starting a simulated one if none answers.
fn connect(
    robot: &str,
    model: Option<&std::path::Path>,
) -> anyhow::Result<(DaemonClient, Option<SpawnedDaemon>)> {
    let mut client = DaemonClient::connect(robot)?;
    if client.wait_for_daemon(Duration::from_millis(400)).is_ok() {
        if model.is_some() {
            eprintln!(
                "learner: a daemon already serves `{robot}`; --model applies only to a daemon this command starts"
            );
        }
        return Ok((client, None));
    }
    let mut daemon = SpawnedDaemon::start(robot, model)?;
    let status = client.wait_for_daemon(Duration::from_secs(15));
    if status.is_err() {
        if !daemon.is_running() {
            bail!(
                "the rt-daemon this command started for `{robot}` exited: {}",
                daemon.messages().trim()
            );
        }
        status?;
    }
    Ok((client, Some(daemon)))
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Cmd::VerticalJump {
            updates,
            rollouts,
            reuse,
            noise,
            seed,
            sessions,
            init,
            robot,
            model,
            out,
            json,
        } => {
            if sessions == 0 {
                bail!("--sessions must be at least 1");
            }
            let initial = match &init {
                Some(p) => {
                    let f = PolicyFile::load(p)?;
                    if f.task != Task::VerticalJump {
                        return Err(PolicyFileError::WrongTask {
                            path: p.clone(),
                            found: f.task.name().into(),
                            wanted: Task::VerticalJump.name().into(),
                        }
                        .into());
                    }
                    f.parameters
                }
                None => PolicyFile::initial(Task::VerticalJump).parameters,
            };
            let cfg = learner::learn::SessionConfig {
                updates,
                rollouts,
                reuse,
                noise,
                seed,
                ..Default::default()
            };
            let (mut client, _daemon) = connect(&robot, model.as_deref())?;
            let started = std::time::Instant::now();
            let total = rollouts * updates + reuse;
            let mut results = Vec::with_capacity(sessions);
            for k in 0..sessions {
                let cfg = learner::learn::SessionConfig {
                    seed: seed + k as u64,
                    ..cfg
                };
                let r = learner::learn::learn_vertical_jump(&mut client, &initial, &cfg, |p| {
                    if !json {
                        eprintln!(
                            "session {}/{sessions}  update {:>3}/{updates}  rollouts {:>4}/{total}  cost {:+.4}  height {:5.1} mm  offset {:+5.1} mm",
                            k + 1,
                            p.update,
                            p.rollouts,
                            p.metrics.cost,
                            p.metrics.jump_height_m * 1e3,
                            p.metrics.touchdown_offset_m * 1e3
                        );
                    }
                })?;
                results.push(r);
            }
            let wall_s = started.elapsed().as_secs_f64();
            let summary = learner::run_dir::write_vertical_jump(
                &out,
                &mut client,
                &initial,
                &results,
                &cfg,
                wall_s,
            )?;
            if json {
                println!("{summary}");
            } else {
                eprintln!("wrote {}", out.display());
                println!("{}", serde_json::to_string_pretty(&summary)?);
            }
        }
        Cmd::Eval {
            task,
            policy,
            robot,
            model,
            json,
            timeout_s,
        } => {
            let task = task_from_name(&task).ok_or_else(|| {
                anyhow::anyhow!(
                    "--task: unknown task `{task}` (expected vertical-jump, long-jump or hop)"
                )
            })?;
            let policy_path = policy.clone();
            let policy = match &policy {
                Some(p) => {
                    let f = PolicyFile::load(p)?;
                    if f.task != task {
                        return Err(PolicyFileError::WrongTask {
                            path: p.clone(),
                            found: f.task.name().into(),
                            wanted: task.name().into(),
                        }
                        .into());
                    }
                    f
                }
                None => PolicyFile::initial(task),
            };
            if !(timeout_s.is_finite() && timeout_s > 0.0) {
                bail!("--timeout-s must be positive, got {timeout_s}");
            }
            let (mut client, _daemon) = connect(&robot, model.as_deref())?;
            let request = RolloutRequest::new(task, 0, &policy.parameters);
            let trace = client.rollout(request, Duration::from_secs_f64(timeout_s))?;
            match trace.outcome {
                Outcome::Rejected => {
                    let why = trace
                        .rejection
                        .map_or_else(|| "no reason given".to_string(), |r| r.to_string());
                    let src = policy_path
                        .as_ref()
                        .map(|p| format!(" in {}", p.display()))
                        .unwrap_or_default();
                    bail!("the daemon rejected the policy{src}: {why}");
                }
                Outcome::Aborted => {
                    bail!(
                        "the rollout was aborted after {} samples (faults: {})",
                        trace.samples.len(),
                        fault_names(trace.header.faults)
                    )
                }
                Outcome::Completed => {}
            }
            let value = match task {
                Task::VerticalJump | Task::LongJump => {
                    let m = jump_metrics(&trace.samples, [70.0, 70.0])
                        .context("computing the jump's metrics")?;
                    let mut v = serde_json::to_value(m)?;
                    v["task"] = task.name().into();
                    v["samples"] = trace.samples.len().into();
                    v
                }
                Task::Hop => {
                    let hops = shm_schema::TaskSettings::for_task(Task::Hop).hops as usize;
                    let m = hop_metrics(&trace.samples, hops, hops.saturating_sub(6))
                        .context("computing the hops' metrics")?;
                    let mut v = serde_json::to_value(m)?;
                    v["task"] = task.name().into();
                    v["l_td_m"] = policy
                        .parameters
                        .first()
                        .copied()
                        .unwrap_or(f64::NAN)
                        .into();
                    v["samples"] = trace.samples.len().into();
                    v
                }
            };
            if json {
                println!("{value}");
            } else {
                println!("{}", serde_json::to_string_pretty(&value)?);
            }
        }
    }
    Ok(())
}

/// The names of the fault bits of a trace header (controller-core's and the daemon's own).
fn fault_names(bits: u32) -> String {
    const NAMES: [(u32, &str); 7] = [
        (1 << 0, "non-finite sensor value"),
        (1 << 1, "hip over-torque"),
        (1 << 2, "knee over-torque"),
        (1 << 3, "non-finite command"),
        (1 << 16, "backend failure"),
        (1 << 17, "emergency stop"),
        (1 << 18, "rollout could not start"),
    ];
    let names: Vec<&str> = NAMES
        .iter()
        .filter(|(b, _)| bits & b != 0)
        .map(|(_, n)| *n)
        .collect();
    if names.is_empty() {
        format!("none ({bits:#x})")
    } else {
        format!("{} ({bits:#x})", names.join(", "))
    }
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("learner: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
