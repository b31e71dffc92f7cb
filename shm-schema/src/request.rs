//! The rollout request (learner → daemon) and its validation.

use crate::SCHEMA_VERSION;
use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;

/// Most policy parameters a request carries.
pub const MAX_PARAMS: usize = 16;

/// The tasks of the paper.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum Task {
    /// Jump from rest, maximising height (section IV-A): 10 parameters, hip then knee desired
    /// motor velocities at the basis centres, rad/s.
    VerticalJump = 1,
    /// Jump from rest to a target distance (section IV-B): the same 10 parameters.
    LongJump = 2,
    /// Periodic hopping (section V): 7 parameters, l_td (m), five c_z(η) weights (N/m), l0_z (m).
    Hop = 3,
}

impl Task {
    /// The task of a wire code.
    pub fn from_code(code: u32) -> Option<Task> {
        match code {
            1 => Some(Task::VerticalJump),
            2 => Some(Task::LongJump),
            3 => Some(Task::Hop),
            _ => None,
        }
    }

    /// Number of policy parameters.
    pub const fn parameter_count(self) -> usize {
        match self {
            Task::VerticalJump | Task::LongJump => 10,
            Task::Hop => 7,
        }
    }

    /// The task's command-line name.
    pub const fn name(self) -> &'static str {
        match self {
            Task::VerticalJump => "vertical-jump",
            Task::LongJump => "long-jump",
            Task::Hop => "hop",
        }
    }
}

/// Settings of a rollout besides the policy.
///
/// # Safety
/// Plain `f64`/`u32` fields, `#[repr(C)]`, no padding holes that carry meaning.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("scarleth_rl::TaskSettings")]
pub struct TaskSettings {
    /// Jumps: start height z0 of the base, m (paper: 0.4).
    pub start_height_m: f64,
    /// Jumps: policy duration t_N, s (paper: 0.3).
    pub thrust_duration_s: f64,
    /// Constant upward force on the base, N (paper: 0 for the vertical jump, on for the long
    /// jump and hopping). Honoured by the simulator; on the robot it is the payload springs.
    pub compensation_force_n: f64,
    /// Hopping: height above touchdown the rollout starts from, m.
    pub drop_height_m: f64,
    /// Hopping: hops per rollout (paper: 10).
    pub hops: u32,
    /// Reserved, zero.
    pub reserved: u32,
}

impl TaskSettings {
    /// The paper's settings for `task`.
    pub const fn for_task(task: Task) -> Self {
        match task {
            Task::VerticalJump => Self::jump(0.0),
            Task::LongJump => Self::jump(30.0),
            Task::Hop => Self {
                start_height_m: 0.0,
                thrust_duration_s: 0.0,
                compensation_force_n: 30.0,
                drop_height_m: 0.1,
                hops: 10,
                reserved: 0,
            },
        }
    }

    const fn jump(compensation_force_n: f64) -> Self {
        Self {
            start_height_m: 0.4,
            thrust_duration_s: 0.3,
            compensation_force_n,
            drop_height_m: 0.0,
            hops: 0,
            reserved: 0,
        }
    }
}

/// The accepted ranges of the settings (inclusive).
pub struct SettingsRange;

impl SettingsRange {
    /// z0, m.
    pub const START_HEIGHT_M: (f64, f64) = (0.25, 0.5);
    /// t_N, s.
    pub const THRUST_DURATION_S: (f64, f64) = (0.05, 1.0);
    /// Compensation force, N.
    pub const COMPENSATION_FORCE_N: (f64, f64) = (0.0, 60.0);
    /// Hopping drop height, m.
    pub const DROP_HEIGHT_M: (f64, f64) = (0.0, 0.3);
    /// Hops per rollout.
    pub const HOPS: (u32, u32) = (1, 30);
    /// |jump motor velocity parameter|, rad/s (the drives clamp to 16 rad/s anyway).
    pub const JUMP_VELOCITY_RADPS: f64 = 50.0;
    /// Hopping l_td and l0_z, m.
    pub const HOP_LENGTH_M: (f64, f64) = (0.15, 0.52);
    /// Hopping c_z weights, N/m.
    pub const HOP_STIFFNESS_N_PER_M: (f64, f64) = (0.0, 20_000.0);
}

