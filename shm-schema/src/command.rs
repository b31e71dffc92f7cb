//! Commands to the daemon (learner/operator → daemon).

use crate::{SCHEMA_VERSION, SchemaError};
use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;

/// What to do.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum CommandKind {
    /// Abort the running rollout, bring the robot to rest and disable (mode Stopped).
    Stop = 1,
    /// Emergency stop: safe command at once, latched like a fault.
    EStop = 2,
    /// Clear latched faults (the only way out of Fault).
    Reset = 3,
    /// Enable after a stop (mode Idle).
    Enable = 4,
}

/// A command.
///
/// # Safety
/// `#[repr(C)]`, plain numbers; the kind travels as a `u32` code.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[repr(C)]
#[type_name("scarleth_rl::Command")]
pub struct Command {
    /// Must be [`SCHEMA_VERSION`].
    pub schema_version: u32,
    /// [`CommandKind`] code.
    pub kind: u32,
}

impl Command {
    /// A command of this build's schema.
    pub const fn new(kind: CommandKind) -> Self {
        Self {
            schema_version: SCHEMA_VERSION,
            kind: kind as u32,
        }
    }

    /// Checks the version and the kind.
    pub fn validate(&self) -> Result<CommandKind, SchemaError> {
        if self.schema_version != SCHEMA_VERSION {
            return Err(SchemaError::Version {
                found: self.schema_version,
            });
        }
        match self.kind {
            1 => Ok(CommandKind::Stop),
            2 => Ok(CommandKind::EStop),
            3 => Ok(CommandKind::Reset),
            4 => Ok(CommandKind::Enable),
            code => Err(SchemaError::UnknownCode {
                field: "kind",
                code,
            }),
        }
    }
}

const _: () = assert!(core::mem::size_of::<Command>() == 8);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commands_validate() {
        assert_eq!(
            Command::new(CommandKind::Reset).validate(),
            Ok(CommandKind::Reset)
        );
        assert!(
            Command {
                schema_version: 9,
                kind: 1
            }
            .validate()
            .is_err()
        );
        assert!(
            Command {
                schema_version: SCHEMA_VERSION,
                kind: 0
            }
            .validate()
            .is_err()
        );
    }
}
