//! `rt-daemon`: the leg's real-time daemon.
//!
//! - `run` is the daemon: the 1 kHz loop serving rollouts over iceoryx2;
//! - `latency` measures the loop's wake-up latency;
//! - `ctl` is the operator command on the robot PC: status (`--watch`, `--json`), stop,
//!   estop, reset, enable;
//! - `probe` reads the bus without a daemon and without writing anything: which nodes answer,
//!   their identity, whether each object the drive profile writes or maps is there.
//!
//! What a robot PC needs, nothing else: the simulator's offline tools are `leg-sim` (crate
//! `sim-tools`), the CAN emulator is `leg-emulator` (crate `emulator`).

use anyhow::{Context, bail};
use clap::{Parser, Subcommand, ValueEnum};
use rt_daemon::daemon::config::DaemonConfig;
use rt_daemon::daemon::rt::Clock;
use rt_daemon::sim::model::Model;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser)]
#[command(version = rt_daemon::VERSION_WITH_SCHEMA, about = "The leg's 1 kHz real-time daemon")]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Clone, Copy, ValueEnum)]
enum BackendKind {
    /// The in-process simulator.
    Sim,
    /// The CANopen drives and base encoder over SocketCAN (design/can.md).
    Can,
}

#[derive(Clone, Copy, ValueEnum)]
enum ClockKind {
    /// Absolute 1 ms deadlines, as on the robot.
    Realtime,
    /// As fast as possible, simulated time (simulation only).
    Freerun,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run the daemon: the 1 kHz loop serving rollouts over iceoryx2 until SIGINT/SIGTERM.
    Run {
        /// The robot backend.
        #[arg(long, value_enum, default_value = "sim")]
        backend: BackendKind,
        /// How the loop keeps time.
        #[arg(long, value_enum, default_value = "realtime")]
        clock: ClockKind,
        /// Simulator model: `default`, `scarleth-estimate`, `scarleth-actuators`, `hardware-twin`, or a model file.
        #[arg(long, default_value = "default")]
        model: String,
        /// Daemon configuration file (TOML).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Robot name (overrides the config file's); service names start with it.
        #[arg(long)]
        robot: Option<String>,
        /// `--backend can`: the SocketCAN interface (overrides the config file's `[can] iface`).
        #[arg(long)]
        can_iface: Option<String>,
        /// Where the latched state (faults, e-stop, clean shutdown) is kept across restarts
        /// (overrides `[state] dir`; default: systemd's `$STATE_DIRECTORY`; required for
        /// `--backend can`).
        #[arg(long)]
        state_dir: Option<PathBuf>,
    },
    /// The operator command: watch a running daemon, send it stop, estop, reset, enable.
    ///
    /// Exit codes: 0 ok; 1 the daemon reports a fault (or did not do what was asked);
    /// 2 no daemon (not running, or not reachable as this user). Run it as the daemon's user.
    Ctl {
        /// Robot name (default: the config file's, else `leg0`).
        #[arg(long)]
        robot: Option<String>,
        /// The daemon's configuration file, for the robot name.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Print JSON (one object; one per line with --watch).
        #[arg(long, global = true)]
        json: bool,
        /// How long to wait for the daemon's status or confirmation, ms.
        #[arg(long, default_value_t = 2000, global = true)]
        timeout_ms: u64,
        /// Say on stderr how long connecting and the daemon's first status took.
        #[arg(long, global = true)]
        timing: bool,
        #[command(subcommand)]
        action: CtlAction,
    },
    /// Read the bus without a daemon and without writing anything (SDO uploads only: no NMT,
    /// nothing enabled or configured): which of the configuration's nodes answer, their
    /// identity, and whether each object the drive profile checks, writes or maps is there.
    ///
    /// Exit codes: 0 every node fits the profile; 1 one does not (the table says which object);
    /// 2 no bus (the interface cannot be opened) or the configuration is invalid.
    Probe {
        /// Daemon configuration file (TOML; its [can] section: profile, units, bitrate).
        #[arg(long)]
        config: Option<PathBuf>,
        /// The SocketCAN interface (overrides the config file's `[can] iface`).
        #[arg(long)]
        can_iface: Option<String>,
        /// Print one JSON object instead of the table.
        #[arg(long)]
        json: bool,
        /// How long to wait for each answer, ms.
        #[arg(long, default_value_t = 100)]
        timeout_ms: u64,
    },
    /// Measure the RT loop's wake-up latency on the simulated robot (realtime clock, jump
    /// rollouts back to back, no IPC).
    Latency {
        /// How long to run, s.
        #[arg(long, default_value_t = 5.0)]
        duration_s: f64,
        /// Daemon configuration file (TOML; its [rt] section applies).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Print one JSON line.
        #[arg(long)]
        json: bool,
    },
}