/// A request for one rollout of a policy.
///
/// # Safety
/// `#[repr(C)]`, fixed-size, no pointers; the task travels as a `u32` code so that any bit
/// pattern is a valid value of this type and [`RolloutRequest::validate`] decides.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("scarleth_rl::RolloutRequest")]
pub struct RolloutRequest {
    /// Must be [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// [`Task`] code.
    pub task: u32,
    /// Chosen by the client; echoed in the trace header.
    pub request_id: u64,
    /// Number of valid entries of `params`.
    pub param_count: u32,
    /// Seed of the simulator's sensor noise for this rollout, drawn afresh per rollout by the
    /// client (the learner derives it from the parameters, so a run stays reproducible). 0:
    /// the model's own fixed seed, the same noise every rollout. Hardware ignores it.
    pub noise_seed: u32,
    /// The client that asks (non-zero, random per client process): the daemon sends the trace
    /// on that client's own trace service (`<robot>/v<V>/rollout-trace/<client as 16 hex
    /// digits>`, [`crate::trace_service_name`]), so that only the client that asked receives
    /// it; with `request_id` it also makes a request unique (a retransmission runs once).
    pub client_id: u64,
    /// When the client sent it, `CLOCK_REALTIME`, ns since the Unix epoch: the daemon rejects a
    /// request older than its configured age ([`RejectReason::Stale`]), e.g. one that sat in a
    /// link's queue while the link was down (hosts' clocks must be synchronised for that).
    pub sent_unix_ns: u64,
    /// [`RolloutRequest::COMPACT_TRACE`] or 0; other bits are refused.
    pub flags: u32,
    /// Reserved, zero.
    pub reserved: u32,
    /// Policy parameters; entries past `param_count` are ignored.
    pub params: [f64; MAX_PARAMS],
    /// Task settings.
    pub settings: TaskSettings,
}

/// Why a request is rejected (a code in the trace header).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum RejectReason {
    /// Not rejected.
    None = 0,
    /// Another schema version.
    SchemaVersion = 1,
    /// Unknown task code.
    UnknownTask = 2,
    /// `param_count` is not the task's parameter count.
    ParameterCount = 3,
    /// A parameter is NaN or infinite (detail: its index).
    NonFiniteParameter = 4,
    /// A parameter is outside its range (detail: its index).
    ParameterOutOfRange = 5,
    /// A setting is non-finite or out of range (detail: which, see [`Rejection::setting_name`]).
    SettingOutOfRange = 6,
    /// The daemon is faulted, stopped or busy (detail: [`Rejection::not_ready`]'s mode and
    /// reason).
    NotReady = 7,
    /// No client id (0): nobody to answer (the daemon logs it and sends no trace; not part of
    /// [`RolloutRequest::validate`], which checks the policy and is also used in process).
    NoClient = 8,
    /// The request is older than the daemon accepts, or from the future: its sender's clock
    /// and the daemon's differ by more than that (detail: |age| in ms, saturating).
    Stale = 9,
    /// A flag bit this schema does not know (detail: the flags).
    UnknownFlags = 10,
    /// Not a rollout: the answer to a [`RolloutRequest::PROBE`] (nothing ran).
    Probe = 11,
    /// The leg did not reach the task's start posture within the daemon's time limit (it
    /// moved toward it slowly; the thrust never started). Detail: the joints' errors (target −
    /// measured) in mrad, hip in bits 0–15 and knee in bits 16–31, each an `i16`
    /// ([`Rejection::start_pose`]).
    StartPoseNotReached = 12,
    /// The hop starts hanging with its foot above the ground, which the robot cannot get to
    /// by itself, and the measured base height is not there. Detail: the measured and the
    /// needed base height in mm, bits 0–15 and 16–31, each an `i16` ([`Rejection::base_height`]).
    HangingStartMissing = 13,
    /// A jump starts standing, and with the joints at the start posture the base is not at
    /// the start height (the foot is not on the ground). Detail as for
    /// [`RejectReason::HangingStartMissing`].
    BaseNotAtStartHeight = 14,
    /// The joints are not calibrated (the robot's angles would be wrong). Detail: the
    /// [`crate::CalibrationState`] code.
    NotCalibrated = 15,
}

