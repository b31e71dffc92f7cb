//! Short learning runs of hopping and of the long-jump library end to end (learner → the
//! freerun daemon it starts), and a jump played from the library.

use shm_schema::phase;
use std::path::Path;
use tests::{Csv, learner, unique_robot};

fn json(stdout: &str) -> serde_json::Value {
    serde_json::from_str(stdout.trim()).expect("JSON")
}

/// The hip-to-foot distance in the first sample of a trace CSV, m: a hop starts in flight with
/// the leg at the policy's touchdown length l_td.
fn initial_leg_length(trace: &Path) -> f64 {
    let t = Csv::load(trace);
    let r = t.rows.first().expect("samples");
    let (dx, dz) = (
        r[t.index("x")] - r[t.index("x_foot")],
        r[t.index("z")] - r[t.index("z_foot")],
    );
    dx.hypot(dz)
}

/// The jump's length measured from a trace CSV, m: the foot's x at touchdown (the first sample
/// of the stopping phase), relative to its x where the thrust began; checked against the
/// geometry: the foot was up by at least 5 mm in between, and is back on the ground there
/// (between 5 mm below and 3 mm above where it stood loaded: the contact model lets a standing
/// foot sink ≈ 1 mm). This is the learner's touchdown rule, so `reached_m` equals it exactly;
/// the geometric checks are the independent part. (Not the first sample with the contact flag
/// after lift-off: the flag is estimated from the spring deflection and flickers while the
/// springs ring early in the flight — one such sample with the foot 6.7 mm up, 2026-12-15.)
fn jump_length(trace: &Path) -> f64 {
    let t = Csv::load(trace);
    let (ph, xf, zf) = (t.index("phase"), t.index("x_foot"), t.index("z_foot"));
    let start = t
        .rows
        .iter()
        .position(|r| r[ph] == f64::from(phase::THRUST))
        .expect("a thrust");
    let (x_th, ground) = (t.rows[start][xf], t.rows[start][zf]);
    let down = (start..t.rows.len())
        .find(|&i| t.rows[i][ph] == f64::from(phase::STOPPING))
        .expect("a touchdown");
    let highest = t.rows[start..down]
        .iter()
        .map(|r| r[zf] - ground)
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(
        highest >= 0.005,
        "the foot never left the ground: {highest} m"
    );
    let at = t.rows[down][zf] - ground;
    assert!(
        (-0.005..=0.003).contains(&at),
        "touchdown with the foot {at} m above where it stood"
    );
    t.rows[down][xf] - x_th
}

#[test]
fn a_short_hopping_session_lowers_the_cost_and_reports_the_spring() {
    let dir = tempfile::tempdir().expect("a temp dir");
    let out = dir.path().join("hop");
    let robot = unique_robot("hop");
    let (ok, stdout, stderr) = learner(&[
        "hop",
        "--sim",
        "--updates",
        "4",
        "--rollouts",
        "5",
        "--reuse",
        "2",
        "--robot",
        &robot,
        "--out",
        out.to_str().expect("utf-8"),
        "--json",
        // the traces are read below as CSV (the default is MCAP)
        "--trace-format",
        "csv",
    ]);
    assert!(ok, "{stderr}");
    let v = json(&stdout);
    assert_eq!(v["task"], "hop");
    let (w0, w1) = (
        v["initial"]["motor_work_per_step_j"]
            .as_f64()
            .expect("work"),
        v["final"]["motor_work_per_step_j"].as_f64().expect("work"),
    );
    let (c0, c1) = (
        v["initial"]["cost"].as_f64().expect("cost"),
        v["final"]["cost"].as_f64().expect("cost"),
    );
    assert!(c1 < c0, "no improvement: {c0} → {c1} (work {w0} → {w1})");
    // l_td as played: the daemon starts each hop with the leg at the policy's l_td; the
    // learned one is the first parameter of policy.toml
    let (l0, l1) = (
        v["initial"]["l_td_m"].as_f64().expect("l_td"),
        v["final"]["l_td_m"].as_f64().expect("l_td"),
    );
    let played0 = initial_leg_length(&out.join("trace_initial.csv"));
    let played1 = initial_leg_length(&out.join("trace_learned.csv"));
    assert!(
        (played0 - l0).abs() < 1e-9,
        "initial l_td {l0}, played {played0}"
    );
    assert!(
        (played1 - l1).abs() < 1e-9,
        "learned l_td {l1}, played {played1}"
    );
    let policy = learner::policy_file::PolicyFile::load(&out.join("policy.toml")).expect("policy");
    assert_eq!(policy.parameters[0], l1, "policy.toml's l_td");
    assert!(
        v["final"]["min_foot_clearance_m"]
            .as_f64()
            .expect("clearance")
            > 0.0
    );
    assert_eq!(v["c_z"].as_array().expect("c_z samples").len(), 11);
    for f in [
        "policy.toml",
        "spring.svg",
        "cost.svg",
        "trace_initial.csv",
        "trace_learned.csv",
    ] {
        assert!(out.join(f).is_file(), "no {f}");
    }
}

