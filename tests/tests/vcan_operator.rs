//! The operator's stop and e-stop reaching the drives on real SocketCAN (`$VCAN_IFACE` in the
//! QEMU guest of `scripts/vm-can-test`): `leg-emulator` plays the robot and logs each
//! drive's CiA 402 state; a CAN daemon with a fresh state directory comes up stopped (first
//! start), its drives booted to switched on and no further; `ctl enable` walks them to
//! operation enabled; `ctl stop` leaves them enabled, holding the leg, and `ctl disable` ramps
//! and disables them (switched on); `ctl estop` quick-stops them (the EPOS2s then in switch on
//! disabled) and latches until `reset` and `enable`; a restart after a clean shutdown in idle
//! comes up with the drives not enabled, awaiting the operator's `enable` (issue 22, "no
//! enabling without an operator"); the joints need a calibration before a rollout or a motion,
//! one taken with `ctl calibrate` is kept across a daemon restart while the drives keep power
//! and dropped once they lose it; a jog moves one joint slowly.
//!
//! Ignored on the host (no AF_CAN there); the harness runs it with `--ignored`. Timing in the
//! guest is TCG's: the cycle-exact behaviour is tested on the in-memory bus
//! (`emulator/tests/master_drive_requests.rs`).

use std::time::Duration;
use tests::{LoggedChild, ctl, unique_robot};

/// Long enough for anything in the guest.
const GUEST_WAIT: Duration = Duration::from_secs(60);

struct Robot {
    name: String,
    emulator: LoggedChild,
    daemon: LoggedChild,
    state: tempfile::TempDir,
    config: tempfile::NamedTempFile,
}

impl Robot {
    /// The emulator (drives just powered on) and a CAN daemon at its first start.
    fn start(tag: &str) -> Robot {
        Self::start_with(tag, &[], false)
    }

    /// The emulator with `extra` arguments and a CAN daemon on a fresh state directory (its
    /// first start), or (`idle`) on one of a clean idle shutdown with a calibration.
    fn start_with(tag: &str, extra: &[&str], idle: bool) -> Robot {
        let name = unique_robot(tag);
        let emulator = tests::start_emulator(2000, extra);
        let config = tempfile::NamedTempFile::new().expect("a config file");
        // the robot's default: no start enables the drives by itself
        let text = tests::guest_can_config(5000, 1000)
            .replace("enable_at_start = true", "enable_at_start = false");
        std::fs::write(config.path(), text).expect("written");
        let state = if idle {
            tests::idle_state_dir(&name)
        } else {
            tempfile::tempdir().expect("a state directory")
        };
        let daemon = tests::start_can_daemon("daemon", &name, config.path(), state.path());
        Robot {
            name,
            emulator,
            daemon,
            state,
            config,
        }
    }

    /// `ctl status --json`, parsed.
    fn status(&self) -> serde_json::Value {
        let (_, out, err) = ctl(&[
            "--robot",
            &self.name,
            "--timeout-ms",
            "30000",
            "--json",
            "status",
        ]);
        serde_json::from_str(&out).unwrap_or_else(|e| panic!("{e}: {out}{err}"))
    }

    fn logs(&self) -> String {
        format!("{}\n{}", self.emulator.log(), self.daemon.log())
    }

    /// `ctl CMD` with the guest's patience; its exit code and stderr.
    fn ctl(&self, cmd: &str) -> (i32, String) {
        let (code, _, err) = ctl(&["--robot", &self.name, "--timeout-ms", "30000", cmd]);
        (code, err)
    }

    /// Waits until the emulator logged both drives entering `state` after byte `from`.
    fn both_drives(&self, from: usize, state: &str) {
        for node in [1, 2] {
            let want = format!("node {node}: CiA 402 {state}");
            assert!(
                self.emulator
                    .wait_line(from, GUEST_WAIT, |l| l.ends_with(&want)),
                "no `{want}`\n{}",
                self.logs()
            );
        }
    }

    /// The first start: the drives booted to switched on, not enabled; then `enable`.
    fn enable_after_first_start(&self) {
        self.both_drives(0, "SwitchedOn");
        let (code, err) = self.ctl("status");
        assert_eq!(code, 0, "stopped at a first start: {err}\n{}", self.logs());
        assert!(
            !self.emulator.text().contains("CiA 402 OperationEnabled"),
            "enabled before `ctl enable`\n{}",
            self.logs()
        );
        let from = self.emulator.text().len();
        let (code, err) = self.ctl("enable");
        assert_eq!(code, 0, "{err}\n{}", self.logs());
        self.both_drives(from, "OperationEnabled");
    }
}

