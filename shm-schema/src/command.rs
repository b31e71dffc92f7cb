//! Commands to the daemon (learner/operator → daemon).

use crate::{SCHEMA_VERSION, SchemaError};
use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;

/// What to do.
///
/// Stop and e-stop are taken from any client (the `command` service, which also crosses to a
/// workstation) and from the operator; everything else only from the operator command on the
/// robot PC (the `operator` service, which never leaves the host): see
/// [`CommandKind::operator_only`].
///
/// What the drives do: enabled and following the daemon while idle, running, holding or moving
/// (stop included: the leg is held by the joint position loop); ramped to zero and disabled
/// (power stage on, no torque: the leg is not held) after `disable`, a reset and a start that
/// awaits enable; quick stop after an e-stop (on the EPOS2 the motors brake on the quick-stop
/// deceleration 0x6085, then the drive leaves quick stop active by itself for switch on
/// disabled: the power stage goes off and the leg is not held).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum CommandKind {
    /// Abort the running rollout and hold the leg where it comes to rest, drives enabled, with
    /// the joint position loop (mode Stopped; `enable` leaves it). Only `disable` and e-stop
    /// take the power away.
    Stop = 1,
    /// Emergency stop: quick stop in the cycle it arrives, latched like a fault (mode
    /// Stopped with the e-stop fault; `reset` then `enable` leave it).
    EStop = 2,
    /// Clear latched faults and the e-stop; the drives stay disabled (mode Stopped) until
    /// `enable`.
    Reset = 3,
    /// Walk the drives back to operation enabled after a stop or a reset (mode Idle); refused
    /// while a fault is latched.
    Enable = 4,
    /// Hold the leg's current pose, drives enabled (mode Stopped, holding); refused while a
    /// fault is latched or a rollout runs.
    Hold = 5,
    /// Ramp the motors to zero and disable them: the leg is no longer held and drops onto its
    /// stand (mode Stopped, disabled).
    Disable = 6,
    /// Move slowly to the standing pose, then hold it (mode Stopped, moving then holding).
    Stand = 7,
    /// Move slowly to the rest pose on the ground, then hold it.
    Lower = 8,
    /// Move one joint ([`Command::joint`]) at [`Command::velocity_radps`] for
    /// [`Command::duration_s`], both bounded by the daemon, the other joint held; then hold.
    Jog = 9,
    /// Take the joints' zero offsets from the leg as it is now, in the configured reference
    /// pose, hanging free with the drives not enabled (no spring load: motor and joint agree);
    /// refused while the drives hold the leg or it moves.
    Calibrate = 10,
}

impl CommandKind {
    /// Every kind, in code order.
    pub const ALL: [CommandKind; 10] = [
        CommandKind::Stop,
        CommandKind::EStop,
        CommandKind::Reset,
        CommandKind::Enable,
        CommandKind::Hold,
        CommandKind::Disable,
        CommandKind::Stand,
        CommandKind::Lower,
        CommandKind::Jog,
        CommandKind::Calibrate,
    ];

    /// The kind of a wire code.
    pub const fn from_code(code: u32) -> Option<CommandKind> {
        match code {
            1 => Some(CommandKind::Stop),
            2 => Some(CommandKind::EStop),
            3 => Some(CommandKind::Reset),
            4 => Some(CommandKind::Enable),
            5 => Some(CommandKind::Hold),
            6 => Some(CommandKind::Disable),
            7 => Some(CommandKind::Stand),
            8 => Some(CommandKind::Lower),
            9 => Some(CommandKind::Jog),
            10 => Some(CommandKind::Calibrate),
            _ => None,
        }
    }

    /// The command-line name (`stop`, `estop`, `reset`, `enable`, `hold`, …).
    pub const fn name(self) -> &'static str {
        match self {
            CommandKind::Stop => "stop",
            CommandKind::EStop => "estop",
            CommandKind::Reset => "reset",
            CommandKind::Enable => "enable",
            CommandKind::Hold => "hold",
            CommandKind::Disable => "disable",
            CommandKind::Stand => "stand",
            CommandKind::Lower => "lower",
            CommandKind::Jog => "jog",
            CommandKind::Calibrate => "calibrate",
        }
    }

    /// Whether only the operator service may carry it: everything but stop and e-stop (reset
    /// and enable arm the robot again, the others move it or drop it).
    pub const fn operator_only(self) -> bool {
        !matches!(self, CommandKind::Stop | CommandKind::EStop)
    }

    /// Whether it moves the leg (hold, stand, lower, jog).
    pub const fn moves(self) -> bool {
        matches!(
            self,
            CommandKind::Hold | CommandKind::Stand | CommandKind::Lower | CommandKind::Jog
        )
    }
}

/// The joint a [`CommandKind::Jog`] moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum JogJoint {
    /// The hip.
    Hip = 1,
    /// The knee.
    Knee = 2,
}

impl JogJoint {
    /// The joint of a wire code.
    pub const fn from_code(code: u32) -> Option<JogJoint> {
        match code {
            1 => Some(JogJoint::Hip),
            2 => Some(JogJoint::Knee),
            _ => None,
        }
    }

