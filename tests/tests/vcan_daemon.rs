//! The hardware path end to end on real SocketCAN (`$VCAN_IFACE`, a vcan interface in the QEMU
//! guest of `scripts/vm-can-test`): `leg-emulator` plays the robot on the bus (two
//! CiA 402 drives and the base encoder, the simulator behind them), `rt-daemon run --backend
//! can` is the master, `learner eval` drives it over iceoryx2.
//!
//! Ignored on the host (no AF_CAN there); the harness runs them with `--ignored`. Timing inside
//! QEMU's TCG is meaningless (wake-ups of 0.1–9 ms), so these tests assert function, not
//! latency: the emulator steps its simulator once per SYNC, so the jump does not depend on how
//! late the cycles are, and its SYNC watchdog is set generously.

use std::time::{Duration, Instant};
use tests::{LoggedChild, learner, unique_robot};

/// The guest's `[can]` section (see [`tests::guest_can_config`]); the drives' consumer time
/// for the master's heartbeat is 1 s.
fn guest_config(tpdo_timeout_cycles: u32) -> String {
    tests::guest_can_config(tpdo_timeout_cycles, 1000)
}

/// The emulator (with `extra` arguments) and a CAN daemon for `robot` on the interface.
fn robot_on_the_bus(robot: &str, extra: &[&str]) -> (LoggedChild, LoggedChild) {
    robot_on_the_bus_with(robot, extra, 5000)
}

/// As [`robot_on_the_bus`], with the daemon's TPDO tolerance in cycles.
fn robot_on_the_bus_with(
    robot: &str,
    extra: &[&str],
    tpdo_timeout_cycles: u32,
) -> (LoggedChild, LoggedChild) {
    // drives that kept power: the stored calibration of `idle_state_dir` is trusted
    let mut args = vec!["--kept-power"];
    args.extend_from_slice(extra);
    let emulator = tests::start_emulator(2000, &args);
    let config = std::env::temp_dir().join(format!("vcan-{robot}.toml"));
    std::fs::write(&config, guest_config(tpdo_timeout_cycles)).expect("the config is written");
    // as after a clean restart while idle (the drives are enabled at once)
    let state = tests::idle_state_dir(robot).keep();
    let daemon = tests::start_can_daemon("daemon", robot, &config, &state);
    (emulator, daemon)
}

/// `learner eval` of the vertical jump on `robot`'s daemon (never a simulated one in its place:
/// without `--sim` a daemon that does not answer is an error, so the CAN test cannot pass on a
/// simulator the learner started).
fn eval(robot: &str) -> Result<serde_json::Value, String> {
    eval_with(robot, &[])
}

/// As [`eval`], with `extra` arguments (`--sim`: on a simulated daemon the learner starts).
fn eval_with(robot: &str, extra: &[&str]) -> Result<serde_json::Value, String> {
    let mut args = vec![
        "eval",
        "--task",
        "vertical-jump",
        "--robot",
        robot,
        "--json",
        "--timeout-s",
        "120",
    ];
    args.extend_from_slice(extra);
    let (ok, stdout, stderr) = learner(&args);
    if ok {
        serde_json::from_str(stdout.trim()).map_err(|e| format!("{e}: {stdout}"))
    } else {
        Err(stderr)
    }
}

#[test]
#[ignore = "needs vcan: scripts/vm-can-test"]
fn a_vertical_jump_over_can_matches_the_simulated_backend() {
    let robot = unique_robot("can");
    let (emulator, daemon) = robot_on_the_bus(&robot, &[]);
    // the master boots the bus first: until every drive is in operation enabled a rollout
    // cannot start (the trace says so), so ask again
    let deadline = Instant::now() + Duration::from_secs(90);
    let can = loop {
        match eval(&robot) {
            Ok(v) => break v,
            Err(e) if Instant::now() < deadline => {
                eprintln!("not yet: {}", e.trim());
                std::thread::sleep(Duration::from_millis(500));
            }
            Err(e) => panic!("{e}\n{}\n{}", emulator.log(), daemon.log()),
        }
    };
    // the journal names the drives the boot found (the emulated EPOS2s' EDS identity); the
    // status goes out every period, so the line is there by the time a rollout ran
    let log = daemon.log();
    assert!(
        log.contains(
            "drives at boot: hip (node 1) vendor 0xfb product 0x64200000 revision 0x21220000 \
             firmware 0x2122"
        ),
        "{log}"
    );
    drop(daemon);
    drop(emulator);
    let sim = eval_with(&unique_robot("sim"), &["--sim"]).expect("the simulated backend");
    let h = |v: &serde_json::Value| v["jump_height_m"].as_f64().expect("a height");
    let (hc, hs) = (h(&can), h(&sim));
    eprintln!("jump height: CAN {hc:.4} m, simulated backend {hs:.4} m");
    // The same simulator on both sides; over the bus the controller sees quantised positions
    // (10 µm base, 14-bit joint encoders), velocities differentiated and filtered (≈ 2 ms lag),
    // and its command takes effect one SYNC later; the emulator starts from the standing pose
    // the simulated backend prepares, but the prepare phase then settles it through the bus.
    // These shift the lift-off by milliseconds: the same kind of jump, within 30 % + 5 mm.
    assert!(hc > 0.01, "no jump over CAN: {can}");
    assert!(
        (hc - hs).abs() <= 0.3 * hs + 0.005,
        "CAN {hc} m vs sim {hs} m\n{can}\n{sim}"
    );
}

