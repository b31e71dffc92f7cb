//! Checkpoint and resume: a learning run killed (SIGKILL) in the middle and resumed with
//! `--resume` ends with exactly the policy and learning curve of the same run uninterrupted.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use tests::{bin, learner, unique_robot};

const ARGS: [&str; 11] = [
    "vertical-jump",
    "--sim",
    "--updates",
    "40",
    "--rollouts",
    "5",
    "--reuse",
    "2",
    "--sessions",
    "2",
    "--json",
];

fn updates_in(checkpoint: &Path) -> usize {
    std::fs::read_to_string(checkpoint)
        .ok()
        .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
        .and_then(|v| v["state"]["updates"].as_u64())
        .unwrap_or(0) as usize
}

#[test]
fn a_killed_run_resumes_to_the_uninterrupted_result() {
    let dir = tempfile::tempdir().expect("a temp dir");
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));

    let mut args = ARGS.to_vec();
    let robot_a = unique_robot("resume-a");
    args.extend_from_slice(&["--robot", &robot_a, "--out", a.to_str().expect("utf-8")]);
    let (ok, _, stderr) = learner(&args);
    assert!(ok, "{stderr}");

    // the same run, killed once the first session has checkpointed a few updates
    let mut args = ARGS.to_vec();
    let robot_b = unique_robot("resume-b");
    args.extend_from_slice(&["--robot", &robot_b, "--out", b.to_str().expect("utf-8")]);
    let mut child = Command::new(bin("learner"))
        .args(&args)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("learner starts");
    let ckpt = b.join("session-0").join("checkpoint.json");
    let start = Instant::now();
    while updates_in(&ckpt) < 3 {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no checkpoint appeared"
        );
        std::thread::sleep(Duration::from_micros(500));
    }
    child.kill().expect("killed");
    let _ = child.wait();
    let done = updates_in(&ckpt);
    assert!(
        !b.join("summary.json").exists() && done < 40,
        "the run finished before it was killed ({done} updates): the test proves nothing"
    );

    let robot_c = unique_robot("resume-c");
    let (ok, _, stderr) = learner(&[
        "vertical-jump",
        "--sim",
        "--resume",
        b.to_str().expect("utf-8"),
        "--robot",
        &robot_c,
        "--json",
    ]);
    assert!(ok, "{stderr}");
    for f in ["policy.toml", "learning_curve.csv"] {
        let (x, y) = (
            std::fs::read_to_string(a.join(f)).expect("uninterrupted"),
            std::fs::read_to_string(b.join(f)).expect("resumed"),
        );
        assert_eq!(x, y, "{f} differs after resuming from update {done}");
    }
}

#[test]
fn resume_refuses_a_directory_without_a_run() {
    let dir = tempfile::tempdir().expect("a temp dir");
    let (ok, _, stderr) = learner(&[
        "vertical-jump",
        "--sim",
        "--resume",
        dir.path().to_str().expect("utf-8"),
        "--robot",
        &unique_robot("resume-none"),
    ]);
    assert!(!ok);
    assert!(stderr.contains("run.json"), "{stderr}");
}

/// A run file asking for absurdly many sessions (crafted or damaged) is refused with the file
/// named, before any daemon is asked for anything — not multiplied into an overflow or run for
/// ever.
#[test]
fn resume_refuses_a_run_with_absurd_sessions() {
    let dir = tempfile::tempdir().expect("a temp dir");
    let robot = unique_robot("resume-absurd");
    // a real run file first, from a tiny run, then its session count made absurd
    let out = dir.path().join("run");
    let (ok, _, stderr) = learner(&[
        "vertical-jump",
        "--sim",
        "--updates",
        "1",
        "--rollouts",
        "2",
        "--reuse",
        "0",
        "--robot",
        &robot,
        "--json",
        "--out",
        out.to_str().expect("utf-8"),
    ]);
    assert!(ok, "{stderr}");
    let path = out.join("run.json");
    let mut run: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).expect("written")).expect("json");
    run["sessions"] = serde_json::json!(u64::MAX / 2);
    std::fs::write(&path, run.to_string()).expect("rewritten");
    let (ok, _, stderr) = learner(&[
        "vertical-jump",
        "--sim",
        "--resume",
        out.to_str().expect("utf-8"),
        "--robot",
        &robot,
    ]);
    assert!(!ok);
    assert!(
        stderr.contains("run.json") && stderr.contains("sessions (expected 1 to"),
        "{stderr}"
    );
}
