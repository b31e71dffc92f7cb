//! The operator command against a running daemon (sim backend, realtime clock, as on the
//! robot PC): what `status` says and its exit codes, the safety state machine of stop, e-stop,
//! reset and enable, who may send what, and an e-stop that gets through a flood.

use learner::client::DaemonClient;
use shm_schema::CommandKind;
use std::time::{Duration, Instant};
use tests::{Daemon, ctl, ctl_status, learner, unique_robot, wait_ctl_status};

fn faults(v: &serde_json::Value) -> Vec<String> {
    v["faults"]
        .as_array()
        .expect("a list")
        .iter()
        .map(|f| f.as_str().expect("a name").to_string())
        .collect()
}

/// A daemon with a fresh state directory, enabled (a first start comes up stopped).
fn enabled_daemon(tag: &str) -> (Daemon, tempfile::TempDir) {
    let dir = tempfile::tempdir().expect("a state directory");
    let robot = unique_robot(tag);
    let d = Daemon::start_with(
        &robot,
        "realtime",
        &["--state-dir", dir.path().to_str().expect("UTF-8")],
    );
    let (code, v) = ctl_status(&robot);
    assert_eq!(code, 0, "stopped at a first start is not a fault: {v}");
    assert_eq!(v["mode"], "stopped");
    assert_eq!(v["reason"], "first start (no state file yet)");
    let (code, _, err) = ctl(&["--robot", &robot, "enable"]);
    assert_eq!(code, 0, "{err}");
    (d, dir)
}

#[test]
fn without_a_daemon_ctl_exits_2_and_says_it_is_not_running() {
    let robot = unique_robot("nodaemon");
    let (code, out, err) = ctl(&["--robot", &robot, "status"]);
    assert_eq!(code, 2, "{out} {err}");
    assert!(err.contains("not running"), "{err}");
    // and it created nothing: a learner asking for this robot still finds no daemon
    let (code, _, err) = ctl(&["--robot", &robot, "estop"]);
    assert_eq!(code, 2, "{err}");
}

/// iceoryx2 makes its resources accessible to their owner only: the operator command run as
/// another user says so and which user to be, instead of iceoryx2's `InternalError`.
#[test]
fn as_another_user_ctl_exits_2_and_names_the_owner() {
    // SAFETY: geteuid has no preconditions.
    if unsafe { libc::geteuid() } != 0 {
        eprintln!("skipped: needs root to run a command as another user");
        return;
    }
    let (d, _dir) = enabled_daemon("otheruser");
    use std::os::unix::process::CommandExt;
    let out = std::process::Command::new(tests::bin("rt-daemon"))
        .args(["ctl", "--robot", &d.robot, "status"])
        .uid(65534)
        .gid(65534)
        .env_remove("HOME")
        .output();
    let out = match out {
        Ok(o) => o,
        Err(e) => {
            eprintln!("skipped: cannot run the binary as uid 65534 here: {e}");
            return;
        }
    };
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("not reachable as this user") && err.contains("uid 0"),
        "{err}"
    );
}

