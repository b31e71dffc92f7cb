//! A short vertical-jump learning session end to end (learner → freerun daemon it starts):
//! the run directory has its files, the summary its fields, and PI² improved the jump. The
//! simulator is deterministic and the noise seeded, so the outcome is reproducible.

use std::path::Path;
use tests::{Csv, learner, unique_robot};

/// Runs `learner vertical-jump ARGS --robot R --out OUT --json`; returns the summary.
fn session(args: &[&str], robot: &str, out: &Path) -> serde_json::Value {
    let mut all = vec!["vertical-jump", "--sim"];
    all.extend_from_slice(args);
    all.extend_from_slice(&[
        "--robot",
        robot,
        "--out",
        out.to_str().expect("utf-8"),
        "--json",
    ]);
    let (ok, stdout, stderr) = learner(&all);
    assert!(ok, "{stderr}");
    serde_json::from_str(stdout.trim()).expect("JSON")
}

#[test]
fn a_short_session_improves_the_jump_and_writes_its_run_directory() {
    let dir = tempfile::tempdir().expect("a temp dir");
    let out = dir.path().join("run");
    let robot = unique_robot("learn");
    let v = session(
        &[
            "--updates",
            "4",
            "--rollouts",
            "6",
            "--reuse",
            "3",
            "--seed",
            "1",
        ],
        &robot,
        &out,
    );
    assert_eq!(v["rollouts"], 6 * 4 + 3);
    let (c0, c1) = (
        v["initial"]["cost"].as_f64().expect("cost"),
        v["final"]["cost"].as_f64().expect("cost"),
    );
    assert!(c1 < c0, "no improvement: {c0} → {c1}");
    for f in [
        "policy.toml",
        "learning_curve.csv",
        "summary.json",
        "cost.svg",
        "jump.svg",
        "trace_initial.mcap",
        "trace_learned.mcap",
    ] {
        assert!(out.join(f).is_file(), "no {f}");
    }
    let curve = std::fs::read_to_string(out.join("learning_curve.csv")).expect("curve");
    assert_eq!(curve.lines().count(), 1 + 5, "header + initial + 4 updates");
    assert_eq!(v["sessions"], 1);
    // the learned policy file, played again by `learner eval`, is the policy the session
    // reported: the simulator is deterministic, so its noiseless rollout has the same cost and
    // jump, bit for bit (the parameters go through policy.toml's decimal floats and back)
    let (ok, stdout, stderr) = learner(&[
        "eval",
        "--sim",
        "--task",
        "vertical-jump",
        "--policy",
        out.join("policy.toml").to_str().expect("utf-8"),
        "--robot",
        &robot,
        "--json",
    ]);
    assert!(ok, "{stderr}");
    let e: serde_json::Value = serde_json::from_str(stdout.trim()).expect("JSON");
    for field in ["cost", "jump_height_m", "touchdown_offset_m"] {
        assert_eq!(
            e[field].as_f64().expect("eval's metric"),
            v["final"][field].as_f64().expect("the session's metric"),
            "{field}: eval {e} vs the session's final {}",
            v["final"]
        );
    }
}

#[test]
fn several_sessions_are_reported_as_mean_and_std() {
    let dir = tempfile::tempdir().expect("a temp dir");
    let out = dir.path().join("run");
    let robot = unique_robot("sessions");
    let v = session(
        &[
            "--updates",
            "2",
            "--rollouts",
            "4",
            "--reuse",
            "2",
            "--sessions",
            "2",
        ],
        &robot,
        &out,
    );
    assert_eq!(v["sessions"], 2);
    // the summary's mean and (population) std, recomputed from the sessions' own results
    let per_session = v["final_per_session"].as_array().expect("sessions");
    assert_eq!(per_session.len(), 2);
    let costs: Vec<f64> = per_session
        .iter()
        .map(|s| s["cost"].as_f64().expect("a cost"))
        .collect();
    for field in ["cost", "jump_height_m", "touchdown_offset_m"] {
        let x: Vec<f64> = per_session
            .iter()
            .map(|s| s[field].as_f64().expect("a number"))
            .collect();
        let mean = x.iter().sum::<f64>() / x.len() as f64;
        let std = (x.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / x.len() as f64).sqrt();
        let (m, sd) = (
            v["final"][field].as_f64().expect("a mean"),
            v["final_std"][field].as_f64().expect("a std"),
        );
        assert!(
            (m - mean).abs() <= 1e-12 * mean.abs(),
            "{field}: mean {m} vs {mean}"
        );
        assert!(
            (sd - std).abs() <= 1e-12 * std.abs(),
            "{field}: std {sd} vs {std}"
        );
    }
    // session k explores with seed + k: the two sessions learn different policies
    assert!(costs[0] != costs[1], "both sessions ended at {}", costs[0]);
    // the learning curve's last row holds the same sessions, mean and std
    let curve = Csv::load(&out.join("learning_curve.csv"));
    assert_eq!(
        curve.header[curve.header.len() - 2..],
        ["cost_session0", "cost_session1"]
    );
    let last = curve.rows.last().expect("a final row");
    for (k, c) in costs.iter().enumerate() {
        assert_eq!(last[curve.index(&format!("cost_session{k}"))], *c);
    }
    assert_eq!(last[curve.index("cost_mean")], v["final"]["cost"]);
    assert_eq!(last[curve.index("cost_std")], v["final_std"]["cost"]);
}

