//! The status as the operator sees it: a report built from one [`Status`], printed for people
//! or as JSON.

use crate::daemon::daemon_faults;
use canopen::master::{ErrorHistory, MasterFault};
use serde::Serialize;
use shm_schema::{Mode, ModeReason, MotionKind, Status};

/// The backend's fault, decoded from the status's code and details (CAN: canopen's
/// `MasterFault`, rebuilt by `MasterFault::from_parts`); also what the daemon's journal says.
///
/// In JSON: `kind`, `node`, `code` and `detail` (the three raw words) always, `text` the whole
/// fault in words, then the parts its kind has and no others — `object` (SDO aborted, SDO
/// timeout, wrong device: `0x6060:00`, index and sub as CiA 301 writes them), `abort_code` and
/// `abort_text` (SDO aborted; the text when the code is one CiA 301 names), `emcy` (`code`,
/// `code_text`, `register`, `manufacturer`: the five bytes), `silent_ms` (heartbeat lost: how
/// long the node had been silent when the fault was raised), `expected` and `found` (wrong
/// device). Codes are JSON numbers; `text` shows them in hex. A fault latched before the
/// daemon kept details (a version-1 state file) has none of the parts, and its `text` says so.
/// A fault the drive signalled (an EMCY, its fault state, leaving operation enabled) has
/// `error_history` too, once the master has begun reading it ([`DriveErrorHistory`]).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BackendFault {
    /// What kind (CAN: "TPDO missing", "heartbeat lost", …).
    pub kind: &'static str,
    /// The node it names (CAN node id; 0: none).
    pub node: u32,
    /// The raw code (kind in bits 8–15, node in 0–7).
    pub code: u32,
    /// The raw details (`MasterFault::detail`).
    pub detail: [u32; 3],
    /// The fault in words: `node 1: SDO to 0x6060:00 refused: SDO abort 0x06090030 (invalid
    /// value for parameter)`.
    pub text: String,
    /// The object it is about, `0xIIII:SS`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub object: Option<String>,
    /// The SDO abort code (CiA 301).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub abort_code: Option<u32>,
    /// What CiA 301 calls that abort code.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub abort_text: Option<&'static str>,
    /// The emergency message.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub emcy: Option<EmcyDetail>,
    /// How long the node's heartbeat had been missing, ms.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub silent_ms: Option<u32>,
    /// The identity value the drive profile expects (under its mask).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub expected: Option<u32>,
    /// The identity value the node answered.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub found: Option<u32>,
    /// The faulted drive's error history (0x1003), as far as it has been read.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub error_history: Option<DriveErrorHistory>,
}

/// The faulted drive's error history (0x1003), decoded from the status's
/// `backend_fault_history` (canopen's `ErrorHistory::from_words`); its `text` is also the
/// daemon's journal line.
///
/// In JSON: `node`; `count`, 0x1003:00 as the drive answered it (how many errors it holds;
/// `null` before it was read, or when the drive refused or did not answer); `entries`, newest
/// first, at most 5 (what the master reads), each `code` (the low 16 bits, CiA 301/402),
/// `text` (what the code means), `detail` (the high 16 bits, the manufacturer's) and `raw`
/// (the whole entry); `complete`, the read is over (all read, or refused or unanswered); and
/// `text`, all of it in words.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DriveErrorHistory {
    /// The drive's node id.
    pub node: u8,
    /// How many errors the drive holds.
    pub count: Option<u8>,
    /// The entries read, newest first.
    pub entries: Vec<HistoryEntry>,
    /// No more will be read.
    pub complete: bool,
    /// In words: `drive node 2 error history (0x1003, 1 of 1): 0x2310 continuous
    /// over-current`.
    pub text: String,
}

/// One entry of 0x1003.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct HistoryEntry {
    /// The error code (low 16 bits).
    pub code: u16,
    /// What it means (the class for codes CiA 301/402 do not name).
    pub text: &'static str,
    /// The manufacturer's detail (high 16 bits).
    pub detail: u16,
    /// The entry as the drive answered it.
    pub raw: u32,
}

