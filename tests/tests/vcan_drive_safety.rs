//! Drives that stop without their master, on real SocketCAN (`$VCAN_IFACE` in the QEMU guest of
//! `scripts/vm-can-test`): `leg-emulator` plays the robot with its SYNC watchdog off
//! (`--sync-timeout-ms 0`), so that only the heartbeat consumer the daemon's master configured
//! (0x1016:01 for node 127, 0x6007 = quick stop) can stop the drives; `learner eval` starts a
//! jump through the CAN daemon, and the daemon is SIGKILLed while the jump runs. Each drive
//! must then be in quick stop with its motor target at zero, within the consumer time plus one
//! cycle of the daemon's last frame; the emulator logs what it measured ("master heartbeat
//! (node 127) lost after X ms (Y ms after the last frame from the bus)"). The daemon is then
//! started again on the same state directory: it must come up in fault ("restarted after an
//! unclean exit"), bring the drives up to switched on and no further, and refuse requests.
//!
//! Ignored on the host (no AF_CAN there); the harness runs it with `--ignored`. Under QEMU's
//! TCG the RT loop runs a few hundred cycles per second with gaps of up to ~200 ms, so the
//! guest's consumer time is 1 s (the robot's is 50 ms, tested to the cycle on the in-memory
//! bus in `emulator/tests/master_drive_requests.rs`).

use std::io::Write;
use std::time::{Duration, Instant};
use tests::{LoggedChild, unique_robot};

/// The drives' consumer time for the master's heartbeat in the guest, ms.
const CONSUMER_MS: u16 = 1000;
/// What the guest adds to the bound of the consumer time plus one cycle: under TCG, on a
/// loaded host, the emulator's own timers fire late (15 ms was seen). The exact bound is
/// tested to the cycle on the in-memory bus (`emulator/tests/master_drive_requests.rs`).
const GUEST_SLACK_MS: f64 = 100.0;
/// One cycle of the daemon, ms.
const CYCLE_MS: f64 = 1.0;

/// One emulator line "node N: master heartbeat (node 127) lost after X ms (Y ms after the last
/// frame from the bus); QuickStop: CiA 402 STATE, motor target V rad/s".
#[derive(Debug)]
struct Lost {
    line: String,
    after_heartbeat_ms: f64,
    after_last_frame_ms: f64,
}

fn number_after(line: &str, prefix: &str) -> Option<f64> {
    let rest = &line[line.find(prefix)? + prefix.len()..];
    rest.split_whitespace().next()?.parse().ok()
}

fn lost_lines(log: &str) -> Vec<Lost> {
    log.lines()
        .filter(|l| l.contains("master heartbeat (node 127) lost"))
        .filter_map(|l| {
            Some(Lost {
                line: l.to_string(),
                after_heartbeat_ms: number_after(l, "lost after ")?,
                after_last_frame_ms: number_after(l, " ms (")?,
            })
        })
        .collect()
}

