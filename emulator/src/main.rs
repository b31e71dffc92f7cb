//! `leg-emulator`: the robot's CAN nodes in front of the simulator on a SocketCAN interface.
//!
//! Drives 1 (hip) and 2 (knee: EPOS2s or CiA 402 CSV drives) and the base encoder 3 (CiA
//! 406; or the base on the EPOS2s' analog inputs, as the sensor map of `--config` has it),
//! booted by the daemon's master (`rt-daemon run --backend can`); the master's SYNC is the
//! simulator's clock. Runs until SIGINT/SIGTERM and logs boot, state changes and faults to stderr.

use clap::Parser;
use emulator::{EmulatorConfig, FaultSpec};
use rt_daemon::sim::model::Model;
use std::path::Path;
use std::process::ExitCode;

/// Emulate the robot's CAN nodes in front of the simulator on a SocketCAN interface.
///
/// Drives 1 (hip) and 2 (knee, CiA 402) and the base encoder 3 (CiA 406), booted by the
/// daemon's master; the master's SYNC is the simulator's clock. Runs until SIGINT/SIGTERM
/// and logs boot, state changes and faults to stderr.
#[derive(Parser)]
#[command(name = "leg-emulator", version)]
struct Cli {
    /// The SocketCAN interface, e.g. `vcan0`.
    #[arg(long)]
    can_iface: String,
    /// Simulator model: `default`, `scarleth-estimate`, `scarleth-actuators`, `hardware-twin`, or a model file.
    #[arg(long, default_value = "default")]
    model: String,
    /// Payload-compensation force on the base, N (default: the model's).
    #[arg(long, allow_hyphen_values = true)]
    compensation_force_n: Option<f64>,
    /// Which drives the hip and knee are: `epos2` (maxon EPOS2 70/10 from its EDS: velocity
    /// mode −2 in rpm, ScarlETH's gears 100 and 112.5, 2000 counts; the daemon's default
    /// profile) or `cia402-csv` (a CiA 402 drive in cyclic synchronous velocity with the
    /// example units). The daemon's `[can] profile` must be the same. Default: `epos2`, or
    /// the profile of `--config`.
    #[arg(long, value_parser = parse_personality)]
    personality: Option<canopen::profile::DriveProfile>,
    /// The daemon's configuration file: the emulated robot takes its `[can]` profile, units
    /// per joint and sensor map (`[can.sensors]`: e.g. the base on a drive's analog input,
    /// and then no base encoder node), so that it is wired as the daemon expects.
    #[arg(long, value_name = "FILE")]
    config: Option<std::path::PathBuf>,
    /// The drives' watchdog, ms: with operation enabled, no SYNC or RPDO for this long
    /// zeroes the motor, faults the drive and sends an EMCY. 0 switches it off (then only
    /// the heartbeat consumer the master configures stops a drive without its master).
    /// Default: 20 for `cia402-csv`, 0 for `epos2` (an EPOS2 has no SYNC watchdog).
    #[arg(long)]
    sync_timeout_ms: Option<u64>,
    /// A fault to inject (repeatable): `KIND[:NODE[:ARG]]`.
    ///
    /// KIND is `silent` (drop every frame), `no-heartbeat`, `emcy` (ARG: the error code,
    /// default 0x2310; a drive also faults) or `delay-tpdo` (ARG: SYNC cycles, default 5).
    /// NODE is 1 (hip, default), 2 (knee) or 3 (base encoder).
    #[arg(long = "fault", value_name = "KIND[:NODE[:ARG]]")]
    faults: Vec<FaultSpec>,
    /// When to inject the faults, ms after both drives first reach operation enabled.
    #[arg(long, default_value_t = 0)]
    fault_after_ms: u64,
    /// Leave node NODE (1 hip, 2 knee, 3 base encoder) out: it is never on the bus, so
    /// another device or CANopen stack can play it (repeatable). With a drive absent the
    /// fault schedule never starts (it waits for both drives).
    #[arg(long = "absent", value_name = "NODE", value_parser = parse_node)]
    absent: Vec<canopen::NodeId>,
    /// The drives kept power since a daemon configured them (their 100 ms heartbeat on from the
    /// start, no boot-up): what a daemon restarted on a powered robot finds, and what makes a
    /// stored calibration trusted. Default: the drives have just been powered on.
    #[arg(long)]
    kept_power: bool,
}

/// A node id of the emulated robot: 1 (hip), 2 (knee) or 3 (base encoder).
fn parse_node(text: &str) -> Result<canopen::NodeId, String> {
    match text {
        "1" => Ok(canopen::cyclic::HIP),
        "2" => Ok(canopen::cyclic::KNEE),
        "3" => Ok(canopen::cyclic::BASE_ENCODER),
        _ => Err(format!(
            "`{text}`: the nodes are 1 (hip), 2 (knee) and 3 (base encoder)"
        )),
    }
}

/// A drive personality by its profile's name.
fn parse_personality(text: &str) -> Result<canopen::profile::DriveProfile, String> {
    canopen::profile::DriveProfile::from_name(text)
        .ok_or_else(|| format!("`{text}`: the personalities are `epos2` and `cia402-csv`"))
}

fn run(cli: Cli) -> anyhow::Result<()> {
    let model = Model::by_name_or_path(&cli.model, Path::new("."))?;
    let daemon = match &cli.config {
        Some(path) => Some(rt_daemon::daemon::config::DaemonConfig::load(path)?),
        None => None,
    };
    let personality = match (cli.personality, &daemon) {
        (Some(p), Some(d)) if p != d.can.drive_profile() => anyhow::bail!(
            "--personality {p} differs from the profile `{}` of the configuration",
            d.can.drive_profile()
        ),
        (Some(p), _) => p,
        (None, Some(d)) => d.can.drive_profile(),
        (None, None) => canopen::profile::DriveProfile::Epos2,
    };
    let mut base = match personality {
        canopen::profile::DriveProfile::Epos2 => EmulatorConfig::epos2(model),
        canopen::profile::DriveProfile::Cia402Csv => EmulatorConfig::new(model),
    };
    if let Some(d) = &daemon {
        base.conversions = d.can.conversion_params();
        base.sensors = d.can.master().sensors;
    }
    let sync_timeout_us = cli
        .sync_timeout_ms
        .map_or(base.sync_timeout_us, |ms| ms.saturating_mul(1000));
    let config = EmulatorConfig {
        compensation_force_n: cli.compensation_force_n,
        sync_timeout_us,
        faults: cli.faults,
        fault_after_us: cli.fault_after_ms.saturating_mul(1000),
        absent: cli.absent,
        kept_power_heartbeat_ms: cli.kept_power.then_some(100),
        ..base
    };
    emulator::robot::run_on_socketcan(config, &cli.can_iface)?;
    Ok(())
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("leg-emulator: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