impl DriveErrorHistory {
    /// The history of a status's `backend_fault_history`; `None` when there is none.
    pub fn new(words: [u32; 6]) -> Option<Self> {
        let h = ErrorHistory::from_words(words)?;
        let entries: Vec<HistoryEntry> = h
            .read()
            .iter()
            .map(|&raw| {
                // Cannot truncate: the two halves of the entry.
                let code = (raw & 0xFFFF) as u16;
                HistoryEntry {
                    code,
                    text: canopen::emcy::error_code_text(code),
                    detail: (raw >> 16) as u16,
                    raw,
                }
            })
            .collect();
        let node = h.node.get();
        let listed = entries
            .iter()
            .map(|e| {
                if e.detail == 0 {
                    format!("{:#06x} {}", e.code, e.text)
                } else {
                    format!("{:#06x} {} (detail {:#06x})", e.code, e.text, e.detail)
                }
            })
            .collect::<Vec<_>>()
            .join("; ");
        let text = match (h.count, h.done) {
            (None, true) => {
                format!("drive node {node} has no error history (0x1003 refused or unanswered)")
            }
            (None, false) => format!("drive node {node} error history (0x1003): being read"),
            (Some(0), _) => format!("drive node {node} error history (0x1003): empty"),
            (Some(count), done) => format!(
                "drive node {node} error history (0x1003, {} of {count}{}){}",
                entries.len(),
                if done { "" } else { " so far, being read" },
                if entries.is_empty() {
                    String::new()
                } else {
                    format!(": {listed}")
                }
            ),
        };
        Some(Self {
            node,
            count: h.count,
            entries,
            complete: h.done,
            text,
        })
    }

    /// Whether the journal has a line for it: the read is over, and the drive had errors
    /// or refused (an empty history says nothing the fault did not).
    pub fn journaled(&self) -> bool {
        self.complete && self.count != Some(0)
    }
}

/// An emergency message's contents (CiA 301).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct EmcyDetail {
    /// The error code.
    pub code: u16,
    /// What it means (the class for codes CiA 301/402 do not name).
    pub code_text: &'static str,
    /// The error register (0x1001).
    pub register: u8,
    /// The manufacturer-specific bytes.
    pub manufacturer: [u8; 5],
}

impl BackendFault {
    /// The fault of a status's `backend_fault` code and `backend_fault_detail`; `None` for
    /// code 0 (no fault).
    pub fn new(code: u32, detail: [u32; 3]) -> Option<Self> {
        if code == 0 {
            return None;
        }
        let kind = MasterFault::kind_name(code);
        let node = code & 0xFF;
        let mut b = BackendFault {
            kind,
            node,
            code,
            detail,
            text: format!("{kind} (node {node}, code {code:#06x})"),
            object: None,
            abort_code: None,
            abort_text: None,
            emcy: None,
            silent_ms: None,
            expected: None,
            found: None,
            error_history: None,
        };
        let Some(f) = MasterFault::from_parts(code, detail) else {
            // not a fault this build knows: the raw numbers are all there is
            return Some(b);
        };
        if detail == [0; 3] && has_details(&f) {
            // every fault of these kinds has a non-zero detail: these were not kept
            b.text = format!(
                "{kind} (node {node}, code {code:#06x}; its details were not kept: latched \
                 before the daemon kept them)"
            );
            return Some(b);
        }
        b.text = f.to_string();
        match f {
            MasterFault::HeartbeatLost { silent_ms, .. } => b.silent_ms = Some(silent_ms),
            MasterFault::Emcy {
                code,
                register,
                manufacturer,
                ..
            } => {
                b.emcy = Some(EmcyDetail {
                    code,
                    code_text: canopen::emcy::error_code_text(code),
                    register,
                    manufacturer,
                })
            }
            MasterFault::SdoAborted { object, code, .. } => {
                b.object = Some(object.to_string());
                b.abort_code = Some(code.0);
                b.abort_text = code.description();
            }
            MasterFault::SdoTimeout { object, .. } => b.object = Some(object.to_string()),
            MasterFault::WrongDevice {
                object,
                expected,
                found,
                ..
            } => {
                b.object = Some(object.to_string());
                b.expected = Some(expected);
                b.found = Some(found);
            }
            MasterFault::DriveFault(_)
            | MasterFault::TpdoMissing(_)
            | MasterFault::BootTimeout(_)
            | MasterFault::NodeRebooted(_)
            | MasterFault::Bus
            | MasterFault::DriveLeftOperation(_) => {}
        }
        Some(b)
    }

    /// The fault with the faulted drive's error history of a status's
    /// `backend_fault_history` (none when those are zeros).
    pub fn with_error_history(self, words: [u32; 6]) -> Self {
        Self {
            error_history: DriveErrorHistory::new(words),
            ..self
        }
    }
}

