//! The daemon's latched state on disk: faults, the e-stop and whether the last run ended
//! cleanly, so that a crash, a SIGKILL, a watchdog restart or a power loss never brings the
//! robot back up enabled (architecture.md, "Safety state").
//!
//! The file (`<state dir>/<robot>.state.toml`, the state dir being systemd's
//! `StateDirectory=`) is written atomically — a temporary file in the same directory, fsync,
//! rename, fsync of the directory — by a thread of its own ([`Writer`]), never by the RT
//! thread, and never blocking the I/O thread (an fsync under I/O load can take long). The
//! daemon writes it once at start (`clean_shutdown = false`), on every change of its latched
//! state, and a last time after the robot reached its safe state on SIGTERM/SIGINT
//! (`clean_shutdown = true`).
//!
//! At start ([`startup`]), in this order:
//! - no file: the first start with this state directory → `Stopped` ([`ModeReason::FirstStart`]:
//!   the drives come up, not enabled, until the operator's `enable`);
//! - a file that does not parse → `Fault` ([`ModeReason::StateFileDamaged`]); one of another
//!   format, version or robot → `Fault` ([`ModeReason::StateFileForeign`]); the bad file is kept
//!   beside as `….bad` for inspection;
//! - `clean_shutdown = false` → `Fault` ([`ModeReason::UncleanExit`]), with whatever was latched;
//! - a clean shutdown in `Fault` → `Fault` with its reason; with the e-stop latched → `Stopped`
//!   with the e-stop; `Stopped` otherwise → `Stopped`, a leg that was held (a stop, the
//!   operator's hold or motion, a rejected start) awaiting enable (no start holds a leg by
//!   itself), a disabled one disabled;
//!   `Idle` → `Idle` on the simulated backend, and on a real one (CAN) `Stopped`
//!   ([`ModeReason::AwaitingEnable`]): no start walks the robot's drives to operation enabled
//!   with nobody there, unless `[can] enable_at_start` says so.
//!
//! In every case but `Idle` the drives are brought up but not to operation enabled, and
//! requests are refused (`NotReady`, with the reason) until `reset` (for a fault) and `enable`.
//!
//! Versions: 2 adds `backend_fault_detail` and `backend_fault_history` (the backend fault's
//! details and the faulted drive's error history, see [`Latched::backend_fault_detail`] and
//! [`Latched::backend_fault_history`]). A file of version 1, as the daemon before it wrote, is
//! read as it is, its details and history zeros: an upgrade comes up as the previous version left the
//! robot, never in fault as "foreign". A version above [`VERSION`] is foreign (a downgrade
//! does not guess at a newer layout).

use super::daemon_faults;
use serde::{Deserialize, Serialize};
use shm_schema::{Mode, ModeReason};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;

/// The `format` field of every state file.
pub const FORMAT: &str = "rt-daemon-state";
/// The version of the layout below (what this daemon writes).
pub const VERSION: u32 = 2;
/// The oldest version this daemon reads (1: without `backend_fault_detail`).
pub const OLDEST_READ_VERSION: u32 = 1;

/// What the daemon keeps across restarts.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Latched {
    /// The mode to come back to (`Running` is kept as `Idle`).
    pub mode: Mode,
    /// Why (the status's reason).
    pub reason: ModeReason,
    /// Latched fault bits (controller-core's and the daemon's, the e-stop included).
    pub faults: u32,
    /// The backend's latched fault code.
    pub backend_fault: u32,
    /// Its details ([`crate::backend::Backend::fault_detail`]); zeros when none, or when read
    /// from a version-1 file, which kept none.
    pub backend_fault_detail: [u32; 3],
    /// What the faulted device reported about it ([`crate::backend::Backend::fault_history`]:
    /// CAN, the drive's error history 0x1003 as canopen's `ErrorHistory::words`); zeros when
    /// none, or when read from a file that kept none.
    pub backend_fault_history: [u32; 6],
}

