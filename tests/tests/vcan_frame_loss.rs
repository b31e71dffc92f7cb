//! The CAN bus losing frames (the soak's CAN fault, `scripts/soak` runs on the simulated
//! backend): `leg-emulator` and a CAN daemon on `$VCAN_IFACE` in the QEMU guest of
//! `scripts/vm-can-test`, with the kernel's `netem` qdisc dropping frames on the interface
//! (vcan is loaded with `echo=1` there, so every frame passes the qdisc: without echo the CAN
//! core hands local receivers their copy before the qdisc and netem drops nothing they see).
//!
//! What must hold on a lossy bus: every rollout asked for is answered — a trace, or a refusal
//! with its reason — none is lost; a fault it causes is reported by name and cleared by the
//! documented procedure (`ctl reset`, `ctl enable`); once the loss stops the robot serves again.
//! Each test prints one line with what it measured, as JSON (`report frame-loss {…}`, which
//! `scripts/vm-can-test` repeats in its summary).
//!
//! Ignored on the host (no AF_CAN, no netem there); the harness runs them with `--ignored`.

use shm_schema::phase;
use std::process::Command;
use std::time::{Duration, Instant};
use tests::{LoggedChild, ctl, ctl_status, learner, unique_robot};

/// Long enough for anything in the guest.
const GUEST_WAIT: Duration = Duration::from_secs(90);