/// Whether faults of `f`'s kind carry details (and then always a non-zero first word: a
/// silence of at least one cycle, an EMCY code other than 0, an object index other than 0).
fn has_details(f: &MasterFault) -> bool {
    match f {
        MasterFault::HeartbeatLost { .. }
        | MasterFault::Emcy { .. }
        | MasterFault::SdoAborted { .. }
        | MasterFault::SdoTimeout { .. }
        | MasterFault::WrongDevice { .. } => true,
        MasterFault::DriveFault(_)
        | MasterFault::TpdoMissing(_)
        | MasterFault::BootTimeout(_)
        | MasterFault::NodeRebooted(_)
        | MasterFault::Bus
        | MasterFault::DriveLeftOperation(_) => false,
    }
}

/// What `rt-daemon ctl status` reports (JSON field names are the public interface).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Report {
    /// The robot.
    pub robot: String,
    /// `idle`, `running`, `fault`, `stopped`.
    pub mode: &'static str,
    /// Why, in words (`none` when idle or running).
    pub reason: &'static str,
    /// What the operator does about it (empty when nothing).
    pub remedy: &'static str,
    /// The latched faults by name.
    pub faults: Vec<&'static str>,
    /// The latched fault bits.
    pub fault_bits: u32,
    /// The backend's fault.
    pub backend_fault: Option<BackendFault>,
    /// The drives are enabled.
    pub drives_enabled: bool,
    /// What the daemon moves the leg for outside a rollout (`none`, `hold`, `stand`, `lower`,
    /// `jog`, `start-pose`).
    pub motion: &'static str,
    /// The motion's setpoint reached its target (a hold always).
    pub motion_arrived: bool,
    /// Where the motion goes (hip, knee), rad; none without one.
    pub motion_target_rad: Option<[f64; 2]>,
    /// The joint angles (hip, knee) at the last cycle, rad; none before the first reading.
    pub joint_rad: Option<[f64; 2]>,
    /// The base (x, z) at the last cycle, m.
    pub base_m: Option<[f64; 2]>,
    /// Whether the joints are calibrated, in words.
    pub calibration: &'static str,
    /// Rollouts and motions may run (calibrated, or a simulation).
    pub calibration_usable: bool,
    /// When the calibration in use was taken (UTC), if known.
    pub calibrated_utc: Option<String>,
    /// Its offsets: hip motor, hip joint, knee motor, knee joint, rad.
    pub calibration_offsets_rad: [f64; 4],
    /// The angle that latched the last joint-range fault, rad (none without one).
    pub range_fault_rad: Option<f64>,
    /// RT cycles run.
    pub cycles: u64,
    /// Cycles that woke a period or more late.
    pub overruns: u64,
    /// Periods skipped after those late cycles (the loop never catches up in a burst).
    pub missed_periods: u64,
    /// Wake-up latency, 99th percentile, µs.
    pub latency_p99_us: f64,
    /// Wake-up latency, 99.9th percentile, µs (to the 1 µs histogram's resolution).
    pub latency_p999_us: f64,
    /// Wake-up latency, maximum, µs.
    pub latency_max_us: f64,
    /// The RT thread runs with SCHED_FIFO.
    pub realtime_priority: bool,
    /// Rollouts completed.
    pub rollouts: u64,
    /// Requests rejected.
    pub rejected: u64,
    /// The request being run (0: none).
    pub current_request_id: u64,
    /// Commands applied by the RT thread.
    pub commands_applied: u64,
    /// Sender → RT thread, median, µs.
    pub command_latency_p50_us: f64,
    /// 99th percentile, µs.
    pub command_latency_p99_us: f64,
    /// Maximum, µs.
    pub command_latency_max_us: f64,
    /// Input the backend did not trust.
    pub backend_untrusted: u32,
    /// Frames the backend lost.
    pub backend_frames_lost: u32,
    /// Seconds since the daemon started.
    pub uptime_s: f64,
    /// The schema both sides speak.
    pub schema_version: u32,
    /// The daemon reports a fault (mode fault, or a fault latched): the exit code 1.
    pub faulted: bool,
}

/// The status's calibration state.
fn calibration_state(s: &Status) -> shm_schema::CalibrationState {
    shm_schema::CalibrationState::from_code(s.calibration)
        .unwrap_or(shm_schema::CalibrationState::None)
}