/// The claim of `learner/README.md` (Determinism): a session spread over two daemons
/// (`--robot a,b`) learns exactly what it learns on one — update u's noise comes from a
/// generator seeded by (seed, u), not from the daemon that runs a rollout, and the simulator is
/// deterministic.
#[test]
fn a_session_on_two_daemons_learns_the_policy_it_learns_on_one() {
    let dir = tempfile::tempdir().expect("a temp dir");
    let args = [
        "--updates",
        "2",
        "--rollouts",
        "4",
        "--reuse",
        "2",
        "--seed",
        "3",
    ];
    let one = dir.path().join("one");
    let v1 = session(&args, &unique_robot("one"), &one);
    let two = dir.path().join("two");
    let robots = format!("{},{}", unique_robot("two-a"), unique_robot("two-b"));
    let v2 = session(&args, &robots, &two);
    assert_eq!(v1["robots"].as_array().expect("robots").len(), 1);
    assert_eq!(v2["robots"].as_array().expect("robots").len(), 2);
    for f in ["policy.toml", "learning_curve.csv"] {
        let (a, b) = (
            std::fs::read_to_string(one.join(f)).expect("written"),
            std::fs::read_to_string(two.join(f)).expect("written"),
        );
        assert_eq!(a, b, "{f} differs between one daemon and two");
    }
}

/// The vertical-jump results issue 11 asks of the default model (the actuator physics) for full
/// sessions (30 updates, K = 10, 5 reused) with the noise shrinking by 0.9 per update, as
/// `scripts/demo` learns it, all five of the demo's: every session at least 1.5× the initial
/// jump, landing within 10 mm of its start, sliding at most 10 mm, lowering the body at least
/// 10 mm before the push (its countermovement; seed 4 learned 6 mm before the initial jump got
/// one of its own, `controller_core::jump::INITIAL_JUMP_THETA`); converged within 300 rollouts.
#[test]
fn full_sessions_with_a_decaying_noise_jump_high_and_land_where_they_started() {
    let dir = tempfile::tempdir().expect("a temp dir");
    let out = dir.path().join("run");
    let robot = unique_robot("decay");
    let v = session(
        &["--sessions", "5", "--noise-decay", "0.9", "--seed", "1"],
        &robot,
        &out,
    );
    assert_eq!(v["noise_decay"], 0.9);
    let initial = v["initial"]["jump_height_m"].as_f64().expect("height");
    let sessions = v["final_per_session"].as_array().expect("sessions");
    assert_eq!(sessions.len(), 5);
    for s in sessions {
        let h = s["jump_height_m"].as_f64().expect("height");
        let dx = s["touchdown_offset_m"].as_f64().expect("offset");
        let slip = s["foot_slip_m"].as_f64().expect("slip");
        let cm = s["countermovement_depth_m"].as_f64().expect("depth");
        assert!(h >= 1.5 * initial, "{h} vs initial {initial}");
        assert!(dx.abs() <= 0.010, "offset {dx} m");
        assert!(slip <= 0.010, "slid {slip} m");
        assert!(cm >= 0.010, "countermovement {cm} m");
    }
    let converged = v["converged_at_rollout_max"].as_f64().expect("converged");
    assert!(converged <= 300.0, "{converged}");
}