impl Latched {
    /// Nothing latched, enabled.
    pub const IDLE: Latched = Latched {
        mode: Mode::Idle,
        reason: ModeReason::None,
        faults: 0,
        backend_fault: 0,
        backend_fault_detail: [0; 3],
        backend_fault_history: [0; 6],
    };
}

/// The file's contents.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StateRecord {
    /// Always [`FORMAT`].
    pub format: String,
    /// [`VERSION`] when written; [`OLDEST_READ_VERSION`]..=[`VERSION`] when read.
    pub version: u32,
    /// The robot this daemon serves.
    pub robot: String,
    /// True only when written after the robot reached its safe state at a requested exit.
    pub clean_shutdown: bool,
    /// `idle`, `fault` or `stopped`.
    pub mode: String,
    /// The [`ModeReason`] code.
    pub reason: u32,
    /// The reason in words (for people reading the file; not read back).
    pub reason_text: String,
    /// Latched fault bits.
    pub faults: u32,
    /// The backend's fault code.
    pub backend_fault: u32,
    /// Its details (version 2; absent from version 1, read as zeros).
    #[serde(default)]
    pub backend_fault_detail: [u32; 3],
    /// The faulted drive's error history, six words (version 2; absent from version 1 and
    /// from the first builds of version 2, read as zeros).
    #[serde(default)]
    pub backend_fault_history: [u32; 6],
    /// The writing process.
    pub pid: u32,
    /// When it was written, ms since the Unix epoch.
    pub written_unix_ms: u64,
}

impl StateRecord {
    /// The record of `latched` for `robot`.
    pub fn new(robot: &str, latched: &Latched, clean_shutdown: bool) -> Self {
        let mode = match latched.mode {
            Mode::Running => Mode::Idle,
            m => m,
        };
        Self {
            format: FORMAT.into(),
            version: VERSION,
            robot: robot.into(),
            clean_shutdown,
            mode: mode.name().into(),
            reason: latched.reason as u32,
            reason_text: latched.reason.text().into(),
            faults: latched.faults,
            backend_fault: latched.backend_fault,
            backend_fault_detail: latched.backend_fault_detail,
            backend_fault_history: latched.backend_fault_history,
            pid: std::process::id(),
            written_unix_ms: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_millis() as u64),
        }
    }
}

/// Why a state file cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum StateFileError {
    /// It cannot be read (other than not existing).
    #[error("{path}: cannot read the state file: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// It does not parse as a state file.
    #[error("{path}: damaged state file: {source}")]
    Damaged {
        /// The file.
        path: PathBuf,
        /// The parser's message (with line and column).
        source: toml::de::Error,
    },
    /// It parses, but is not ours.
    #[error("{path}: not this daemon's state file: {problem}")]
    Foreign {
        /// The file.
        path: PathBuf,
        /// What does not match.
        problem: String,
    },
    /// It cannot be written.
    #[error("{path}: cannot write the state file: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
}

/// The state file of `robot` in `dir`.
pub fn path_in(dir: &Path, robot: &str) -> PathBuf {
    dir.join(format!("{robot}.state.toml"))
}

/// Reads the state file: `Ok(None)` when there is none.
pub fn load(path: &Path, robot: &str) -> Result<Option<StateRecord>, StateFileError> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(source) => {
            return Err(StateFileError::Read {
                path: path.into(),
                source,
            });
        }
    };
    let r: StateRecord = toml::from_str(&text).map_err(|source| StateFileError::Damaged {
        path: path.into(),
        source,
    })?;
    let foreign = |problem: String| {
        Err(StateFileError::Foreign {
            path: path.into(),
            problem,
        })
    };
    if r.format != FORMAT {
        return foreign(format!("format `{}`, expected `{FORMAT}`", r.format));
    }
    if !(OLDEST_READ_VERSION..=VERSION).contains(&r.version) {
        return foreign(format!(
            "version {}, this daemon reads {OLDEST_READ_VERSION} to {VERSION}",
            r.version
        ));
    }
    if r.robot != robot {
        return foreign(format!("robot `{}`, this daemon serves `{robot}`", r.robot));
    }
    if !matches!(r.mode.as_str(), "idle" | "fault" | "stopped") {
        return Err(StateFileError::Foreign {
            path: path.into(),
            problem: format!("mode `{}` (idle, fault or stopped)", r.mode),
        });
    }
    if ModeReason::from_code(r.reason).is_none() {
        return foreign(format!("unknown reason code {}", r.reason));
    }
    Ok(Some(r))
}

