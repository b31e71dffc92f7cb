//! A soft latency check: 5 s of the RT loop at 1 kHz on the simulated robot (realtime clock,
//! jump rollouts back to back) completes with under 1 % overruns, no allocation and no minor
//! page fault in the loop. The hard numbers come from `scripts/bench-latency`, as ratios to
//! cyclictest in the same run: this host is shared and not PREEMPT_RT.

use std::process::Command;

#[test]
fn five_seconds_at_one_kilohertz() {
    let out = Command::new(tests::bin("rt-daemon"))
        .args(["latency", "--duration-s", "5", "--json"])
        .output()
        .expect("rt-daemon latency runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON line");
    println!("{v}");
    let cycles = v["cycles"].as_u64().expect("cycles");
    let overruns = v["overruns"].as_u64().expect("overruns");
    assert!(cycles >= 5000, "{v}");
    assert!(
        (overruns as f64) < 0.01 * cycles as f64,
        "{overruns} overruns in {cycles} cycles"
    );
    assert_eq!(v["allocations_in_loop"], 0, "{v}");
    assert_eq!(v["minor_faults_in_loop"], 0, "{v}");
}
