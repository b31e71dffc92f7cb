#![doc = include_str!("../README.md")]
#![no_std]
#![warn(missing_docs)]

#[cfg(feature = "ipc")]
extern crate std;

mod command;
#[cfg(feature = "ipc")]
pub mod ipc;
mod names;
mod request;
mod status;
mod trace;

pub use command::{Command, CommandKind};
pub use names::{
    MAX_ROBOT_NAME, MAX_SERVICE_NAME, NameError, Service, service_name, trace_service_name,
};
pub use request::{
    MAX_PARAMS, RejectReason, Rejection, RolloutRequest, SettingsRange, Task, TaskSettings,
    ValidRequest,
};
pub use status::{CommandStats, LoopStats, Mode, ModeReason, Status};
pub use trace::{MAX_TRACE_SAMPLES, Outcome, TraceHeader, TraceSample, phase};

/// Version of the message layout; part of every service name and every message, so that a
/// daemon and a learner built from different schemas never exchange data.
pub const SCHEMA_VERSION: u32 = 6;

/// Why a received message is not acceptable (status, trace header, command).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SchemaError {
    /// The message carries another schema version.
    Version {
        /// What it carries.
        found: u32,
    },
    /// A `u32` code names no known value of its field.
    UnknownCode {
        /// The field.
        field: &'static str,
        /// The code.
        code: u32,
    },
    /// A count or number is out of its range.
    OutOfRange {
        /// The field.
        field: &'static str,
    },
}

impl core::fmt::Display for SchemaError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            SchemaError::Version { found } => {
                write!(
                    f,
                    "schema version {found}, this build speaks {SCHEMA_VERSION}"
                )
            }
            SchemaError::UnknownCode { field, code } => write!(f, "`{field}`: unknown code {code}"),
            SchemaError::OutOfRange { field } => write!(f, "`{field}` is out of range"),
        }
    }
}