/// What the daemon starts with, decided from what [`load`] found (see the module docs);
/// `hold_idle`: a clean shutdown in `Idle` comes back `Stopped`, awaiting the operator's
/// enable (a real backend's start).
pub fn startup(found: &Result<Option<StateRecord>, StateFileError>, hold_idle: bool) -> Latched {
    let r = match found {
        Ok(None) => {
            return Latched {
                mode: Mode::Stopped,
                reason: ModeReason::FirstStart,
                ..Latched::IDLE
            };
        }
        Ok(Some(r)) => r,
        Err(StateFileError::Foreign { .. }) => return fault(ModeReason::StateFileForeign),
        Err(_) => return fault(ModeReason::StateFileDamaged),
    };
    let reason = ModeReason::from_code(r.reason).unwrap_or(ModeReason::None);
    let kept = |mode, reason| Latched {
        mode,
        reason,
        faults: r.faults,
        backend_fault: r.backend_fault,
        // a version-1 file has none (zeros), and details never outlive their code
        backend_fault_detail: if r.backend_fault == 0 {
            [0; 3]
        } else {
            r.backend_fault_detail
        },
        backend_fault_history: if r.backend_fault == 0 {
            [0; 6]
        } else {
            r.backend_fault_history
        },
    };
    if !r.clean_shutdown {
        return kept(Mode::Fault, ModeReason::UncleanExit);
    }
    match r.mode.as_str() {
        "fault" => kept(Mode::Fault, reason),
        _ if r.faults & daemon_faults::ESTOP != 0 => kept(Mode::Stopped, ModeReason::EStop),
        _ if r.faults != 0 || r.backend_fault != 0 => {
            kept(Mode::Fault, ModeReason::LatchedBeforeRestart)
        }
        // a leg that was held (a stop, the operator's hold or motion) is not held again by a
        // start alone: the drives wait for the operator's enable
        "stopped" => Latched {
            mode: Mode::Stopped,
            reason: match reason {
                ModeReason::None
                | ModeReason::StopCommand
                | ModeReason::Holding
                | ModeReason::Moving
                | ModeReason::StartPoseNotReached => ModeReason::AwaitingEnable,
                r => r,
            },
            ..Latched::IDLE
        },
        _ if hold_idle => Latched {
            mode: Mode::Stopped,
            reason: ModeReason::AwaitingEnable,
            ..Latched::IDLE
        },
        _ => Latched::IDLE,
    }
}

/// In fault for `reason`, with nothing latched (the file could not be used).
fn fault(reason: ModeReason) -> Latched {
    Latched {
        mode: Mode::Fault,
        reason,
        ..Latched::IDLE
    }
}

/// Writes `record` to `path` atomically: a new temporary file beside it (created exclusively,
/// mode 0600), fsync, rename over `path`, fsync of the directory.
pub fn write_atomic(path: &Path, record: &StateRecord) -> Result<(), StateFileError> {
    let err = |source| StateFileError::Write {
        path: path.into(),
        source,
    };
    let text = toml::to_string(record).map_err(|e| err(std::io::Error::other(e)))?;
    super::atomic_file::write_text_atomic(
        path,
        "# rt-daemon's latched state (faults, e-stop, clean shutdown); written by the daemon, do not edit\n",
        &text,
    )
    .map_err(err)
}

