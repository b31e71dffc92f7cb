//! `learner`: learns the paper's tasks with PI² against rt-daemons (`vertical-jump`, `hop`,
//! `long-jump`), plays jumps from a long-jump library (`jump`), and evaluates policies
//! (`eval`: one noiseless rollout, its metrics).

use anyhow::{Context, bail};
use clap::Parser;
use learner::cli::{Cli, Cmd, Learn, Robots, TraceOut};
use learner::library::{Library, learn_library, learning_order};
use learner::optimizer::OptimizerKind;
use learner::policy_file::{PolicyFile, PolicyFileError, task_from_name};
use learner::pool::{RolloutPool, connect};
use learner::progress::Progress;
use learner::run_dir::{Run, write_atomic, write_run};
use learner::session::{Checkpoint, SessionConfig, SessionResult, run_session};
use learner::tasks::{self, JumpCost, LearningTask, LongJumpTask, VerticalJumpTask};
use learner::trace_file::{TraceFormat, TraceInfo, write_trace};
use shm_schema::{Outcome, RolloutRequest, Task, TraceSample};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::time::Duration;

/// What a run directory remembers of its command, for `--resume`.
#[derive(serde::Serialize, serde::Deserialize)]
struct RunFile {
    task: String,
    config: SessionConfig,
    sessions: usize,
    initial: Vec<f64>,
    /// The model the daemons were started with (`--model`), which a resumed run must use too.
    #[serde(default)]
    model: Option<PathBuf>,
    /// The vertical jump's cost (`--paper-cost`); runs written before it existed used eq. 8.
    #[serde(default = "paper_eq8")]
    jump_cost: JumpCost,
}

/// Most sessions one run may have (a run file asking for more is refused, not run for ever).
const MAX_SESSIONS: usize = 10_000;

fn paper_eq8() -> JumpCost {
    JumpCost::PaperEq8
}

/// Loads a policy file and checks its task is one of `tasks`.
fn load_policy(path: &Path, tasks: &[Task]) -> anyhow::Result<PolicyFile> {
    let f = PolicyFile::load(path)?;
    if !tasks.contains(&f.task) {
        return Err(PolicyFileError::WrongTask {
            path: path.into(),
            found: f.task.name().into(),
            wanted: tasks[0].name().into(),
        }
        .into());
    }
    Ok(f)
}

fn timeout(r: &Robots) -> anyhow::Result<Duration> {
    if !(r.timeout_s.is_finite() && r.timeout_s > 0.0) {
        bail!("--timeout-s must be positive, got {}", r.timeout_s);
    }
    Ok(Duration::from_secs_f64(r.timeout_s))
}

fn pool(r: &Robots) -> anyhow::Result<RolloutPool> {
    Ok(RolloutPool::new(&r.robot, &r.if_no_daemon(), timeout(r)?)?)
}

/// The session settings of `learn` for `task`.
fn config(task: &dyn LearningTask, learn: &Learn, default_updates: usize) -> SessionConfig {
    let mut cfg = SessionConfig::paper(task, learn.updates.unwrap_or(default_updates));
    cfg.optimizer = learn.optimizer.unwrap_or_default();
    cfg.failures = learn.failures;
    cfg.rollouts = learn.rollouts;
    cfg.reuse = learn.reuse.unwrap_or(match cfg.optimizer {
        OptimizerKind::Pi2 => cfg.reuse,
        OptimizerKind::CmaEs => 0,
    });
    cfg.seed = learn.seed;
    cfg.noise_decay = learn.noise_decay;
    if let Some(n) = learn.noise {
        cfg.noise = match task.task() {
            // --noise sets the stiffness weights' σ; the lengths keep theirs
            Task::Hop => {
                let mut v = task.default_noise();
                v[1] = n;
                v
            }
            _ => vec![n; task.layout().len()],
        };
    }
    cfg
}

/// The task object a run learns: the vertical jump with the run's cost, hopping as it is.
fn learning_task(task: Task, jump_cost: JumpCost) -> Arc<dyn LearningTask> {
    match task {
        Task::VerticalJump => Arc::new(VerticalJumpTask::new(jump_cost)),
        _ => Arc::from(tasks::for_task(task)),
    }
}