#[test]
fn a_small_long_jump_library_is_learned_and_played() {
    let dir = tempfile::tempdir().expect("a temp dir");
    let out = dir.path().join("lib");
    let robot = unique_robot("lj");
    let (ok, stdout, stderr) = learner(&[
        "long-jump",
        "--sim",
        "--from",
        "-0.1",
        "--to",
        "0.1",
        "--updates",
        "2",
        "--rollouts",
        "5",
        "--reuse",
        "2",
        "--robot",
        &robot,
        "--out",
        out.to_str().expect("utf-8"),
        "--json",
        // the traces are read below as CSV (the default is MCAP)
        "--trace-format",
        "csv",
    ]);
    assert!(ok, "{stderr}");
    let v = json(&stdout);
    let targets = v["targets"].as_array().expect("targets");
    let t: Vec<f64> = targets
        .iter()
        .map(|t| t["target_m"].as_f64().expect("target"))
        .collect();
    assert_eq!(t.len(), 3);
    assert!((t[0] + 0.1).abs() < 1e-9 && t[1].abs() < 1e-9 && (t[2] - 0.1).abs() < 1e-9);
    let curves = Csv::load(&out.join("learning_curves.csv"));
    let (mut start_error, mut library_error) = (0.0, 0.0);
    for x in targets {
        let (target, reached, error) = (
            x["target_m"].as_f64().expect("target"),
            x["reached_m"].as_f64().expect("reached"),
            x["error_m"].as_f64().expect("error"),
        );
        // the distance and error measured from the played jump's trace
        let measured = jump_length(&out.join(format!("trace_{target:+.2}.csv")));
        assert!(
            (measured - reached).abs() < 1e-12,
            "target {target}: reached {reached}, trace {measured}"
        );
        assert!((error - (measured - target)).abs() < 1e-12, "{x}");
        assert_eq!(x["rollouts"], 2 * 5 + 2);
        // learning moved the error: the policy the target started from (update 0 of its
        // curve) against the one the library keeps
        let first = curves
            .rows
            .iter()
            .find(|r| r[curves.index("target_m")] == target && r[curves.index("update")] == 0.0)
            .expect("the target's curve");
        let e0 = first[curves.index("reached_m")] - target;
        assert!(
            error.abs() <= e0.abs(),
            "target {target}: error {e0} before learning, {error} after"
        );
        start_error += e0.abs();
        library_error += error.abs();
    }
    assert!(
        library_error < start_error,
        "the errors summed {start_error} m before learning, {library_error} m after"
    );
    for f in [
        "library.toml",
        "targets.svg",
        "learning_curves.csv",
        "summary.json",
    ] {
        assert!(out.join(f).is_file(), "no {f}");
    }
    // a jump between two targets, and one outside the library
    let lib = out.to_str().expect("utf-8");
    let (ok, stdout, stderr) = learner(&[
        "jump",
        "--sim",
        "--library",
        lib,
        "--distance",
        "0.05",
        "--robot",
        &robot,
        "--json",
    ]);
    assert!(ok, "{stderr}");
    let j = json(&stdout);
    let from: Vec<f64> = j["from_targets_m"]
        .as_array()
        .expect("targets")
        .iter()
        .map(|t| t.as_f64().expect("a target"))
        .collect();
    assert_eq!(
        from,
        [t[1], t[2]],
        "0.05 m lies between the targets 0 and 0.1 m"
    );
    // interpolating the neighbours' policies lands between the distances they reached
    let (lo, hi) = (
        targets[1]["reached_m"].as_f64().expect("reached"),
        targets[2]["reached_m"].as_f64().expect("reached"),
    );
    let played = j["reached_m"].as_f64().expect("reached");
    assert!(
        lo.min(hi) < played && played < lo.max(hi),
        "jumped {played} m, the neighbours {lo} and {hi} m"
    );
    let (ok, _, stderr) = learner(&[
        "jump",
        "--sim",
        "--library",
        lib,
        "--distance",
        "0.5",
        "--robot",
        &robot,
    ]);
    assert!(!ok);
    assert!(stderr.contains("outside the library"), "{stderr}");
}