/// `tc` (iproute2) with `args`; its stdout, or a panic with its stderr.
fn tc(args: &[&str]) -> String {
    let tc = ["/usr/sbin/tc", "/sbin/tc"]
        .into_iter()
        .find(|p| std::path::Path::new(p).exists())
        .expect("tc (iproute2) is installed");
    let out = Command::new(tc).args(args).output().expect("tc runs");
    assert!(
        out.status.success(),
        "tc {}: {}",
        args.join(" "),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// netem dropping `percent` % of the frames sent on the interface, until dropped.
struct Loss {
    iface: String,
}

impl Loss {
    fn start(percent: f64) -> Loss {
        let iface = tests::vcan_iface();
        let p = format!("{percent}%");
        tc(&["qdisc", "add", "dev", &iface, "root", "netem", "loss", &p]);
        Loss { iface }
    }

    /// (frames sent, frames dropped) by the qdisc so far.
    fn counters(&self) -> (u64, u64) {
        let s = tc(&["-s", "qdisc", "show", "dev", &self.iface]);
        parse_qdisc_counters(&s).unwrap_or_else(|| panic!("no counters in `tc -s qdisc`: {s}"))
    }
}

impl Drop for Loss {
    fn drop(&mut self) {
        let _ = Command::new("tc")
            .args(["qdisc", "del", "dev", &self.iface, "root"])
            .output();
    }
}

/// `Sent 1234 bytes 77 pkt (dropped 3, overlimits 0 requeues 0)` → (77, 3).
fn parse_qdisc_counters(s: &str) -> Option<(u64, u64)> {
    let line = s.lines().find(|l| l.trim_start().starts_with("Sent "))?;
    let words: Vec<&str> = line.split_whitespace().collect();
    let pkt = words.iter().position(|w| *w == "pkt")?;
    let sent = words.get(pkt - 1)?.parse().ok()?;
    let dropped = words
        .iter()
        .position(|w| *w == "(dropped")
        .and_then(|i| words.get(i + 1))
        .map(|w| w.trim_end_matches(','))?
        .parse()
        .ok()?;
    Some((sent, dropped))
}

struct Robot {
    name: String,
    emulator: LoggedChild,
    daemon: LoggedChild,
    _state: tempfile::TempDir,
    _config: tempfile::NamedTempFile,
}

impl Robot {
    /// The emulator and a CAN daemon as after a clean restart while idle (drives enabled at once).
    fn start(tag: &str) -> Robot {
        let name = unique_robot(tag);
        let emulator = tests::start_emulator(2000, &["--kept-power"]);
        let config = tempfile::NamedTempFile::new().expect("a config file");
        // heartbeats (every 100 ms) judged over 3 s, not 1 s, on both sides: one run of seven
        // (2026-12-15) faulted with "heartbeat lost" 1 s into a rollout while netem dropped 1 %,
        // i.e. ten heartbeats in a row gone, which independent 1 % loss does not do (≈ 1e-20):
        // the emulator, which sends them, then ran at normal priority in the TCG guest and its
        // answers lagged by up to 0.17 s (it runs SCHED_FIFO now, see `tests::start_emulator`).
        // This test is about lost frames, not a stalled guest.
        let can = tests::guest_can_config_with(5000, 3000, 3000);
        std::fs::write(config.path(), can).expect("written");
        let state = tests::idle_state_dir(&name);
        let daemon = tests::start_can_daemon("daemon", &name, config.path(), state.path());
        Robot {
            name,
            emulator,
            daemon,
            _state: state,
            _config: config,
        }
    }

    fn logs(&self) -> String {
        format!("{}\n{}", self.emulator.log(), self.daemon.log())
    }

    /// One `learner eval` of the vertical jump: its JSON and what its trace shows, or the
    /// learner's message.
    fn eval(&self) -> Result<(serde_json::Value, TraceFacts), String> {
        let trace = tempfile::Builder::new()
            .suffix(".csv")
            .tempfile()
            .expect("a trace file");
        let path = trace.path().to_str().expect("UTF-8");
        let (ok, stdout, stderr) = learner(&[
            "eval",
            "--task",
            "vertical-jump",
            "--robot",
            &self.name,
            "--json",
            "--timeout-s",
            "120",
            "--trace",
            path,
        ]);
        if !ok {
            return Err(stderr);
        }
        keep_trace(&self.name, trace.path());
        let v = serde_json::from_str(stdout.trim()).map_err(|e| format!("{e}: {stdout}"))?;
        Ok((v, TraceFacts::of(trace.path())))
    }

    /// Asks until a rollout is served (the bus boots first); its metrics.
    fn first_jump(&self) -> (serde_json::Value, TraceFacts) {
        let deadline = Instant::now() + GUEST_WAIT;
        loop {
            match self.eval() {
                Ok(v) => return v,
                Err(e) if Instant::now() < deadline => {
                    eprintln!("not yet: {}", e.trim());
                    std::thread::sleep(Duration::from_millis(500));
                }
                Err(e) => panic!("no rollout served: {e}\n{}", self.logs()),
            }
        }
    }

    /// `ctl CMD` with the guest's patience: its exit code and stderr.
    fn ctl(&self, cmd: &str) -> (i32, String) {
        let (code, _, err) = ctl(&["--robot", &self.name, "--timeout-ms", "30000", cmd]);
        (code, err)
    }
}

/// What a served rollout's trace (CSV of `learner eval --trace`) shows.
#[derive(Debug, Clone, Copy)]
struct TraceFacts {
    /// How far each motor turned during the thrust (hip, knee), rad: the drives followed the
    /// policy's targets.
    motor_travel_rad: [f64; 2],
    /// The share of thrust and flight cycles whose readings (base, joints, motors) were all
    /// the previous cycle's: no fresh TPDO came. What the guest's timing does to the loop.
    stale_share: f64,
}

impl TraceFacts {
    fn of(path: &std::path::Path) -> TraceFacts {
        let t = tests::Csv::load(path);
        let (rows, col) = (&t.rows, |name: &str| t.index(name));
        let ph = col("phase");
        let thrust = |r: &&Vec<f64>| r[ph] == f64::from(phase::THRUST);
        let travel = |i: usize| {
            let (lo, hi) = rows
                .iter()
                .filter(thrust)
                .map(|r| r[i])
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                    (lo.min(v), hi.max(v))
                });
            (hi - lo).max(0.0)
        };
        let readings = ["x", "z", "q_hip", "q_knee", "phi_mot_hip", "phi_mot_knee"].map(col);
        let moving: Vec<bool> = rows
            .windows(2)
            .filter(|w| {
                [phase::THRUST, phase::FLIGHT]
                    .map(f64::from)
                    .contains(&w[1][ph])
            })
            .map(|w| readings.iter().all(|&i| w[0][i] == w[1][i]))
            .collect();
        TraceFacts {
            motor_travel_rad: [travel(col("phi_mot_hip")), travel(col("phi_mot_knee"))],
            stale_share: moving.iter().filter(|s| **s).count() as f64 / moving.len().max(1) as f64,
        }
    }

    /// Both motors turned by at least 0.1 rad during the thrust (≈ 0.45 and 0.66 rad in the
    /// guest): the drives did what they were told.
    fn drives_moved(&self) -> bool {
        self.motor_travel_rad.iter().all(|t| *t >= 0.1)
    }
}

