//! The binaries say which IPC schema they speak: `scripts/scarleth-link` names the services it
//! bridges from `learner --version` on a workstation and `rt-daemon --version` on the robot
//! PC ("0.1.0 (IPC schema 8)"), so a link follows an upgrade instead of a number copied into
//! the script (issue 21). `scripts/two-host-test`'s `schema-version` checks the links it writes.

use std::process::Command;

/// What scarleth-link looks for (its `sed` expression): ` (IPC schema N)`.
fn schema_suffix() -> String {
    format!(" (IPC schema {})", shm_schema::SCHEMA_VERSION)
}

#[test]
fn learner_version_names_the_schema() {
    let out = Command::new(tests::bin("learner"))
        .arg("--version")
        .output()
        .expect("the learner runs");
    assert!(out.status.success(), "{out:?}");
    let text = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        text.trim(),
        format!("learner {}{}", env!("CARGO_PKG_VERSION"), schema_suffix())
    );
}

/// The string rt-daemon's `--version` is made of (its clap definition takes it).
#[test]
fn the_daemons_version_string_names_the_schema() {
    assert_eq!(
        rt_daemon::VERSION_WITH_SCHEMA,
        format!("{}{}", env!("CARGO_PKG_VERSION"), schema_suffix())
    );
}
