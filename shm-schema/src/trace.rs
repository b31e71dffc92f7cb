//! The rollout trace (daemon → learner): a slice of per-tick samples with a header.

use crate::request::RejectReason;
use crate::{SCHEMA_VERSION, SchemaError};
use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;

/// Most samples one trace carries: 15 s at 1 kHz (ten hops take about 8 s, a jump 1.6 s).
pub const MAX_TRACE_SAMPLES: usize = 15_000;

/// How a rollout ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum Outcome {
    /// The rollout ran to its end; the samples are complete.
    Completed = 1,
    /// The request was rejected before anything moved (reason in the header).
    Rejected = 2,
    /// The rollout started but was cut short: a fault, a stop command, or its time limit
    /// (faults in the header); the samples up to then are included.
    Aborted = 3,
}

impl Outcome {
    /// The outcome of a wire code.
    pub fn from_code(code: u32) -> Option<Outcome> {
        match code {
            1 => Some(Outcome::Completed),
            2 => Some(Outcome::Rejected),
            3 => Some(Outcome::Aborted),
            _ => None,
        }
    }
}

/// The header of a trace (iceoryx2 user header).
///
/// # Safety
/// `#[repr(C)]`, fixed-size, plain numbers; enums as `u32` codes.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("scarleth_rl::TraceHeader")]
pub struct TraceHeader {
    /// Must be [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// [`Outcome`] code.
    pub outcome: u32,
    /// The request this answers.
    pub request_id: u64,
    /// [`RejectReason`] code (0 unless rejected).
    pub reason: u32,
    /// The rejection's detail (parameter index, setting number, …).
    pub reason_detail: u32,
    /// Faults latched during the rollout (controller-core's `Faults` bits).
    pub faults: u32,
    /// Number of samples of the rollout: the first `sample_count` of the slice (the daemon
    /// writes a rollout straight into the shared memory it sends, a slice lent before the
    /// rollout's length is known, so the slice may be longer; what follows is not this trace's).
    pub sample_count: u32,
    /// Time between samples, s.
    pub dt_s: f64,
    /// The task code of the request.
    pub task: u32,
    /// The request's flags, echoed (`RolloutRequest::COMPACT_TRACE`: the slice is the
    /// rollout's length).
    pub request_flags: u32,
    /// Wall time the RT thread spent on the rollout, from its start to its last tick, ns
    /// (in freerun: the rollout's compute; the rest of a round trip is IPC).
    pub rollout_wall_ns: u64,
    /// The client the request came from (its `client_id`; the trace goes out on that
    /// client's trace service only).
    pub client_id: u64,
}

impl Default for TraceHeader {
    fn default() -> Self {
        Self {
            schema_version: SCHEMA_VERSION,
            outcome: Outcome::Rejected as u32,
            request_id: 0,
            reason: 0,
            reason_detail: 0,
            faults: 0,
            sample_count: 0,
            dt_s: 1e-3,
            task: 0,
            request_flags: 0,
            rollout_wall_ns: 0,
            client_id: 0,
        }
    }
}

impl TraceHeader {
    /// Checks version, codes and counts against the slice actually received (at least
    /// `sample_count` long).
    pub fn validate(&self, slice_len: usize) -> Result<(Outcome, RejectReason), SchemaError> {
        if self.schema_version != SCHEMA_VERSION {
            return Err(SchemaError::Version {
                found: self.schema_version,
            });
        }
        let outcome = Outcome::from_code(self.outcome).ok_or(SchemaError::UnknownCode {
            field: "outcome",
            code: self.outcome,
        })?;
        let reason = RejectReason::from_code(self.reason).ok_or(SchemaError::UnknownCode {
            field: "reason",
            code: self.reason,
        })?;
        if self.sample_count as usize > slice_len || slice_len > MAX_TRACE_SAMPLES {
            return Err(SchemaError::OutOfRange {
                field: "sample_count",
            });
        }
        if !(self.dt_s.is_finite() && self.dt_s > 0.0) {
            return Err(SchemaError::OutOfRange { field: "dt_s" });
        }
        Ok((outcome, reason))
    }
}