/// `learner vertical-jump | hop`: sessions of one task, with checkpoints, or their resumption.
/// `jump_cost` is the vertical jump's (ignored for hopping; a resumed run keeps its own).
fn learn_sessions(
    task: Task,
    learn: Learn,
    sessions: usize,
    resume: Option<PathBuf>,
    jump_cost: JumpCost,
) -> anyhow::Result<()> {
    let (out, run) = match &resume {
        Some(dir) => {
            let path = dir.join("run.json");
            let text = std::fs::read_to_string(&path)
                .with_context(|| format!("--resume: reading {}", path.display()))?;
            let run: RunFile = serde_json::from_str(&text)
                .with_context(|| format!("--resume: parsing {}", path.display()))?;
            if run.task != task.name() {
                bail!(
                    "--resume: {} is a {} run, not {}",
                    dir.display(),
                    run.task,
                    task.name()
                );
            }
            if let Some(o) = learn.optimizer.filter(|o| *o != run.config.optimizer) {
                bail!(
                    "--resume: the run learns with --optimizer {}, not {}",
                    run.config.optimizer.name(),
                    o.name()
                );
            }
            match (&learn.robots.model, &run.model) {
                (Some(given), Some(stored)) if given != stored => bail!(
                    "--resume: the run used --model {}, not {}",
                    stored.display(),
                    given.display()
                ),
                (Some(given), None) => bail!(
                    "--resume: the run used the daemons' default model, not {}",
                    given.display()
                ),
                _ => {}
            }
            (dir.clone(), run)
        }
        None => {
            if sessions == 0 || sessions > MAX_SESSIONS {
                bail!("--sessions must be 1 to {MAX_SESSIONS}");
            }
            let initial = match &learn.init {
                Some(p) => load_policy(p, &[task])?.parameters,
                None => PolicyFile::initial(task).parameters,
            };
            let out = learn
                .out
                .clone()
                .unwrap_or_else(|| PathBuf::from(format!("runs/{}", task.name())));
            let run = RunFile {
                task: task.name().into(),
                config: config(learning_task(task, jump_cost).as_ref(), &learn, 30),
                sessions,
                initial,
                model: learn.robots.model.clone(),
                jump_cost,
            };
            std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
            write_atomic(&out, "run.json", &serde_json::to_string_pretty(&run)?)?;
            (out, run)
        }
    };
    let t = learning_task(task, run.jump_cost);
    let robots = Robots {
        model: run.model.clone(),
        ..learn.robots.clone()
    };
    let pool = pool(&robots)?;
    if run.sessions == 0 || run.sessions > MAX_SESSIONS {
        bail!(
            "{}: {} sessions (expected 1 to {MAX_SESSIONS})",
            out.join("run.json").display(),
            run.sessions
        );
    }
    let total = run
        .sessions
        .saturating_mul(run.config.rollouts_after(run.config.updates));
    let mut progress = Progress::new(total as u64, learn.json);
    let started = std::time::Instant::now();
    let mut results: Vec<SessionResult> = Vec::with_capacity(run.sessions);
    for k in 0..run.sessions {
        let cfg = SessionConfig {
            seed: run.config.seed + k as u64,
            ..run.config.clone()
        };
        let dir = out.join(format!("session-{k}"));
        std::fs::create_dir_all(&dir)?;
        let ckpt = dir.join("checkpoint.json");
        let previous = if resume.is_some() && ckpt.is_file() {
            Some(Checkpoint::load(&ckpt)?)
        } else {
            None
        };
        if let Some(c) = previous.as_ref().filter(|c| c.complete()) {
            results.push(SessionResult::from_checkpoint(c));
            continue;
        }
        let offset = k.saturating_mul(run.config.rollouts_after(run.config.updates));
        let r = run_session(&pool, &t, &run.initial, &cfg, Some(&ckpt), previous, |p| {
            progress.point(k, run.sessions, offset, p)
        })?;
        results.push(r);
    }
    progress.finish();
    let summary = write_run(
        &out,
        &pool,
        &Run {
            task: &t,
            cfg: &run.config,
            initial: &run.initial,
            results: &results,
            wall_s: started.elapsed().as_secs_f64(),
            trace_format: learn.trace_format,
        },
    )?;
    if learn.json {
        println!("{summary}");
    } else {
        eprintln!("wrote {}", out.display());
        println!("{}", serde_json::to_string_pretty(&summary)?);
    }
    Ok(())
}

