//! The daemon proper: the 1 kHz RT thread, the iceoryx2 I/O thread, and what they share.
//!
//! ```text
//! learner ──(iceoryx2: requests, commands)──▶ I/O thread ──(mailbox)──▶ RT thread ──▶ backend
//!         ◀──(iceoryx2: traces, status)───────┘          ◀──(trace slot, stats)──┘
//! ```
//! The RT thread never calls iceoryx2, never logs and never allocates after start; the I/O
//! thread owns the ports, validates everything it receives and publishes what the RT thread
//! hands over.

pub(crate) mod atomic_file;
pub mod calibration;
pub mod can_config;
pub mod config;
pub mod config_error;
pub mod daemon_faults;
pub mod executor;
pub mod handoff;
pub(crate) mod io;
pub mod motion;
pub mod motion_config;
pub mod rt;
pub(crate) mod rtsys;
pub(crate) mod sd_notify;
pub mod sensor_config;
pub(crate) mod state_file;
pub(crate) mod stats;
pub(crate) mod trace_lender;
pub(crate) mod trace_outlets;

use crate::alloc_count;
use crate::backend::{Backend, SimBackend};
use crate::sim::model::Model;
use crate::sim::{SimOptions, Simulator};
use config::DaemonConfig;
use executor::Executor;
use rt::{Clock, LoopLimits, Shared};
use std::sync::Arc;
use std::sync::atomic::Ordering;

/// Why the daemon stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum DaemonError {
    /// The I/O thread could not serve: another daemon serves the robot, or iceoryx2 failed.
    #[error(transparent)]
    Io(#[from] io::IoError),
    /// A thread could not be started.
    #[error("cannot start the {0} thread: {1}")]
    Thread(&'static str, std::io::Error),
    /// A thread panicked.
    #[error("the {0} thread panicked")]
    Panicked(&'static str),
    /// The signal handlers could not be installed.
    #[error("cannot install the SIGINT/SIGTERM handlers: {0}")]
    Signals(std::io::Error),
    /// The configuration is unusable (checked again where it is used).
    #[error("configuration: {0}")]
    Config(String),
    /// The state file's writer could not be started.
    #[error("cannot start the state-file writer: {0}")]
    StateWriter(std::io::Error),
    /// The last write of the state file (the clean-shutdown mark) failed: the next start
    /// will come up in fault.
    #[error("{0}")]
    StateFile(#[from] state_file::StateFileError),
}

/// What the RT thread managed to get of its real-time setup.
#[derive(Debug, Clone, Default)]
pub struct RtSetup {
    /// SCHED_FIFO in force.
    pub fifo: bool,
    /// Problems, one line each, to report once.
    pub warnings: Vec<String>,
}

/// Memory locking for the whole process; returns a warning if it is not allowed.
pub fn lock_memory(enabled: bool) -> Option<String> {
    if !enabled {
        return None;
    }
    rtsys::lock_memory()
        .err()
        .map(|e| format!("mlockall failed ({e}): running with pageable memory"))
}

/// The RT thread's own setup: priority, CPU, stack prefault (before `watch_this_thread`).
pub fn setup_rt_thread(cfg: &config::RtConfig) -> RtSetup {
    let mut out = RtSetup::default();
    match rtsys::set_fifo(cfg.priority) {
        Ok(()) => out.fifo = true,
        Err(e) => out.warnings.push(format!(
            "no real-time priority (SCHED_FIFO {} refused: {e}); running anyway with normal scheduling",
            cfg.priority
        )),
    }
    if let Some(cpu) = cfg.cpu
        && let Err(e) = rtsys::pin_to_cpu(cpu)
    {
        out.warnings
            .push(format!("cannot pin the RT thread to CPU {cpu}: {e}"));
    }
    rtsys::prefault_stack(256 * 1024);
    out
}

/// Marks the RT thread as done when dropped (at the end of its loop, or while unwinding).
struct RtDone<'a>(&'a Shared);

impl Drop for RtDone<'_> {
    fn drop(&mut self) {
        self.0.rt_done.store(true, Ordering::Release);
        self.0.shutdown.store(true, Ordering::Release);
        self.0.wake_io();
    }
}

/// Ends the daemon when dropped (the I/O thread's end, or its unwinding).
struct IoDone<'a>(&'a Shared);

