//! Short learning runs of hopping and of the long-jump library end to end (learner → the
//! freerun daemon it starts), and a jump played from the library.

use tests::{learner, unique_robot};

fn json(stdout: &str) -> serde_json::Value {
    serde_json::from_str(stdout.trim()).expect("JSON")
}

#[test]
fn a_short_hopping_session_lowers_the_cost_and_reports_the_spring() {
    let dir = tempfile::tempdir().expect("a temp dir");
    let out = dir.path().join("hop");
    let robot = unique_robot("hop");
    let (ok, stdout, stderr) = learner(&[
        "hop",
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
    assert_eq!(v["initial"]["l_td_m"], 0.35);
    assert!(
        v["final"]["min_foot_clearance_m"]
            .as_f64()
            .expect("clearance")
            > 0.0
    );
    assert_eq!(v["c_z"].as_array().expect("c_z samples").len(), 11);
    for f in ["policy.toml", "spring.svg", "cost.svg", "trace_learned.csv"] {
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
    for x in targets {
        let (r, e) = (
            x["reached_m"].as_f64().expect("reached"),
            x["error_m"].as_f64().expect("error"),
        );
        assert!((r - x["target_m"].as_f64().expect("target") - e).abs() < 1e-12);
        assert_eq!(x["rollouts"], 2 * 5 + 2);
    }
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
    assert_eq!(j["from_targets_m"].as_array().expect("targets").len(), 2);
    assert!(j["reached_m"].as_f64().expect("reached").is_finite());
    let (ok, _, stderr) = learner(&[
        "jump",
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
