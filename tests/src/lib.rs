//! End-to-end tests across processes live in `tests/tests/`; this library only holds what they
//! share: finding the workspace's binaries, and daemons that are always stopped (SIGKILL on
//! drop, so that a failing test leaves nothing running).
//!
//! The tests run the debug binaries of `rt-daemon`, `learner` and `leg-emulator` (crate
//! `emulator`; the guest tests); `scripts/test` builds them first ([`BUILD_BINARIES`]).
#![warn(missing_docs)]

use learner::client::DaemonClient;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::Duration;

/// The workspace root.
pub fn workspace_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The command that builds every binary these tests run.
pub const BUILD_BINARIES: &str = "cargo build -p rt-daemon -p learner -p emulator";

/// A workspace binary (`target/debug/NAME`, or under `$CARGO_TARGET_DIR`).
pub fn bin(name: &str) -> PathBuf {
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| workspace_root().join("target"));
    let p = target.join("debug").join(name);
    assert!(
        p.is_file(),
        "{} is missing: build it first ({BUILD_BINARIES})",
        p.display()
    );
    p
}

/// A robot name no other test uses (services are per robot name).
pub fn unique_robot(tag: &str) -> String {
    static N: AtomicU32 = AtomicU32::new(0);
    format!(
        "t{}-{tag}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    )
}

/// An rt-daemon child process; killed (SIGKILL) when dropped unless stopped before.
pub struct Daemon {
    /// The child.
    pub child: Child,
    /// Its robot name.
    pub robot: String,
}

impl Daemon {
    /// Starts `rt-daemon run --backend sim --clock CLOCK --robot ROBOT` and waits until it
    /// publishes its status.
    pub fn start(robot: &str, clock: &str) -> Daemon {
        Self::start_with(robot, clock, &[])
    }

    /// As [`Daemon::start`], with more arguments to `rt-daemon run` (e.g. `--state-dir DIR`).
    pub fn start_with(robot: &str, clock: &str, extra: &[&str]) -> Daemon {
        let child = Command::new(bin("rt-daemon"))
            .args([
                "run",
                "--backend",
                "sim",
                "--clock",
                clock,
                "--robot",
                robot,
            ])
            .args(extra)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("rt-daemon starts");
        let d = Daemon {
            child,
            robot: robot.into(),
        };
        let mut c = DaemonClient::connect(robot).expect("iceoryx2 services");
        c.wait_for_daemon(Duration::from_secs(20))
            .expect("the daemon publishes its status");
        d
    }

    /// A client for this daemon's robot.
    pub fn client(&self) -> DaemonClient {
        let mut c = DaemonClient::connect(&self.robot).expect("iceoryx2 services");
        c.wait_for_daemon(Duration::from_secs(5))
            .expect("the daemon answers");
        c
    }

    /// SIGKILL, and reap.
    pub fn kill(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }

    /// SIGTERM; the exit status after at most `grace`.
    pub fn terminate(&mut self, grace: Duration) -> Option<std::process::ExitStatus> {
        terminate(&mut self.child, grace)
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        self.kill();
    }
}

/// A state directory whose state file says the last run of `robot` shut down cleanly while
/// idle: a daemon started with it comes up idle, as after a clean restart (the CAN backend
/// needs a state directory; a first start would come up stopped until `ctl enable`; a CAN
/// daemon comes up idle only with `[can] enable_at_start = true`, as
/// [`guest_can_config_with`] writes it). With a calibration of zero offsets, which is right
/// for the emulator (its encoders read absolute angles) and trusted once its drives show they
/// kept power: start it with `--kept-power` ([`start_emulator`]'s `extra`).
pub fn idle_state_dir(robot: &str) -> tempfile::TempDir {
    let dir = tempfile::tempdir().expect("a state directory");
    std::fs::write(
        dir.path().join(format!("{robot}.calibration.toml")),
        format!(
            "format = \"rt-daemon-calibration\"\nversion = 1\nrobot = \"{robot}\"\n\
             method = \"reference-pose\"\nreference_rad = [0.0, -0.05]\n\
             offsets_rad = [0.0, 0.0, 0.0, 0.0]\ndrives = [0, 0, 0, 0, 0, 0, 0, 0]\n\
             taken_unix_ms = 0\ntaken_utc = \"1970-01-01T00:00:00Z\"\n"
        ),
    )
    .expect("the calibration file is written");
    std::fs::write(
        dir.path().join(format!("{robot}.state.toml")),
        format!(
            "format = \"rt-daemon-state\"\nversion = 1\nrobot = \"{robot}\"\nclean_shutdown = true\n\
             mode = \"idle\"\nreason = 0\nreason_text = \"none\"\nfaults = 0\nbackend_fault = 0\n\
             pid = 0\nwritten_unix_ms = 0\n"
        ),
    )
    .expect("the state file is written");
    dir
}

/// Runs `rt-daemon ctl ARGS`; returns (exit code, stdout, stderr).
pub fn ctl(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(bin("rt-daemon"))
        .arg("ctl")
        .args(args)
        .stdin(Stdio::null())
        .output()
        .expect("rt-daemon ctl runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// `rt-daemon ctl --robot ROBOT --json status`, parsed; with its exit code.
pub fn ctl_status(robot: &str) -> (i32, serde_json::Value) {
    let (code, out, err) = ctl(&["--robot", robot, "--json", "status"]);
    let v = serde_json::from_str(out.trim()).unwrap_or_else(|e| {
        panic!("ctl status printed no JSON ({e}): exit {code}, stdout {out:?}, stderr {err:?}")
    });
    (code, v)
}

/// Polls `ctl status` until `ok` holds for its JSON, up to `timeout`; the last status.
pub fn wait_ctl_status(
    robot: &str,
    timeout: Duration,
    ok: impl Fn(&serde_json::Value) -> bool,
) -> serde_json::Value {
    let start = std::time::Instant::now();
    loop {
        let (_, v) = ctl_status(robot);
        if ok(&v) {
            return v;
        }
        assert!(
            start.elapsed() < timeout,
            "no status as wanted within {timeout:?}; the last: {v}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Runs `learner ARGS`; returns (success, stdout, stderr).
pub fn learner(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(bin("learner"))
        .args(args)
        .stdin(Stdio::null())
        .output()
        .expect("the learner runs");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// A numeric CSV file with a header (a learner's traces and learning curves), by column.
pub struct Csv {
    /// Column names.
    pub header: Vec<String>,
    /// Rows of numbers, each as long as the header.
    pub rows: Vec<Vec<f64>>,
}

impl Csv {
    /// Reads `path`; panics (failing the test) on a missing file, a row of another width or a
    /// cell that is not a number.
    pub fn load(path: &Path) -> Csv {
        let text =
            std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let mut lines = text.lines();
        let header: Vec<String> = lines
            .next()
            .unwrap_or_else(|| panic!("{}: no header", path.display()))
            .split(',')
            .map(String::from)
            .collect();
        let rows = lines
            .enumerate()
            .map(|(i, l)| {
                let row: Vec<f64> = l
                    .split(',')
                    .map(|v| {
                        v.parse()
                            .unwrap_or_else(|e| panic!("{}:{}: `{v}`: {e}", path.display(), i + 2))
                    })
                    .collect();
                assert_eq!(row.len(), header.len(), "{}:{}", path.display(), i + 2);
                row
            })
            .collect();
        Csv { header, rows }
    }

    /// The index of column `name`; panics if there is none.
    pub fn index(&self, name: &str) -> usize {
        self.header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("no column `{name}` in {:?}", self.header))
    }

    /// Column `name`.
    pub fn col(&self, name: &str) -> Vec<f64> {
        let i = self.index(name);
        self.rows.iter().map(|r| r[i]).collect()
    }
}

/// A child process whose stderr goes to a log file (a pipe nobody reads could fill and block
/// it), killed (SIGKILL) when dropped; its log is removed with it.
pub struct LoggedChild {
    /// The child.
    pub child: Child,
    log: PathBuf,
    what: String,
}

impl LoggedChild {
    /// Starts the workspace binary `program` with `args`; `what` names it in messages.
    pub fn start(program: &str, what: &str, args: &[&str]) -> LoggedChild {
        Self::start_under(&[], program, what, args)
    }

    /// As [`LoggedChild::start`], run by the command `wrapper` (e.g. `chrt -f 85`, which
    /// execs the program: the child is still the program's process). Empty: none.
    pub fn start_under(wrapper: &[&str], program: &str, what: &str, args: &[&str]) -> LoggedChild {
        let log = std::env::temp_dir().join(format!(
            "test-{what}-{}-{}.log",
            std::process::id(),
            unique_robot("log")
        ));
        let err = std::fs::File::create_new(&log).expect("a new log file");
        let mut command = match wrapper.split_first() {
            Some((first, rest)) => {
                let mut c = Command::new(first);
                c.args(rest).arg(bin(program));
                c
            }
            None => Command::new(bin(program)),
        };
        let child = command
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(err)
            .spawn()
            .unwrap_or_else(|e| panic!("{what} starts: {e}"));
        LoggedChild {
            child,
            log,
            what: what.into(),
        }
    }

    /// What it wrote to stderr so far.
    pub fn text(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// The log under a heading, for assertion messages.
    pub fn log(&self) -> String {
        format!("--- {} ---\n{}", self.what, self.text())
    }

    /// Whether it has exited.
    pub fn exited(&mut self) -> bool {
        matches!(self.child.try_wait(), Ok(Some(_)))
    }

    /// SIGTERM (a clean shutdown); the exit status after at most `grace`.
    pub fn terminate(&mut self, grace: Duration) -> Option<std::process::ExitStatus> {
        terminate(&mut self.child, grace)
    }

    /// Waits up to `timeout` until the log has a line past its first `from` bytes that
    /// satisfies `line`; true if it came.
    pub fn wait_line(&self, from: usize, timeout: Duration, line: impl Fn(&str) -> bool) -> bool {
        let start = std::time::Instant::now();
        loop {
            if self
                .text()
                .get(from..)
                .is_some_and(|t| t.lines().any(&line))
            {
                return true;
            }
            if start.elapsed() > timeout {
                return false;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

/// SIGTERM to `child`; its exit status after at most `grace`.
fn terminate(child: &mut std::process::Child, grace: Duration) -> Option<std::process::ExitStatus> {
    // SAFETY: signalling our own child.
    unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGTERM) };
    let start = std::time::Instant::now();
    while start.elapsed() < grace {
        if let Ok(Some(s)) = child.try_wait() {
            return Some(s);
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    None
}

impl Drop for LoggedChild {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
        let _ = std::fs::remove_file(&self.log);
    }
}

/// The vcan interface of the guest tests (`$VCAN_IFACE`, default `vcan0`).
pub fn vcan_iface() -> String {
    std::env::var("VCAN_IFACE").unwrap_or_else(|_| "vcan0".into())
}

/// The daemon's `[can]` section for the QEMU guest. Under TCG the RT loop manages a few
/// hundred cycles per second and the emulator's TPDOs come in bursts with gaps of 20–200 ms
/// (measured with a python-can sniffer in the guest): a TPDO tolerance of even 30 cycles gave
/// random "TPDO missing" faults. So in the guest a heartbeat may be missing 1 s and a cyclic
/// TPDO `tpdo_timeout_cycles`, and the drives' consumer time for the master's heartbeat is
/// `drive_consumer_ms` (the robot's 50 ms would quick-stop them in a gap). The robot's
/// defaults are tested to the cycle on the in-memory bus (`emulator/tests/`,
/// `emulator/tests/can_backend_with_emulator.rs`).
pub fn guest_can_config(tpdo_timeout_cycles: u32, drive_consumer_ms: u32) -> String {
    guest_can_config_with(tpdo_timeout_cycles, drive_consumer_ms, 1000)
}

/// As [`guest_can_config`], with the master's heartbeat consumer time `heartbeat_timeout_ms`.
///
/// With `enable_at_start = true`: the tests that start on [`idle_state_dir`] want the drives
/// enabled at once, as after a clean restart before the robot's default held them until
/// `ctl enable` (issue 22); `vcan_operator` tests the default.
pub fn guest_can_config_with(
    tpdo_timeout_cycles: u32,
    drive_consumer_ms: u32,
    heartbeat_timeout_ms: u32,
) -> String {
    format!(
        "[can]\ntpdo_timeout_cycles = {tpdo_timeout_cycles}\nheartbeat_timeout_ms = {heartbeat_timeout_ms}\nboot_timeout_ms = 30000\nsdo_timeout_ms = 2000\ndrive_consumer_ms = {drive_consumer_ms}\nenable_at_start = true\n"
    )
}

/// `leg-emulator` on the guest's vcan interface with its SYNC watchdog at
/// `sync_timeout_ms` (0: off) and `extra` arguments; waits 300 ms for its nodes' power-on
/// boot-ups to be on the bus.
///
/// In the guest of `scripts/vm-can-test` (`VM_CAN_TEST` set, run as root) the emulator runs
/// SCHED_FIFO 85, above the daemon's threads (RT 80, I/O 50): it stands for the drives, which
/// are hardware of their own and answer every SYNC within the cycle. At normal priority it
/// shared the guest's two TCG vCPUs with the daemon's RT and I/O threads and the learner: in
/// `vcan_frame_loss` (2026-12-15) the readings then stayed unchanged for up to 170 cycles in a
/// row and the jump heights ranged from 0 to 0.13 m; at FIFO 85, for at most 8 cycles, and
/// 0.029–0.033 m (22 rollouts in 2 runs).
pub fn start_emulator(sync_timeout_ms: u32, extra: &[&str]) -> LoggedChild {
    let iface = vcan_iface();
    let timeout = sync_timeout_ms.to_string();
    let mut args = vec!["--can-iface", &iface, "--sync-timeout-ms", &timeout];
    args.extend_from_slice(extra);
    let wrapper: &[&str] = if std::env::var_os("VM_CAN_TEST").is_some() {
        &["chrt", "-f", "85"]
    } else {
        &[]
    };
    let mut emulator = LoggedChild::start_under(wrapper, "leg-emulator", "emulator", &args);
    std::thread::sleep(Duration::from_millis(300));
    assert!(
        !emulator.exited(),
        "the emulator exited at once (under {wrapper:?})\n{}",
        emulator.log()
    );
    emulator
}

/// `rt-daemon run --backend can` for `robot` on the guest's vcan interface, with the config
/// file `config` and the state directory `state`; `what` names it in messages.
pub fn start_can_daemon(
    what: &str,
    robot: &str,
    config: &std::path::Path,
    state: &std::path::Path,
) -> LoggedChild {
    let iface = vcan_iface();
    LoggedChild::start(
        "rt-daemon",
        what,
        &[
            "run",
            "--backend",
            "can",
            "--can-iface",
            &iface,
            "--robot",
            robot,
            "--config",
            config.to_str().expect("UTF-8"),
            "--state-dir",
            state.to_str().expect("UTF-8"),
        ],
    )
}
