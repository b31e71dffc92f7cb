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
    /// In the safe state after a fault, the drives not enabled; only the operator's reset
    /// leaves it (to Stopped).
    Fault = 3,
    /// No rollouts: the leg held by the daemon (stop, the operator's hold, stand, lower, jog:
    /// drives enabled), or the drives not enabled (the operator's disable, a latched e-stop's
    /// quick stop, a start or a reset that awaits enable; the reason says which); the
    /// operator's enable leaves it (after a reset, for a latched e-stop).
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

    /// Lower-case name for people and JSON.
    pub const fn name(self) -> &'static str {
        match self {
            Mode::Idle => "idle",
            Mode::Running => "running",
            Mode::Fault => "fault",
            Mode::Stopped => "stopped",
        }
    }
}

/// Why the daemon is in its mode (the status's `reason`, a `NotReady` rejection's detail).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum ModeReason {
    /// Nothing to say (idle or running).
    None = 0,
    /// A stop command.
    StopCommand = 1,
    /// An e-stop command (latched).
    EStop = 2,
    /// The backend failed (the status's `backend_fault` says how).
    Backend = 3,
    /// The controller's safety limits tripped (the status's `faults` say which).
    Controller = 4,
    /// The daemon restarted after an unclean exit (a crash, SIGKILL, the watchdog, power loss).
    UncleanExit = 5,
    /// The state file could not be read or parsed.
    StateFileDamaged = 6,
    /// The state file is not this daemon's (another robot, format or version).
    StateFileForeign = 7,
    /// A fault or e-stop latched before the restart is still latched.
    LatchedBeforeRestart = 8,
    /// The first start with this state directory (no state file yet).
    FirstStart = 9,
    /// The drives stay disabled until the operator's enable: faults cleared by a reset, or a
    /// start after a clean shutdown in idle on a real backend (the CAN daemon never enables
    /// the robot by a start alone).
    AwaitingEnable = 10,
    /// The state file cannot be written, so a latched fault would not survive a restart.
    StateFileUnwritable = 11,
    /// Holding the leg's pose, drives enabled: the operator's hold, or a stand, lower or jog
    /// that is done.
    Holding = 12,
    /// Moving slowly for the operator (stand, lower or jog: [`Status::motion`] says which).
    Moving = 13,
    /// The operator disabled the drives: the leg is not held.
    Disabled = 14,
    /// The calibration file could not be read or parsed (kept beside as `….bad`).
    CalibrationFileDamaged = 15,
    /// The calibration file is not this daemon's (another robot, format or version).
    CalibrationFileForeign = 16,
    /// A rollout was rejected because the leg did not reach its start posture (on the robot:
    /// the leg is held where it is until the operator has looked at it).
    StartPoseNotReached = 17,
}

impl ModeReason {
    /// The reason of a wire code.
    pub const fn from_code(code: u32) -> Option<ModeReason> {
        Some(match code {
            0 => ModeReason::None,
            1 => ModeReason::StopCommand,
            2 => ModeReason::EStop,
            3 => ModeReason::Backend,
            4 => ModeReason::Controller,
            5 => ModeReason::UncleanExit,
            6 => ModeReason::StateFileDamaged,
            7 => ModeReason::StateFileForeign,
            8 => ModeReason::LatchedBeforeRestart,
            9 => ModeReason::FirstStart,
            10 => ModeReason::AwaitingEnable,
            11 => ModeReason::StateFileUnwritable,
            12 => ModeReason::Holding,
            13 => ModeReason::Moving,
            14 => ModeReason::Disabled,
            15 => ModeReason::CalibrationFileDamaged,
            16 => ModeReason::CalibrationFileForeign,
            17 => ModeReason::StartPoseNotReached,
            _ => return None,
        })
    }