impl Drop for IoDone<'_> {
    fn drop(&mut self) {
        self.0.shutdown.store(true, Ordering::Release);
        self.0.wake_rt();
    }
}

/// Stack of the RT thread, bytes.
pub const RT_STACK: usize = 1024 * 1024;

/// Runs the daemon on the in-process simulator until SIGINT/SIGTERM: the RT thread, the I/O
/// thread, systemd notification. Returns when both threads have stopped, the robot in its
/// safe state.
pub fn run_sim(model: Model, config: DaemonConfig, clock: Clock) -> Result<(), DaemonError> {
    let options = SimOptions::for_model(&model);
    let mut sim = Simulator::new(model, options, Default::default());
    // the simulated leg starts standing at rest at the stand height, as a robot put down on
    // its stand would (the default state has the foot below the ground, and the leg would be
    // shot into the air before the first rollout places it)
    if let Some(standing) = sim.standing_state(config.motion.stand_height_m, 0.0) {
        sim.reset(standing);
    }
    run(SimBackend::new(sim), config, clock)
}

/// Runs the daemon on the CANopen drives and encoder behind `bus` (SocketCAN on the robot),
/// with the `[can]` settings of `config`: the master boots the bus in the RT loop's first
/// cycles, rollouts start once every drive is in operation enabled. Only the realtime clock:
/// the drives keep their own time.
pub fn run_can<B: canopen::bus::CanBus + Send + 'static>(
    bus: B,
    config: DaemonConfig,
) -> Result<(), DaemonError> {
    if config.state.dir.is_none() {
        return Err(DaemonError::Config(
            "--backend can needs a state directory (--state-dir, [state] dir, or systemd's StateDirectory=) so that a latched fault or e-stop survives a restart".into(),
        ));
    }
    let conv = config.can.conversions().map_err(DaemonError::Config)?;
    let backend = crate::can::CanBackend::new(bus, conv, config.can.master());
    run(backend, config, Clock::Realtime)
}

/// The latched state to start from, and the state file's writer (none without a state dir).
fn open_state(
    config: &DaemonConfig,
    hold_idle: bool,
) -> Result<(state_file::Latched, Option<Arc<state_file::Writer>>), DaemonError> {
    use shm_schema::Mode;
    let Some(dir) = &config.state.dir else {
        return Ok((state_file::Latched::IDLE, None));
    };
    let path = state_file::path_in(dir, &config.robot);
    let found = state_file::load(&path, &config.robot);
    let latched = state_file::startup(&found, hold_idle);
    match &found {
        Ok(None) => eprintln!(
            "rt-daemon: no state file at {} (first start): the drives stay disabled until `rt-daemon ctl enable`",
            path.display()
        ),
        Ok(Some(r)) if !r.clean_shutdown => eprintln!(
            "rt-daemon: the last run (pid {}) did not exit cleanly: starting in fault; the drives stay disabled until `rt-daemon ctl reset` and `enable`",
            r.pid
        ),
        Ok(Some(_)) => {}
        Err(e) => {
            let kept = match e {
                state_file::StateFileError::Damaged { .. }
                | state_file::StateFileError::Foreign { .. } => state_file::keep_bad(&path)
                    .map(|p| format!("; kept as {}", p.display()))
                    .unwrap_or_default(),
                _ => String::new(),
            };
            eprintln!("rt-daemon: {e}{kept}; starting in fault until `rt-daemon ctl reset`");
        }
    }
    if latched.mode != Mode::Idle {
        eprintln!(
            "rt-daemon: starting {}: {} ({})",
            latched.mode.name(),
            latched.reason.text(),
            latched.reason.remedy()
        );
    }
    // the start's mark (`clean_shutdown = false`) is on disk before anything moves: a crash
    // from here on comes back in fault; a mark that cannot be written is a fault now
    let mut latched = latched;
    if let Err(e) = state_file::write_atomic(
        &path,
        &state_file::StateRecord::new(&config.robot, &latched, false),
    ) {
        eprintln!("rt-daemon: {e}; starting in fault (the state could not survive a restart)");
        latched.faults |= daemon_faults::STATE_FILE;
        latched.mode = Mode::Fault;
        latched.reason = shm_schema::ModeReason::StateFileUnwritable;
    }
    let writer = state_file::Writer::start(path).map_err(DaemonError::StateWriter)?;
    Ok((latched, Some(Arc::new(writer))))
}