/// Moves a file that could not be used aside (`….bad`) so that it can be inspected; the
/// daemon then writes its own.
pub fn keep_bad(path: &Path) -> std::io::Result<PathBuf> {
    let mut bad = path.as_os_str().to_owned();
    bad.push(".bad");
    let bad = PathBuf::from(bad);
    std::fs::rename(path, &bad)?;
    Ok(bad)
}

/// The writer thread: takes records, coalesces bursts to the newest, writes each atomically.
/// A failed write raises a flag ([`Writer::take_failed`]) (the I/O thread turns it into a latched fault:
/// a latch that would not survive a restart is no latch).
pub struct Writer {
    tx: Option<mpsc::Sender<StateRecord>>,
    thread: Option<std::thread::JoinHandle<()>>,
    failed: Arc<AtomicBool>,
    path: PathBuf,
}

impl Writer {
    /// Starts the thread for `path`.
    pub fn start(path: PathBuf) -> std::io::Result<Self> {
        let (tx, rx) = mpsc::channel::<StateRecord>();
        let failed = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&failed);
        let p = path.clone();
        let thread = std::thread::Builder::new()
            .name("state".into())
            .spawn(move || {
                while let Ok(mut record) = rx.recv() {
                    while let Ok(newer) = rx.try_recv() {
                        record = newer;
                    }
                    if let Err(e) = write_atomic(&p, &record) {
                        eprintln!("rt-daemon: {e}");
                        flag.store(true, Ordering::Release);
                    }
                }
            })?;
        Ok(Self {
            tx: Some(tx),
            thread: Some(thread),
            failed,
            path,
        })
    }

    /// Queues `record` (never blocks).
    pub fn write(&self, record: StateRecord) {
        if let Some(tx) = &self.tx {
            let _ = tx.send(record);
        }
    }

    /// Whether a write failed since the last call (and clears it).
    pub fn take_failed(&self) -> bool {
        self.failed.swap(false, Ordering::AcqRel)
    }

    /// Writes `last` after everything queued, waits for it, and ends the thread; the result
    /// of that last write.
    pub fn finish(mut self, last: StateRecord) -> Result<(), StateFileError> {
        drop(self.tx.take());
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        write_atomic(&self.path, &last)
    }
}