    /// What it means, for people.
    pub const fn text(self) -> &'static str {
        match self {
            ModeReason::None => "none",
            ModeReason::StopCommand => "stopped by a stop command, holding its pose",
            ModeReason::EStop => "emergency stop (latched)",
            ModeReason::Backend => "the backend failed",
            ModeReason::Controller => "the controller's safety limits tripped",
            ModeReason::UncleanExit => "restarted after an unclean exit",
            ModeReason::StateFileDamaged => "the state file is damaged",
            ModeReason::StateFileForeign => "the state file is not this daemon's",
            ModeReason::LatchedBeforeRestart => "a fault or e-stop latched before the restart",
            ModeReason::FirstStart => "first start (no state file yet)",
            ModeReason::AwaitingEnable => "waiting for enable (after a reset or a restart)",
            ModeReason::StateFileUnwritable => "the state file cannot be written",
            ModeReason::Holding => "holding its pose for the operator",
            ModeReason::Moving => "moving slowly for the operator",
            ModeReason::Disabled => "the drives disabled by the operator (the leg is not held)",
            ModeReason::CalibrationFileDamaged => "the calibration file is damaged",
            ModeReason::CalibrationFileForeign => "the calibration file is not this daemon's",
            ModeReason::StartPoseNotReached => {
                "a rollout's start posture was not reached (the leg is held where it is)"
            }
        }
    }

    /// What the operator does about it.
    pub const fn remedy(self) -> &'static str {
        match self {
            ModeReason::None => "",
            ModeReason::StopCommand
            | ModeReason::FirstStart
            | ModeReason::AwaitingEnable
            | ModeReason::Holding
            | ModeReason::Moving
            | ModeReason::Disabled => "enable to run",
            ModeReason::StateFileUnwritable => {
                "check the state directory (disk full? permissions?), then reset and enable"
            }
            ModeReason::StartPoseNotReached => {
                "check the leg (blocked? folded?), bring it near with ctl stand, then enable"
            }
            ModeReason::CalibrationFileDamaged | ModeReason::CalibrationFileForeign => {
                "reset, then calibrate again (ctl calibrate) and enable"
            }
            _ => "check the robot, then reset and enable",
        }
    }
}

/// Whether the joint angles are calibrated ([`Status::calibration`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum CalibrationState {
    /// No calibration: on the robot, rollouts and motions are refused.
    None = 0,
    /// A stored calibration, waiting for the drives to show they kept power since it was taken
    /// (their encoders count from where they were; CAN: the heartbeats heard before the boot).
    Checking = 1,
    /// Calibrated: the joint angles are the robot's.
    Calibrated = 2,
    /// The stored calibration was dropped: the drives were powered off since (or booted
    /// again), so their encoders count from a new zero.
    Dropped = 3,
    /// Not needed: a simulation's angles are its own.
    NotNeeded = 4,
}

impl CalibrationState {
    /// The state of a wire code.
    pub const fn from_code(code: u32) -> Option<CalibrationState> {
        Some(match code {
            0 => CalibrationState::None,
            1 => CalibrationState::Checking,
            2 => CalibrationState::Calibrated,
            3 => CalibrationState::Dropped,
            4 => CalibrationState::NotNeeded,
            _ => return None,
        })
    }

    /// Whether rollouts and motions may run.
    pub const fn usable(self) -> bool {
        matches!(
            self,
            CalibrationState::Calibrated | CalibrationState::NotNeeded
        )
    }

    /// What it means, for people.
    pub const fn text(self) -> &'static str {
        match self {
            CalibrationState::None => {
                "not calibrated: hang the leg free in the reference pose, drives disabled, and run `ctl calibrate`"
            }
            CalibrationState::Checking => {
                "stored, waiting for the drives to show they kept power since"
            }
            CalibrationState::Calibrated => "calibrated",
            CalibrationState::Dropped => {
                "dropped: the drives were powered off since it was taken (their encoders count from a new zero); calibrate again"
            }
            CalibrationState::NotNeeded => "not needed (simulation)",
        }
    }
}

/// What the daemon moves the leg for outside a rollout ([`Status::motion`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum MotionKind {
    /// Nothing held (the drives are not enabled, or a rollout runs).
    None = 0,
    /// Holding a pose: idle between rollouts, after a stop or the operator's hold, or a
    /// motion that is done.
    Hold = 1,
    /// The operator's stand.
    Stand = 2,
    /// The operator's lower.
    Lower = 3,
    /// The operator's jog.
    Jog = 4,
    /// Bringing the leg to a rollout's start posture (before its controller starts).
    StartPose = 5,
}

impl MotionKind {
    /// The motion of a wire code.
    pub const fn from_code(code: u32) -> Option<MotionKind> {
        Some(match code {
            0 => MotionKind::None,
            1 => MotionKind::Hold,
            2 => MotionKind::Stand,
            3 => MotionKind::Lower,
            4 => MotionKind::Jog,
            5 => MotionKind::StartPose,
            _ => return None,
        })
    }

