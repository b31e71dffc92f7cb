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

pub use command::{Command, CommandKind, JogJoint};
pub use names::{
    MAX_ROBOT_NAME, MAX_SERVICE_NAME, NameError, Service, service_name, trace_service_name,
};
pub use request::{
    MAX_PARAMS, RejectReason, Rejection, RolloutRequest, SettingsRange, Task, TaskSettings,
    ValidRequest,
};
pub use status::{CalibrationState, CommandStats, LoopStats, Mode, ModeReason, MotionKind, Status};
pub use trace::{MAX_TRACE_SAMPLES, Outcome, TraceHeader, TraceSample, phase};

/// Version of the message layout; part of every service name and every message, so that a
/// daemon and a learner built from different schemas never exchange data. (8: the operator's
/// motion commands with their arguments in [`Command`] and `calibrate`, the status's pose,
/// motion and calibration ([`Status::joint_rad`], [`Status::motion`], [`Status::calibration`]),
/// the start-pose and calibration rejections ([`RejectReason::StartPoseNotReached`] and after
/// it); 7: the status carries the backend
/// fault's details and the faulted drive's error history.)
pub const SCHEMA_VERSION: u32 = 8;

/// [`SCHEMA_VERSION`] as a string literal, for `concat!` ([`version_with_schema!`]); checked
/// against it at compile time.
#[macro_export]
macro_rules! schema_version_text {
    () => {
        "8"
    };
}

/// [`SCHEMA_VERSION`] in decimal.
pub const SCHEMA_VERSION_TEXT: &str = schema_version_text!();

const _: () = assert!(
    matches!(parse_decimal(SCHEMA_VERSION_TEXT), Some(v) if v == SCHEMA_VERSION),
    "schema_version_text! must be SCHEMA_VERSION"
);

/// The calling crate's version and the schema it speaks, `0.1.0 (IPC schema 8)`: the binaries'
/// `--version` (clap's `version = …`). `scripts/scarleth-link` reads the schema from it to name
/// the services it bridges, so the text `(IPC schema N)` is an interface.
#[macro_export]
macro_rules! version_with_schema {
    () => {
        concat!(
            env!("CARGO_PKG_VERSION"),
            " (IPC schema ",
            $crate::schema_version_text!(),
            ")"
        )
    };
}

/// A decimal number of 1 to 9 digits (the compile-time check above).
const fn parse_decimal(s: &str) -> Option<u32> {
    let b = s.as_bytes();
    if b.is_empty() || b.len() > 9 {
        return None;
    }
    let mut n = 0u32;
    let mut i = 0;
    while i < b.len() {
        if !b[i].is_ascii_digit() {
            return None;
        }
        n = n * 10 + (b[i] - b'0') as u32;
        i += 1;
    }
    Some(n)
}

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

#[cfg(test)]
mod tests {
    extern crate std;
    use super::*;
    use std::string::ToString;

    #[test]
    fn the_version_texts_name_the_schema() {
        assert_eq!(SCHEMA_VERSION_TEXT, SCHEMA_VERSION.to_string());
        let v = version_with_schema!();
        assert!(v.starts_with(env!("CARGO_PKG_VERSION")), "{v}");
        assert!(
            v.ends_with(&std::format!(" (IPC schema {SCHEMA_VERSION})")),
            "{v}"
        );
        assert_eq!(parse_decimal("12"), Some(12));
        assert_eq!(parse_decimal(""), None);
        assert_eq!(parse_decimal("7a"), None);
    }
}