/// Both numbers, if both are finite.
fn finite(v: [f64; 2]) -> Option<[f64; 2]> {
    v.iter().all(|x| x.is_finite()).then_some(v)
}

impl Report {
    /// The leg's row: where the joints and the base are, and what holds or moves them.
    fn leg_text(&self) -> String {
        let mut t = match (self.joint_rad, self.base_m) {
            (Some([h, k]), Some([x, z])) => {
                format!("hip {h:+.3} rad, knee {k:+.3} rad, base x {x:+.3} m z {z:.3} m")
            }
            (Some([h, k]), None) => format!("hip {h:+.3} rad, knee {k:+.3} rad"),
            _ => "not read yet".into(),
        };
        match (self.motion, self.motion_target_rad) {
            ("none", _) => t.push_str("; not held"),
            ("hold", _) => t.push_str("; held"),
            (m, Some([h, k])) => t.push_str(&format!(
                "; {m} to hip {h:+.3} rad, knee {k:+.3} rad{}",
                if self.motion_arrived {
                    " (arrived, held)"
                } else {
                    ""
                }
            )),
            (m, None) => t.push_str(&format!("; {m}")),
        }
        t
    }

    /// The report of a validated status.
    pub fn new(robot: &str, s: &Status) -> Self {
        let mode = Mode::from_code(s.mode).unwrap_or(Mode::Fault);
        let reason = ModeReason::from_code(s.reason).unwrap_or(ModeReason::None);
        let backend_fault = BackendFault::new(s.backend_fault, s.backend_fault_detail)
            .map(|b| b.with_error_history(s.backend_fault_history));
        Self {
            robot: robot.into(),
            mode: mode.name(),
            reason: reason.text(),
            remedy: reason.remedy(),
            faults: daemon_faults::names(s.faults).collect(),
            fault_bits: s.faults,
            backend_fault,
            drives_enabled: s.drives_enabled != 0,
            motion: MotionKind::from_code(s.motion)
                .unwrap_or(MotionKind::None)
                .name(),
            motion_arrived: s.motion_arrived != 0,
            motion_target_rad: finite(s.motion_target_rad),
            joint_rad: finite(s.joint_rad),
            base_m: finite(s.base_m),
            calibration: calibration_state(s).text(),
            calibration_usable: calibration_state(s).usable(),
            calibrated_utc: (s.calibrated_unix_ms != 0)
                .then(|| crate::daemon::calibration::utc_text(s.calibrated_unix_ms)),
            calibration_offsets_rad: s.calibration_offsets_rad,
            range_fault_rad: s.range_fault_rad.is_finite().then_some(s.range_fault_rad),
            cycles: s.stats.cycles,
            overruns: s.stats.overruns,
            missed_periods: s.stats.missed_periods,
            latency_p99_us: s.stats.latency_p99_us,
            latency_p999_us: s.stats.latency_p999_us,
            latency_max_us: s.stats.latency_max_us,
            realtime_priority: s.realtime_priority != 0,
            rollouts: s.rollouts,
            rejected: s.rejected,
            current_request_id: s.current_request_id,
            commands_applied: s.commands.applied,
            command_latency_p50_us: s.commands.latency_p50_us,
            command_latency_p99_us: s.commands.latency_p99_us,
            command_latency_max_us: s.commands.latency_max_us,
            backend_untrusted: s.backend_untrusted,
            backend_frames_lost: s.backend_frames_lost,
            uptime_s: s.uptime_ms as f64 / 1e3,
            schema_version: s.schema_version,
            faulted: mode == Mode::Fault || s.faults != 0 || s.backend_fault != 0,
        }
    }

    /// One JSON object (every number in a status is finite: they are counts and measured
    /// times).
    pub fn json(&self) -> String {
        serde_json::to_string(self).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"))
    }

    /// One line, for logs and pipes.
    pub fn line(&self) -> String {
        let mut l = format!("{}: {}", self.robot, self.mode);
        if self.reason != ModeReason::None.text() {
            l.push_str(&format!(" ({})", self.reason));
        }
        if !self.faults.is_empty() {
            l.push_str(&format!(", faults: {}", self.faults.join(", ")));
        }
        if let Some(b) = &self.backend_fault {
            l.push_str(&format!(", backend: {}", b.text));
            if let Some(h) = &b.error_history {
                l.push_str(&format!(", {}", h.text));
            }
        }
        l.push_str(&format!(
            ", {} cycles, {} overruns, p99 {:.0} µs, max {:.0} µs, {} rollouts, up {}",
            self.cycles,
            self.overruns,
            self.latency_p99_us,
            self.latency_max_us,
            self.rollouts,
            duration(self.uptime_s)
        ));
        l
    }

