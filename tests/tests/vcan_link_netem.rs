//! The link to a workstation over a bad cable: `scripts/two-host-test` in the QEMU guest of
//! `scripts/vm-can-test`, whose Debian kernel has `sch_netem` (this host's has not), with netem
//! delaying every packet on both ends of the namespaces' veth pair by 2 ms ± 1 ms and dropping
//! 1 %: an eval and a short learning session through the link give the local results (the
//! simulator is deterministic: an update lost or run twice would change them). (Pulling the
//! cable is tested on the host: `scripts/two-host-test`, netns-cut-resume.)
//!
//! Ignored on the host (no netem there); the harness runs it with `--ignored` and the tunnel
//! binary built on the host (`SCARLETH_TUNNEL`). Timing under TCG is meaningless: function
//! only. Prints the script's measurements as `report link-netem …` lines.

use std::process::Command;

#[test]
#[ignore = "needs netem: scripts/vm-can-test"]
fn the_link_over_a_delaying_lossy_cable_loses_no_update() {
    assert!(
        std::env::var_os("SCARLETH_TUNNEL").is_some(),
        "no tunnel binary: run scripts/two-host-test on the host once (it builds it)"
    );
    let out = Command::new(tests::workspace_root().join("scripts/two-host-test"))
        .args([
            "--only",
            "schema-version,eval-same-as-local,netem-session",
            "--netem",
            "delay 2ms 1ms loss 1%",
            "--link-timeout",
            "120",
        ])
        .env("RT_DAEMON", tests::bin("rt-daemon"))
        .env("LEARNER", tests::bin("learner"))
        .output()
        .expect("two-host-test runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    for line in stdout.lines() {
        if let Some(m) = line.strip_prefix("# ") {
            println!("report link-netem {m}");
        }
    }
    assert!(
        out.status.success() && stdout.contains(" 0 failed"),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
}