    /// Lower-case name for people and JSON.
    pub const fn name(self) -> &'static str {
        match self {
            MotionKind::None => "none",
            MotionKind::Hold => "hold",
            MotionKind::Stand => "stand",
            MotionKind::Lower => "lower",
            MotionKind::Jog => "jog",
            MotionKind::StartPose => "start-pose",
        }
    }
}

/// How long commands took from their sender to the RT thread (same host, `CLOCK_MONOTONIC`),
/// since start.
///
/// # Safety
/// `#[repr(C)]`, plain numbers.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("scarleth_rl::CommandStats")]
pub struct CommandStats {
    /// Commands the RT thread applied.
    pub applied: u64,
    /// Of those, how many carried a send time (and are in the latencies below).
    pub timed: u64,
    /// Median sender → RT-thread latency, µs (to the histogram's resolution).
    pub latency_p50_us: f64,
    /// 99th percentile, µs.
    pub latency_p99_us: f64,
    /// Maximum, µs.
    pub latency_max_us: f64,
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
    /// The backend's latched fault (0: none; CAN: canopen's `MasterFault::code`, kind in bits
    /// 8–15 — 1 heartbeat lost, 2 emergency message, 3 drive fault, 4 TPDO missing, 5 SDO
    /// aborted, 6 SDO timeout, 7 boot timeout, 8 node rebooted, 9 bus failure, 10 drive left
    /// operation enabled, 11 wrong device — and the node id in bits 0–7); its details are
    /// [`Status::backend_fault_detail`].
    pub backend_fault: u32,
    /// Input the backend counted and did not trust since start (CAN: frames that do not
    /// decode, PDOs of unknown or unconfigured nodes, unexpected SDO answers, impossible
    /// statusword jumps), saturating.
    pub backend_untrusted: u32,
    /// Frames the backend lost since start (CAN: frames not sent because the adapter's
    /// transmit queue was full, plus receive overruns, each counting once), saturating.
    pub backend_frames_lost: u32,
    /// [`ModeReason`] code: why the daemon is faulted or stopped.
    pub reason: u32,
    /// Traces copied out since start: the rollout ran before a shared-memory buffer was lent
    /// to it (traces normally go out without a copy); 0 in steady operation.
    pub traces_copied: u64,
    /// Milliseconds since the daemon started.
    pub uptime_ms: u64,
    /// 1 when the backend's drives are enabled (the simulator's always are), else 0.
    pub drives_enabled: u32,
    /// The details of [`Status::backend_fault`] (CAN: canopen's `MasterFault::detail`, from
    /// which `MasterFault::from_parts` rebuilds the fault: the SDO's object and abort code,
    /// the EMCY's code, register and manufacturer bytes, how long a heartbeat was silent, …);
    /// zeros when there is no fault, the fault has none, or it was latched by a daemon that
    /// kept none (a state file of version 1). Any value is valid: plain numbers shown as they
    /// are. (It takes the place of v6's `reserved` padding word and 8 bytes more.)
    pub backend_fault_detail: [u32; 3],
    /// What the faulted device itself reports about [`Status::backend_fault`] (CAN: the
    /// faulted drive's error history 0x1003, canopen's `ErrorHistory::words`: word 0 the node
    /// id in bits 0–7, the count 0x1003:00 in bits 8–15, how many entries were read in bits
    /// 16–23, bit 24 set once the read is over, bit 25 once the count was read; words 1–5
    /// the entries, newest first, each the error code in the low 16 bits and the
    /// manufacturer's detail in the high 16). The master reads it one entry a cycle after a
    /// fault the drive signalled (an EMCY, its fault state, leaving operation enabled), so it
    /// grows over the first statuses of a fault. Zeros when there is none. Any value is
    /// valid: plain numbers shown as they are.
    pub backend_fault_history: [u32; 6],
    /// [`MotionKind`] code: what the daemon moves the leg for outside a rollout.
    pub motion: u32,
    /// 1 once the motion's setpoint reached its target (a hold always), else 0.
    pub motion_arrived: u32,
    /// The joint angles (hip, knee) at the last cycle, rad, as the backend reads them (NaN
    /// before the first reading).
    pub joint_rad: [f64; 2],
    /// The base position (x, z) at the last cycle, m.
    pub base_m: [f64; 2],
    /// Where the motion goes (hip, knee), rad (NaN without one).
    pub motion_target_rad: [f64; 2],
    /// [`CalibrationState`] code.
    pub calibration: u32,
    /// Why the last `calibrate` was refused (0: it was not; 1 the drives hold the leg, 2 the
    /// leg moves, 3 no sensor reading yet, 4 a rollout runs, 5 a fault is latched).
    pub calibration_refusal: u32,
    /// Counts the calibrations taken since start (`ctl calibrate` waits for it to change).
    pub calibration_seq: u32,
    /// Zero.
    pub reserved: u32,
    /// When the calibration in use was taken, ms since the Unix epoch (0: none).
    pub calibrated_unix_ms: u64,
    /// The offsets in use (hip motor, hip joint, knee motor, knee joint), rad, added to the
    /// drives' readings (zeros without a calibration).
    pub calibration_offsets_rad: [f64; 4],
    /// The joint angle that latched the last joint-range fault (the fault bits say which
    /// joint), rad; NaN when there was none since start.
    pub range_fault_rad: f64,
    /// Loop statistics.
    pub stats: LoopStats,
    /// Commands and their latency to the RT thread.
    pub commands: CommandStats,
}