/// The calibration stored in the state directory (its offsets, and the file the I/O thread
/// writes new ones to). A damaged or foreign file is kept beside as `….bad` and the daemon
/// starts in fault, like a bad state file (unless it is in fault already).
fn open_calibration(
    config: &DaemonConfig,
    shared: &Shared,
) -> (Option<calibration::Offsets>, Option<io::CalibrationFile>) {
    let Some(dir) = &config.state.dir else {
        return (None, None);
    };
    let path = calibration::path_in(dir, &config.robot);
    let mut file = io::CalibrationFile {
        path: path.clone(),
        reference: config.calibration.reference(),
        loaded_unix_ms: 0,
    };
    match calibration::load(&path, &config.robot) {
        Ok(None) => {
            eprintln!(
                "rt-daemon: no calibration at {} (the robot refuses rollouts and motions until `rt-daemon ctl calibrate`)",
                path.display()
            );
            (None, Some(file))
        }
        Ok(Some(r)) => {
            eprintln!(
                "rt-daemon: calibration of {} loaded from {} (trusted once the drives show they kept power since)",
                r.taken_utc,
                path.display()
            );
            file.loaded_unix_ms = r.taken_unix_ms;
            (Some(r.offsets()), Some(file))
        }
        Err(e) => {
            let reason = match e {
                calibration::CalibrationFileError::Foreign { .. } => {
                    shm_schema::ModeReason::CalibrationFileForeign
                }
                _ => shm_schema::ModeReason::CalibrationFileDamaged,
            };
            let kept = match e {
                calibration::CalibrationFileError::Damaged { .. }
                | calibration::CalibrationFileError::Foreign { .. } => state_file::keep_bad(&path)
                    .map(|p| format!("; kept as {}", p.display()))
                    .unwrap_or_default(),
                _ => String::new(),
            };
            eprintln!("rt-daemon: {e}{kept}; starting in fault until `rt-daemon ctl reset`");
            shared.fault_at_start(reason);
            (None, Some(file))
        }
    }
}