/// One control tick of a rollout.
///
/// # Safety
/// `#[repr(C)]`, only `f64` and `u32`, no pointers.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("scarleth_rl::TraceSample")]
pub struct TraceSample {
    /// Time since the rollout began, s.
    pub t_s: f64,
    /// The controller's phase (task-specific code).
    pub phase: u32,
    /// The controller's debounced contact state (0/1).
    pub contact: u32,
    /// Base x, z, m.
    pub base_m: [f64; 2],
    /// Foot contact point x, z, m.
    pub foot_m: [f64; 2],
    /// Joint angles hip, knee, rad.
    pub joint_rad: [f64; 2],
    /// Joint velocities, rad/s.
    pub joint_vel_radps: [f64; 2],
    /// Motor angles, rad.
    pub motor_rad: [f64; 2],
    /// Motor velocities, rad/s.
    pub motor_vel_radps: [f64; 2],
    /// Spring torques c·(φ_mot − φ_joint), Nm.
    pub spring_torque_nm: [f64; 2],
    /// Commanded motor velocities, rad/s.
    pub w_des_radps: [f64; 2],
    /// Motor power ω_mot·T, W.
    pub motor_power_w: [f64; 2],
    /// Locomotion time η (hopping), 0 for jumps.
    pub eta: f64,
}

impl TraceSample {
    /// Every number finite.
    pub fn is_finite(&self) -> bool {
        let pairs = [
            self.base_m,
            self.foot_m,
            self.joint_rad,
            self.joint_vel_radps,
            self.motor_rad,
            self.motor_vel_radps,
            self.spring_torque_nm,
            self.w_des_radps,
            self.motor_power_w,
        ];
        self.t_s.is_finite()
            && self.eta.is_finite()
            && pairs.iter().all(|p| p[0].is_finite() && p[1].is_finite())
    }
}

const _: () = assert!(core::mem::size_of::<TraceHeader>() == 64);
const _: () = assert!(core::mem::size_of::<TraceSample>() == 8 + 8 + 9 * 16 + 8);

/// The controller phase codes of [`TraceSample::phase`].
pub mod phase {
    /// Jump: moving to and settling in the start posture.
    pub const PREPARE: u32 = 0;
    /// Jump: playing the policy.
    pub const THRUST: u32 = 1;
    /// Jump: in the air.
    pub const FLIGHT: u32 = 2;
    /// Jump: landed, absorbing.
    pub const STOPPING: u32 = 3;
    /// Jump: finished.
    pub const DONE: u32 = 4;
    /// Hopping: in the air.
    pub const HOP_FLIGHT: u32 = 5;
    /// Hopping: on the ground.
    pub const STANCE: u32 = 6;
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The rollout's samples are the first `sample_count` of the slice: a longer slice is
    /// valid, a shorter one or one beyond the maximum is not; version and codes are checked.
    #[test]
    fn a_header_is_checked_against_its_slice() {
        let h = TraceHeader {
            outcome: Outcome::Completed as u32,
            sample_count: 3,
            ..TraceHeader::default()
        };
        assert_eq!(h.validate(3), Ok((Outcome::Completed, RejectReason::None)));
        assert!(h.validate(MAX_TRACE_SAMPLES).is_ok());
        let short = Err(SchemaError::OutOfRange {
            field: "sample_count",
        });
        assert_eq!(h.validate(2), short);
        assert_eq!(h.validate(MAX_TRACE_SAMPLES + 1), short);
        let old = TraceHeader {
            schema_version: SCHEMA_VERSION - 1,
            ..h
        };
        assert!(matches!(old.validate(3), Err(SchemaError::Version { .. })));
        let odd = TraceHeader { outcome: 99, ..h };
        assert!(matches!(
            odd.validate(3),
            Err(SchemaError::UnknownCode { .. })
        ));
        let no_dt = TraceHeader { dt_s: 0.0, ..h };
        assert!(no_dt.validate(3).is_err());
    }
}