#[test]
#[ignore = "needs vcan: scripts/vm-can-test"]
fn a_killed_daemon_leaves_the_drives_in_quick_stop_and_restarts_in_fault() {
    let robot = unique_robot("cankill");
    let emulator = tests::start_emulator(0, &["--kept-power"]);
    let config = std::env::temp_dir().join(format!("vcan-{robot}.toml"));
    std::fs::write(
        &config,
        tests::guest_can_config(5000, u32::from(CONSUMER_MS)),
    )
    .expect("the config is written");
    // as after a clean restart while idle (the drives are enabled at once)
    let state = tests::idle_state_dir(&robot);
    let mut daemon = tests::start_can_daemon("daemon", &robot, &config, state.path());
    let mut client = learner::client::DaemonClient::connect(&robot).expect("iceoryx2");
    let eval = || {
        LoggedChild::start(
            "learner",
            "learner",
            &[
                "eval",
                "--task",
                "vertical-jump",
                "--robot",
                &robot,
                "--json",
                "--timeout-s",
                "120",
            ],
        )
    };
    // ask for a jump until the drives are booted and one runs, then kill the daemon in it
    let mut jump = eval();
    let deadline = Instant::now() + Duration::from_secs(120);
    let running_since = loop {
        assert!(
            Instant::now() < deadline,
            "no jump started\n{}\n{}\n{}",
            emulator.log(),
            daemon.log(),
            jump.log()
        );
        if let Ok(Some(s)) = client.status()
            && s.mode == shm_schema::Mode::Running as u32
        {
            break Instant::now();
        }
        if jump.exited() {
            std::thread::sleep(Duration::from_millis(300));
            jump = eval();
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    // into the jump (under TCG ~100 cycles), still running
    std::thread::sleep(Duration::from_millis(300));
    let still =
        matches!(client.status(), Ok(Some(s)) if s.mode == shm_schema::Mode::Running as u32);
    daemon.child.kill().expect("SIGKILL");
    let killed_at = Instant::now();
    let _ = daemon.child.wait();
    assert!(
        still,
        "the jump ended within 300 ms of its start ({:?} ago)\n{}",
        running_since.elapsed(),
        daemon.log()
    );
    // both drives report their reaction
    let wait = Duration::from_millis(u64::from(CONSUMER_MS)) + Duration::from_secs(10);
    let lost = loop {
        let lost = lost_lines(&emulator.text());
        if lost.len() >= 2 || killed_at.elapsed() > wait {
            break lost;
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    assert_eq!(lost.len(), 2, "both drives\n{}", emulator.log());
    for l in &lost {
        // straight to fd 2, past libtest's capture, so that the guest's log shows the numbers
        let _ = writeln!(
            std::io::stderr(),
            "measured: quick stop {:.3} ms after the master's last heartbeat, {:.3} ms after its \
             last frame (consumer time {CONSUMER_MS} ms)",
            l.after_heartbeat_ms,
            l.after_last_frame_ms
        );
        assert!(
            l.line
                .contains("QuickStop: CiA 402 QuickStopActive, motor target 0 rad/s"),
            "{}",
            l.line
        );
        assert!(
            l.after_heartbeat_ms > f64::from(CONSUMER_MS),
            "not before the consumer time: {}",
            l.line
        );
        assert!(
            l.after_last_frame_ms <= f64::from(CONSUMER_MS) + CYCLE_MS + GUEST_SLACK_MS,
            "within the consumer time plus one cycle (and the guest's slack) of the last frame: {}\n{}",
            l.line,
            emulator.log()
        );
    }

    // the daemon restarted after the SIGKILL: in fault ("restarted after an unclean exit"), the
    // drives brought up to switched on and no further, requests refused until reset and enable
    let from = emulator.text().len();
    let restarted = tests::start_can_daemon("restarted daemon", &robot, &config, state.path());
    let wait = Duration::from_secs(60);
    let start = Instant::now();
    let v = loop {
        let (code, out, _) = tests::ctl(&["--robot", &robot, "--json", "status"]);
        if let Ok(v) = serde_json::from_str::<serde_json::Value>(out.trim()) {
            assert_eq!(code, 1, "a fault: {v}");
            break v;
        }
        assert!(start.elapsed() < wait, "no status\n{}", restarted.log());
        std::thread::sleep(Duration::from_millis(100));
    };
    assert_eq!(v["mode"], "fault", "{v}");
    assert_eq!(v["reason"], "restarted after an unclean exit", "{v}");
    for node in [1, 2] {
        let want = format!("node {node}: CiA 402 SwitchedOn");
        let got = loop {
            let t = emulator.text();
            if t[from..].lines().any(|l| l.ends_with(&want)) {
                break true;
            }
            if start.elapsed() > wait {
                break false;
            }
            std::thread::sleep(Duration::from_millis(100));
        };
        assert!(
            got,
            "no `{want}` after the restart\n{}\n{}",
            emulator.log(),
            restarted.log()
        );
    }
    // a few more seconds (the guest's cycles are slow): still not enabled
    std::thread::sleep(Duration::from_secs(3));
    let after = &emulator.text()[from..];
    assert!(
        !after.contains("CiA 402 OperationEnabled"),
        "enabled after an unclean restart\n{}",
        emulator.log()
    );
    let (ok, _, err) = tests::learner(&[
        "eval",
        "--task",
        "vertical-jump",
        "--robot",
        &robot,
        "--timeout-s",
        "60",
    ]);
    assert!(
        !ok && err.contains("restarted after an unclean exit"),
        "{err}"
    );
    let _ = std::fs::remove_file(&config);
}