impl RejectReason {
    /// The reason of a wire code (unknown codes are `None`).
    pub fn from_code(code: u32) -> Option<RejectReason> {
        Some(match code {
            0 => RejectReason::None,
            1 => RejectReason::SchemaVersion,
            2 => RejectReason::UnknownTask,
            3 => RejectReason::ParameterCount,
            4 => RejectReason::NonFiniteParameter,
            5 => RejectReason::ParameterOutOfRange,
            6 => RejectReason::SettingOutOfRange,
            7 => RejectReason::NotReady,
            8 => RejectReason::NoClient,
            9 => RejectReason::Stale,
            10 => RejectReason::UnknownFlags,
            11 => RejectReason::Probe,
            12 => RejectReason::StartPoseNotReached,
            13 => RejectReason::HangingStartMissing,
            14 => RejectReason::BaseNotAtStartHeight,
            15 => RejectReason::NotCalibrated,
            _ => return None,
        })
    }
}

/// A rejection: the reason and a detail (a parameter index or setting number).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rejection {
    /// Why.
    pub reason: RejectReason,
    /// Which parameter or setting, where that applies.
    pub detail: u32,
}

const SETTING_NAMES: [&str; 5] = [
    "start_height_m",
    "thrust_duration_s",
    "compensation_force_n",
    "drop_height_m",
    "hops",
];

impl Rejection {
    /// A [`RejectReason::NotReady`] rejection saying why: the daemon's mode in bits 16–31 and
    /// the [`crate::ModeReason`] in bits 0–15 of the detail.
    pub fn not_ready(mode: crate::Mode, reason: crate::ModeReason) -> Self {
        Self {
            reason: RejectReason::NotReady,
            detail: (mode as u32) << 16 | (reason as u32 & 0xFFFF),
        }
    }

    /// The mode and reason of a [`Rejection::not_ready`] detail (`None` for what no daemon of
    /// this schema sends).
    pub fn not_ready_parts(detail: u32) -> Option<(crate::Mode, crate::ModeReason)> {
        Some((
            crate::Mode::from_code(detail >> 16)?,
            crate::ModeReason::from_code(detail & 0xFFFF)?,
        ))
    }

    /// A [`RejectReason::Stale`] rejection of a request `age_ms` old (negative: sent "after"
    /// it arrived, by the clocks).
    pub fn stale(age_ms: i64) -> Self {
        Self {
            reason: RejectReason::Stale,
            detail: u32::try_from(age_ms.unsigned_abs()).unwrap_or(u32::MAX),
        }
    }

    /// A [`RejectReason::StartPoseNotReached`] rejection with the joints' errors, rad.
    pub fn start_pose(hip_error_rad: f64, knee_error_rad: f64) -> Self {
        Self {
            reason: RejectReason::StartPoseNotReached,
            detail: pack_i16(hip_error_rad * 1e3, knee_error_rad * 1e3),
        }
    }

    /// A rejection for a base height: `reason` is [`RejectReason::HangingStartMissing`] or
    /// [`RejectReason::BaseNotAtStartHeight`]; heights in m.
    pub fn base_height(reason: RejectReason, measured_m: f64, needed_m: f64) -> Self {
        Self {
            reason,
            detail: pack_i16(measured_m * 1e3, needed_m * 1e3),
        }
    }

    /// The two numbers of a [`Rejection::start_pose`] (rad) or [`Rejection::base_height`] (m)
    /// detail, in that order.
    pub fn pair(detail: u32) -> (f64, f64) {
        let lo = (detail & 0xFFFF) as u16 as i16;
        let hi = (detail >> 16) as u16 as i16;
        (f64::from(lo) * 1e-3, f64::from(hi) * 1e-3)
    }

    /// The setting a [`RejectReason::SettingOutOfRange`] detail names.
    pub fn setting_name(detail: u32) -> &'static str {
        SETTING_NAMES.get(detail as usize).copied().unwrap_or("?")
    }
}

/// Two numbers, rounded and saturated to `i16`, as one word (the first in bits 0–15).
fn pack_i16(first: f64, second: f64) -> u32 {
    let one = |v: f64| {
        let v = if v.is_finite() { v } else { 0.0 };
        // rounded half away from zero (`as` truncates, and saturates)
        let r = if v >= 0.0 { v + 0.5 } else { v - 0.5 };
        r.clamp(f64::from(i16::MIN), f64::from(i16::MAX)) as i16 as u16 as u32
    };
    one(first) | one(second) << 16
}

