//! Latched state that survives restarts (sim backend, a state directory as systemd's
//! `StateDirectory=` gives one): a SIGKILL comes back in fault, a latched e-stop comes back
//! latched, a clean restart comes back as it was, a damaged or foreign state file is a fault.

use std::path::Path;
use std::time::Duration;
use tests::{Daemon, ctl, ctl_status, learner, unique_robot, wait_ctl_status};

fn start(robot: &str, dir: &Path) -> Daemon {
    Daemon::start_with(
        robot,
        "realtime",
        &["--state-dir", dir.to_str().expect("UTF-8")],
    )
}

fn ok(args: &[&str]) {
    let (code, out, err) = ctl(args);
    assert_eq!(code, 0, "ctl {args:?}: {out} {err}");
}

fn state_file(dir: &Path, robot: &str) -> String {
    std::fs::read_to_string(dir.join(format!("{robot}.state.toml"))).expect("a state file")
}

/// SIGTERM and wait for a clean exit (the daemon marks it in the state file).
fn stop_cleanly(d: &mut Daemon) {
    let status = d
        .terminate(Duration::from_secs(10))
        .expect("it exits on SIGTERM");
    assert!(status.success(), "{status:?}");
}

#[test]
fn a_sigkill_comes_back_in_fault_until_reset_and_enable() {
    let dir = tempfile::tempdir().expect("a state directory");
    let robot = unique_robot("killed");
    let mut d = start(&robot, dir.path());
    ok(&["--robot", &robot, "enable"]);
    assert_eq!(ctl_status(&robot).1["mode"], "idle");
    assert!(state_file(dir.path(), &robot).contains("clean_shutdown = false"));
    d.kill();

    let _d = start(&robot, dir.path());
    let (code, v) = ctl_status(&robot);
    assert_eq!(code, 1, "{v}");
    assert_eq!(v["mode"], "fault");
    assert_eq!(v["reason"], "restarted after an unclean exit");
    let (ok_, _, err) = learner(&["eval", "--task", "vertical-jump", "--robot", &robot]);
    assert!(
        !ok_ && err.contains("restarted after an unclean exit"),
        "{err}"
    );
    // enable alone does not leave a fault
    let (code, _, _) = ctl(&["--robot", &robot, "enable"]);
    assert_eq!(code, 1);
    ok(&["--robot", &robot, "reset"]);
    assert_eq!(ctl_status(&robot).1["mode"], "stopped");
    ok(&["--robot", &robot, "enable"]);
    let (ok_, out, err) = learner(&[
        "eval",
        "--task",
        "vertical-jump",
        "--robot",
        &robot,
        "--json",
    ]);
    assert!(ok_, "{out} {err}");
}

#[test]
fn an_estop_survives_a_clean_restart_and_a_clean_idle_restart_is_idle() {
    let dir = tempfile::tempdir().expect("a state directory");
    let robot = unique_robot("estopkept");
    let mut d = start(&robot, dir.path());
    ok(&["--robot", &robot, "enable"]);
    ok(&["--robot", &robot, "estop"]);
    stop_cleanly(&mut d);
    assert!(state_file(dir.path(), &robot).contains("clean_shutdown = true"));

    let mut d = start(&robot, dir.path());
    let (code, v) = ctl_status(&robot);
    assert_eq!(code, 1, "{v}");
    assert_eq!(v["mode"], "stopped");
    assert_eq!(v["faults"][0], "e-stop");
    ok(&["--robot", &robot, "reset"]);
    ok(&["--robot", &robot, "enable"]);
    stop_cleanly(&mut d);

    let mut d = start(&robot, dir.path());
    let (code, v) = ctl_status(&robot);
    assert_eq!((code, v["mode"].as_str()), (0, Some("idle")), "{v}");
    // a stop command is kept too: the robot does not enable itself at the next start
    ok(&["--robot", &robot, "stop"]);
    stop_cleanly(&mut d);
    let _d = start(&robot, dir.path());
    let (code, v) = ctl_status(&robot);
    assert_eq!((code, v["mode"].as_str()), (0, Some("stopped")), "{v}");
}

#[test]
fn a_damaged_or_foreign_state_file_is_a_fault_and_is_kept_aside() {
    let dir = tempfile::tempdir().expect("a state directory");
    let robot = unique_robot("damaged");
    let file = dir.path().join(format!("{robot}.state.toml"));
    std::fs::write(&file, "format = \"rt-daemon-state\"\nversion = 1\nrobot = ").expect("written");
    let mut d = start(&robot, dir.path());
    let (code, v) = ctl_status(&robot);
    assert_eq!(code, 1, "{v}");
    assert_eq!(
        (v["mode"].as_str(), v["reason"].as_str()),
        (Some("fault"), Some("the state file is damaged"))
    );
    assert!(dir.path().join(format!("{robot}.state.toml.bad")).is_file());
    ok(&["--robot", &robot, "reset"]);
    ok(&["--robot", &robot, "enable"]);
    stop_cleanly(&mut d);

    // the file of another robot in its place
    let other =
        state_file(dir.path(), &robot).replace(&format!("robot = \"{robot}\""), "robot = \"leg9\"");
    std::fs::write(&file, other).expect("written");
    let _d = start(&robot, dir.path());
    let v = wait_ctl_status(&robot, Duration::from_secs(5), |v| v["mode"] == "fault");
    assert_eq!(v["reason"], "the state file is not this daemon's");
}

/// A latch that cannot be written would not survive a restart: the daemon faults.
#[test]
fn a_state_file_that_cannot_be_written_is_a_fault() {
    let dir = tempfile::tempdir().expect("a state directory");
    let robot = unique_robot("unwritable");
    let _d = start(&robot, dir.path());
    ok(&["--robot", &robot, "enable"]);
    // the daemon writes its state file on a thread of its own, after `ctl enable` returned:
    // the directory goes once the file records the enable, so that the stop's write fails
    // (or, if the enable's write had not yet synced the directory, that one: either faults)
    let file = dir.path().join(format!("{robot}.state.toml"));
    let deadline = std::time::Instant::now() + Duration::from_secs(5);
    while !std::fs::read_to_string(&file).is_ok_and(|s| s.contains("mode = \"idle\"")) {
        assert!(
            std::time::Instant::now() < deadline,
            "the state file never recorded the enable"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    std::fs::remove_dir_all(dir.path()).expect("removed");
    // the stop is applied; its write fails at once, and `ctl stop` may already see the fault
    // when it reads the result (exit 1 with the fault named: CI, 2026-12-15) or not (exit 0)
    let (code, out, err) = ctl(&["--robot", &robot, "stop"]);
    assert!(
        code == 0 || (code == 1 && format!("{out}{err}").contains("state file cannot be written")),
        "ctl stop: {code} {out} {err}"
    );
    let v = wait_ctl_status(&robot, Duration::from_secs(5), |v| v["mode"] == "fault");
    assert_eq!(v["reason"], "the state file cannot be written");
    assert!(
        v["faults"]
            .as_array()
            .expect("a list")
            .iter()
            .any(|f| f == "state file unwritable")
    );
}