#[test]
fn estop_latches_until_reset_then_enable_and_refuses_requests_meanwhile() {
    let (d, _dir) = enabled_daemon("estop");
    let robot = d.robot.clone();
    let (code, v) = ctl_status(&robot);
    assert_eq!((code, v["mode"].as_str()), (0, Some("idle")), "{v}");
    assert_eq!(v["schema_version"], shm_schema::SCHEMA_VERSION);

    let (code, out, err) = ctl(&["--robot", &robot, "estop"]);
    assert_eq!(code, 0, "an e-stop that latched is done: {out} {err}");
    let (code, v) = ctl_status(&robot);
    assert_eq!(code, 1, "a latched e-stop is a fault to report: {v}");
    assert_eq!(v["mode"], "stopped");
    assert_eq!(faults(&v), vec!["e-stop"]);

    // a request is refused, with the reason
    let (ok, out, err) = learner(&["eval", "--task", "vertical-jump", "--robot", &robot]);
    assert!(!ok, "{out}");
    assert!(
        err.contains("not ready") && err.contains("emergency stop"),
        "{err}"
    );

    // enable is refused while the e-stop is latched
    let (code, _, err) = ctl(&["--robot", &robot, "enable"]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("reset first"), "{err}");
    assert_eq!(ctl_status(&robot).1["mode"], "stopped");

    // reset clears it, the drives stay disabled until enable
    let (code, _, err) = ctl(&["--robot", &robot, "reset"]);
    assert_eq!(code, 0, "{err}");
    let (code, v) = ctl_status(&robot);
    assert_eq!(code, 0, "{v}");
    assert_eq!(v["mode"], "stopped");
    assert_eq!(
        v["reason"],
        "waiting for enable (after a reset or a restart)"
    );
    assert!(faults(&v).is_empty());
    let (ok, _, err) = learner(&["eval", "--task", "vertical-jump", "--robot", &robot]);
    assert!(!ok && err.contains("waiting for enable"), "{err}");

    let (code, _, err) = ctl(&["--robot", &robot, "enable"]);
    assert_eq!(code, 0, "{err}");
    let (ok, out, err) = learner(&[
        "eval",
        "--task",
        "vertical-jump",
        "--robot",
        &robot,
        "--json",
    ]);
    assert!(ok, "enabled again, a rollout runs: {out} {err}");
}