    /// `hip` or `knee`.
    pub const fn name(self) -> &'static str {
        match self {
            JogJoint::Hip => "hip",
            JogJoint::Knee => "knee",
        }
    }
}

/// A command.
///
/// # Safety
/// `#[repr(C)]`, plain numbers; the kind travels as a `u32` code, so any bit pattern is a value
/// and [`Command::validate`] decides.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("scarleth_rl::Command")]
pub struct Command {
    /// Must be [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// [`CommandKind`] code.
    pub kind: u32,
    /// When the sender published it, ns of the host's `CLOCK_MONOTONIC` (0: unknown). Only
    /// for measuring how long a command takes to reach the RT thread on the same host; the
    /// daemon trusts nothing else of it.
    pub sent_ns: u64,
    /// A jog's [`JogJoint`] code (0 for the other kinds).
    pub joint: u32,
    /// Zero.
    pub reserved: u32,
    /// A jog's joint velocity, rad/s (the daemon bounds it; 0 for the other kinds).
    pub velocity_radps: f64,
    /// How long a jog moves, s (the daemon bounds it; 0 for the other kinds).
    pub duration_s: f64,
}

impl Command {
    /// A command of this build's schema, sent at `sent_ns` (`CLOCK_MONOTONIC`; 0: unknown).
    pub const fn new(kind: CommandKind, sent_ns: u64) -> Self {
        Self {
            schema_version: SCHEMA_VERSION,
            kind: kind as u32,
            sent_ns,
            joint: 0,
            reserved: 0,
            velocity_radps: 0.0,
            duration_s: 0.0,
        }
    }

    /// A jog of `joint` at `velocity_radps` for `duration_s`.
    pub const fn jog(joint: JogJoint, velocity_radps: f64, duration_s: f64, sent_ns: u64) -> Self {
        Self {
            joint: joint as u32,
            velocity_radps,
            duration_s,
            ..Self::new(CommandKind::Jog, sent_ns)
        }
    }

    /// Checks the version and the kind (and a jog's joint, and that its velocity and duration
    /// are finite, the duration not negative: the daemon bounds them).
    pub fn validate(&self) -> Result<CommandKind, SchemaError> {
        if self.schema_version != SCHEMA_VERSION {
            return Err(SchemaError::Version {
                found: self.schema_version,
            });
        }
        let kind = CommandKind::from_code(self.kind).ok_or(SchemaError::UnknownCode {
            field: "kind",
            code: self.kind,
        })?;
        if kind == CommandKind::Jog {
            JogJoint::from_code(self.joint).ok_or(SchemaError::UnknownCode {
                field: "joint",
                code: self.joint,
            })?;
            if !(self.velocity_radps.is_finite()
                && self.duration_s.is_finite()
                && self.duration_s >= 0.0)
            {
                return Err(SchemaError::OutOfRange {
                    field: "jog velocity or duration",
                });
            }
        }
        Ok(kind)
    }

    /// A validated jog's joint (`None` for another kind).
    pub fn jog_joint(&self) -> Option<JogJoint> {
        (self.kind == CommandKind::Jog as u32)
            .then(|| JogJoint::from_code(self.joint))
            .flatten()
    }
}

const _: () = assert!(core::mem::size_of::<Command>() == 40);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commands_validate() {
        assert_eq!(
            Command::new(CommandKind::Reset, 0).validate(),
            Ok(CommandKind::Reset)
        );
        assert!(
            Command {
                schema_version: 9,
                ..Command::new(CommandKind::Stop, 0)
            }
            .validate()
            .is_err()
        );
        for kind in [0, 11, u32::MAX] {
            assert!(
                Command {
                    kind,
                    ..Command::new(CommandKind::Stop, 0)
                }
                .validate()
                .is_err()
            );
        }
    }

    #[test]
    fn only_stop_and_estop_are_everyones() {
        for (i, k) in CommandKind::ALL.into_iter().enumerate() {
            assert_eq!(k as u32, i as u32 + 1);
            assert_eq!(CommandKind::from_code(k as u32), Some(k));
            assert_eq!(
                k.operator_only(),
                !matches!(k, CommandKind::Stop | CommandKind::EStop),
                "{}",
                k.name()
            );
        }
    }

    #[test]
    fn a_jog_names_a_joint_and_finite_numbers() {
        let j = Command::jog(JogJoint::Knee, -0.2, 1.5, 0);
        assert_eq!(j.validate(), Ok(CommandKind::Jog));
        assert_eq!(j.jog_joint(), Some(JogJoint::Knee));
        for bad in [
            Command { joint: 0, ..j },
            Command { joint: 3, ..j },
            Command {
                velocity_radps: f64::NAN,
                ..j
            },
            Command {
                duration_s: -1.0,
                ..j
            },
            Command {
                duration_s: f64::INFINITY,
                ..j
            },
        ] {
            assert!(bad.validate().is_err(), "{bad:?}");
        }
        // the other kinds ignore the jog's fields
        assert_eq!(Command::new(CommandKind::Hold, 0).jog_joint(), None);
    }
}