#[test]
#[ignore = "needs vcan: scripts/vm-can-test"]
fn a_stop_holds_the_drives_enabled_and_disable_lets_go() {
    let r = Robot::start("canstop");
    r.enable_after_first_start();
    let from = r.emulator.text().len();
    let (code, err) = r.ctl("stop");
    assert_eq!(code, 0, "{err}\n{}", r.logs());
    // still enabled, the leg held by the position loop
    let v = r.status();
    assert_eq!(
        (&v["mode"], &v["drives_enabled"], &v["motion"]),
        (&"stopped".into(), &true.into(), &"hold".into()),
        "{v}\n{}",
        r.logs()
    );
    std::thread::sleep(Duration::from_millis(500));
    assert!(
        !r.emulator.text()[from..].contains("CiA 402 SwitchedOn"),
        "a stop disabled the drives\n{}",
        r.logs()
    );
    // the operator's disable lets go: ramped to zero, then disable operation (switched on)
    let (code, err) = r.ctl("disable");
    assert_eq!(code, 0, "{err}\n{}", r.logs());
    r.both_drives(from, "SwitchedOn");
    let from = r.emulator.text().len();
    let (code, err) = r.ctl("enable");
    assert_eq!(code, 0, "{err}\n{}", r.logs());
    r.both_drives(from, "OperationEnabled");
}

#[test]
#[ignore = "needs vcan: scripts/vm-can-test"]
fn the_joints_need_a_calibration_which_lasts_while_the_drives_keep_power() {
    let mut r = Robot::start("cancal");
    r.both_drives(0, "SwitchedOn");
    let v = r.status();
    assert_eq!(v["calibration_usable"], false, "{v}");
    assert!(
        v["calibration"]
            .as_str()
            .is_some_and(|t| t.starts_with("not calibrated")),
        "{v}"
    );
    // no motion and no rollout without it
    let (code, err) = r.ctl("stand");
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("not calibrated"), "{err}");
    let (code, err) = r.ctl("enable");
    assert_eq!(
        code,
        0,
        "enable holds the leg where it is: {err}\n{}",
        r.logs()
    );
    let (ok, out, err) = tests::learner(&["eval", "--task", "vertical-jump", "--robot", &r.name]);
    assert!(!ok, "a rollout ran uncalibrated: {out}");
    assert!(err.contains("not calibrated"), "{err}\n{}", r.logs());
    // calibrated with the drives not enabled: the springs unloaded
    let (code, err) = r.ctl("disable");
    assert_eq!(code, 0, "{err}\n{}", r.logs());
    // (refused while the leg still settles after the disable: asked until it is still)
    let start = std::time::Instant::now();
    loop {
        let (code, err) = r.ctl("calibrate");
        if code == 0 {
            break;
        }
        assert!(err.contains("moves"), "{err}\n{}", r.logs());
        assert!(start.elapsed() < GUEST_WAIT, "{err}\n{}", r.logs());
        std::thread::sleep(Duration::from_millis(500));
    }
    let file = r.state.path().join(format!("{}.calibration.toml", r.name));
    assert!(file.exists(), "no calibration file\n{}", r.logs());
    assert_eq!(r.status()["calibration"], "calibrated");
    // a restart of the daemon on drives that kept power: the stored calibration is trusted
    let status = r.daemon.terminate(GUEST_WAIT).expect("the daemon exits");
    assert!(status.success(), "{status}\n{}", r.logs());
    r.daemon = tests::start_can_daemon("daemon-again", &r.name, r.config.path(), r.state.path());
    assert!(
        r.daemon.wait_line(0, GUEST_WAIT, |l| l
            .contains("the stored calibration is trusted")),
        "{}",
        r.logs()
    );
    assert_eq!(r.status()["calibration"], "calibrated");
    // the drives lose power (a new emulator) while the daemon is down: dropped
    let status = r.daemon.terminate(GUEST_WAIT).expect("the daemon exits");
    assert!(status.success(), "{status}\n{}", r.logs());
    r.emulator
        .terminate(GUEST_WAIT)
        .expect("the emulator exits");
    r.emulator = tests::start_emulator(2000, &[]);
    r.daemon = tests::start_can_daemon("daemon-third", &r.name, r.config.path(), r.state.path());
    assert!(
        r.daemon
            .wait_line(0, GUEST_WAIT, |l| l.contains("calibration dropped")),
        "{}",
        r.logs()
    );
    let v = r.status();
    assert_eq!(v["calibration_usable"], false, "{v}");
    assert!(!file.exists(), "the stale file is moved aside");
}