    /// Several lines, for a person at a terminal.
    pub fn text(&self) -> String {
        let mut t = format!("{}: {}", self.robot, self.mode);
        if self.reason != ModeReason::None.text() {
            t.push_str(&format!(" — {}", self.reason));
            if !self.remedy.is_empty() {
                t.push_str(&format!("; {}", self.remedy));
            }
        }
        t.push('\n');
        let faults = if self.faults.is_empty() {
            "none".to_string()
        } else {
            let mut f = self.faults.join(", ");
            if let Some(q) = self.range_fault_rad
                && self.faults.iter().any(|n| n.ends_with("out of range"))
            {
                f.push_str(&format!(" (at {q:+.3} rad)"));
            }
            f
        };
        let backend = match &self.backend_fault {
            None => "no fault".to_string(),
            // the kind's name and the code beside the sentence, as the docs' fault table
            // names them (a fault this build does not know is only those)
            Some(b) if MasterFault::from_parts(b.code, b.detail).is_some() => {
                format!("{} [{}, code {:#06x}]", b.text, b.kind, b.code)
            }
            Some(b) => b.text.clone(),
        };
        let rows = [
            ("faults", faults),
            ("backend", backend),
            (
                "drives",
                if self.drives_enabled {
                    "enabled".into()
                } else {
                    "disabled".into()
                },
            ),
            ("leg", self.leg_text()),
            (
                "zeros",
                match &self.calibrated_utc {
                    Some(when) if self.calibration_usable => format!(
                        "{} {when}: offsets motor/joint hip {:+.4}/{:+.4} rad, knee {:+.4}/{:+.4} rad",
                        self.calibration,
                        self.calibration_offsets_rad[0],
                        self.calibration_offsets_rad[1],
                        self.calibration_offsets_rad[2],
                        self.calibration_offsets_rad[3]
                    ),
                    Some(when) => format!("{} (taken {when})", self.calibration),
                    None => self.calibration.to_string(),
                },
            ),
            (
                "loop",
                format!(
                    "{} cycles, {} overruns, wake-up p99 {:.0} µs, max {:.0} µs, SCHED_FIFO {}",
                    self.cycles,
                    self.overruns,
                    self.latency_p99_us,
                    self.latency_max_us,
                    if self.realtime_priority { "yes" } else { "no" }
                ),
            ),
            (
                "rollouts",
                format!(
                    "{} served, {} rejected{}",
                    self.rollouts,
                    self.rejected,
                    if self.current_request_id != 0 {
                        format!(", running request {:#x}", self.current_request_id)
                    } else {
                        String::new()
                    }
                ),
            ),
            (
                "commands",
                format!(
                    "{} applied, to the RT thread p50 {:.0} µs, p99 {:.0} µs, max {:.0} µs",
                    self.commands_applied,
                    self.command_latency_p50_us,
                    self.command_latency_p99_us,
                    self.command_latency_max_us
                ),
            ),
            (
                "bus",
                format!(
                    "{} untrusted frames, {} frames lost",
                    self.backend_untrusted, self.backend_frames_lost
                ),
            ),
            ("uptime", duration(self.uptime_s)),
            ("schema", format!("v{}", self.schema_version)),
        ];
        // under the backend's fault, the drive's own account of it
        let history = self
            .backend_fault
            .as_ref()
            .and_then(|b| b.error_history.as_ref());
        for (k, v) in rows {
            t.push_str(&format!("  {:<10}{v}\n", format!("{k}:")));
            if k == "backend"
                && let Some(h) = history
            {
                t.push_str(&format!("  {:<10}{}\n", "history:", h.text));
            }
        }
        t
    }
}