/// Runs the daemon on `backend` (see [`run_sim`]).
pub fn run<B: Backend + Send + 'static>(
    backend: B,
    config: DaemonConfig,
    clock: Clock,
) -> Result<(), DaemonError> {
    let shared = Arc::new(Shared::new(shm_schema::MAX_TRACE_SAMPLES));
    // a real robot's drives are never enabled by a start alone (issue 22: "no enabling
    // without an operator"), unless the configuration asks for it, loudly
    let hold_idle = !B::SIMULATED && !config.can.enable_at_start;
    if !B::SIMULATED && config.can.enable_at_start {
        eprintln!(
            "rt-daemon: warning: [can] enable_at_start = true: after a clean shutdown in idle \
             the drives walk to operation enabled at start, with nobody asking"
        );
    }
    let (latched, state) = open_state(&config, hold_idle)?;
    shared.restore(&latched);
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, Arc::clone(&shared.shutdown))
            .map_err(DaemonError::Signals)?;
    }
    if let Some(w) = lock_memory(config.rt.lock_memory) {
        eprintln!("rt-daemon: {w}");
    }
    let _pm_qos = rtsys::hold_cpu_dma_latency_zero()
        .inspect_err(|e| eprintln!("rt-daemon: {e}"))
        .ok();
    let max_ticks = (config.rollout.max_duration_s * 1e3).round() as usize;
    let robot = config.robot_params();
    let motion = config.motion_config();
    let calibrating = config.calibration;
    let (stored, calibration_file) = open_calibration(&config, &shared);
    let rt_cfg = config.rt;
    let rt_shared = Arc::clone(&shared);
    let rt = std::thread::Builder::new()
        .name("rt".into())
        .stack_size(RT_STACK)
        .spawn(move || {
            // however the RT thread ends (a panic included), the I/O thread learns of it and
            // stops serving
            let _done = RtDone(&rt_shared);
            let setup = setup_rt_thread(&rt_cfg);
            for w in &setup.warnings {
                eprintln!("rt-daemon: {w}");
            }
            rt_shared
                .realtime_priority
                .store(setup.fifo, Ordering::Relaxed);
            let mut exec = Executor::new(backend, robot, max_ticks)
                .with_motion(motion)
                .with_calibration(stored, calibrating);
            rt::rt_loop(&mut exec, &rt_shared, clock, LoopLimits::default());
        })
        .map_err(|e| DaemonError::Thread("RT", e))?;
    let _ = shared.rt_thread.set(rt.thread().clone());

    let io_shared = Arc::clone(&shared);
    let settings = io::IoSettings {
        calibration: calibration_file,
        robot: config.robot.clone(),
        status_period: std::time::Duration::from_millis(config.status.period_ms),
        busy_poll: match clock {
            Clock::Realtime => std::time::Duration::from_micros(500),
            Clock::Freerun => std::time::Duration::from_millis(2),
        },
        state: state.clone(),
        max_request_age: (config.rollout.max_request_age_ms > 0)
            .then(|| std::time::Duration::from_millis(config.rollout.max_request_age_ms)),
    };
    let io_priority =
        (clock == Clock::Realtime && rt_cfg.io_priority > 0).then_some(rt_cfg.io_priority);
    let io = std::thread::Builder::new()
        .name("io".into())
        .spawn(move || {
            // however the I/O thread ends (a panic included), the RT thread learns of it and
            // brings the robot to its safe state
            let _done = IoDone(&io_shared);
            if let Some(p) = io_priority
                && let Err(e) = rtsys::set_fifo(p)
            {
                eprintln!(
                    "rt-daemon: the I/O thread runs with normal scheduling (SCHED_FIFO {p} refused: {e}); commands may take longer to reach the RT thread on a busy machine"
                );
            }
            let sd = sd_notify::SdNotify::from_env();
            let r = io::io_loop(&settings, &io_shared, || {
                eprintln!(
                    "rt-daemon: serving `{}` ({:?} clock)",
                    settings.robot, clock
                );
                sd.notify("READY=1");
            });
            // whatever ended the I/O thread ends the daemon
            io_shared.shutdown.store(true, Ordering::Release);
            io_shared.wake_rt();
            sd.notify("STOPPING=1");
            r
        })
        .map_err(|e| DaemonError::Thread("I/O", e))?;
    let _ = shared.io_thread.set(io.thread().clone());

    let io_result = io.join();
    shared.shutdown.store(true, Ordering::Release);
    shared.wake_rt();
    // the RT thread always finishes (its safe state) before the daemon returns, whatever
    // happened to the I/O thread
    let rt_result = rt.join();
    let io_result = io_result.map_err(|_| DaemonError::Panicked("I/O"))?;
    rt_result.map_err(|_| DaemonError::Panicked("RT"))?;
    io_result?;
    // commands that arrived during the shutdown (after the RT thread's last cycle): an e-stop
    // or a stop is kept in the last state; a state-file fault means the exit is not clean
    let late = shared.commands.take();
    rt::apply_commands(late & !handoff::CommandFlags::ENABLE, &shared);
    if late & handoff::CommandFlags::STATE_FILE != 0 {
        return Err(DaemonError::Config(
            "the state file could not be written during the run; the next start comes up in fault"
                .into(),
        ));
    }
    // the robot is in its safe state and both threads ended as asked: only now is the exit
    // clean (a panic or an error above leaves the mark of the start, `clean_shutdown = false`)
    if let Some(writer) = state.and_then(Arc::into_inner) {
        if writer.take_failed() {
            return Err(DaemonError::Config(
                "a write of the state file failed; the next start comes up in fault".into(),
            ));
        }
        let mut last = shared.latched();
        if last.mode == shm_schema::Mode::Running {
            last.mode = shm_schema::Mode::Idle;
        }
        writer.finish(state_file::StateRecord::new(&config.robot, &last, true))?;
    }
    Ok(())
}

