//! The learner's MCAP traces read back with the independent Python reader (PyPI `mcap`): every
//! channel, schema, message count, field and metadata record checked against the CSV trace of
//! the same rollout (`tests/python/check_mcap_trace.py`; the simulated daemon is deterministic,
//! so a second rollout of the same policy gives the same samples bit for bit).
//!
//! The reader is installed with pip into a venv under `target/` on first use; where pip cannot
//! install it (no index reachable), the tests say so and skip.

use std::path::{Path, PathBuf};
use std::process::Command;
use tests::{learner, unique_robot, workspace_root};

/// The venv's python with `mcap` importable, installing it if needed; `None` (with the reason
/// on stderr) if pip cannot.
fn python_with_mcap() -> Option<PathBuf> {
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| workspace_root().join("target"));
    let venv = target.join("mcap-venv");
    let python = |dir: &Path| dir.join("bin").join("python");
    let imports = |py: &Path| {
        Command::new(py)
            .args(["-c", "import mcap.reader"])
            .output()
            .is_ok_and(|o| o.status.success())
    };
    if imports(&python(&venv)) {
        return Some(python(&venv));
    }
    // built beside and renamed into place, so that tests in parallel processes never see a
    // half-installed venv (a venv finds itself through its python's path: it survives the move)
    let tmp = target.join(format!("mcap-venv.tmp-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    let step = |what: &str, cmd: &mut Command| -> Result<(), String> {
        let o = cmd.output().map_err(|e| format!("{what}: {e}"))?;
        if o.status.success() {
            Ok(())
        } else {
            Err(format!(
                "{what}: {}",
                String::from_utf8_lossy(&o.stderr).trim()
            ))
        }
    };
    let made = step(
        "python3 -m venv",
        Command::new("python3").arg("-m").arg("venv").arg(&tmp),
    )
    .and_then(|()| {
        step(
            "pip install mcap",
            Command::new(python(&tmp)).args(["-m", "pip", "install", "--quiet", "mcap"]),
        )
    });
    if let Err(e) = made {
        let _ = std::fs::remove_dir_all(&tmp);
        eprintln!("SKIPPED: the Python mcap reader could not be installed ({e})");
        return None;
    }
    if std::fs::rename(&tmp, &venv).is_err() {
        // another test process was first
        let _ = std::fs::remove_dir_all(&tmp);
    }
    assert!(
        imports(&python(&venv)),
        "{}: mcap was installed but does not import",
        venv.display()
    );
    Some(python(&venv))
}

/// Runs the checker on an MCAP trace and the CSV of the same rollout; returns its report.
fn check(python: &Path, mcap: &Path, csv: &Path, task: &str) -> serde_json::Value {
    let script = workspace_root().join("tests/python/check_mcap_trace.py");
    let o = Command::new(python)
        .arg(&script)
        .arg(mcap)
        .arg(csv)
        .arg(task)
        .output()
        .expect("python runs");
    assert!(
        o.status.success(),
        "{} against {}: {}",
        mcap.display(),
        csv.display(),
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).expect("the checker's JSON")
}

fn s(p: &Path) -> &str {
    p.to_str().expect("utf-8")
}