impl core::fmt::Display for Rejection {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let d = self.detail;
        match self.reason {
            RejectReason::None => write!(f, "accepted"),
            RejectReason::SchemaVersion => {
                write!(f, "schema version {d}, the daemon speaks {SCHEMA_VERSION}")
            }
            RejectReason::UnknownTask => write!(f, "unknown task code {d}"),
            RejectReason::ParameterCount => {
                write!(
                    f,
                    "{d} parameters given; vertical-jump and long-jump take 10, hop takes 7"
                )
            }
            RejectReason::NonFiniteParameter => write!(f, "parameter {d} is not finite"),
            RejectReason::ParameterOutOfRange => write!(
                f,
                "parameter {d} is out of range (jump motor velocities within ±{} rad/s; hop lengths {:?} m, stiffnesses {:?} N/m)",
                SettingsRange::JUMP_VELOCITY_RADPS,
                SettingsRange::HOP_LENGTH_M,
                SettingsRange::HOP_STIFFNESS_N_PER_M
            ),
            RejectReason::SettingOutOfRange => {
                write!(f, "setting `{}` is out of range", Self::setting_name(d))
            }
            RejectReason::NotReady => match Self::not_ready_parts(d) {
                Some((mode, crate::ModeReason::None)) => {
                    write!(f, "the daemon is not ready: {} (busy)", mode.name())
                }
                Some((mode, reason)) => write!(
                    f,
                    "the daemon is not ready: {}, {} ({})",
                    mode.name(),
                    reason.text(),
                    reason.remedy()
                ),
                None => write!(f, "the daemon is not ready (faulted, stopped or busy)"),
            },
            RejectReason::NoClient => write!(f, "the request names no client (client_id 0)"),
            RejectReason::UnknownFlags => write!(f, "unknown request flags {d:#x}"),
            RejectReason::Probe => write!(f, "a probe of the way to this client (nothing ran)"),
            RejectReason::StartPoseNotReached => {
                let (hip, knee) = Self::pair(d);
                write!(
                    f,
                    "the leg did not reach the start posture in time (hip off by {hip:+.3} rad, knee by {knee:+.3} rad; nothing was played): a blocked or folded leg? check it, bring it near with `ctl stand`, enable, and send again"
                )
            }
            RejectReason::HangingStartMissing => {
                let (z, needed) = Self::pair(d);
                write!(
                    f,
                    "the hop starts hanging with the base at z = {needed:.3} m, and it is at {z:.3} m: the robot cannot lift itself there; hang the leg at that height (the glider held), then send again"
                )
            }
            RejectReason::NotCalibrated => write!(
                f,
                "the joints are not calibrated ({})",
                crate::CalibrationState::from_code(d)
                    .unwrap_or(crate::CalibrationState::None)
                    .text()
            ),
            RejectReason::BaseNotAtStartHeight => {
                let (z, needed) = Self::pair(d);
                write!(
                    f,
                    "the jump starts standing with the base at z = {needed:.3} m, and at the start posture it is at {z:.3} m: is the foot on the ground? (nothing was played)"
                )
            }
            RejectReason::Stale => write!(
                f,
                "the request arrived {d} ms from when it was sent, more than the daemon accepts (a link that held it, or the hosts' clocks differ: synchronise them, e.g. with chrony)"
            ),
        }
    }
}

/// A request that passed [`RolloutRequest::validate`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ValidRequest {
    /// The task.
    pub task: Task,
    /// The request id.
    pub request_id: u64,
    /// The sensor-noise seed (0: the model's own).
    pub noise_seed: u32,
    /// The client that asked (non-zero).
    pub client_id: u64,
    /// When it was sent, ns since the Unix epoch (the sender's clock).
    pub sent_unix_ns: u64,
    /// The request's flags ([`RolloutRequest::COMPACT_TRACE`]).
    pub flags: u32,
    /// The parameters (`task.parameter_count()` of them, then zeros).
    pub params: [f64; MAX_PARAMS],
    /// The settings.
    pub settings: TaskSettings,
}

impl ValidRequest {
    /// The task's parameters.
    pub fn params(&self) -> &[f64] {
        &self.params[..self.task.parameter_count()]
    }
}

