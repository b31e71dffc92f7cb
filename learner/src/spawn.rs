//! Starting a simulated daemon when none answers, so that `learner …` works on a fresh
//! checkout with nothing else running. The child is stopped (SIGTERM, then SIGKILL after a
//! grace period) when the handle is dropped.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Why a daemon could not be started.
#[derive(Debug, thiserror::Error)]
pub enum SpawnError {
    /// No `rt-daemon` binary was found.
    #[error(
        "cannot find the rt-daemon binary (looked at $RT_DAEMON, next to this program, and on PATH); build it with `cargo build -p rt-daemon`"
    )]
    NotFound,
    /// It could not be started.
    #[error("cannot start {path}: {source}")]
    Start {
        /// The binary.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
}

/// A daemon this process started.
pub struct SpawnedDaemon {
    child: Child,
    log: PathBuf,
}

/// Where `rt-daemon` is: `$RT_DAEMON`, next to the current executable (cargo puts the
/// workspace's binaries together), or on PATH.
pub fn find_daemon() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("RT_DAEMON") {
        return Some(PathBuf::from(p));
    }
    let exe = std::env::current_exe().ok()?;
    let dir = exe.parent()?;
    for cand in [dir.join("rt-daemon"), dir.join("..").join("rt-daemon")] {
        if cand.is_file() {
            return Some(cand);
        }
    }
    std::env::var_os("PATH").and_then(|paths| {
        std::env::split_paths(&paths)
            .map(|p| p.join("rt-daemon"))
            .find(|p| p.is_file())
    })
}

impl SpawnedDaemon {
    /// Starts `rt-daemon run --backend sim --clock freerun --robot ROBOT [--model MODEL]`.
    pub fn start(robot: &str, model: Option<&Path>) -> Result<Self, SpawnError> {
        let path = find_daemon().ok_or(SpawnError::NotFound)?;
        let mut cmd = Command::new(&path);
        cmd.args([
            "run",
            "--backend",
            "sim",
            "--clock",
            "freerun",
            "--robot",
            robot,
        ]);
        if let Some(m) = model {
            cmd.arg("--model").arg(m);
        }
        // its messages go to a log file (a pipe nobody reads could fill up and block it)
        let log =
            std::env::temp_dir().join(format!("rt-daemon-{robot}-{}.log", std::process::id()));
        let stderr = std::fs::File::create(&log)
            .map(Stdio::from)
            .unwrap_or_else(|_| Stdio::null());
        cmd.stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(stderr);
        // the daemon ends with this process, even if it is killed without a chance to clean up
        // SAFETY: prctl is async-signal-safe; nothing else runs between fork and exec here.
        unsafe {
            use std::os::unix::process::CommandExt;
            cmd.pre_exec(|| {
                libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
                Ok(())
            });
        }
        let child = cmd
            .spawn()
            .map_err(|source| SpawnError::Start { path, source })?;
        Ok(Self { child, log })
    }

    /// What the daemon printed so far.
    pub fn messages(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// The child's pid.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Whether it is still running.
    pub fn is_running(&mut self) -> bool {
        matches!(self.child.try_wait(), Ok(None))
    }

    /// SIGTERM, wait up to `grace`, then SIGKILL.
    pub fn stop(&mut self, grace: Duration) {
        if !self.is_running() {
            return;
        }
        // SAFETY: signalling our own child by pid.
        unsafe { libc::kill(self.child.id() as libc::pid_t, libc::SIGTERM) };
        let start = Instant::now();
        while start.elapsed() < grace {
            if !self.is_running() {
                return;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for SpawnedDaemon {
    fn drop(&mut self) {
        self.stop(Duration::from_secs(3));
        let _ = std::fs::remove_file(&self.log);
    }
}