/// The report of `rt-daemon latency`.
#[derive(Debug, Clone, PartialEq)]
pub struct LatencyReport {
    /// Cycles run.
    pub cycles: u64,
    /// Loop statistics.
    pub stats: shm_schema::LoopStats,
    /// Allocations made by the RT thread inside its loop.
    pub allocations_in_loop: u64,
    /// Minor page faults of the RT thread after its warm-up.
    pub minor_faults_in_loop: u64,
    /// SCHED_FIFO was in force.
    pub fifo: bool,
    /// The wake-up latency histogram (the RT thread's shared statistics).
    pub histogram: Vec<(u32, u32)>,
    /// Setup warnings.
    pub warnings: Vec<String>,
}

/// Runs the RT loop in realtime mode on the simulated robot for `duration_s`, with rollouts
/// of the initial jump policy posted back to back (so every cycle does real work), no IPC.
pub fn latency(
    model: Model,
    config: &DaemonConfig,
    duration_s: f64,
) -> Result<LatencyReport, DaemonError> {
    let shared = Arc::new(Shared::new(shm_schema::MAX_TRACE_SAMPLES));
    let mut warnings: Vec<String> = lock_memory(config.rt.lock_memory).into_iter().collect();
    let _pm_qos = rtsys::hold_cpu_dma_latency_zero()
        .map_err(|e| warnings.push(e.to_string()))
        .ok();
    let options = SimOptions::for_model(&model);
    let backend = SimBackend::new(Simulator::new(model, options, Default::default()));
    let robot = config.robot_params();
    let motion = config.motion_config();
    let rt_cfg = config.rt;
    let cycles = (duration_s * 1e3).round() as u64;
    let allocations_before = alloc_count::watched_allocations();
    let rt_shared = Arc::clone(&shared);
    let rt = std::thread::Builder::new()
        .name("rt".into())
        .stack_size(RT_STACK)
        .spawn(move || {
            let setup = setup_rt_thread(&rt_cfg);
            let mut exec = Executor::new(backend, robot, 10_000).with_motion(motion);
            rt::rt_loop(
                &mut exec,
                &rt_shared,
                Clock::Realtime,
                LoopLimits {
                    max_cycles: Some(cycles),
                    warmup_cycles: 1000,
                },
            );
            setup
        })
        .map_err(|e| DaemonError::Thread("RT", e))?;
    // the feeder: keep a jump request waiting, and drain finished traces
    let request = shm_schema::RolloutRequest::new(
        shm_schema::Task::VerticalJump,
        1,
        &controller_core::jump::INITIAL_JUMP_THETA,
    )
    .validate()
    .expect("the initial policy is a valid request");
    while !rt.is_finished() {
        if !shared.mailbox.is_full() {
            shared.mailbox.post(&request);
        }
        drop(shared.trace.begin_read());
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    let setup = rt.join().map_err(|_| DaemonError::Panicked("RT"))?;
    warnings.extend(setup.warnings);
    Ok(LatencyReport {
        cycles: shared.stats.cycles(),
        stats: shared.stats.summary(),
        allocations_in_loop: alloc_count::watched_allocations() - allocations_before,
        minor_faults_in_loop: shared.steady_minor_faults.load(Ordering::Relaxed),
        fifo: setup.fifo,
        histogram: shared.stats.latency_histogram(),
        warnings,
    })
}
