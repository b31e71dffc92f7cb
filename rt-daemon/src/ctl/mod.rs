//! `rt-daemon ctl`: the operator command on the robot PC — watch a running daemon, and send it
//! stop, e-stop, reset and enable, and move the leg slowly (hold, stand, lower, jog) or let it
//! go (disable).
//!
//! It is a subcommand of the daemon's own binary rather than a program of its own: it speaks
//! exactly the daemon's schema (a mismatch cannot be installed), ships in the robot package
//! with it, and reads the same config file for the robot name. It opens only the status and
//! the operator's own services, and only ones that exist (it never creates a robot's services, so "not running" is told apart from "not
//! answering"), and it sends on the `operator` service, which never leaves the host (the
//! remote-learner link carries only `command`: stop and e-stop) and has slots of its own, so
//! that clients holding every client slot cannot lock the operator out.
//!
//! Exit codes: 0 ok; 1 the daemon reports a fault (or refused the command); 2 no daemon
//! (not running, or not reachable as this user — iceoryx2 makes its resources accessible to
//! their owner only, so run it as the daemon's user).

pub mod report;

use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use report::Report;
use shm_schema::ipc::{IpcError, OpenExistingError, OperatorServices, ipc_err};
use shm_schema::{Command, CommandKind, Mode, ModeReason, MotionKind, Status};
use std::io::IsTerminal;
use std::time::{Duration, Instant};

/// How a `ctl` call ended (the process's exit code).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// 0: done, nothing faulted.
    Ok = 0,
    /// 1: the daemon reports a fault, or did not do what was asked.
    Fault = 1,
    /// 2: no daemon answers.
    NoDaemon = 2,
}

/// Why no daemon answers.
#[derive(Debug, thiserror::Error)]
pub enum NoDaemon {
    /// iceoryx2's files belong to another user.
    #[error(
        "robot `{robot}` is not reachable as this user: iceoryx2's resources in {root} belong to uid {owner} and are accessible to their owner only; run this as that user (e.g. `sudo -u rtdaemon rt-daemon ctl …`)"
    )]
    OtherUser {
        /// The robot.
        robot: String,
        /// iceoryx2's root directory.
        root: String,
        /// Its owner.
        owner: u32,
    },
    /// The robot's services do not exist, or no live daemon holds them.
    #[error("no daemon for robot `{robot}`: not running ({detail})")]
    NotRunning {
        /// The robot.
        robot: String,
        /// What was found.
        detail: String,
    },
    /// It exists but published no status in time.
    #[error("the daemon for robot `{robot}` does not answer (no status within {waited:?})")]
    Silent {
        /// The robot.
        robot: String,
        /// How long we waited.
        waited: Duration,
    },
    /// Anything else iceoryx2 refused.
    #[error("robot `{robot}`: iceoryx2")]
    Ipc {
        /// The robot.
        robot: String,
        /// iceoryx2's error.
        #[source]
        source: IpcError,
    },
}

/// A connection to a running daemon's status and operator services.
pub struct Operator {
    robot: String,
    _node: Node<ipc::Service>,
    _services: OperatorServices,
    status: Subscriber<ipc::Service, Status, ()>,
    commands: Publisher<ipc::Service, Command, ()>,
    wake: Option<Notifier<ipc::Service>>,
    last: Option<(Status, Instant)>,
    /// How long the connection took: to the ports, then to the first status.
    pub timing: Timing,
}

/// Where a connection's time went (`ctl --timing` prints it), ms.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Timing {
    /// Node, services and ports.
    pub ports_ms: f64,
    /// From the ports to the first status (the daemon's answer).
    pub status_ms: f64,
}

/// Whether iceoryx2's root directory belongs to another user (then nothing of it opens).
fn other_users_root(robot: &str) -> Option<NoDaemon> {
    use std::os::unix::fs::MetadataExt;
    let root = shm_schema::ipc::root_path();
    let meta = std::fs::metadata(&root).ok()?;
    // SAFETY: geteuid has no preconditions.
    let me = unsafe { libc::geteuid() };
    (me != 0 && meta.uid() != me).then(|| NoDaemon::OtherUser {
        robot: robot.into(),
        root: root.display().to_string(),
        owner: meta.uid(),
    })
}