/// `learner long-jump`: the library.
fn long_jump(learn: Learn, from: f64, to: f64, step: f64) -> anyhow::Result<()> {
    if !(from.is_finite() && to.is_finite() && step.is_finite() && step > 0.0)
        || from > 0.0
        || to < 0.0
    {
        bail!("--from ≤ 0 ≤ --to and a positive --step, got {from}, {to}, {step}");
    }
    let start = match &learn.init {
        Some(p) => load_policy(p, &[Task::VerticalJump, Task::LongJump])?.parameters,
        None => PolicyFile::initial(Task::VerticalJump).parameters,
    };
    let probe = LongJumpTask::new(0.0, None);
    let cfg = config(&probe, &learn, 3);
    let targets = learning_order(from, to, step);
    let out = learn
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("runs/long-jump"));
    let pool = pool(&learn.robots)?;
    let per = cfg.rollouts_after(cfg.updates);
    let mut progress = Progress::new((per * targets.len()) as u64, learn.json);
    let mut index = std::collections::HashMap::new();
    for (k, t) in targets.iter().enumerate() {
        index.insert(t.to_bits(), k);
    }
    let format = learn.trace_format;
    let summary = learn_library(&out, &pool, &start, &targets, &cfg, format, |target, p| {
        let k = index.get(&target.to_bits()).copied().unwrap_or(0);
        progress.target(target, k * per, p)
    })?;
    progress.finish();
    if learn.json {
        println!("{summary}");
    } else {
        eprintln!("wrote {}", out.display());
        println!("{}", serde_json::to_string_pretty(&summary)?);
    }
    Ok(())
}

/// The file and format `--trace` and `--trace-format` ask for, if any.
fn trace_target(out: &TraceOut) -> anyhow::Result<Option<(PathBuf, TraceFormat)>> {
    let Some(path) = &out.trace else {
        return Ok(None);
    };
    let format = out
        .trace_format
        .or_else(|| TraceFormat::from_path(path))
        .with_context(|| {
            format!(
                "--trace {}: name a .mcap or .csv file, or give --trace-format",
                path.display()
            )
        })?;
    Ok(Some((path.clone(), format)))
}

/// Writes a trace where `--trace` asks, saying where on stderr.
fn save_trace(
    target: &Option<(PathBuf, TraceFormat)>,
    samples: &[TraceSample],
    info: &TraceInfo,
) -> anyhow::Result<()> {
    if let Some((path, format)) = target {
        write_trace(path, *format, samples, info)
            .with_context(|| format!("--trace {}", path.display()))?;
        eprintln!("learner: wrote the trace to {}", path.display());
    }
    Ok(())
}

/// `learner jump`: one jump from a library.
fn jump(
    library: PathBuf,
    distance: f64,
    robots: Robots,
    json: bool,
    trace_out: TraceOut,
) -> anyhow::Result<()> {
    let target = trace_target(&trace_out)?;
    let lib = Library::load(&library)?;
    let (params, from) = lib.policy_for(distance)?;
    let pool = pool(&robots)?;
    let task: Arc<dyn LearningTask> =
        Arc::new(LongJumpTask::new(distance, Some(lib.apex_target_m)));
    let (e, trace) = pool.trace(&task, &params)?;
    if trace.is_empty() {
        bail!("the jump returned no trace");
    }
    let mut v = e.metrics.to_json();
    v["distance_m"] = distance.into();
    v["from_targets_m"] = from.clone().into();
    let info = TraceInfo {
        task: task.task(),
        settings: task.settings(),
        parameters: params.clone(),
        policy_source: format!(
            "{}: interpolated for {distance} m between the targets {from:?} m",
            library.display()
        ),
        header: None,
        metrics: Some(v.clone()),
    };
    save_trace(&target, &trace, &info)?;
    if json {
        println!("{v}");
    } else {
        println!("{}", serde_json::to_string_pretty(&v)?);
    }
    Ok(())
}