#[test]
fn a_stop_holds_the_leg_and_only_enable_leaves_it() {
    let (d, _dir) = enabled_daemon("stop");
    let robot = d.robot.clone();
    let (code, _, err) = ctl(&["--robot", &robot, "stop"]);
    assert_eq!(code, 0, "{err}");
    let (code, v) = ctl_status(&robot);
    assert_eq!(code, 0, "a stop is not a fault: {v}");
    assert_eq!(v["mode"], "stopped");
    assert_eq!(v["reason"], "stopped by a stop command, holding its pose");
    // the leg is held: drives enabled, the position loop on the pose it had
    assert_eq!(v["drives_enabled"], true, "{v}");
    assert_eq!(v["motion"], "hold", "{v}");
    let (ok, _, err) = learner(&["eval", "--task", "vertical-jump", "--robot", &robot]);
    assert!(!ok && err.contains("stopped by a stop command"), "{err}");
    let (code, _, err) = ctl(&["--robot", &robot, "enable"]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(ctl_status(&robot).1["mode"], "idle");
    // the status in JSON and as text carry the same facts
    let (code, text, _) = ctl(&["--robot", &robot, "status"]);
    assert_eq!(code, 0);
    assert!(
        text.starts_with(&format!("{robot}: idle"))
            && text.contains("schema:")
            && text.contains(&format!("v{}", shm_schema::SCHEMA_VERSION)),
        "{text}"
    );
}

/// `disable` lets the leg go (drives disabled, nothing held) and says so; `hold`, `stand` and
/// `jog` take it again (drives enabled), `stand` reports where the leg went; a stop pre-empts a
/// motion; enable leaves it all for idle.
#[test]
fn disable_lets_go_and_hold_stand_and_jog_move_the_leg_slowly() {
    let (d, _dir) = enabled_daemon("motion");
    let robot = d.robot.clone();
    let (code, _, err) = ctl(&["--robot", &robot, "disable"]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("no longer held"), "{err}");
    let (_, v) = ctl_status(&robot);
    assert_eq!(
        (&v["mode"], &v["reason"], &v["drives_enabled"], &v["motion"]),
        (
            &"stopped".into(),
            &"the drives disabled by the operator (the leg is not held)".into(),
            &false.into(),
            &"none".into()
        ),
        "{v}"
    );
    let (code, _, err) = ctl(&["--robot", &robot, "hold"]);
    assert_eq!(code, 0, "{err}");
    let (_, v) = ctl_status(&robot);
    assert_eq!(
        (&v["drives_enabled"], &v["motion"]),
        (&true.into(), &"hold".into()),
        "{v}"
    );
    let (code, out, err) = ctl(&["--robot", &robot, "--json", "stand"]);
    assert_eq!(code, 0, "{out}{err}");
    let v: serde_json::Value = serde_json::from_str(&out).expect("JSON");
    assert_eq!(
        (&v["motion"], &v["motion_arrived"]),
        (&"stand".into(), &true.into()),
        "{v}"
    );
    assert_eq!(v["reason"], "holding its pose for the operator", "{v}");
    let q = v["joint_rad"].as_array().expect("joint angles").clone();
    let target = v["motion_target_rad"].as_array().expect("a target").clone();
    for (q, t) in q.iter().zip(&target) {
        let (q, t) = (q.as_f64().expect("a number"), t.as_f64().expect("a number"));
        assert!((q - t).abs() < 0.1, "at {q}, target {t}: {v}");
    }
    let (code, out, err) = ctl(&[
        "--robot",
        &robot,
        "--json",
        "jog",
        "--joint",
        "knee",
        "--velocity",
        "-0.2",
        "--for",
        "0.5",
    ]);
    assert_eq!(code, 0, "{out}{err}");
    let v: serde_json::Value = serde_json::from_str(&out).expect("JSON");
    let knee = v["joint_rad"][1].as_f64().expect("a number");
    let from = q[1].as_f64().expect("a number");
    assert!(
        (knee - (from - 0.1)).abs() < 0.05,
        "knee {from} → {knee}: {v}"
    );
    // a stop pre-empts a motion: the leg held where it is
    let (code, _, err) = ctl(&["--robot", &robot, "lower", "--wait-s", "0"]);
    assert_eq!(code, 1, "not arrived at once: {err}");
    let (code, _, err) = ctl(&["--robot", &robot, "stop"]);
    assert_eq!(code, 0, "{err}");
    let (_, v) = ctl_status(&robot);
    assert_eq!(
        (&v["reason"], &v["motion"]),
        (
            &"stopped by a stop command, holding its pose".into(),
            &"hold".into()
        ),
        "{v}"
    );
    let (code, _, err) = ctl(&["--robot", &robot, "enable"]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(ctl_status(&robot).1["mode"], "idle");
}

/// Reset and enable arm the robot again: only the operator command on the robot PC may send
/// them, and the motions and disable with them. A client's are ignored (the client's stop after them shows they were read).
#[test]
fn a_client_can_stop_and_estop_but_not_reset_or_enable() {
    let (d, _dir) = enabled_daemon("client");
    let robot = d.robot.clone();
    let client = DaemonClient::connect(&robot).expect("a client");
    client.command(CommandKind::EStop).expect("sent");
    let v = wait_ctl_status(&robot, Duration::from_secs(5), |v| {
        faults(v) == vec!["e-stop"]
    });
    let applied = v["commands_applied"].as_u64().expect("a count");
    client.command(CommandKind::Reset).expect("sent");
    client.command(CommandKind::Enable).expect("sent");
    for kind in [
        CommandKind::Hold,
        CommandKind::Disable,
        CommandKind::Stand,
        CommandKind::Lower,
    ] {
        client.command(kind).expect("sent");
    }
    client.command(CommandKind::Stop).expect("sent");
    let v = wait_ctl_status(&robot, Duration::from_secs(5), |v| {
        v["commands_applied"].as_u64() > Some(applied)
    });
    assert_eq!(
        v["commands_applied"].as_u64(),
        Some(applied + 1),
        "only the stop was applied: {v}"
    );
    assert_eq!(faults(&v), vec!["e-stop"], "still latched: {v}");
    assert_eq!(v["mode"], "stopped");
}

/// An e-stop is never lost: every client slot of the command service taken, one client
/// flooding it with (at least) 10⁵ commands; the operator's e-stop latches during the flood,
/// and so does another client's after the operator's reset, and the daemon still answers.
#[test]
fn an_estop_gets_through_a_flood_with_every_client_slot_taken() {
    use std::sync::Arc;
    use std::sync::atomic::{AtomicU8, Ordering};
    let (d, _dir) = enabled_daemon("flood");
    let robot = d.robot.clone();
    let mut clients: Vec<DaemonClient> = (0..shm_schema::ipc::MAX_CLIENTS)
        .map(|_| DaemonClient::connect(&robot).expect("a client slot"))
        .collect();
    assert!(
        DaemonClient::connect(&robot).is_err(),
        "every client slot is taken"
    );
    let flooder = clients.pop().expect("a client");
    let before = ctl_status(&robot).1["commands_applied"]
        .as_u64()
        .expect("a count");
    // the operator, beside the flood: 1 = e-stopped and reset, 2 = done
    let stage = Arc::new(AtomicU8::new(0));
    let operator = {
        let (robot, stage) = (robot.clone(), Arc::clone(&stage));
        std::thread::spawn(move || {
            wait_ctl_status(&robot, Duration::from_secs(10), |v| {
                v["commands_applied"].as_u64() > Some(before + 10)
            });
            let estop = ctl(&["--robot", &robot, "estop"]);
            let latched = faults(&ctl_status(&robot).1).contains(&"e-stop".to_string());
            let reset = ctl(&["--robot", &robot, "reset"]);
            stage.store(1, Ordering::Release);
            (estop, latched, reset)
        })
    };
    let start = Instant::now();
    let mut sent = 0u64;
    let mut client_estop_at = None;
    while sent < 100_000 || client_estop_at.is_none() {
        flooder.command(CommandKind::Stop).expect("sent");
        sent += 1;
        if client_estop_at.is_none() && stage.load(Ordering::Acquire) == 1 {
            clients[0].command(CommandKind::EStop).expect("sent");
            client_estop_at = Some(sent);
        }
        assert!(start.elapsed() < Duration::from_secs(60), "the flood ends");
    }
    let took = start.elapsed();
    let ((code, _, err), latched, (reset_code, _, reset_err)) =
        operator.join().expect("the operator thread");
    assert_eq!(code, 0, "the operator's e-stop during the flood: {err}");
    assert!(latched, "the operator's e-stop latched");
    assert_eq!(reset_code, 0, "{reset_err}");
    let v = wait_ctl_status(&robot, Duration::from_secs(5), |v| {
        faults(v).contains(&"e-stop".to_string())
    });
    eprintln!(
        "flood: {sent} commands in {took:?}; the client's e-stop went out after {client_estop_at:?} of them; {} commands applied",
        v["commands_applied"]
    );
    let (code, v) = ctl_status(&robot);
    assert_eq!(
        code, 1,
        "the daemon answers, the client's e-stop latched: {v}"
    );
}

/// `status --watch` in a pipe prints one plain line per refresh until SIGINT, then exits with
/// the status's code.
#[test]
fn watch_prints_plain_lines_in_a_pipe_until_interrupted() {
    let (d, _dir) = enabled_daemon("watch");
    let child = std::process::Command::new(tests::bin("rt-daemon"))
        .args([
            "ctl",
            "--robot",
            &d.robot,
            "status",
            "--watch",
            "--interval-ms",
            "50",
        ])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("ctl runs");
    // at least three refreshes, then Ctrl-C
    let start = Instant::now();
    let pid = child.id() as libc::pid_t;
    let reader = std::thread::spawn(move || child.wait_with_output());
    std::thread::sleep(Duration::from_millis(400));
    // SAFETY: signalling our own child by pid.
    unsafe { libc::kill(pid, libc::SIGINT) };
    let out = reader.join().expect("joined").expect("ctl output");
    assert!(start.elapsed() < Duration::from_secs(10));
    let text = String::from_utf8_lossy(&out.stdout);
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines.len() >= 3, "{text}");
    for l in &lines {
        assert!(
            l.starts_with(&format!("{}: idle", d.robot)) && !l.contains('\x1b'),
            "a plain line: {l:?}"
        );
    }
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// `ctl calibrate` (here on the simulated leg, whose angles need none): refused while the
/// drives hold the leg, taken with them disabled and kept in the state directory with its date;
/// a restart loads it; a damaged calibration file starts the daemon in fault, kept as `.bad`.
#[test]
fn calibrate_is_taken_unloaded_kept_loaded_and_a_damaged_file_is_a_fault() {
    let (d, dir) = enabled_daemon("calibrate");
    let robot = d.robot.clone();
    let (_, v) = ctl_status(&robot);
    assert_eq!(v["calibration"], "not needed (simulation)", "{v}");
    // enabled and idle: the leg is held, its springs loaded
    let (code, _, err) = ctl(&["--robot", &robot, "calibrate"]);
    assert_eq!(code, 1, "{err}");
    assert!(err.contains("ctl disable"), "{err}");
    let (code, _, err) = ctl(&["--robot", &robot, "disable"]);
    assert_eq!(code, 0, "{err}");
    // the leg comes to rest after the disable: asked until it is still
    let start = Instant::now();
    loop {
        let (code, _, err) = ctl(&["--robot", &robot, "calibrate"]);
        if code == 0 {
            break;
        }
        assert!(err.contains("moves"), "{err}");
        assert!(start.elapsed() < Duration::from_secs(10), "{err}");
        std::thread::sleep(Duration::from_millis(200));
    }
    let (_, v) = ctl_status(&robot);
    assert_eq!(v["calibration"], "calibrated", "{v}");
    assert!(
        v["calibrated_utc"]
            .as_str()
            .is_some_and(|t| t.ends_with('Z')),
        "{v}"
    );
    let file = dir.path().join(format!("{robot}.calibration.toml"));
    let text = std::fs::read_to_string(&file).expect("the calibration file");
    assert!(
        text.contains("format = \"rt-daemon-calibration\""),
        "{text}"
    );
    // the offsets that make the leg read the default reference pose (0, −0.05)
    let offsets: Vec<f64> = v["calibration_offsets_rad"]
        .as_array()
        .expect("offsets")
        .iter()
        .map(|x| x.as_f64().expect("a number"))
        .collect();
    let q = v["joint_rad"].as_array().expect("angles");
    assert!((q[0].as_f64().expect("hip")).abs() < 0.01, "{v}");
    assert!((q[1].as_f64().expect("knee") + 0.05).abs() < 0.01, "{v}");
    assert!(offsets.iter().any(|o| o.abs() > 0.1), "{v}");
    let mut d = d;
    let exit = d
        .terminate(Duration::from_secs(10))
        .expect("exits on SIGTERM");
    assert!(exit.success(), "{exit}");
    // a restart loads it
    let mut d = Daemon::start_with(
        &robot,
        "realtime",
        &["--state-dir", dir.path().to_str().expect("UTF-8")],
    );
    let v = wait_ctl_status(&robot, Duration::from_secs(5), |v| {
        v["calibration"] == "calibrated"
    });
    assert_eq!(
        v["calibration_offsets_rad"].as_array().map(Vec::len),
        Some(4)
    );
    let exit = d
        .terminate(Duration::from_secs(10))
        .expect("exits on SIGTERM");
    assert!(exit.success(), "{exit}");
    // a damaged one is a fault, kept aside
    std::fs::write(&file, "offsets_rad = [0.1,").expect("written");
    let _d = Daemon::start_with(
        &robot,
        "realtime",
        &["--state-dir", dir.path().to_str().expect("UTF-8")],
    );
    let (code, v) = ctl_status(&robot);
    assert_eq!(code, 1, "{v}");
    assert_eq!(
        (&v["mode"], &v["reason"]),
        (&"fault".into(), &"the calibration file is damaged".into()),
        "{v}"
    );
    assert!(
        dir.path()
            .join(format!("{robot}.calibration.toml.bad"))
            .exists()
    );
}