impl RolloutRequest {
    /// Flag: send the trace as long as the rollout, not in the whole buffer the daemon wrote it
    /// into (a buffer for the longest trace, 2.5 MB, of which a jump fills 0.3 MB). A client
    /// whose daemon runs on another host sets it: a link tunnel carries the whole buffer, so the
    /// daemon's copy of the rollout's samples into one of their size (tens of µs) saves the
    /// network milliseconds; on one host the trace goes out without a copy.
    pub const COMPACT_TRACE: u32 = 1;
    /// Flag: run nothing, answer at once with an empty trace (outcome rejected, reason
    /// [`RejectReason::Probe`]). A client reached through a link sends probes until one is
    /// answered before its first rollout: its own trace service is new, and a trace the daemon
    /// sends before both tunnels have bridged it reaches nobody. A daemon without the flag
    /// answers [`RejectReason::UnknownFlags`], which shows the way as well.
    pub const PROBE: u32 = 2;
    /// The flags this schema knows.
    pub const KNOWN_FLAGS: u32 = Self::COMPACT_TRACE | Self::PROBE;

    /// A request for `task` with `params` and the task's default settings. Parameters beyond
    /// [`MAX_PARAMS`] are dropped (and the count then fails validation on the daemon's side).
    pub fn new(task: Task, request_id: u64, params: &[f64]) -> Self {
        let mut p = [0.0; MAX_PARAMS];
        for (d, s) in p.iter_mut().zip(params) {
            *d = *s;
        }
        Self {
            schema_version: SCHEMA_VERSION,
            task: task as u32,
            request_id,
            param_count: params.len() as u32,
            noise_seed: 0,
            client_id: 0,
            sent_unix_ns: 0,
            flags: 0,
            reserved: 0,
            params: p,
            settings: TaskSettings::for_task(task),
        }
    }

    /// Checks every field: schema version, task, parameter count, finiteness and range of
    /// every parameter and setting.
    pub fn validate(&self) -> Result<ValidRequest, Rejection> {
        let reject = |reason, detail| Err(Rejection { reason, detail });
        if self.schema_version != SCHEMA_VERSION {
            return reject(RejectReason::SchemaVersion, self.schema_version);
        }
        if self.flags & !Self::KNOWN_FLAGS != 0 {
            return reject(RejectReason::UnknownFlags, self.flags);
        }
        let Some(task) = Task::from_code(self.task) else {
            return reject(RejectReason::UnknownTask, self.task);
        };
        let n = task.parameter_count();
        if self.param_count as usize != n {
            return reject(RejectReason::ParameterCount, self.param_count);
        }
        for (i, &p) in self.params[..n].iter().enumerate() {
            if !p.is_finite() {
                return reject(RejectReason::NonFiniteParameter, i as u32);
            }
            let ok = match task {
                Task::VerticalJump | Task::LongJump => {
                    p.abs() <= SettingsRange::JUMP_VELOCITY_RADPS
                }
                Task::Hop if i == 0 || i == n - 1 => within(p, SettingsRange::HOP_LENGTH_M),
                Task::Hop => within(p, SettingsRange::HOP_STIFFNESS_N_PER_M),
            };
            if !ok {
                return reject(RejectReason::ParameterOutOfRange, i as u32);
            }
        }
        let s = &self.settings;
        let checks: [(bool, u32); 5] = match task {
            Task::VerticalJump | Task::LongJump => [
                (within(s.start_height_m, SettingsRange::START_HEIGHT_M), 0),
                (
                    within(s.thrust_duration_s, SettingsRange::THRUST_DURATION_S),
                    1,
                ),
                (
                    within(s.compensation_force_n, SettingsRange::COMPENSATION_FORCE_N),
                    2,
                ),
                (s.drop_height_m.is_finite(), 3),
                (true, 4),
            ],
            Task::Hop => [
                (s.start_height_m.is_finite(), 0),
                (s.thrust_duration_s.is_finite(), 1),
                (
                    within(s.compensation_force_n, SettingsRange::COMPENSATION_FORCE_N),
                    2,
                ),
                (within(s.drop_height_m, SettingsRange::DROP_HEIGHT_M), 3),
                (
                    s.hops >= SettingsRange::HOPS.0 && s.hops <= SettingsRange::HOPS.1,
                    4,
                ),
            ],
        };
        if let Some(&(_, which)) = checks.iter().find(|(ok, _)| !ok) {
            return reject(RejectReason::SettingOutOfRange, which);
        }
        let mut params = [0.0; MAX_PARAMS];
        params[..n].copy_from_slice(&self.params[..n]);
        Ok(ValidRequest {
            task,
            request_id: self.request_id,
            noise_seed: self.noise_seed,
            client_id: self.client_id,
            sent_unix_ns: self.sent_unix_ns,
            flags: self.flags,
            params,
            settings: *s,
        })
    }
}