impl Operator {
    /// Connects to the daemon of `robot` and waits up to `timeout` for its status.
    pub fn connect(robot: &str, timeout: Duration) -> Result<Self, NoDaemon> {
        let start = Instant::now();
        let ipc = |source: IpcError| match other_users_root(robot) {
            Some(e) => e,
            None => NoDaemon::Ipc {
                robot: robot.into(),
                source,
            },
        };
        // (stale nodes are the daemon's and the learners' to clean up: a dead daemon's services
        // are told apart by `daemon_alive` below)
        let node = shm_schema::ipc::node(&format!("rt-daemon-ctl-{robot}-{}", std::process::id()))
            .map_err(ipc)?;
        let services = match OperatorServices::open_existing(&node, robot) {
            Ok(s) => s,
            Err(OpenExistingError::NotFound) => {
                return Err(NoDaemon::NotRunning {
                    robot: robot.into(),
                    detail: "its services do not exist".into(),
                });
            }
            Err(OpenExistingError::Ipc(e)) => return Err(ipc(e)),
        };
        if shm_schema::ipc::daemon_alive(robot) == Some(false) {
            return Err(NoDaemon::NotRunning {
                robot: robot.into(),
                detail: "no live process holds its daemon node".into(),
            });
        }
        let status = services
            .status
            .subscriber_builder()
            .create()
            .map_err(ipc_err("status subscriber"))
            .map_err(ipc)?;
        let commands = services
            .operator
            .publisher_builder()
            .create()
            .map_err(ipc_err(
                "operator publisher (is another `rt-daemon ctl` holding both operator slots?)",
            ))
            .map_err(ipc)?;
        // without a wake-up the daemon still reads the command within its 10 ms poll
        let wake = services.operator_wake.notifier_builder().create().ok();
        // wakes the I/O thread, which hands a new subscriber the last status at once
        if let Some(w) = &wake {
            let _ = w.notify();
        }
        let mut op = Self {
            robot: robot.into(),
            _node: node,
            _services: services,
            status,
            commands,
            wake,
            last: None,
            timing: Timing::default(),
        };
        let ports = Instant::now();
        op.timing.ports_ms = (ports - start).as_secs_f64() * 1e3;
        op.wait_status(timeout, |_| true)?;
        op.timing.status_ms = ports.elapsed().as_secs_f64() * 1e3;
        Ok(op)
    }

    /// The robot.
    pub fn robot(&self) -> &str {
        &self.robot
    }

    fn poll(&mut self) -> Result<(), NoDaemon> {
        loop {
            match self.status.receive() {
                Ok(Some(s)) => {
                    let st = *s.payload();
                    drop(s);
                    if st.validate().is_ok() {
                        self.last = Some((st, Instant::now()));
                    }
                }
                Ok(None) => return Ok(()),
                Err(e) => {
                    return Err(NoDaemon::Ipc {
                        robot: self.robot.clone(),
                        source: ipc_err("receive a status")(e),
                    });
                }
            }
        }
    }

    /// The newest status and when it arrived.
    pub fn last(&self) -> Option<(Status, Instant)> {
        self.last
    }

