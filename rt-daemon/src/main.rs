//! `rt-daemon`: the leg's real-time daemon.
//!
//! - `simulate` runs a scripted scenario on the in-process simulator and writes its trajectory
//!   (the columns of the MuJoCo reference trajectories);
//! - `rollout` runs one rollout of a controller (the jump from rest or periodic hopping) in
//!   closed loop on the simulator, writes its trace and prints what the controller measured.

use anyhow::{Context, bail};
use clap::{Parser, Subcommand, ValueEnum};
use controller_core::hop::{HopConfig, hop_policy, initial_hop_policy};
use controller_core::jump::{JumpConfig, initial_jump_policy};
use rt_daemon::backend::SimBackend;
use rt_daemon::rollout::{hop_rollout, jump_rollout};
use rt_daemon::scenario::Scenario;
use rt_daemon::sim::model::Model;
use rt_daemon::sim::{SimOptions, Simulator};
use rt_daemon::trace_csv::write_trace;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser)]
#[command(version, about = "The leg's 1 kHz real-time daemon")]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Clone, Copy, ValueEnum)]
enum Task {
    /// Jump from rest (section IV): 10 parameters, hip then knee motor velocities (rad/s).
    VerticalJump,
    /// Periodic hopping (section V): 7 parameters, l_td (m), five c_z weights (N/m), l0_z (m).
    Hop,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run a scripted scenario on the simulator and write its trajectory (one row per 1 ms).
    Simulate {
        /// The scenario file (TOML; paths in it are relative to it).
        #[arg(long, short)]
        scenario: PathBuf,
        /// The CSV to write (the columns of the MuJoCo reference trajectories).
        #[arg(long, short)]
        out: PathBuf,
    },
    /// Run one rollout of a controller on the simulator; print its measures as JSON.
    Rollout {
        /// Which controller.
        #[arg(long, value_enum)]
        task: Task,
        /// Policy parameters, comma-separated (default: the task's hand-made initial policy).
        #[arg(long, value_delimiter = ',', allow_hyphen_values = true)]
        params: Option<Vec<f64>>,
        /// Model: `default`, `hardware-twin`, or a model file.
        #[arg(long, default_value = "default")]
        model: String,
        /// Hops per rollout (hopping only).
        #[arg(long, default_value_t = 10)]
        hops: u32,
        /// Where to write the trace (CSV, one row per 1 ms).
        #[arg(long, short)]
        out: Option<PathBuf>,
    },
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Cmd::Simulate { scenario, out } => {
            let s = Scenario::load(&scenario)?;
            s.run_to_file(&out)
                .with_context(|| format!("running {}", scenario.display()))?;
            eprintln!("wrote {} ({} rows)", out.display(), s.ticks + 1);
        }
        Cmd::Rollout {
            task,
            params,
            model,
            hops,
            out,
        } => {
            let model = Model::by_name_or_path(&model, Path::new("."))?;
            let options = SimOptions::for_model(&model);
            let geometry = model.geometry();
            let mut backend = SimBackend::new(Simulator::new(model, options, Default::default()));
            let mut samples = Vec::new();
            let json = match task {
                Task::VerticalJump => {
                    let cfg = JumpConfig {
                        geometry,
                        ..JumpConfig::default()
                    };
                    let mut policy = initial_jump_policy(cfg.thrust_duration_s);
                    if let Some(p) = &params {
                        policy
                            .set_parameters(p)
                            .map_err(|e| anyhow::anyhow!("--params: {e}"))?;
                    }
                    let o = jump_rollout(&mut backend, cfg, policy, 10_000, &mut samples)?;
                    let r = o.record;
                    format!(
                        "{{\"task\": \"vertical-jump\", \"jump_height_m\": {}, \"touchdown_offset_m\": {}, \
                         \"countermovement_depth_m\": {}, \"lift_off\": {}, \"t_lift_off_s\": {}, \"touchdown\": {}, \
                         \"faults\": {}, \"ticks\": {}}}",
                        r.jump_height_m(),
                        r.touchdown_offset_m(),
                        r.countermovement_depth_m(),
                        r.lift_off,
                        r.t_lift_off_s,
                        r.touchdown,
                        o.faults.0,
                        o.ticks
                    )
                }
                Task::Hop => {
                    let cfg = HopConfig {
                        geometry,
                        ..HopConfig::default()
                    };
                    let policy = match &params {
                        Some(p) => hop_policy(p).map_err(|e| anyhow::anyhow!("--params: {e}"))?,
                        None => initial_hop_policy(),
                    };
                    let o =
                        hop_rollout(&mut backend, cfg, policy, hops, 0.1, 60_000, &mut samples)?;
                    if o.steps.len() < hops as usize {
                        bail!(
                            "only {} of {hops} hops before the time limit",
                            o.steps.len()
                        );
                    }
                    let steps = &o.steps[..hops as usize];
                    let list = |f: fn(&controller_core::hop::HopStep) -> f64| {
                        steps
                            .iter()
                            .map(|s| format!("{:.6}", f(s)))
                            .collect::<Vec<_>>()
                            .join(", ")
                    };
                    format!(
                        "{{\"task\": \"hop\", \"motor_work_j\": [{}], \"foot_clearance_m\": [{}], \
                         \"stance_time_s\": [{}], \"touchdown_x_m\": [{}], \"faults\": {}, \"ticks\": {}}}",
                        list(|s| s.motor_work_j),
                        list(|s| s.foot_clearance_m),
                        list(|s| s.stance_time_s),
                        list(|s| s.touchdown_x_m),
                        o.faults.0,
                        o.ticks
                    )
                }
            };
            if let Some(out) = out {
                write_trace(&out, &samples)
                    .with_context(|| format!("writing {}", out.display()))?;
                eprintln!("wrote {} ({} rows)", out.display(), samples.len());
            }
            println!("{json}");
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("rt-daemon: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
