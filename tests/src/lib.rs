//! End-to-end tests across processes live in `tests/tests/`; this library only holds what they
//! share: finding the workspace's binaries, and daemons that are always stopped (SIGKILL on
//! drop, so that a failing test leaves nothing running).
//!
//! The tests run the debug binaries of `rt-daemon` and `learner`; `scripts/test` builds them
//! first (`cargo build -p rt-daemon -p learner`).
#![warn(missing_docs)]

use learner::client::DaemonClient;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::Duration;

/// The workspace root.
pub fn workspace_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// A workspace binary (`target/debug/NAME`, or under `$CARGO_TARGET_DIR`).
pub fn bin(name: &str) -> PathBuf {
    let target = std::env::var_os("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| workspace_root().join("target"));
    let p = target.join("debug").join(name);
    assert!(
        p.is_file(),
        "{} is missing: build it first (cargo build -p rt-daemon -p learner)",
        p.display()
    );
    p
}

/// A robot name no other test uses (services are per robot name).
pub fn unique_robot(tag: &str) -> String {
    static N: AtomicU32 = AtomicU32::new(0);
    format!(
        "t{}-{tag}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    )
}

/// An rt-daemon child process; killed (SIGKILL) when dropped unless stopped before.
pub struct Daemon {
    /// The child.
    pub child: Child,
    /// Its robot name.
    pub robot: String,
}

impl Daemon {
    /// Starts `rt-daemon run --backend sim --clock CLOCK --robot ROBOT` and waits until it
    /// publishes its status.
    pub fn start(robot: &str, clock: &str) -> Daemon {
        let child = Command::new(bin("rt-daemon"))
            .args([
                "run",
                "--backend",
                "sim",
                "--clock",
                clock,
                "--robot",
                robot,
            ])
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("rt-daemon starts");
        let d = Daemon {
            child,
            robot: robot.into(),
        };
        let mut c = DaemonClient::connect(robot).expect("iceoryx2 services");
        c.wait_for_daemon(Duration::from_secs(20))
            .expect("the daemon publishes its status");
        d
    }

    /// A client for this daemon's robot.
    pub fn client(&self) -> DaemonClient {
        let mut c = DaemonClient::connect(&self.robot).expect("iceoryx2 services");
        c.wait_for_daemon(Duration::from_secs(5))
            .expect("the daemon answers");
        c
    }

    /// SIGKILL, and reap.
    pub fn kill(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }

    /// SIGTERM; the exit status after at most `grace`.
    pub fn terminate(&mut self, grace: Duration) -> Option<std::process::ExitStatus> {
        // SAFETY: signalling our own child.
        unsafe { libc::kill(self.child.id() as libc::pid_t, libc::SIGTERM) };
        let start = std::time::Instant::now();
        while start.elapsed() < grace {
            if let Ok(Some(s)) = self.child.try_wait() {
                return Some(s);
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        None
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        self.kill();
    }
}

/// Runs `learner ARGS`; returns (success, stdout, stderr).
pub fn learner(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(bin("learner"))
        .args(args)
        .stdin(Stdio::null())
        .output()
        .expect("the learner runs");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}