/// `learner eval --trace` of both a jump and hopping, once as MCAP and once as CSV: the MCAP
/// file has one message per tick on each channel (the sample count `eval` reports), and every
/// value the CSV has.
#[test]
fn eval_traces_read_back_with_the_python_mcap_reader() {
    let Some(python) = python_with_mcap() else {
        return;
    };
    let dir = tempfile::tempdir().expect("a temp dir");
    for task in ["vertical-jump", "hop"] {
        let robot = unique_robot("mcap");
        let (m, c) = (
            dir.path().join(format!("{task}.mcap")),
            dir.path().join(format!("{task}.csv")),
        );
        let mut samples = Vec::new();
        for path in [&m, &c] {
            let (ok, stdout, stderr) = learner(&[
                "eval",
                "--sim",
                "--task",
                task,
                "--robot",
                &robot,
                "--trace",
                s(path),
                "--json",
            ]);
            assert!(ok, "{stderr}");
            let v: serde_json::Value = serde_json::from_str(stdout.trim()).expect("JSON");
            samples.push(v["samples"].as_u64().expect("samples"));
        }
        assert_eq!(samples[0], samples[1], "the rollout is deterministic");
        assert!(
            std::fs::read(&m)
                .expect("the MCAP trace")
                .starts_with(b"\x89MCAP0\r\n"),
            "{} is not MCAP",
            m.display()
        );
        let r = check(&python, &m, &c, task);
        assert_eq!(r["messages"]["/leg/state"], samples[0]);
        assert_eq!(r["messages"]["/tf"], samples[0]);
        assert_eq!(r["outcome"]["outcome"], "completed");
        let params = if task == "hop" { 7 } else { 10 };
        assert_eq!(r["policy_parameters"], params);
    }
}

/// `--trace-format` overrides the extension; a name without a known extension and no
/// `--trace-format` is refused before anything runs.
#[test]
fn the_trace_format_flag_overrides_the_extension() {
    let dir = tempfile::tempdir().expect("a temp dir");
    let robot = unique_robot("mcapfmt");
    let out = dir.path().join("trace.out");
    let (ok, _, stderr) = learner(&[
        "eval",
        "--sim",
        "--task",
        "vertical-jump",
        "--robot",
        &robot,
        "--trace",
        s(&out),
    ]);
    assert!(!ok, "a trace without a format was accepted");
    assert!(stderr.contains("--trace-format"), "{stderr}");
    assert!(!out.exists());
    let (ok, _, stderr) = learner(&[
        "eval",
        "--sim",
        "--task",
        "vertical-jump",
        "--robot",
        &robot,
        "--trace",
        s(&out),
        "--trace-format",
        "mcap",
    ]);
    assert!(ok, "{stderr}");
    let bytes = std::fs::read(&out).expect("the trace");
    assert!(bytes.starts_with(b"\x89MCAP0\r\n"), "not MCAP");
}

/// A run directory's traces are MCAP by default and CSV when asked; the same seeded run gives
/// the same rollouts, so each MCAP trace checks against the other run's CSV.
#[test]
fn run_directory_traces_are_mcap_by_default_and_csv_when_asked() {
    let Some(python) = python_with_mcap() else {
        return;
    };
    let dir = tempfile::tempdir().expect("a temp dir");
    let robot = unique_robot("mcaprun");
    let (a, b) = (dir.path().join("mcap"), dir.path().join("csv"));
    let args = [
        "vertical-jump",
        "--sim",
        "--updates",
        "1",
        "--rollouts",
        "3",
        "--reuse",
        "1",
        "--seed",
        "3",
        "--robot",
        &robot,
        "--json",
    ];
    let mut summaries = Vec::new();
    for (out, extra) in [(&a, &[][..]), (&b, &["--trace-format", "csv"][..])] {
        let mut all: Vec<&str> = args.to_vec();
        all.extend_from_slice(&["--out", s(out)]);
        all.extend_from_slice(extra);
        let (ok, stdout, stderr) = learner(&all);
        assert!(ok, "{stderr}");
        summaries.push(serde_json::from_str::<serde_json::Value>(stdout.trim()).expect("JSON"));
    }
    assert_eq!(summaries[0]["trace_format"], "mcap");
    assert_eq!(summaries[1]["trace_format"], "csv");
    assert!(summaries[0]["trace_write_s"].as_f64().expect("timed") > 0.0);
    for name in ["trace_initial", "trace_learned"] {
        assert!(!a.join(format!("{name}.csv")).exists());
        assert!(!b.join(format!("{name}.mcap")).exists());
        let r = check(
            &python,
            &a.join(format!("{name}.mcap")),
            &b.join(format!("{name}.csv")),
            "vertical-jump",
        );
        assert!(r["rows"].as_u64().expect("rows") > 0);
        assert_eq!(r["messages"]["/leg/state"], r["rows"]);
    }
}