/// Copies a served rollout's trace to `$VM_CAN_TEST_ARTIFACTS` (`scripts/vm-can-test --keep`
/// keeps them) as `<robot>-<n>.csv`, n counting the test binary's served rollouts, when that
/// is set.
fn keep_trace(robot: &str, trace: &std::path::Path) {
    static SERVED: std::sync::atomic::AtomicU32 = std::sync::atomic::AtomicU32::new(0);
    let Some(dir) = std::env::var_os("VM_CAN_TEST_ARTIFACTS") else {
        return;
    };
    let n = SERVED.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let to = std::path::Path::new(&dir).join(format!("{robot}-{n:02}.csv"));
    if let Err(e) = std::fs::copy(trace, &to) {
        eprintln!("cannot keep the trace as {}: {e}", to.display());
    }
}

/// Notes a served rollout in the report; its height.
fn note_served(r: &mut Report, (v, facts): &(serde_json::Value, TraceFacts)) -> f64 {
    r.stale_shares
        .push((facts.stale_share * 1000.0).round() / 1000.0);
    if !facts.drives_moved() {
        r.rollouts_unmoved += 1;
    }
    height(v)
}

fn height(v: &serde_json::Value) -> f64 {
    v["jump_height_m"].as_f64().expect("a jump height")
}

/// What one lossy run measured, printed as one JSON line.
#[derive(Default, serde::Serialize)]
struct Report {
    loss_percent: f64,
    frames_sent: u64,
    frames_dropped: u64,
    rollouts_requested: u32,
    rollouts_completed: u32,
    rollouts_refused: u32,
    rollouts_lost: u32,
    height_lossless_m: f64,
    heights_m: Vec<f64>,
    height_after_m: f64,
    refusals: Vec<String>,
    /// Per served rollout (the clean one first, the one after last): the share of thrust
    /// and flight cycles without fresh readings ([`TraceFacts::stale_share`]).
    stale_shares: Vec<f64>,
    /// Served rollouts whose drives did not move ([`TraceFacts::drives_moved`]).
    rollouts_unmoved: u32,
    mode_after: String,
    reason_after: String,
    backend_fault: String,
    backend_untrusted: u64,
    recovered: bool,
}

/// A refusal names its cause (the learner prints the daemon's reason); a lost rollout is a
/// learner that waited in vain.
fn is_lost(message: &str) -> bool {
    let m = message.to_lowercase();
    m.contains("no trace") || m.contains("timed out") || m.contains("does not answer")
}