/// Injects `fault` after the boot and waits for the daemon's status to report `kind` on
/// `node` (the `MasterFault` code: kind in bits 8–15, node in 0–7) with the daemon in its
/// fault mode; then `ctl status --json` and the journal show the fault's details: a heartbeat
/// loss how long the node was silent, an EMCY its error code (the emulator's default 0x2310).
fn fault_reaches_the_status(fault: &str, kind: u32, node: u32, tpdo_timeout_cycles: u32) {
    let robot = unique_robot("canfault");
    let (emulator, daemon) = robot_on_the_bus_with(
        &robot,
        &["--fault", fault, "--fault-after-ms", "1500"],
        tpdo_timeout_cycles,
    );
    let mut client = learner::client::DaemonClient::connect(&robot).expect("iceoryx2");
    let deadline = Instant::now() + Duration::from_secs(60);
    let detail = loop {
        assert!(
            Instant::now() < deadline,
            "no fault {fault} in the status\n{}\n{}",
            emulator.log(),
            daemon.log()
        );
        if let Ok(Some(s)) = client.status()
            && s.backend_fault != 0
        {
            assert_eq!(
                (s.backend_fault >> 8, s.backend_fault & 0xFF),
                (kind, node),
                "{fault}: code {:#06x}\n{}\n{}",
                s.backend_fault,
                daemon.log(),
                emulator.log()
            );
            assert_eq!(s.mode, shm_schema::Mode::Fault as u32, "{fault}");
            break s.backend_fault_detail;
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let (_, status) = tests::ctl_status(&robot);
    let b = &status["backend_fault"];
    assert_eq!(
        b["code"].as_u64(),
        Some(u64::from(kind << 8 | node)),
        "{status}"
    );
    assert_eq!(b["detail"], serde_json::json!(detail), "{status}");
    let text = b["text"].as_str().expect("the fault in words");
    match kind {
        1 => {
            // silent for longer than the consumer time (guest config: heartbeat_timeout_ms)
            assert!(b["silent_ms"].as_u64().is_some_and(|ms| ms > 0), "{status}");
            assert_eq!(
                b["silent_ms"].as_u64(),
                Some(u64::from(detail[0])),
                "{status}"
            );
            assert!(text.contains("heartbeat lost (none for"), "{text}");
        }
        2 => {
            assert_eq!(b["emcy"]["code"], 0x2310, "{status}");
            assert!(text.contains("error code 0x2310"), "{text}");
        }
        _ => {}
    }
    // the same words are in the daemon's log
    std::thread::sleep(Duration::from_millis(300));
    assert!(
        daemon.log().contains(&format!("backend fault: {text}")),
        "{}",
        daemon.log()
    );
    if kind == 2 {
        // the drive's error history: the emulated EPOS2 keeps the EMCY's code in 0x1003, the
        // master reads it in the cycles after the fault, ctl status shows it and the journal
        // has one line once it is complete
        let status = tests::wait_ctl_status(&robot, Duration::from_secs(30), |v| {
            v["backend_fault"]["error_history"]["complete"] == true
        });
        let h = &status["backend_fault"]["error_history"];
        assert_eq!(h["node"].as_u64(), Some(u64::from(node)), "{status}");
        assert_eq!(h["entries"][0]["code"], 0x2310, "{status}");
        assert_eq!(
            h["entries"][0]["text"], "continuous over-current",
            "{status}"
        );
        let line = h["text"].as_str().expect("the history in words");
        std::thread::sleep(Duration::from_millis(300));
        assert!(daemon.log().contains(line), "{line}\n{}", daemon.log());
    }
}

#[test]
#[ignore = "needs vcan: scripts/vm-can-test"]
fn a_silent_drive_is_reported() {
    // with the TPDO tolerance of the guest, a silent node is caught by its missing heartbeat
    fault_reaches_the_status("silent:2", 1, 2, 5000);
}

#[test]
#[ignore = "needs vcan: scripts/vm-can-test"]
fn a_stopped_heartbeat_is_reported() {
    fault_reaches_the_status("no-heartbeat:1", 1, 1, 5000);
}

#[test]
#[ignore = "needs vcan: scripts/vm-can-test"]
fn an_emergency_message_is_reported() {
    fault_reaches_the_status("emcy:1", 2, 1, 5000);
}

/// Late TPDOs: the encoder sends each SYNC's TPDO 1500 SYNCs late, a gap far beyond the guest's
/// scheduling bursts (≤ ~200 ms), caught with a tolerance of 1000 cycles.
#[test]
#[ignore = "needs vcan: scripts/vm-can-test"]
fn late_encoder_tpdos_are_reported() {
    fault_reaches_the_status("delay-tpdo:3:1500", 4, 3, 1000);
}