fn within(v: f64, (lo, hi): (f64, f64)) -> bool {
    v.is_finite() && v >= lo && v <= hi
}

const _: () = assert!(core::mem::size_of::<TaskSettings>() == 40);
const _: () = assert!(core::mem::size_of::<RolloutRequest>() == 48 + 8 * MAX_PARAMS + 40);

#[cfg(test)]
mod tests {
    use super::*;

    fn jump() -> RolloutRequest {
        RolloutRequest::new(Task::VerticalJump, 7, &[1.0; 10])
    }

    #[test]
    fn a_not_ready_rejection_says_why() {
        extern crate std;
        use std::string::ToString;
        let r = Rejection::not_ready(crate::Mode::Fault, crate::ModeReason::UncleanExit);
        assert_eq!(
            Rejection::not_ready_parts(r.detail),
            Some((crate::Mode::Fault, crate::ModeReason::UncleanExit))
        );
        let text = r.to_string();
        assert!(
            text.contains("fault") && text.contains("restarted after an unclean exit"),
            "{text}"
        );
        assert_eq!(Rejection::not_ready_parts(0xFFFF_FFFF), None);
    }

    #[test]
    fn a_good_request_passes() {
        let v = jump().validate().expect("valid");
        assert_eq!(v.task, Task::VerticalJump);
        assert_eq!(v.params(), &[1.0; 10]);
        assert!(
            RolloutRequest::new(
                Task::Hop,
                1,
                &[0.35, 1000.0, 1000.0, 1000.0, 1000.0, 1000.0, 0.35]
            )
            .validate()
            .is_ok()
        );
    }

    #[test]
    fn each_bad_field_is_rejected_with_its_reason() {
        let mut r = jump();
        r.flags = RolloutRequest::COMPACT_TRACE;
        assert_eq!(
            r.validate().map(|v| v.flags),
            Ok(RolloutRequest::COMPACT_TRACE)
        );
        r.flags = 0b101;
        assert_eq!(
            r.validate().map(|_| ()),
            Err(Rejection {
                reason: RejectReason::UnknownFlags,
                detail: 0b101
            })
        );
        let mut r = jump();
        r.schema_version = SCHEMA_VERSION + 1;
        assert_eq!(
            r.validate().map(|_| ()),
            Err(Rejection {
                reason: RejectReason::SchemaVersion,
                detail: SCHEMA_VERSION + 1
            })
        );
        let mut r = jump();
        r.task = 99;
        assert_eq!(
            r.validate().map(|_| ()).map_err(|e| e.reason),
            Err(RejectReason::UnknownTask)
        );
        let r = RolloutRequest::new(Task::VerticalJump, 1, &[1.0; 7]);
        assert_eq!(
            r.validate().map(|_| ()).map_err(|e| e.reason),
            Err(RejectReason::ParameterCount)
        );
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut r = jump();
            r.params[3] = bad;
            assert_eq!(
                r.validate().map(|_| ()),
                Err(Rejection {
                    reason: RejectReason::NonFiniteParameter,
                    detail: 3
                })
            );
        }
        let mut r = jump();
        r.params[0] = 1e6;
        assert_eq!(
            r.validate().map(|_| ()).map_err(|e| e.reason),
            Err(RejectReason::ParameterOutOfRange)
        );
        let mut r = jump();
        r.settings.start_height_m = 2.0;
        assert_eq!(
            r.validate().map(|_| ()),
            Err(Rejection {
                reason: RejectReason::SettingOutOfRange,
                detail: 0
            })
        );
        let mut r = jump();
        r.settings.thrust_duration_s = f64::NAN;
        assert_eq!(
            r.validate().map(|_| ()),
            Err(Rejection {
                reason: RejectReason::SettingOutOfRange,
                detail: 1
            })
        );
        let mut r = RolloutRequest::new(
            Task::Hop,
            1,
            &[0.35, 1000.0, 1000.0, 1000.0, 1000.0, 1000.0, 0.35],
        );
        r.settings.hops = 0;
        assert_eq!(
            r.validate().map(|_| ()),
            Err(Rejection {
                reason: RejectReason::SettingOutOfRange,
                detail: 4
            })
        );
        assert_eq!(Rejection::setting_name(4), "hops");
    }
}