    /// Waits up to `timeout` for a status (received after this call began, or the one the
    /// service's history held at connection) that satisfies `ok`.
    pub fn wait_status(
        &mut self,
        timeout: Duration,
        ok: impl Fn(&Status) -> bool,
    ) -> Result<Status, NoDaemon> {
        let start = Instant::now();
        loop {
            self.poll()?;
            if let Some((s, _)) = self.last
                && ok(&s)
            {
                return Ok(s);
            }
            if start.elapsed() >= timeout {
                return match self.last {
                    Some((s, _)) => Ok(s),
                    None => Err(NoDaemon::Silent {
                        robot: self.robot.clone(),
                        waited: timeout,
                    }),
                };
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    /// Sends `kind` on the operator service and waits up to `timeout` for the status that
    /// shows the RT thread applied it; returns that status and whether it did what was asked.
    pub fn command(
        &mut self,
        kind: CommandKind,
        timeout: Duration,
    ) -> Result<(Status, bool), NoDaemon> {
        self.send(Command::new(kind, crate::daemon::rtsys::now_ns()), timeout)
    }

    /// Sends `c` (any kind, a jog with its arguments) as [`Operator::command`] does.
    pub fn send(&mut self, mut c: Command, timeout: Duration) -> Result<(Status, bool), NoDaemon> {
        let kind = CommandKind::from_code(c.kind).unwrap_or(CommandKind::Stop);
        if c.sent_ns == 0 {
            c.sent_ns = crate::daemon::rtsys::now_ns();
        }
        self.poll()?;
        let before = self.last.map_or(0, |(s, _)| s.commands.applied);
        let before_seq = self.last.map_or(0, |(s, _)| s.calibration_seq);
        self.commands
            .send_copy(c)
            .map_err(ipc_err("send the command"))
            .map_err(|source| NoDaemon::Ipc {
                robot: self.robot.clone(),
                source,
            })?;
        if let Some(w) = &self.wake {
            let _ = w.notify();
        }
        if kind == CommandKind::Calibrate {
            // taken (a new calibration) or refused (the reason in the status)
            let taken = |s: &Status| s.calibration_seq != before_seq;
            let s = self.wait_status(timeout, |s| {
                s.commands.applied > before && (taken(s) || s.calibration_refusal != 0)
            })?;
            return Ok((s, taken(&s)));
        }
        let done = |s: &Status| done(kind, s);
        let s = self.wait_status(timeout, |s| s.commands.applied > before && done(s))?;
        Ok((s, s.commands.applied > before && done(&s)))
    }
}

/// Whether `s` shows `kind` done.
pub fn done(kind: CommandKind, s: &Status) -> bool {
    let mode = Mode::from_code(s.mode);
    match kind {
        CommandKind::Stop => matches!(mode, Some(Mode::Stopped | Mode::Fault)),
        CommandKind::EStop => s.faults & crate::daemon::daemon_faults::ESTOP != 0,
        CommandKind::Reset => s.faults == 0 && s.backend_fault == 0 && mode != Some(Mode::Fault),
        // and the drives followed (on CAN: every drive walked to operation enabled)
        CommandKind::Enable => {
            matches!(mode, Some(Mode::Idle | Mode::Running)) && s.drives_enabled != 0
        }
        CommandKind::Disable => {
            mode == Some(Mode::Stopped)
                && s.mode_reason() == ModeReason::Disabled
                && s.drives_enabled == 0
        }
        CommandKind::Calibrate => {
            shm_schema::CalibrationState::from_code(s.calibration)
                == Some(shm_schema::CalibrationState::Calibrated)
        }
        // accepted, and the drives follow (the motion's end is waited for apart)
        CommandKind::Hold | CommandKind::Stand | CommandKind::Lower | CommandKind::Jog => {
            let want = match kind {
                CommandKind::Hold => MotionKind::Hold,
                CommandKind::Stand => MotionKind::Stand,
                CommandKind::Lower => MotionKind::Lower,
                _ => MotionKind::Jog,
            };
            mode == Some(Mode::Stopped)
                && matches!(s.mode_reason(), ModeReason::Holding | ModeReason::Moving)
                && s.drives_enabled != 0
                && MotionKind::from_code(s.motion) == Some(want)
        }
    }
}

/// Follows a stand, lower or jog until it arrives, leaves `Moving`, or `wait` passes, with a
/// line on stderr about every half second (where the joints are and where they go).
fn follow_motion(op: &mut Operator, wait: Duration) -> Result<Status, NoDaemon> {
    let start = Instant::now();
    let mut last_line = Instant::now();
    loop {
        let s = op.wait_status(Duration::from_millis(100), |s| {
            s.motion_arrived != 0 || s.mode_reason() != ModeReason::Moving
        })?;
        let over = s.motion_arrived != 0 || s.mode_reason() != ModeReason::Moving;
        if over || start.elapsed() >= wait {
            return Ok(s);
        }
        if last_line.elapsed() >= Duration::from_millis(500) {
            last_line = Instant::now();
            eprintln!(
                "rt-daemon ctl: moving: hip {:+.3} → {:+.3} rad, knee {:+.3} → {:+.3} rad, base z {:.3} m",
                s.joint_rad[0],
                s.motion_target_rad[0],
                s.joint_rad[1],
                s.motion_target_rad[1],
                s.base_m[1]
            );
        }
    }
}

/// An error and its sources, `: `-separated (iceoryx2's errors travel as sources).
fn chain(e: &dyn std::error::Error) -> String {
    let mut text = e.to_string();
    let mut source = e.source();
    while let Some(s) = source {
        text.push_str(": ");
        text.push_str(&s.to_string());
        source = s.source();
    }
    text
}

/// Connects, saying why not; with `timing`, says where the time went.
fn connect(robot: &str, timeout: Duration, timing: bool) -> Option<Operator> {
    match Operator::connect(robot, timeout) {
        Ok(op) => {
            if timing {
                eprintln!(
                    "rt-daemon ctl: timing: ports {:.2} ms, then the daemon's status {:.2} ms",
                    op.timing.ports_ms, op.timing.status_ms
                );
            }
            Some(op)
        }
        Err(e) => {
            eprintln!("rt-daemon ctl: {}", chain(&e));
            None
        }
    }
}

/// How `status` prints.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    /// For people.
    Text,
    /// One JSON object (a line each with `--watch`).
    Json,
}

/// `ctl status`: one report, or (`watch`) one every `interval` until SIGINT/SIGTERM, redrawn
/// in place on a terminal and as plain lines otherwise.
pub fn status(
    robot: &str,
    format: Format,
    watch: Option<Duration>,
    timeout: Duration,
    timing: bool,
) -> Outcome {
    let mut op = match connect(robot, timeout, timing) {
        Some(op) => op,
        None => return Outcome::NoDaemon,
    };
    let Some(interval) = watch else {
        let Some((s, _)) = op.last() else {
            return Outcome::NoDaemon;
        };
        let r = Report::new(robot, &s);
        match format {
            Format::Json => println!("{}", r.json()),
            Format::Text => print!("{}", r.text()),
        }
        return if r.faulted {
            Outcome::Fault
        } else {
            Outcome::Ok
        };
    };
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        let _ = signal_hook::flag::register(sig, std::sync::Arc::clone(&stop));
    }
    let terminal = std::io::stdout().is_terminal() && format == Format::Text;
    let mut outcome = Outcome::Ok;
    while !stop.load(std::sync::atomic::Ordering::Relaxed) {
        if let Err(e) = op.poll() {
            eprintln!("rt-daemon ctl: {}", chain(&e));
            return Outcome::NoDaemon;
        }
        let Some((s, at)) = op.last() else {
            return Outcome::NoDaemon;
        };
        let r = Report::new(robot, &s);
        outcome = if r.faulted {
            Outcome::Fault
        } else {
            Outcome::Ok
        };
        let silent = at.elapsed();
        let stale = (silent > Duration::from_secs(1)).then(|| {
            format!(
                "the daemon does not answer: no status for {:.1} s",
                silent.as_secs_f64()
            )
        });
        match (format, terminal) {
            (Format::Json, _) => println!("{}", r.json()),
            (Format::Text, true) => {
                // home, clear: redrawn in place
                print!("\x1b[H\x1b[2J{}", r.text());
                if let Some(w) = &stale {
                    println!("  !!        {w}");
                }
            }
            (Format::Text, false) => match &stale {
                Some(w) => println!("{}: {w}", robot),
                None => println!("{}", r.line()),
            },
        }
        use std::io::Write;
        let _ = std::io::stdout().flush();
        let until = Instant::now() + interval;
        while Instant::now() < until && !stop.load(std::sync::atomic::Ordering::Relaxed) {
            std::thread::sleep(Duration::from_millis(20).min(interval));
        }
    }
    outcome
}

/// `ctl stop|estop|reset|enable|hold|disable|stand|lower|jog`: sends it, waits for the daemon
/// to show it applied (a stand, lower or jog: then for the motion to arrive, within `motion_wait`,
/// saying on stderr where the leg is), prints the resulting status.
pub fn command(
    robot: &str,
    c: Command,
    format: Format,
    timeout: Duration,
    motion_wait: Duration,
    timing: bool,
) -> Outcome {
    let kind = CommandKind::from_code(c.kind).unwrap_or(CommandKind::Stop);
    let mut op = match connect(robot, timeout, timing) {
        Some(op) => op,
        None => return Outcome::NoDaemon,
    };
    if kind == CommandKind::Disable {
        eprintln!(
            "rt-daemon ctl: disable: the drives ramp to zero and let go: the leg is no longer held and drops onto its stand"
        );
    }
    let (mut s, done) = match op.send(c, timeout) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("rt-daemon ctl: {}", chain(&e));
            return Outcome::NoDaemon;
        }
    };
    if done
        && matches!(
            kind,
            CommandKind::Stand | CommandKind::Lower | CommandKind::Jog
        )
    {
        match follow_motion(&mut op, motion_wait) {
            Ok(last) => s = last,
            Err(e) => {
                eprintln!("rt-daemon ctl: {}", chain(&e));
                return Outcome::NoDaemon;
            }
        }
    }
    let r = Report::new(robot, &s);
    match format {
        Format::Json => println!("{}", r.json()),
        Format::Text => print!("{}", r.text()),
    }
    // arrived: the daemon said so (the mode's reason went from moving to holding); the leg may
    // have moved within its hold since
    if done
        && matches!(
            kind,
            CommandKind::Stand | CommandKind::Lower | CommandKind::Jog
        )
        && s.mode_reason() != ModeReason::Holding
    {
        eprintln!(
            "rt-daemon ctl: {} not done: {}",
            kind.name(),
            if s.mode_reason() == ModeReason::Moving {
                format!(
                    "still moving after {motion_wait:?} (the leg is held as it goes; `ctl hold` stops it where it is)"
                )
            } else {
                format!(
                    "ended {}: {}",
                    Mode::from_code(s.mode).map_or("?", Mode::name),
                    s.mode_reason().text()
                )
            }
        );
        return Outcome::Fault;
    }
    if !done {
        let why = match kind {
            CommandKind::Enable if !r.faults.is_empty() || r.backend_fault.is_some() => {
                "faults are latched: reset first".to_string()
            }
            CommandKind::Enable if r.mode == "fault" => {
                "the daemon is in fault: reset first".into()
            }
            CommandKind::Reset if r.faulted => {
                "a fault is latched again (it came back at once: check the robot)".into()
            }
            CommandKind::Calibrate => {
                crate::daemon::calibration::Refusal::from_code(s.calibration_refusal).map_or_else(
                    || format!("the daemon did not confirm it within {timeout:?}"),
                    |r| r.text().to_string(),
                )
            }
            k if k.moves() && r.faulted => "faults are latched: reset first".into(),
            k if k.moves() && !r.calibration_usable => {
                format!("the joints are {}", r.calibration)
            }
            k if k.moves() && r.mode == "running" => {
                "a rollout runs (a motion never interrupts one): stop first".into()
            }
            _ => format!("the daemon did not confirm it within {timeout:?}"),
        };
        eprintln!("rt-daemon ctl: {} not done: {why}", kind.name());
        return Outcome::Fault;
    }
    eprintln!("rt-daemon ctl: {} done", kind.name());
    // an e-stop that latched is what was asked for; any other latched fault is reported
    if kind == CommandKind::EStop || !r.faulted {
        Outcome::Ok
    } else {
        Outcome::Fault
    }
}
