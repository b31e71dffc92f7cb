//! Service names: `<robot>/v<SCHEMA_VERSION>/<service>`, and a client's trace service
//! `<robot>/v<SCHEMA_VERSION>/rollout-trace/<client id, 16 hex digits>`.

use crate::SCHEMA_VERSION;

/// Longest robot name, bytes.
pub const MAX_ROBOT_NAME: usize = 32;
/// Longest service name, bytes.
pub const MAX_SERVICE_NAME: usize = 80;

/// The services of one robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Service {
    /// Learner → daemon: rollout requests.
    RolloutRequest,
    /// Daemon → one client: its rollout traces; the name's prefix, each client has its own
    /// ([`trace_service_name`]).
    RolloutTrace,
    /// Daemon → anyone: status.
    Status,
    /// Any client → daemon: stop and e-stop (crosses to a workstation over a link).
    Command,
    /// The operator command on the robot PC → daemon: stop, e-stop, reset, enable (never
    /// carried off the host).
    Operator,
    /// Event: wakes the daemon's I/O thread for an operator command (its own event, so that
    /// clients holding every notifier slot of [`Service::DaemonWake`] cannot delay it).
    OperatorWake,
    /// Event: wakes the daemon's I/O thread (a request or command was published).
    DaemonWake,
    /// Event: wakes the clients (a trace or status was published).
    ClientWake,
}

impl Service {
    /// The last component of the service name.
    pub const fn suffix(self) -> &'static str {
        match self {
            Service::RolloutRequest => "rollout-request",
            Service::RolloutTrace => "rollout-trace",
            Service::Status => "status",
            Service::Command => "command",
            Service::Operator => "operator",
            Service::OperatorWake => "operator-wake",
            Service::DaemonWake => "daemon-wake",
            Service::ClientWake => "client-wake",
        }
    }
}

/// Why a service name cannot be made.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NameError {
    /// The robot name is empty, longer than [`MAX_ROBOT_NAME`], or has a character other than
    /// ASCII letters, digits, `-` and `_`.
    RobotName,
}

impl core::fmt::Display for NameError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "a robot name is 1 to {MAX_ROBOT_NAME} ASCII letters, digits, `-` or `_`"
        )
    }
}

impl core::error::Error for NameError {}

/// The service name `<robot>/v<SCHEMA_VERSION>/<service>`, e.g. `leg0/v3/rollout-request`.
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
    let mut digits = [0u8; 10];
    for part in [
        robot,
        "/v",
        format_u32(SCHEMA_VERSION, &mut digits),
        "/",
        service.suffix(),
    ] {
        name.push_str(part).map_err(|_| NameError::RobotName)?;
    }
    Ok(name)
}

/// The trace service of client `client_id` of `robot`: `<robot>/v<V>/rollout-trace/<16 hex
/// digits>`, e.g. `leg0/v8/rollout-trace/00000000deadbeef`.
pub fn trace_service_name(
    robot: &str,
    client_id: u64,
) -> Result<heapless::String<MAX_SERVICE_NAME>, NameError> {
    let mut name = service_name(robot, Service::RolloutTrace)?;
    name.push('/').map_err(|_| NameError::RobotName)?;
    for shift in (0..16).rev() {
        let nibble = ((client_id >> (4 * shift)) & 0xF) as u8;
        let c = char::from(if nibble < 10 {
            b'0' + nibble
        } else {
            b'a' + nibble - 10
        });
        name.push(c).map_err(|_| NameError::RobotName)?;
    }
    Ok(name)
}

fn format_u32(mut v: u32, buf: &mut [u8; 10]) -> &str {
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
        assert_eq!(n.as_str(), "leg0/v8/rollout-request");
        assert_eq!(service_name("", Service::Status), Err(NameError::RobotName));
        assert_eq!(
            service_name("leg/0", Service::Status),
            Err(NameError::RobotName)
        );
        let bytes = [b'a'; MAX_ROBOT_NAME];
        let long = core::str::from_utf8(&bytes).expect("ASCII");
        assert!(service_name(long, Service::RolloutRequest).is_ok());
        let t = trace_service_name(long, u64::MAX).expect("the longest fits");
        assert!(t.ends_with("/v8/rollout-trace/ffffffffffffffff"), "{t}");
        assert_eq!(
            trace_service_name("leg0", 0xdead_beef)
                .expect("valid")
                .as_str(),
            "leg0/v8/rollout-trace/00000000deadbeef"
        );
    }
}