#[test]
#[ignore = "needs vcan and netem: scripts/vm-can-test"]
fn rollouts_on_a_lossy_bus_are_served_or_refused_never_lost() {
    const PERCENT: f64 = 1.0;
    const ROLLOUTS: u32 = 8;
    let robot = Robot::start("canloss");
    let mut r = Report {
        loss_percent: PERCENT,
        ..Report::default()
    };
    let clean = robot.first_jump();
    r.height_lossless_m = note_served(&mut r, &clean);
    assert!(
        r.height_lossless_m > 0.01,
        "no jump before the loss: {} m\n{}",
        r.height_lossless_m,
        robot.logs()
    );
    let loss = Loss::start(PERCENT);
    for _ in 0..ROLLOUTS {
        r.rollouts_requested += 1;
        match robot.eval() {
            Ok(served) => {
                r.rollouts_completed += 1;
                let h = note_served(&mut r, &served);
                r.heights_m.push(h);
            }
            Err(e) if is_lost(&e) => {
                r.rollouts_lost += 1;
                r.refusals.push(e.trim().to_owned());
            }
            Err(e) => {
                r.rollouts_refused += 1;
                r.refusals.push(e.trim().to_owned());
            }
        }
    }
    (r.frames_sent, r.frames_dropped) = loss.counters();
    drop(loss);
    let (_, status) = ctl_status(&robot.name);
    r.mode_after = status["mode"].as_str().unwrap_or("?").to_owned();
    r.reason_after = status["reason"].as_str().unwrap_or("?").to_owned();
    r.backend_fault = status["backend_fault"].to_string();
    r.backend_untrusted = status["backend_untrusted"].as_u64().unwrap_or(0);
    // the documented recovery after a fault; a no-op where there was none
    if status["mode"].as_str() == Some("fault") {
        let (code, err) = robot.ctl("reset");
        assert_eq!(code, 0, "reset: {err}\n{}", robot.logs());
        let (code, err) = robot.ctl("enable");
        assert_eq!(code, 0, "enable: {err}\n{}", robot.logs());
    }
    let after = robot.first_jump();
    r.height_after_m = note_served(&mut r, &after);
    let (_, status) = ctl_status(&robot.name);
    r.recovered = after.1.drives_moved()
        && status["mode"].as_str() != Some("fault")
        && (r.height_after_m - r.height_lossless_m).abs() <= 0.3 * r.height_lossless_m + 0.005;
    println!(
        "report frame-loss {}",
        serde_json::to_string(&r).expect("serialisable")
    );
    assert!(
        r.frames_dropped > 0,
        "netem dropped none of {} frames",
        r.frames_sent
    );
    assert_eq!(
        r.rollouts_lost,
        0,
        "lost rollouts: {:?}\n{}",
        r.refusals,
        robot.logs()
    );
    // Served means done: the drives moved as the policy said, and the leg jumped. (This holds
    // in the guest because the emulator runs SCHED_FIFO there, see `tests::start_emulator`;
    // `stale_shares` reports how many thrust and flight cycles still saw the last readings.)
    assert_eq!(
        r.rollouts_unmoved,
        0,
        "served rollouts whose drives did not move\n{}",
        robot.logs()
    );
    for h in &r.heights_m {
        assert!(
            *h > 0.01,
            "a served rollout did not jump: {:?}\n{}",
            r.heights_m,
            robot.logs()
        );
    }
    assert!(
        r.recovered,
        "after the loss: {} m, before {} m; status {status}\n{}",
        r.height_after_m,
        r.height_lossless_m,
        robot.logs()
    );
}

#[test]
#[ignore = "needs vcan and netem: scripts/vm-can-test"]
fn the_bus_boots_through_lost_frames() {
    // the loss is on before the nodes boot: SDO configuration, NMT and the CiA 402 walk must
    // survive lost requests and answers, or fail with a fault the reset clears
    const PERCENT: f64 = 5.0;
    let loss = Loss::start(PERCENT);
    let robot = Robot::start("canlossboot");
    let deadline = Instant::now() + GUEST_WAIT;
    let mut resets = 0;
    let (metrics, facts) = loop {
        match robot.eval() {
            Ok(served) => break served,
            Err(e) => {
                assert!(
                    Instant::now() < deadline,
                    "the bus never came up with {PERCENT} % loss ({resets} resets): {e}\n{}",
                    robot.logs()
                );
                let (_, status) = ctl_status(&robot.name);
                if status["mode"].as_str() == Some("fault") {
                    eprintln!("fault: {}", status["backend_fault"]);
                    resets += 1;
                    let _ = robot.ctl("reset");
                    let _ = robot.ctl("enable");
                }
                std::thread::sleep(Duration::from_millis(500));
            }
        }
    };
    let (sent, dropped) = loss.counters();
    println!(
        "report frame-loss {}",
        serde_json::json!({
            "loss_percent": PERCENT, "frames_sent": sent, "frames_dropped": dropped,
            "resets": resets, "height_m": height(&metrics),
            "motor_travel_rad": facts.motor_travel_rad, "stale_share": facts.stale_share,
        })
    );
    assert!(dropped > 0, "netem dropped nothing of {sent} frames");
    assert!(
        facts.drives_moved() && height(&metrics) > 0.01,
        "no jump: {} m, the motors turned {:?} rad\n{}",
        height(&metrics),
        facts.motor_travel_rad,
        robot.logs()
    );
}

#[test]
fn qdisc_counters_are_read_from_tc_s() {
    let s = "qdisc netem 8001: root refcnt 2 limit 1000 loss 1%\n Sent 123456 bytes 15432 pkt (dropped 161, overlimits 0 requeues 0)\n backlog 0b 0p requeues 0\n";
    assert_eq!(parse_qdisc_counters(s), Some((15432, 161)));
    assert_eq!(parse_qdisc_counters("qdisc noqueue 0: root"), None);
}