/// `1h 02m 03s`, `2m 03s`, `3.2s`.
fn duration(s: f64) -> String {
    let total = s as u64;
    let (h, m, sec) = (total / 3600, total / 60 % 60, total % 60);
    if h > 0 {
        format!("{h}h {m:02}m {sec:02}s")
    } else if m > 0 {
        format!("{m}m {sec:02}s")
    } else {
        format!("{s:.1}s")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shm_schema::{CommandStats, LoopStats, SCHEMA_VERSION};

    fn status() -> Status {
        Status {
            schema_version: SCHEMA_VERSION,
            mode: Mode::Stopped as u32,
            faults: daemon_faults::ESTOP,
            realtime_priority: 1,
            heartbeat: 10,
            rollouts: 3,
            rejected: 1,
            current_request_id: 0,
            backend_fault: 4 << 8 | 2,
            backend_untrusted: 0,
            backend_frames_lost: 0,
            reason: ModeReason::EStop as u32,
            traces_copied: 0,
            uptime_ms: 3_723_000,
            drives_enabled: 0,
            backend_fault_detail: [0; 3],
            backend_fault_history: [0; 6],
            motion: MotionKind::Stand as u32,
            motion_arrived: 0,
            joint_rad: [0.5, -1.0],
            base_m: [0.0, 0.35],
            motion_target_rad: [0.6435, -1.287],
            calibration: shm_schema::CalibrationState::Calibrated as u32,
            calibration_refusal: 0,
            calibration_seq: 1,
            reserved: 0,
            calibrated_unix_ms: 1_797_942_962_543,
            calibration_offsets_rad: [0.1, -0.2, 0.3, -0.4],
            range_fault_rad: f64::NAN,
            stats: LoopStats::default(),
            commands: CommandStats::default(),
        }
    }

    #[test]
    fn the_leg_row_says_where_it_is_and_where_it_goes() {
        let r = Report::new("leg0", &status());
        let t = r.text();
        assert!(
            t.contains("hip +0.500 rad, knee -1.000 rad, base x +0.000 m z 0.350 m; stand to hip +0.643 rad, knee -1.287 rad"),
            "{t}"
        );
        assert!(
            t.contains("zeros:    calibrated 2026-12-22T12:36:02Z: offsets motor/joint hip +0.1000/-0.2000 rad, knee +0.3000/-0.4000 rad"),
            "{t}"
        );
        let v: serde_json::Value = serde_json::from_str(&r.json()).expect("JSON");
        assert_eq!(v["motion"], "stand");
        assert_eq!(v["calibration_usable"], true);
        assert_eq!(v["joint_rad"][1], -1.0);
        let mut s = status();
        s.joint_rad = [f64::NAN; 2];
        s.motion = MotionKind::None as u32;
        let r = Report::new("leg0", &s);
        assert!(r.text().contains("not read yet; not held"), "{}", r.text());
        let v: serde_json::Value = serde_json::from_str(&r.json()).expect("JSON");
        assert!(v["joint_rad"].is_null());
    }

    #[test]
    fn a_report_names_faults_and_parses_as_json() {
        let r = Report::new("leg0", &status());
        assert_eq!(r.faults, vec!["e-stop"]);
        assert!(r.faulted);
        let b = r.backend_fault.as_ref().expect("a backend fault");
        assert_eq!((b.kind, b.node), ("TPDO missing", 2));
        let v: serde_json::Value = serde_json::from_str(&r.json()).expect("JSON");
        assert_eq!(v["mode"], "stopped");
        assert_eq!(v["reason"], "emergency stop (latched)");
        assert_eq!(v["uptime_s"], 3723.0);
        assert!(r.text().contains("1h 02m 03s"), "{}", r.text());
        assert!(r.line().contains("faults: e-stop"), "{}", r.line());
    }

    /// The JSON of a status whose backend fault is `f`.
    fn json_of(f: MasterFault) -> (Report, serde_json::Value) {
        let mut s = status();
        s.mode = Mode::Fault as u32;
        s.reason = ModeReason::Backend as u32;
        s.backend_fault = f.code();
        s.backend_fault_detail = f.detail();
        let r = Report::new("leg0", &s);
        let v = serde_json::from_str(&r.json()).expect("JSON");
        (r, v)
    }

    fn node(id: u8) -> canopen::NodeId {
        canopen::NodeId::new(id).expect("a node id")
    }

    /// A refused SDO names its object, abort code and text; an EMCY its code, register and
    /// bytes; a heartbeat loss the node and its silence — in the JSON's parts and its text,
    /// the kind, node and code staying where they were.
    #[test]
    fn a_backend_fault_shows_its_details() {
        let (r, v) = json_of(MasterFault::SdoAborted {
            node: node(1),
            object: canopen::ObjectId::new(0x6060, 0),
            code: canopen::sdo::AbortCode::INVALID_VALUE,
        });
        let b = &v["backend_fault"];
        assert_eq!(b["kind"], "SDO aborted");
        assert_eq!(
            (b["node"].as_u64(), b["code"].as_u64()),
            (Some(1), Some(0x0501))
        );
        assert_eq!(b["object"], "0x6060:00");
        assert_eq!(b["abort_code"], 0x0609_0030);
        assert_eq!(b["abort_text"], "invalid value for parameter");
        assert_eq!(
            b["detail"],
            serde_json::json!([0x6060 << 8, 0x0609_0030, 0])
        );
        assert_eq!(
            b["text"],
            "node 1: SDO to 0x6060:00 refused: SDO abort 0x06090030 (invalid value for parameter)"
        );
        assert!(
            b.get("emcy").is_none() && b.get("silent_ms").is_none(),
            "{b}"
        );
        assert!(
            r.text()
                .contains("node 1: SDO to 0x6060:00 refused: SDO abort 0x06090030"),
            "{}",
            r.text()
        );
        assert!(
            r.text().contains("[SDO aborted, code 0x0501]"),
            "{}",
            r.text()
        );
        assert!(
            r.line().contains("backend: node 1: SDO to 0x6060:00"),
            "{}",
            r.line()
        );

        let (_, v) = json_of(MasterFault::Emcy {
            node: node(2),
            code: 0x8611,
            register: 0x21,
            manufacturer: [1, 2, 3, 4, 5],
        });
        let b = &v["backend_fault"];
        assert_eq!(
            (b["kind"].as_str(), b["node"].as_u64()),
            (Some("emergency message"), Some(2))
        );
        assert_eq!(
            b["emcy"],
            serde_json::json!({
                "code": 0x8611, "code_text": "following error", "register": 0x21,
                "manufacturer": [1, 2, 3, 4, 5]
            })
        );
        let text = b["text"].as_str().expect("a text");
        assert!(
            text.contains("0x8611") && text.contains("0x21") && text.contains("01 02 03 04 05"),
            "{text}"
        );

        let (_, v) = json_of(MasterFault::HeartbeatLost {
            node: node(3),
            silent_ms: 251,
        });
        let b = &v["backend_fault"];
        assert_eq!(
            (b["kind"].as_str(), b["node"].as_u64()),
            (Some("heartbeat lost"), Some(3))
        );
        assert_eq!(b["silent_ms"], 251);
        assert_eq!(b["text"], "node 3: heartbeat lost (none for 251 ms)");
        assert!(b.get("object").is_none(), "{b}");

        let (_, v) = json_of(MasterFault::WrongDevice {
            node: node(1),
            object: canopen::ObjectId::new(0x1018, 1),
            expected: 0xFB,
            found: 0x9A,
        });
        let b = &v["backend_fault"];
        assert_eq!(
            (
                b["object"].as_str(),
                b["expected"].as_u64(),
                b["found"].as_u64()
            ),
            (Some("0x1018:01"), Some(0xFB), Some(0x9A))
        );
    }

    /// A fault whose details were not kept (latched by a daemon of state-file version 1) says
    /// so instead of naming object 0x0000:00; one of a kind this build does not know shows
    /// its numbers.
    #[test]
    fn a_fault_without_its_details_says_so() {
        let b = BackendFault::new(0x0501, [0; 3]).expect("a fault");
        assert!(
            b.text
                .contains("SDO aborted (node 1, code 0x0501; its details were not kept"),
            "{}",
            b.text
        );
        assert_eq!((b.object.as_ref(), b.abort_code), (None, None));
        // kinds without details are whole without them
        let t = BackendFault::new(0x0402, [0; 3]).expect("a fault");
        assert_eq!(t.text, "node 2: cyclic TPDO missing");
        let u = BackendFault::new(0x7F01, [1, 2, 3]).expect("a fault");
        assert_eq!(u.text, "unknown (node 1, code 0x7f01)");
        assert_eq!(BackendFault::new(0, [1, 2, 3]), None);
    }

    fn history(count: Option<u8>, read: &[u32], done: bool) -> [u32; 6] {
        let mut entries = [0; canopen::master::HISTORY_ENTRIES];
        entries[..read.len()].copy_from_slice(read);
        ErrorHistory {
            node: node(2),
            count,
            entries,
            len: read.len() as u8,
            done,
        }
        .words()
    }

    /// An EMCY's fault with the knee's error history: under `backend_fault` in the JSON
    /// (each entry's code, its text, the manufacturer's detail and the raw word), as a line
    /// of its own under the fault in the text, and in the one-line form.
    #[test]
    fn the_drives_error_history_is_shown_under_its_fault() {
        let f = MasterFault::Emcy {
            node: node(2),
            code: 0x8611,
            register: 0x21,
            manufacturer: [0; 5],
        };
        let mut s = status();
        s.mode = Mode::Fault as u32;
        s.reason = ModeReason::Backend as u32;
        s.backend_fault = f.code();
        s.backend_fault_detail = f.detail();
        s.backend_fault_history = history(Some(2), &[0x8611, 0x0012_2310], true);
        let r = Report::new("leg0", &s);
        let v: serde_json::Value = serde_json::from_str(&r.json()).expect("JSON");
        let text = "drive node 2 error history (0x1003, 2 of 2): 0x8611 following error; \
                    0x2310 continuous over-current (detail 0x0012)";
        assert_eq!(
            v["backend_fault"]["error_history"],
            serde_json::json!({
                "node": 2,
                "count": 2,
                "entries": [
                    {"code": 0x8611, "text": "following error", "detail": 0, "raw": 0x8611},
                    {"code": 0x2310, "text": "continuous over-current", "detail": 0x12,
                     "raw": 0x0012_2310},
                ],
                "complete": true,
                "text": text,
            })
        );
        // the fault's own fields stay
        assert_eq!(v["backend_fault"]["emcy"]["code"], 0x8611);
        assert!(
            r.text().contains(&format!("\n  history:  {text}\n")),
            "{}",
            r.text()
        );
        let backend_row = r.text().find("backend:").expect("the backend row");
        assert!(r.text().find("history:").expect("the row") > backend_row);
        assert!(r.line().contains(text), "{}", r.line());

        // without a history: no field, no row
        s.backend_fault_history = [0; 6];
        let r = Report::new("leg0", &s);
        let v: serde_json::Value = serde_json::from_str(&r.json()).expect("JSON");
        assert!(v["backend_fault"].get("error_history").is_none(), "{v}");
        assert!(!r.text().contains("history:"), "{}", r.text());
    }

    /// Each state of the read in words, and which of them the journal has a line for.
    #[test]
    fn the_history_says_how_far_it_was_read() {
        let cases = [
            (
                history(None, &[], false),
                "drive node 2 error history (0x1003): being read",
                false,
            ),
            (
                history(Some(3), &[0x2310], false),
                "drive node 2 error history (0x1003, 1 of 3 so far, being read): 0x2310 \
                 continuous over-current",
                false,
            ),
            (
                history(None, &[], true),
                "drive node 2 has no error history (0x1003 refused or unanswered)",
                true,
            ),
            (
                history(Some(0), &[], true),
                "drive node 2 error history (0x1003): empty",
                false,
            ),
            (
                history(Some(7), &[0x8611, 0x8611, 0x8611, 0x8611, 0xFF01], true),
                "drive node 2 error history (0x1003, 5 of 7): 0x8611 following error; 0x8611 \
                 following error; 0x8611 following error; 0x8611 following error; 0xff01 \
                 device specific (class 0xFF00)",
                true,
            ),
        ];
        for (words, text, journaled) in cases {
            let h = DriveErrorHistory::new(words).expect("a history");
            assert_eq!(h.text, text);
            assert_eq!(h.journaled(), journaled, "{text}");
            assert_eq!(h.complete, words[0] & ErrorHistory::DONE != 0);
        }
        assert_eq!(DriveErrorHistory::new([0; 6]), None);
        let refused = DriveErrorHistory::new(history(None, &[], true)).expect("a history");
        assert_eq!(
            serde_json::to_value(&refused).expect("JSON")["count"],
            serde_json::Value::Null
        );
    }

    #[test]
    fn an_idle_daemon_is_not_faulted() {
        let mut s = status();
        s.mode = Mode::Idle as u32;
        s.faults = 0;
        s.backend_fault = 0;
        s.reason = 0;
        let r = Report::new("leg0", &s);
        assert!(!r.faulted);
        assert!(r.faults.is_empty() && r.backend_fault.is_none());
    }
}
