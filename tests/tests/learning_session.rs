//! A short vertical-jump learning session end to end (learner → freerun daemon it starts):
//! the run directory has its files, the summary its fields, and PI² improved the jump. The
//! simulator is deterministic and the noise seeded, so the outcome is reproducible.

use std::path::Path;
use tests::{learner, unique_robot};

/// Runs `learner vertical-jump ARGS --robot R --out OUT --json`; returns the summary.
fn session(args: &[&str], robot: &str, out: &Path) -> serde_json::Value {
    let mut all = vec!["vertical-jump"];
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
        "trace_initial.csv",
        "trace_learned.csv",
    ] {
        assert!(out.join(f).is_file(), "no {f}");
    }
    let curve = std::fs::read_to_string(out.join("learning_curve.csv")).expect("curve");
    assert_eq!(curve.lines().count(), 1 + 5, "header + initial + 4 updates");
    assert_eq!(v["sessions"], 1);
    // the learned policy file is a valid policy for learner eval
    let (ok, _, stderr) = learner(&[
        "eval",
        "--task",
        "vertical-jump",
        "--policy",
        out.join("policy.toml").to_str().expect("utf-8"),
        "--robot",
        &robot,
    ]);
    assert!(ok, "{stderr}");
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
    assert!(v["final_std"]["cost"].as_f64().expect("a std") >= 0.0);
    let header = std::fs::read_to_string(out.join("learning_curve.csv")).expect("curve");
    let header = header.lines().next().expect("a header");
    assert!(
        header.contains("cost_mean,cost_std") && header.ends_with("cost_session0,cost_session1"),
        "{header}"
    );
}

/// The vertical-jump results for full sessions (30 updates, K = 10, 5 reused) with the
/// noise shrinking by 0.9 per update, as `scripts/demo` learns it: every session at least 1.7×
/// the initial jump, landing within 10 mm of its start, a countermovement of at least 10 mm,
/// converged within 300 rollouts.
#[test]
fn full_sessions_with_a_decaying_noise_jump_high_and_land_where_they_started() {
    let dir = tempfile::tempdir().expect("a temp dir");
    let out = dir.path().join("run");
    let robot = unique_robot("decay");
    let v = session(
        &["--sessions", "2", "--noise-decay", "0.9", "--seed", "1"],
        &robot,
        &out,
    );
    assert_eq!(v["noise_decay"], 0.9);
    let initial = v["initial"]["jump_height_m"].as_f64().expect("height");
    for s in v["final_per_session"].as_array().expect("sessions") {
        let h = s["jump_height_m"].as_f64().expect("height");
        let dx = s["touchdown_offset_m"].as_f64().expect("offset");
        let cm = s["countermovement_depth_m"].as_f64().expect("depth");
        assert!(h >= 1.7 * initial, "{h} vs initial {initial}");
        assert!(dx.abs() <= 0.010, "offset {dx} m");
        assert!(cm >= 0.010, "countermovement {cm} m");
    }
    let converged = v["converged_at_rollout_max"].as_f64().expect("converged");
    assert!(converged <= 300.0, "{converged}");
}