impl Status {
    /// Checks the version, the mode and the reason codes.
    pub fn validate(&self) -> Result<Mode, SchemaError> {
        if self.schema_version != SCHEMA_VERSION {
            return Err(SchemaError::Version {
                found: self.schema_version,
            });
        }
        ModeReason::from_code(self.reason).ok_or(SchemaError::UnknownCode {
            field: "reason",
            code: self.reason,
        })?;
        Mode::from_code(self.mode).ok_or(SchemaError::UnknownCode {
            field: "mode",
            code: self.mode,
        })
    }

    /// The reason, once validated ([`ModeReason::None`] for an unknown code).
    pub fn mode_reason(&self) -> ModeReason {
        ModeReason::from_code(self.reason).unwrap_or(ModeReason::None)
    }
}

const _: () = assert!(core::mem::size_of::<LoopStats>() == 72);
const _: () = assert!(core::mem::size_of::<CommandStats>() == 40);
const _: () = assert!(core::mem::size_of::<Status>() == 240 + 72 + 40);
// no padding before the statistics: the detail words fill the 8-byte row after
// drives_enabled, the six history words three rows more, the two motion words one
const _: () = assert!(core::mem::offset_of!(Status, backend_fault_history) == 96);
const _: () = assert!(core::mem::offset_of!(Status, joint_rad) == 128);
const _: () = assert!(core::mem::offset_of!(Status, stats) == 240);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reason_codes_round_trip_and_unknown_ones_are_refused() {
        for code in 0..=17 {
            let r = ModeReason::from_code(code).expect("a reason");
            assert_eq!(r as u32, code);
            assert!(!r.text().is_empty());
        }
        assert_eq!(ModeReason::from_code(18), None);
        for code in 0..=4 {
            let c = CalibrationState::from_code(code).expect("a state");
            assert_eq!(c as u32, code);
            assert_eq!(
                c.usable(),
                matches!(
                    c,
                    CalibrationState::Calibrated | CalibrationState::NotNeeded
                )
            );
        }
        assert_eq!(CalibrationState::from_code(5), None);
        for code in 0..=5 {
            let m = MotionKind::from_code(code).expect("a motion");
            assert_eq!(m as u32, code);
        }
        assert_eq!(MotionKind::from_code(6), None);
        let mut st = Status {
            schema_version: SCHEMA_VERSION,
            mode: Mode::Fault as u32,
            faults: 0,
            realtime_priority: 0,
            heartbeat: 0,
            rollouts: 0,
            rejected: 0,
            current_request_id: 0,
            backend_fault: 0,
            backend_untrusted: 0,
            backend_frames_lost: 0,
            reason: ModeReason::UncleanExit as u32,
            traces_copied: 0,
            uptime_ms: 0,
            drives_enabled: 0,
            backend_fault_detail: [0; 3],
            backend_fault_history: [0; 6],
            motion: 0,
            motion_arrived: 0,
            joint_rad: [0.0; 2],
            base_m: [0.0; 2],
            motion_target_rad: [0.0; 2],
            calibration: 0,
            calibration_refusal: 0,
            calibration_seq: 0,
            reserved: 0,
            calibrated_unix_ms: 0,
            calibration_offsets_rad: [0.0; 4],
            range_fault_rad: f64::NAN,
            stats: LoopStats::default(),
            commands: CommandStats::default(),
        };
        assert_eq!(st.validate(), Ok(Mode::Fault));
        assert_eq!(st.mode_reason(), ModeReason::UncleanExit);
        st.reason = 99;
        assert!(st.validate().is_err());
    }
}