#[derive(Subcommand)]
enum CtlAction {
    /// Print the daemon's mode, faults, loop statistics and counters.
    Status {
        /// Refresh until Ctrl-C: in place on a terminal, a line each otherwise.
        #[arg(long)]
        watch: bool,
        /// Refresh period with --watch, ms.
        #[arg(long, default_value_t = 500)]
        interval_ms: u64,
    },
    /// Abort the rollout and hold the leg where it comes to rest, drives enabled (any client
    /// may). Enable to run again.
    Stop,
    /// Emergency stop: quick stop now, latched until reset (any client may). On the EPOS2 the
    /// drives then switch their power stage off: the leg is not held.
    Estop,
    /// Clear latched faults and the e-stop; the drives stay disabled until enable.
    Reset,
    /// Enable the drives again (refused while a fault is latched).
    Enable,
    /// Hold the leg's current pose, drives enabled (no rollouts until enable).
    Hold,
    /// Ramp the motors to zero and disable the drives: the leg is let go and drops.
    Disable,
    /// Move slowly to the standing pose ([motion] stand_height_m), then hold it.
    Stand {
        /// How long to wait for the leg to arrive, s.
        #[arg(long, default_value_t = 20.0)]
        wait_s: f64,
    },
    /// Move slowly to the rest pose ([motion] rest_rad), then hold it.
    Lower {
        /// How long to wait for the leg to arrive, s.
        #[arg(long, default_value_t = 20.0)]
        wait_s: f64,
    },
    /// Take the joints' zeros: with the leg hanging free in the reference pose ([calibration]
    /// reference_rad), the drives disabled (no spring load), the leg still.
    Calibrate,
    /// Move one joint slowly (a direction check), the other held; then hold.
    Jog {
        /// The joint.
        #[arg(long, value_enum)]
        joint: JogJointArg,
        /// Joint velocity, rad/s (bounded by [motion] jog_max_radps).
        #[arg(long, allow_negative_numbers = true)]
        velocity: f64,
        /// How long, s (bounded by [motion] jog_max_s).
        #[arg(long = "for")]
        for_s: f64,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum JogJointArg {
    Hip,
    Knee,
}

#[global_allocator]
static ALLOCATOR: rt_daemon::alloc_count::CountingAlloc = rt_daemon::alloc_count::CountingAlloc;

fn load_config(path: Option<&Path>, robot: Option<String>) -> anyhow::Result<DaemonConfig> {
    let mut config = match path {
        Some(p) => DaemonConfig::load(p)?,
        None => DaemonConfig::default(),
    };
    if let Some(r) = robot {
        config.robot = r;
        config.validate("--robot")?;
    }
    Ok(config)
}

/// The state directory: `--state-dir`, else the config file's, else systemd's
/// `$STATE_DIRECTORY` (its first entry).
fn resolve_state_dir(config: &mut DaemonConfig, cli: Option<PathBuf>) {
    if let Some(d) = cli {
        config.state.dir = Some(d);
    } else if config.state.dir.is_none()
        && let Some(env) = std::env::var_os("STATE_DIRECTORY")
    {
        config.state.dir = std::env::split_paths(&env).next();
    }
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Cmd::Run {
            backend: BackendKind::Can,
            clock,
            model,
            config,
            robot,
            can_iface,
            state_dir,
        } => {
            let mut config = load_config(config.as_deref(), robot)?;
            resolve_state_dir(&mut config, state_dir);
            if matches!(clock, ClockKind::Freerun) {
                bail!(
                    "--backend can runs on the realtime clock only (the drives keep their own time)"
                );
            }
            if model != "default" {
                bail!("--model is for the simulator; --backend can drives the robot on the bus");
            }
            if let Some(i) = can_iface {
                config.can.iface = i;
                config.can.validate("--can-iface")?;
            }
            let bus = canopen::socket::SocketBus::open(&config.can.iface)
                .with_context(|| format!("opening the CAN interface `{}`", config.can.iface))?;
            eprintln!(
                "rt-daemon: CANopen master on {} (hip node 1, knee node 2, base encoder node 3)",
                config.can.iface
            );
            rt_daemon::daemon::run_can(bus, config)?;
        }
        Cmd::Run {
            backend: BackendKind::Sim,
            clock,
            model,
            config,
            robot,
            can_iface,
            state_dir,
        } => {
            if can_iface.is_some() {
                bail!("--can-iface is for --backend can");
            }
            let mut config = load_config(config.as_deref(), robot)?;
            resolve_state_dir(&mut config, state_dir);
            let model = Model::by_name_or_path(&model, Path::new("."))?;
            let clock = match clock {
                ClockKind::Realtime => Clock::Realtime,
                ClockKind::Freerun => Clock::Freerun,
            };
            rt_daemon::daemon::run_sim(model, config, clock)?;
        }
        Cmd::Latency {
            duration_s,
            config,
            json,
        } => {
            if !(duration_s.is_finite() && duration_s > 0.0 && duration_s <= 3600.0) {
                bail!("--duration-s must be in (0, 3600], got {duration_s}");
            }
            let config = load_config(config.as_deref(), None)?;
            let r = rt_daemon::daemon::latency(Model::default_model(), &config, duration_s)?;
            for w in &r.warnings {
                eprintln!("rt-daemon: {w}");
            }
            let s = r.stats;
            if json {
                let line = rt_daemon::report::latency_json(&r)
                    .context("the latency report (nothing printed)")?;
                println!("{line}");
            } else {
                println!(
                    "{} cycles: wake-up latency min {:.1} µs, avg {:.1} µs, p99 {:.0} µs, p99.9 {:.0} µs, max {:.1} µs; \
                     {} overruns; {} allocations and {} minor faults in the loop; SCHED_FIFO {}",
                    r.cycles,
                    s.latency_min_us,
                    s.latency_avg_us,
                    s.latency_p99_us,
                    s.latency_p999_us,
                    s.latency_max_us,
                    s.overruns,
                    r.allocations_in_loop,
                    r.minor_faults_in_loop,
                    if r.fifo { "on" } else { "off" }
                );
            }
        }
        Cmd::Ctl { .. } | Cmd::Probe { .. } => unreachable!("handled in main"),
    }
    Ok(())
}

/// `rt-daemon ctl …`: its own exit codes (0 ok, 1 fault, 2 no daemon).
fn ctl(
    robot: Option<String>,
    config: Option<PathBuf>,
    json: bool,
    timeout_ms: u64,
    timing: bool,
    action: CtlAction,
) -> ExitCode {
    use rt_daemon::ctl::{Format, Outcome};
    let robot = match load_config(config.as_deref(), robot) {
        Ok(c) => c.robot,
        Err(e) => {
            eprintln!("rt-daemon ctl: error: {e:#}");
            return ExitCode::from(Outcome::NoDaemon as u8);
        }
    };
    let format = if json { Format::Json } else { Format::Text };
    let timeout = std::time::Duration::from_millis(timeout_ms.clamp(1, 60_000));
    let simple = |k| shm_schema::Command::new(k, 0);
    let mut motion_wait = 20.0;
    let kind = match action {
        CtlAction::Status { watch, interval_ms } => {
            let watch =
                watch.then(|| std::time::Duration::from_millis(interval_ms.clamp(50, 60_000)));
            return ExitCode::from(
                rt_daemon::ctl::status(&robot, format, watch, timeout, timing) as u8,
            );
        }
        CtlAction::Stop => simple(shm_schema::CommandKind::Stop),
        CtlAction::Estop => simple(shm_schema::CommandKind::EStop),
        CtlAction::Reset => simple(shm_schema::CommandKind::Reset),
        CtlAction::Enable => simple(shm_schema::CommandKind::Enable),
        CtlAction::Hold => simple(shm_schema::CommandKind::Hold),
        CtlAction::Disable => simple(shm_schema::CommandKind::Disable),
        CtlAction::Calibrate => simple(shm_schema::CommandKind::Calibrate),
        CtlAction::Stand { wait_s } => {
            motion_wait = wait_s;
            simple(shm_schema::CommandKind::Stand)
        }
        CtlAction::Lower { wait_s } => {
            motion_wait = wait_s;
            simple(shm_schema::CommandKind::Lower)
        }
        CtlAction::Jog {
            joint,
            velocity,
            for_s,
        } => {
            if !(velocity.is_finite() && for_s.is_finite() && for_s >= 0.0) {
                eprintln!(
                    "rt-daemon ctl: jog: --velocity must be finite and --for a finite number of seconds ≥ 0"
                );
                return ExitCode::from(Outcome::Fault as u8);
            }
            motion_wait = for_s + 5.0;
            let joint = match joint {
                JogJointArg::Hip => shm_schema::JogJoint::Hip,
                JogJointArg::Knee => shm_schema::JogJoint::Knee,
            };
            shm_schema::Command::jog(joint, velocity, for_s, 0)
        }
    };
    if !motion_wait.is_finite() {
        eprintln!("rt-daemon ctl: --wait-s must be a finite number of seconds");
        return ExitCode::from(Outcome::Fault as u8);
    }
    let motion_wait = std::time::Duration::from_secs_f64(motion_wait.clamp(0.0, 600.0));
    ExitCode::from(
        rt_daemon::ctl::command(&robot, kind, format, timeout, motion_wait, timing) as u8,
    )
}

/// `rt-daemon probe …`: its own exit codes (0 fits, 1 does not, 2 no bus or a bad config).
fn probe(
    config: Option<PathBuf>,
    can_iface: Option<String>,
    json: bool,
    timeout_ms: u64,
) -> ExitCode {
    let config = match load_config(config.as_deref(), None) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("rt-daemon probe: error: {e:#}");
            return ExitCode::from(2);
        }
    };
    let iface = can_iface.unwrap_or_else(|| config.can.iface.clone());
    let bus = match canopen::socket::SocketBus::open(&iface) {
        Ok(b) => b,
        Err(e) => {
            eprintln!("rt-daemon probe: no bus: {e}");
            return ExitCode::from(2);
        }
    };
    let timeout = std::time::Duration::from_millis(timeout_ms.clamp(1, 10_000));
    let mut client = rt_daemon::probe::SocketSdo::new(bus, timeout);
    let report = rt_daemon::probe::probe(&mut client, &config.can, &iface);
    if json {
        match finite_serde::to_json(&report) {
            Ok(text) => println!("{text}"),
            Err(e) => {
                eprintln!("rt-daemon probe: error: {e}");
                return ExitCode::from(2);
            }
        }
    } else {
        print!("{}", report.table());
    }
    ExitCode::from(if report.fits { 0 } else { 1 })
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    if let Cmd::Probe {
        config,
        can_iface,
        json,
        timeout_ms,
    } = cli.command
    {
        return probe(config, can_iface, json, timeout_ms);
    }
    if let Cmd::Ctl {
        robot,
        config,
        json,
        timeout_ms,
        timing,
        action,
    } = cli.command
    {
        return ctl(robot, config, json, timeout_ms, timing, action);
    }
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("rt-daemon: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
