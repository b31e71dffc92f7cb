//! The daemon's status (daemon → anyone), published about every 100 ms and after each rollout.

use crate::{SCHEMA_VERSION, SchemaError};
use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;

/// What the daemon is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum Mode {
    /// Enabled, waiting for a request (the robot holds still).
    Idle = 1,
    /// Running a rollout.
    Running = 2,
    /// In the safe state after a fault; only a reset command leaves it.
    Fault = 3,
    /// Disabled by a stop or e-stop command; enable (after reset, for an e-stop) leaves it.
    Stopped = 4,
}

impl Mode {
    /// The mode of a wire code.
    pub fn from_code(code: u32) -> Option<Mode> {
        match code {
            1 => Some(Mode::Idle),
            2 => Some(Mode::Running),
            3 => Some(Mode::Fault),
            4 => Some(Mode::Stopped),
            _ => None,
        }
    }
}

/// Per-cycle statistics of the RT loop since start.
///
/// # Safety
/// `#[repr(C)]`, plain numbers.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("scarleth_rl::LoopStats")]
pub struct LoopStats {
    /// Cycles run.
    pub cycles: u64,
    /// Cycles that woke a whole period or more late (realtime clock only).
    pub overruns: u64,
    /// Periods skipped because of those late cycles (the loop never catches up in a burst).
    pub missed_periods: u64,
    /// Wake-up latency (actual − planned), µs: minimum, mean, 99th and 99.9th percentile,
    /// maximum (realtime clock only; zeros in freerun).
    pub latency_min_us: f64,
    /// Mean wake-up latency, µs.
    pub latency_avg_us: f64,
    /// 99th percentile, µs.
    pub latency_p99_us: f64,
    /// 99.9th percentile, µs.
    pub latency_p999_us: f64,
    /// Maximum, µs.
    pub latency_max_us: f64,
    /// Longest compute time of one cycle, µs.
    pub compute_max_us: f64,
}

/// The daemon's status.
///
/// # Safety
/// `#[repr(C)]`, plain numbers; the mode travels as a `u32` code.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("scarleth_rl::Status")]
pub struct Status {
    /// Must be [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// [`Mode`] code.
    pub mode: u32,
    /// Latched faults (controller-core's `Faults` bits plus the daemon's own).
    pub faults: u32,
    /// 1 if the RT thread runs with SCHED_FIFO, else 0.
    pub realtime_priority: u32,
    /// Advances every RT cycle (the systemd watchdog is fed only while it does).
    pub heartbeat: u64,
    /// Rollouts completed since start.
    pub rollouts: u64,
    /// Requests rejected since start.
    pub rejected: u64,
    /// The request being run (0 when idle).
    pub current_request_id: u64,
    /// The backend's latched fault (0: none; CAN: kind in bits 8–15 — 1 heartbeat lost,
    /// 2 emergency message, 3 drive fault, 4 TPDO missing, 5 SDO aborted, 6 SDO timeout,
    /// 7 boot timeout, 8 node rebooted, 9 bus failure — and the node id in bits 0–7).
    pub backend_fault: u32,
    /// Input the backend counted and did not trust since start (CAN: frames that do not
    /// decode, PDOs of unknown or unconfigured nodes, unexpected SDO answers, impossible
    /// statusword jumps), saturating.
    pub backend_untrusted: u32,
    /// Frames the backend lost since start (CAN: frames not sent because the adapter's
    /// transmit queue was full, plus receive overruns, each counting once), saturating.
    pub backend_frames_lost: u32,
    /// Reserved, zero.
    pub reserved: u32,
    /// Traces copied out since start: the rollout ran before a shared-memory buffer was lent
    /// to it (traces normally go out without a copy); 0 in steady operation.
    pub traces_copied: u64,
    /// Loop statistics.
    pub stats: LoopStats,
}

impl Status {
    /// Checks the version and the mode code.
    pub fn validate(&self) -> Result<Mode, SchemaError> {
        if self.schema_version != SCHEMA_VERSION {
            return Err(SchemaError::Version {
                found: self.schema_version,
            });
        }
        Mode::from_code(self.mode).ok_or(SchemaError::UnknownCode {
            field: "mode",
            code: self.mode,
        })
    }
}

const _: () = assert!(core::mem::size_of::<LoopStats>() == 72);
const _: () = assert!(core::mem::size_of::<Status>() == 72 + 72);
