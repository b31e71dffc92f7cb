#![doc = include_str!("../README.md")]
#![no_std]
#![warn(missing_docs)]

/// Version of the message layout; part of every service name, so that a daemon and a learner
/// built from different schemas never meet on the same service.
pub const SCHEMA_VERSION: u16 = 1;

/// Longest robot name, bytes.
pub const MAX_ROBOT_NAME: usize = 32;
/// Longest service name, bytes.
pub const MAX_SERVICE_NAME: usize = 64;

/// The services a daemon offers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Service {
    /// Learner → daemon: rollout requests.
    RolloutRequest,
    /// Daemon → learner: rollout traces.
    RolloutTrace,
    /// Daemon → learner: status.
    Status,
    /// Learner → daemon: stop, e-stop, reset, enable.
    Command,
}

impl Service {
    /// The last component of the service name.
    pub const fn suffix(self) -> &'static str {
        match self {
            Service::RolloutRequest => "rollout-request",
            Service::RolloutTrace => "rollout-trace",
            Service::Status => "status",
            Service::Command => "command",
        }
    }
}

/// Why a service name cannot be made.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NameError {
    /// The robot name is empty, too long, or has a character other than ASCII letters, digits,
    /// `-` and `_`.
    RobotName,
}

/// The service name `<robot>/v<SCHEMA_VERSION>/<service>`, e.g. `leg0/v1/rollout-request`.
pub fn service_name(
    robot: &str,
    service: Service,
) -> Result<heapless::String<MAX_SERVICE_NAME>, NameError> {
    let valid = !robot.is_empty()
        && robot.len() <= MAX_ROBOT_NAME
        && robot
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'-' || b == b'_');
    if !valid {
        return Err(NameError::RobotName);
    }
    let mut name = heapless::String::new();
    let mut version = [0u8; 5];
    let digits = format_u16(SCHEMA_VERSION, &mut version);
    for part in [robot, "/v", digits, "/", service.suffix()] {
        name.push_str(part).map_err(|_| NameError::RobotName)?;
    }
    Ok(name)
}

fn format_u16(mut v: u16, buf: &mut [u8; 5]) -> &str {
    let mut i = buf.len();
    loop {
        i -= 1;
        buf[i] = b'0' + (v % 10) as u8;
        v /= 10;
        if v == 0 {
            break;
        }
    }
    core::str::from_utf8(&buf[i..]).unwrap_or("0")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_carry_robot_and_version() {
        let n = service_name("leg0", Service::RolloutRequest).expect("valid");
        assert_eq!(n.as_str(), "leg0/v1/rollout-request");
        assert_eq!(service_name("", Service::Status), Err(NameError::RobotName));
        assert_eq!(
            service_name("leg/0", Service::Status),
            Err(NameError::RobotName)
        );
    }
}