impl Drop for Writer {
    fn drop(&mut self) {
        drop(self.tx.take());
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(clean: bool, mode: Mode, reason: ModeReason, faults: u32) -> StateRecord {
        StateRecord::new(
            "leg0",
            &Latched {
                mode,
                reason,
                faults,
                ..Latched::IDLE
            },
            clean,
        )
    }

    #[test]
    fn what_a_start_comes_up_with() {
        let cases = [
            (
                record(true, Mode::Idle, ModeReason::None, 0),
                Mode::Idle,
                ModeReason::None,
            ),
            (
                record(true, Mode::Running, ModeReason::None, 0),
                Mode::Idle,
                ModeReason::None,
            ),
            (
                record(false, Mode::Idle, ModeReason::None, 0),
                Mode::Fault,
                ModeReason::UncleanExit,
            ),
            (
                record(true, Mode::Stopped, ModeReason::EStop, daemon_faults::ESTOP),
                Mode::Stopped,
                ModeReason::EStop,
            ),
            (
                record(
                    true,
                    Mode::Fault,
                    ModeReason::Backend,
                    daemon_faults::BACKEND,
                ),
                Mode::Fault,
                ModeReason::Backend,
            ),
            // a held leg is not held again by a start alone; a disabled one stays disabled
            (
                record(true, Mode::Stopped, ModeReason::StopCommand, 0),
                Mode::Stopped,
                ModeReason::AwaitingEnable,
            ),
            (
                record(true, Mode::Stopped, ModeReason::Holding, 0),
                Mode::Stopped,
                ModeReason::AwaitingEnable,
            ),
            (
                record(true, Mode::Stopped, ModeReason::Moving, 0),
                Mode::Stopped,
                ModeReason::AwaitingEnable,
            ),
            (
                record(true, Mode::Stopped, ModeReason::Disabled, 0),
                Mode::Stopped,
                ModeReason::Disabled,
            ),
            (
                record(true, Mode::Idle, ModeReason::None, 1),
                Mode::Fault,
                ModeReason::LatchedBeforeRestart,
            ),
        ];
        for (r, mode, reason) in cases.clone() {
            let l = startup(&Ok(Some(r.clone())), false);
            assert_eq!((l.mode, l.reason), (mode, reason), "{r:?}");
            assert_eq!(l.faults, r.faults, "what was latched stays latched");
        }
        let first = startup(&Ok(None), false);
        assert_eq!(
            (first.mode, first.reason),
            (Mode::Stopped, ModeReason::FirstStart)
        );
        // on a real backend a clean idle shutdown comes back held, awaiting the enable; the
        // other cases are the same
        for (r, mode, reason) in cases {
            let l = startup(&Ok(Some(r.clone())), true);
            let want = match (mode, reason) {
                (Mode::Idle, _) => (Mode::Stopped, ModeReason::AwaitingEnable),
                other => other,
            };
            assert_eq!((l.mode, l.reason), want, "{r:?}");
        }
    }

    #[test]
    fn a_written_file_reads_back_and_bad_files_are_faults() {
        let dir = tempfile::tempdir().expect("a temporary directory");
        let path = path_in(dir.path(), "leg0");
        assert!(matches!(load(&path, "leg0"), Ok(None)));
        let r = record(true, Mode::Stopped, ModeReason::EStop, daemon_faults::ESTOP);
        write_atomic(&path, &r).expect("written");
        assert_eq!(load(&path, "leg0").expect("readable"), Some(r));
        // only the file itself is left in the directory (no temporary files)
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .expect("listable")
            .map(|e| e.expect("entry").file_name())
            .collect();
        assert_eq!(names.len(), 1, "{names:?}");

        let other = load(&path, "leg1");
        assert!(
            matches!(other, Err(StateFileError::Foreign { .. })),
            "{other:?}"
        );
        assert_eq!(startup(&other, false).reason, ModeReason::StateFileForeign);

        std::fs::write(&path, "format = \"rt-daemon-state\"\nversion = ").expect("written");
        let damaged = load(&path, "leg0");
        let msg = damaged
            .as_ref()
            .map_err(|e| e.to_string())
            .expect_err("damaged");
        assert!(msg.contains("line"), "the parser's position: {msg}");
        assert_eq!(startup(&damaged, false).mode, Mode::Fault);
        assert_eq!(
            startup(&damaged, false).reason,
            ModeReason::StateFileDamaged
        );

        let text = toml::to_string(&record(true, Mode::Idle, ModeReason::None, 0))
            .expect("serialisable")
            .replace("version = 2", "version = 7");
        std::fs::write(&path, text).expect("written");
        assert_eq!(
            startup(&load(&path, "leg0"), false).reason,
            ModeReason::StateFileForeign
        );
        let bad = keep_bad(&path).expect("moved aside");
        assert!(bad.is_file() && !path.exists());
    }

    /// A state file of version 1, byte for byte as the daemon before version 2 wrote it (its
    /// `StateRecord` through `toml::to_string`, after the header line): a backend fault (SDO
    /// aborted on node 1) latched at a clean shutdown.
    const VERSION_1_BACKEND_FAULT: &str = "\
# rt-daemon's latched state (faults, e-stop, clean shutdown); written by the daemon, do not edit
format = \"rt-daemon-state\"
version = 1
robot = \"leg0\"
clean_shutdown = true
mode = \"fault\"
reason = 3
reason_text = \"the backend failed\"
faults = 65536
backend_fault = 1281
pid = 4242
written_unix_ms = 1766390400000
";

    /// An upgrade must not start the robot in fault as "foreign": a version-1 file reads, and
    /// the start comes up as it would have before (the fault and its code kept, no details);
    /// so do version 1's idle and e-stop files (tests/src/lib.rs writes the idle one).
    #[test]
    fn a_version_1_file_is_read_as_the_previous_daemon_left_it() {
        let dir = tempfile::tempdir().expect("a temporary directory");
        let path = path_in(dir.path(), "leg0");
        std::fs::write(&path, VERSION_1_BACKEND_FAULT).expect("written");
        let found = load(&path, "leg0");
        let r = found.as_ref().expect("readable").as_ref().expect("there");
        assert_eq!(
            (r.version, r.backend_fault_detail, r.backend_fault_history),
            (1, [0; 3], [0; 6])
        );
        assert_eq!(
            startup(&found, false),
            Latched {
                mode: Mode::Fault,
                reason: ModeReason::Backend,
                faults: daemon_faults::BACKEND,
                backend_fault: 0x0501,
                backend_fault_detail: [0; 3],
                backend_fault_history: [0; 6],
            }
        );
        let idle = VERSION_1_BACKEND_FAULT
            .replace("mode = \"fault\"", "mode = \"idle\"")
            .replace("reason = 3", "reason = 0")
            .replace("faults = 65536", "faults = 0")
            .replace("backend_fault = 1281", "backend_fault = 0");
        std::fs::write(&path, &idle).expect("written");
        assert_eq!(startup(&load(&path, "leg0"), false), Latched::IDLE);
        let estop = VERSION_1_BACKEND_FAULT
            .replace("mode = \"fault\"", "mode = \"stopped\"")
            .replace("reason = 3", "reason = 2")
            .replace(
                "faults = 65536",
                &format!("faults = {}", daemon_faults::ESTOP),
            )
            .replace("backend_fault = 1281", "backend_fault = 0");
        std::fs::write(&path, &estop).expect("written");
        let l = startup(&load(&path, "leg0"), false);
        assert_eq!(
            (l.mode, l.reason, l.faults),
            (Mode::Stopped, ModeReason::EStop, daemon_faults::ESTOP)
        );
        // unclean: in fault, with what was latched
        std::fs::write(
            &path,
            VERSION_1_BACKEND_FAULT.replace("clean_shutdown = true", "clean_shutdown = false"),
        )
        .expect("written");
        let l = startup(&load(&path, "leg0"), false);
        assert_eq!(
            (l.mode, l.reason, l.backend_fault),
            (Mode::Fault, ModeReason::UncleanExit, 0x0501)
        );
    }

    /// Version 2 keeps the details beside the code; a file of a later version is foreign.
    #[test]
    fn the_details_are_kept_and_a_newer_version_is_foreign() {
        let dir = tempfile::tempdir().expect("a temporary directory");
        let path = path_in(dir.path(), "leg0");
        let latched = Latched {
            mode: Mode::Fault,
            reason: ModeReason::Backend,
            faults: daemon_faults::BACKEND,
            backend_fault: 0x0501,
            backend_fault_detail: [0x6060 << 8, 0x0609_0030, 0],
            backend_fault_history: [0; 6],
        };
        write_atomic(&path, &StateRecord::new("leg0", &latched, true)).expect("written");
        let text = std::fs::read_to_string(&path).expect("readable");
        assert!(text.contains("version = 2\n"), "{text}");
        assert!(
            text.contains("backend_fault_detail = [6316032, 101253168, 0]"),
            "{text}"
        );
        assert_eq!(startup(&load(&path, "leg0"), false), latched);

        std::fs::write(&path, text.replace("version = 2", "version = 3")).expect("written");
        let newer = load(&path, "leg0");
        let msg = newer
            .as_ref()
            .map_err(|e| e.to_string())
            .expect_err("foreign");
        assert!(msg.contains("version 3, this daemon reads 1 to 2"), "{msg}");
        assert_eq!(startup(&newer, false).reason, ModeReason::StateFileForeign);
        assert_eq!(startup(&newer, false).mode, Mode::Fault);
        std::fs::write(&path, text.replace("version = 2", "version = 0")).expect("written");
        assert_eq!(
            startup(&load(&path, "leg0"), false).reason,
            ModeReason::StateFileForeign
        );
    }

    /// Version 2 keeps the faulted drive's error history beside the fault (an EMCY of the
    /// knee, one entry read); a version-2 file without it (as the first builds of version 2
    /// wrote) reads with none, and a history never outlives its fault.
    #[test]
    fn the_error_history_is_kept_with_its_fault() {
        let dir = tempfile::tempdir().expect("a temporary directory");
        let path = path_in(dir.path(), "leg0");
        let history = canopen::master::ErrorHistory {
            node: canopen::NodeId::new(2).expect("a node id"),
            count: Some(1),
            entries: [0x0012_2310, 0, 0, 0, 0],
            len: 1,
            done: true,
        };
        let latched = Latched {
            mode: Mode::Fault,
            reason: ModeReason::Backend,
            faults: daemon_faults::BACKEND,
            backend_fault: 2 << 8 | 2,
            backend_fault_detail: [0x2310, 0, 0],
            backend_fault_history: history.words(),
        };
        write_atomic(&path, &StateRecord::new("leg0", &latched, true)).expect("written");
        let text = std::fs::read_to_string(&path).expect("readable");
        assert!(text.contains("version = 2\n"), "{text}");
        let words = history.words().map(|w| w.to_string()).join(", ");
        assert!(
            text.contains(&format!("backend_fault_history = [{words}]")),
            "{text}"
        );
        let back = startup(&load(&path, "leg0"), false);
        assert_eq!(back, latched);
        assert_eq!(
            canopen::master::ErrorHistory::from_words(back.backend_fault_history),
            Some(history)
        );

        // without the key: no history
        let without: String = text
            .lines()
            .filter(|l| !l.starts_with("backend_fault_history"))
            .map(|l| format!("{l}\n"))
            .collect();
        assert_ne!(without, text);
        std::fs::write(&path, &without).expect("written");
        assert_eq!(
            startup(&load(&path, "leg0"), false),
            Latched {
                backend_fault_history: [0; 6],
                ..latched.clone()
            }
        );
        // a history beside no fault is dropped, as details are
        std::fs::write(
            &path,
            text.replace("backend_fault = 514", "backend_fault = 0"),
        )
        .expect("written");
        let l = startup(&load(&path, "leg0"), false);
        assert_eq!(
            (l.backend_fault, l.backend_fault_history),
            (0, [0; 6]),
            "{l:?}"
        );
    }

    #[test]
    fn the_writer_writes_the_newest_and_the_last_record() {
        let dir = tempfile::tempdir().expect("a temporary directory");
        let path = path_in(dir.path(), "leg0");
        let w = Writer::start(path.clone()).expect("thread");
        for f in 0..50 {
            w.write(record(false, Mode::Fault, ModeReason::Controller, f));
        }
        w.finish(record(true, Mode::Idle, ModeReason::None, 0))
            .expect("last write");
        let r = load(&path, "leg0").expect("readable").expect("there");
        assert!(r.clean_shutdown);
        assert_eq!(r.faults, 0);
    }

    #[test]
    fn an_unwritable_directory_is_reported() {
        let w = Writer::start(PathBuf::from(
            "/nonexistent-dir-of-rt-daemon/leg0.state.toml",
        ))
        .expect("thread");
        w.write(record(false, Mode::Idle, ModeReason::None, 0));
        let e = w.finish(record(true, Mode::Idle, ModeReason::None, 0));
        assert!(matches!(e, Err(StateFileError::Write { .. })), "{e:?}");
    }
}