#[test]
#[ignore = "needs vcan: scripts/vm-can-test"]
fn a_jog_moves_one_joint_slowly_and_holds() {
    // calibrated (zero offsets: the emulator's encoders are absolute) on drives that kept
    // power, after a clean idle shutdown: the drives wait for the operator, and the jog itself
    // brings them up
    let r = Robot::start_with("canjog", &["--kept-power"], true);
    r.both_drives(0, "SwitchedOn");
    let before = r.status();
    assert_eq!(
        before["calibration"],
        "calibrated",
        "{before}\n{}",
        r.logs()
    );
    let q0 = before["joint_rad"].clone();
    let (code, out, err) = ctl(&[
        "--robot",
        &r.name,
        "--timeout-ms",
        "30000",
        "--json",
        "jog",
        "--joint",
        "hip",
        "--velocity",
        "0.2",
        "--for",
        "1",
    ]);
    assert_eq!(code, 0, "{out}{err}\n{}", r.logs());
    let v: serde_json::Value = serde_json::from_str(&out).expect("JSON");
    let moved = |i: usize| {
        v["joint_rad"][i].as_f64().expect("an angle") - q0[i].as_f64().expect("an angle")
    };
    assert!((moved(0) - 0.2).abs() < 0.08, "hip moved {}: {v}", moved(0));
    assert!(moved(1).abs() < 0.1, "knee moved {}: {v}", moved(1));
    assert_eq!(
        (&v["motion"], &v["drives_enabled"]),
        (&"jog".into(), &true.into()),
        "{v}"
    );
}

#[test]
#[ignore = "needs vcan: scripts/vm-can-test"]
fn an_estop_quick_stops_the_drives_and_latches_until_reset_and_enable() {
    let r = Robot::start("canestop");
    r.enable_after_first_start();
    let from = r.emulator.text().len();
    let (code, err) = r.ctl("estop");
    assert_eq!(code, 0, "{err}\n{}", r.logs());
    // the guest's drives are EPOS2s (the default profile): a quick stop brakes, then the drive
    // goes to switch on disabled by itself (canopen/README.md, "The EPOS2")
    r.both_drives(from, "SwitchOnDisabled");
    let (code, _) = r.ctl("status");
    assert_eq!(code, 1, "the e-stop is latched\n{}", r.logs());
    let (code, err) = r.ctl("enable");
    assert_eq!(code, 1, "enable refused while latched: {err}");
    let (code, err) = r.ctl("reset");
    assert_eq!(code, 0, "{err}\n{}", r.logs());
    let from = r.emulator.text().len();
    let (code, err) = r.ctl("enable");
    assert_eq!(code, 0, "{err}\n{}", r.logs());
    r.both_drives(from, "OperationEnabled");
}

#[test]
#[ignore = "needs vcan: scripts/vm-can-test"]
fn a_restart_after_a_clean_idle_shutdown_does_not_enable_the_drives() {
    let mut r = Robot::start("canrestart");
    r.enable_after_first_start();
    let status = r
        .daemon
        .terminate(GUEST_WAIT)
        .expect("the daemon exits on SIGTERM");
    assert!(status.success(), "{status}\n{}", r.logs());
    let from = r.emulator.text().len();
    r.daemon = tests::start_can_daemon("daemon-again", &r.name, r.config.path(), r.state.path());
    // the master boots the bus again: the drives to switched on, and no further
    r.both_drives(from, "SwitchedOn");
    let (code, out, err) = ctl(&[
        "--robot",
        &r.name,
        "--timeout-ms",
        "30000",
        "--json",
        "status",
    ]);
    assert_eq!(code, 0, "{out}{err}\n{}", r.logs());
    let v: serde_json::Value = serde_json::from_str(&out).expect("JSON");
    assert_eq!(v["mode"], "stopped", "{out}");
    assert_eq!(
        v["reason"], "waiting for enable (after a reset or a restart)",
        "{out}"
    );
    assert!(
        !r.emulator.text()[from..].contains("CiA 402 OperationEnabled"),
        "enabled by the restart\n{}",
        r.logs()
    );
    let from = r.emulator.text().len();
    let (code, err) = r.ctl("enable");
    assert_eq!(code, 0, "{err}\n{}", r.logs());
    r.both_drives(from, "OperationEnabled");
}
