//! The sd_notify integration, against a stand-in for systemd's notify socket: the daemon sends
//! READY=1 once it serves, WATCHDOG=1 while its RT loop runs, and STOPPING=1 on SIGTERM.

use std::os::unix::net::UnixDatagram;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[test]
fn ready_watchdog_and_stopping() {
    let dir = tempfile::tempdir().expect("a temp dir");
    let path = dir.path().join("notify.sock");
    let socket = UnixDatagram::bind(&path).expect("bind");
    socket
        .set_read_timeout(Some(Duration::from_millis(200)))
        .expect("timeout");
    let robot = tests::unique_robot("sd");
    let mut child = Command::new(tests::bin("rt-daemon"))
        .args([
            "run",
            "--backend",
            "sim",
            "--clock",
            "realtime",
            "--robot",
            &robot,
        ])
        .env("NOTIFY_SOCKET", &path)
        .env("WATCHDOG_USEC", "200000")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("rt-daemon starts");
    let mut seen: Vec<String> = Vec::new();
    let mut buf = [0u8; 256];
    let start = Instant::now();
    let mut terminated = false;
    while start.elapsed() < Duration::from_secs(20) {
        if let Ok(n) = socket.recv(&mut buf) {
            seen.push(String::from_utf8_lossy(&buf[..n]).into_owned());
        }
        let watchdogs = seen.iter().filter(|m| m.as_str() == "WATCHDOG=1").count();
        if !terminated && seen.iter().any(|m| m == "READY=1") && watchdogs >= 3 {
            // SAFETY: signalling our own child.
            unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGTERM) };
            terminated = true;
        }
        if seen.iter().any(|m| m == "STOPPING=1") {
            break;
        }
    }
    // after STOPPING=1 it exits by itself, with success
    let stop = Instant::now();
    let status = loop {
        if let Ok(Some(s)) = child.try_wait() {
            break Some(s);
        }
        if stop.elapsed() > Duration::from_secs(5) {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(10));
    };
    assert!(
        seen.iter().any(|m| m == "READY=1"),
        "no READY=1 in {seen:?}"
    );
    assert!(
        seen.iter().filter(|m| m.as_str() == "WATCHDOG=1").count() >= 3,
        "too few WATCHDOG=1 in {seen:?}"
    );
    assert!(
        seen.iter().any(|m| m == "STOPPING=1"),
        "no STOPPING=1 in {seen:?}"
    );
    assert_eq!(
        seen.iter().position(|m| m == "READY=1"),
        Some(0),
        "READY=1 must come first: {seen:?}"
    );
    let status = status.expect("the daemon exits within 5 s of SIGTERM");
    assert!(status.success(), "{status:?}");
}