/// `learner eval`.
fn eval(
    task: String,
    policy: Option<PathBuf>,
    target: f64,
    noise_seeds: u32,
    robots: Robots,
    json: bool,
    trace_out: TraceOut,
) -> anyhow::Result<()> {
    let target_file = trace_target(&trace_out)?;
    let task = task_from_name(&task).ok_or_else(|| {
        anyhow::anyhow!("--task: unknown task `{task}` (expected vertical-jump, long-jump or hop)")
    })?;
    let policy_path = policy.clone();
    let policy = match &policy {
        Some(p) => load_policy(p, &[task])?,
        None => PolicyFile::initial(task),
    };
    let wait = timeout(&robots)?;
    let robot = robots.robot.first().context("--robot: no name given")?;
    let (mut client, _daemon) = connect(robot, &robots.if_no_daemon())?;
    let t: Box<dyn LearningTask> = match task {
        Task::LongJump => Box::new(LongJumpTask::new(target, None)),
        _ => tasks::for_task(task),
    };
    let mut request = RolloutRequest::new(task, 0, &policy.parameters);
    request.settings = t.settings();
    let trace = client.rollout(request, wait)?;
    let source = policy_path.as_ref().map_or_else(
        || "the task's hand-made initial policy".to_string(),
        |p| p.display().to_string(),
    );
    let mut info = TraceInfo {
        task,
        settings: request.settings,
        parameters: policy.parameters.clone(),
        policy_source: source,
        header: Some(trace.header),
        metrics: None,
    };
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
            // an aborted rollout's trace is the one worth looking at
            save_trace(&target_file, &trace.samples, &info)?;
            let hint = if trace.header.faults & (1 << 18) != 0 {
                "; the robot could not be prepared — with the CAN backend the drives may still be \
                 booting, or the bus is in its safe state (the daemon's log and status say which)"
            } else {
                ""
            };
            bail!(
                "the rollout was aborted after {} samples (faults: {}){hint}",
                trace.samples.len(),
                fault_names(trace.header.faults)
            )
        }
        Outcome::Completed => {}
    }
    let e = t
        .evaluate(&trace.samples)
        .with_context(|| format!("computing the {}'s metrics", task.name()))?;
    let mut v = e.metrics.to_json();
    v["task"] = task.name().into();
    v["samples"] = trace.samples.len().into();
    if task == Task::Hop {
        v["l_td_m"] = policy.parameters[0].into();
        v["l0_z_m"] = policy.parameters[6].into();
    }
    info.metrics = Some(v.clone());
    save_trace(&target_file, &trace.samples, &info)?;
    if noise_seeds > 0 {
        let mut runs = Vec::with_capacity(noise_seeds as usize);
        for seed in 1..=noise_seeds {
            request.noise_seed = seed;
            let r = client.rollout(request, wait)?;
            let e = match r.outcome {
                Outcome::Completed => t.evaluate(&r.samples).unwrap_or_else(|_| t.failed()),
                _ => t.failed(),
            };
            runs.push(e.metrics.to_json());
        }
        let (mean, std) = learner::run_dir::mean_objects(&runs);
        v["noise"] = serde_json::json!({ "seeds": noise_seeds, "mean": mean, "std": std });
    }
    if json {
        println!("{v}");
    } else {
        println!("{}", serde_json::to_string_pretty(&v)?);
    }
    Ok(())
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Cmd::VerticalJump {
            learn,
            sessions,
            resume,
            paper_cost,
        } => {
            let cost = if paper_cost {
                JumpCost::PaperEq8
            } else {
                JumpCost::Eq10UntilLiftOff
            };
            learn_sessions(Task::VerticalJump, learn, sessions, resume, cost)
        }
        Cmd::Hop {
            learn,
            sessions,
            resume,
        } => learn_sessions(Task::Hop, learn, sessions, resume, JumpCost::default()),
        Cmd::LongJump {
            learn,
            from,
            to,
            step,
        } => long_jump(learn, from, to, step),
        Cmd::Jump {
            library,
            distance,
            robots,
            json,
            trace,
        } => jump(library, distance, robots, json, trace),
        Cmd::Eval {
            task,
            policy,
            target,
            noise_seeds,
            robots,
            json,
            trace,
        } => eval(task, policy, target, noise_seeds, robots, json, trace),
    }
}

/// The names of the fault bits of a trace header (controller-core's and the daemon's own).
fn fault_names(bits: u32) -> String {
    const NAMES: [(u32, &str); 10] = [
        (1 << 0, "non-finite sensor value"),
        (1 << 1, "hip over-torque"),
        (1 << 2, "knee over-torque"),
        (1 << 3, "non-finite command"),
        (1 << 16, "backend failure"),
        (1 << 17, "emergency stop"),
        (1 << 18, "rollout could not start"),
        (1 << 19, "state file unwritable"),
        (1 << 20, "hip out of range"),
        (1 << 21, "knee out of range"),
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
