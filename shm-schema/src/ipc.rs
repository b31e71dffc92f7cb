//! The iceoryx2 services of one robot, opened with the same settings by both sides (feature
//! `ipc`). Only publish-subscribe and events: they also cross hosts over a tunnel.

use crate::{Command, RolloutRequest, Service, Status, TraceHeader, TraceSample, service_name};
use iceoryx2::node::NodeView;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe};
use std::boxed::Box;
use std::format;
use std::string::{String, ToString};

/// The request service's subscriber queue (requests waiting for the daemon).
pub const REQUEST_QUEUE: usize = 64;
/// The command and operator services' queue per sender (iceoryx2 keeps one per
/// publisher–subscriber pair, so one sender's flood overwrites only its own).
pub const COMMAND_QUEUE: usize = 16;
/// Traces a subscriber can hold before the oldest is dropped. Every client of a robot
/// receives every trace: a client that lets more than this many traces of other clients'
/// requests arrive after its own before it reads loses its own (it then times out). One
/// learner per robot does not meet this; several busy clients on a loaded host can.
pub const TRACE_QUEUE: usize = 2;
/// Most operator commands (`rt-daemon ctl`) connected to one robot at once: their own
/// service, so that clients holding every slot of the command service cannot lock the
/// operator out.
pub const MAX_OPERATORS: usize = 2;
/// Most clients (learners, operator tools) per robot. With the trace queue this sizes the
/// trace segment, which is allocated once for the longest trace: about
/// (MAX_CLIENTS · (TRACE_QUEUE + 1) + 2) · MAX_TRACE_SAMPLES · 168 B ≈ 35 MB (the daemon
/// loans two: one lent to the rollout being written, one for a rejection meanwhile).
pub const MAX_CLIENTS: usize = 4;

/// The cause an [`IpcError`] carries: iceoryx2's own error (or ours, for a name we could not
/// build), kept as a typed value so that a caller can downcast it instead of parsing text.
pub type IpcCause = Box<dyn core::error::Error + Send + Sync + 'static>;

/// An iceoryx2 call failed: which step, and iceoryx2's error as its [`source`]
/// (`core::error::Error::source`; print the chain, e.g. with anyhow's `{:#}`, to see it).
///
/// [`source`]: core::error::Error::source
#[derive(Debug)]
pub struct IpcError {
    /// What was being done.
    pub what: &'static str,
    /// Why it failed (`None`: a check of ours, said by `what` alone).
    pub source: Option<IpcCause>,
}

impl IpcError {
    /// The step `what` failed with `source`.
    pub fn new(
        what: &'static str,
        source: impl core::error::Error + Send + Sync + 'static,
    ) -> Self {
        IpcError {
            what,
            source: Some(Box::new(source)),
        }
    }

    /// The step `what` failed a check of ours; `what` says which.
    pub fn check(what: &'static str) -> Self {
        IpcError { what, source: None }
    }

    /// The cause as the iceoryx2 error type `E`, if it is one.
    pub fn cause<E: core::error::Error + 'static>(&self) -> Option<&E> {
        self.source.as_deref()?.downcast_ref::<E>()
    }
}

impl core::fmt::Display for IpcError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.what)
    }
}

impl std::error::Error for IpcError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        self.source
            .as_deref()
            .map(|e| e as &(dyn std::error::Error + 'static))
    }
}

/// Wraps an iceoryx2 error into an [`IpcError`] naming the step.
pub fn ipc_err<E: core::error::Error + Send + Sync + 'static>(
    what: &'static str,
) -> impl FnOnce(E) -> IpcError {
    move |e| IpcError::new(what, e)
}

/// The services of one robot.
pub struct Services {
    /// Learner → daemon.
    pub request: publish_subscribe::PortFactory<ipc::Service, RolloutRequest, ()>,
    /// Daemon → learner.
    pub trace: publish_subscribe::PortFactory<ipc::Service, [TraceSample], TraceHeader>,
    /// Daemon → anyone (history 1: a new subscriber sees the last status at once).
    pub status: publish_subscribe::PortFactory<ipc::Service, Status, ()>,
    /// Any client → daemon: stop and e-stop.
    pub command: publish_subscribe::PortFactory<ipc::Service, Command, ()>,
    /// The operator command on the robot PC → daemon: stop, e-stop, reset, enable.
    pub operator: publish_subscribe::PortFactory<ipc::Service, Command, ()>,
    /// Wakes the daemon.
    pub daemon_wake: event::PortFactory<ipc::Service>,
    /// Wakes the daemon for an operator command.
    pub operator_wake: event::PortFactory<ipc::Service>,
    /// Wakes the clients.
    pub client_wake: event::PortFactory<ipc::Service>,
}

fn name(robot: &str, s: Service) -> Result<ServiceName, IpcError> {
    let n = service_name(robot, s).map_err(ipc_err("service name"))?;
    ServiceName::new(n.as_str()).map_err(ipc_err("service name"))
}

/// Why [`OperatorServices::open_existing`] failed.
#[derive(Debug)]
pub enum OpenExistingError {
    /// The robot's services do not exist: no daemon (or client) of this schema has opened
    /// them since the last reboot or cleanup.
    NotFound,
    /// iceoryx2 refused for another reason (permissions, a corrupted service, other settings).
    Ipc(IpcError),
}

impl core::fmt::Display for OpenExistingError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            OpenExistingError::NotFound => write!(f, "the robot's services do not exist"),
            OpenExistingError::Ipc(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for OpenExistingError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            OpenExistingError::NotFound => None,
            OpenExistingError::Ipc(e) => e.source(),
        }
    }
}

impl From<IpcError> for OpenExistingError {
    fn from(e: IpcError) -> Self {
        OpenExistingError::Ipc(e)
    }
}

/// Opens a service builder's service, or creates it too when `create`.
macro_rules! open {
    ($builder:expr, $create:expr, $what:literal, $not_found:path) => {{
        let b = $builder;
        if $create {
            b.open_or_create().map_err(ipc_err($what))
        } else {
            match b.open() {
                Ok(s) => Ok(s),
                Err($not_found) => return Err(OpenExistingError::NotFound),
                Err(e) => Err(ipc_err($what)(e)),
            }
        }
    }};
}

impl Services {
    /// Opens (or creates) every service of `robot`.
    pub fn open(node: &Node<ipc::Service>, robot: &str) -> Result<Self, IpcError> {
        match Self::open_with(node, robot, true) {
            Ok(s) => Ok(s),
            Err(OpenExistingError::Ipc(e)) => Err(e),
            Err(OpenExistingError::NotFound) => Err(IpcError::check(
                "open the services: not found although created",
            )),
        }
    }

    fn open_with(
        node: &Node<ipc::Service>,
        robot: &str,
        create: bool,
    ) -> Result<Self, OpenExistingError> {
        use iceoryx2::service::builder::event::EventOpenError as E;
        use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenError as P;
        let request = open!(
            node.service_builder(&name(robot, Service::RolloutRequest)?)
                .publish_subscribe::<RolloutRequest>()
                .max_publishers(MAX_CLIENTS)
                // the daemon and a link tunnel (which subscribes to every service it bridges);
                // one daemon per robot is guarded by the operator service's one subscriber
                .max_subscribers(2)
                .subscriber_max_buffer_size(REQUEST_QUEUE)
                .history_size(0),
            create,
            "open the rollout-request service",
            P::DoesNotExist
        )?;
        let trace = open!(
            node.service_builder(&name(robot, Service::RolloutTrace)?)
                .publish_subscribe::<[TraceSample]>()
                .user_header::<TraceHeader>()
                .max_publishers(2)
                .max_subscribers(MAX_CLIENTS)
                .subscriber_max_buffer_size(TRACE_QUEUE)
                .subscriber_max_borrowed_samples(1)
                .history_size(0),
            create,
            "open the rollout-trace service",
            P::DoesNotExist
        )?;
        let status = status_service(node, robot, create)?;
        let command = open!(
            node.service_builder(&name(robot, Service::Command)?)
                .publish_subscribe::<Command>()
                .max_publishers(MAX_CLIENTS)
                .max_subscribers(2)
                .subscriber_max_buffer_size(COMMAND_QUEUE)
                .history_size(0),
            create,
            "open the command service",
            P::DoesNotExist
        )?;
        let operator = operator_service(node, robot, create)?;
        let operator_wake = operator_wake_service(node, robot, create)?;
        let daemon_wake = open!(
            node.service_builder(&name(robot, Service::DaemonWake)?)
                .event()
                .max_notifiers(MAX_CLIENTS)
                .max_listeners(2),
            create,
            "open the daemon-wake event",
            E::DoesNotExist
        )?;
        let client_wake = open!(
            node.service_builder(&name(robot, Service::ClientWake)?)
                .event()
                .max_notifiers(2)
                .max_listeners(MAX_CLIENTS),
            create,
            "open the client-wake event",
            E::DoesNotExist
        )?;
        Ok(Self {
            request,
            trace,
            status,
            command,
            operator,
            daemon_wake,
            operator_wake,
            client_wake,
        })
    }
}

fn status_service(
    node: &Node<ipc::Service>,
    robot: &str,
    create: bool,
) -> Result<publish_subscribe::PortFactory<ipc::Service, Status, ()>, OpenExistingError> {
    use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenError as P;
    let s = open!(
        node.service_builder(&name(robot, Service::Status)?)
            .publish_subscribe::<Status>()
            .max_publishers(2)
            // the operator command reads the status even when every client's slot is taken
            .max_subscribers(MAX_CLIENTS + MAX_OPERATORS)
            .subscriber_max_buffer_size(2)
            .history_size(1),
        create,
        "open the status service",
        P::DoesNotExist
    )?;
    Ok(s)
}

fn operator_service(
    node: &Node<ipc::Service>,
    robot: &str,
    create: bool,
) -> Result<publish_subscribe::PortFactory<ipc::Service, Command, ()>, OpenExistingError> {
    use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenError as P;
    let s = open!(
        node.service_builder(&name(robot, Service::Operator)?)
            .publish_subscribe::<Command>()
            .max_publishers(MAX_OPERATORS)
            // the daemon alone: a second daemon for the robot cannot subscribe (the daemon's
            // single-instance guard), and no link tunnel can bridge it while the daemon runs
            .max_subscribers(1)
            .subscriber_max_buffer_size(COMMAND_QUEUE)
            .history_size(0),
        create,
        "open the operator service",
        P::DoesNotExist
    )?;
    Ok(s)
}

fn operator_wake_service(
    node: &Node<ipc::Service>,
    robot: &str,
    create: bool,
) -> Result<event::PortFactory<ipc::Service>, OpenExistingError> {
    use iceoryx2::service::builder::event::EventOpenError as E;
    let s = open!(
        node.service_builder(&name(robot, Service::OperatorWake)?)
            .event()
            .max_notifiers(MAX_OPERATORS)
            .max_listeners(1),
        create,
        "open the operator-wake event",
        E::DoesNotExist
    )?;
    Ok(s)
}

/// What the operator command needs of a robot: the status, and its own command service and
/// wake event (fewer services to open than a client's, so it answers quickly on a busy PC).
pub struct OperatorServices {
    /// Daemon → anyone.
    pub status: publish_subscribe::PortFactory<ipc::Service, Status, ()>,
    /// The operator command → daemon.
    pub operator: publish_subscribe::PortFactory<ipc::Service, Command, ()>,
    /// Wakes the daemon for an operator command.
    pub operator_wake: event::PortFactory<ipc::Service>,
}

impl OperatorServices {
    /// Opens them without creating any.
    pub fn open_existing(
        node: &Node<ipc::Service>,
        robot: &str,
    ) -> Result<Self, OpenExistingError> {
        Ok(Self {
            status: status_service(node, robot, false)?,
            operator: operator_service(node, robot, false)?,
            operator_wake: operator_wake_service(node, robot, false)?,
        })
    }
}

/// Removes what dead nodes (processes killed with SIGKILL) left in shared memory; returns how
/// many were cleaned.
pub fn remove_stale_nodes() -> usize {
    quiet();
    let mut cleaned = 0;
    let _ = Node::<ipc::Service>::list(Config::global_config(), |state| {
        if let NodeState::<ipc::Service>::Dead(view) = state
            && view.try_remove_stale_resources().is_ok()
        {
            cleaned += 1;
        }
        CallbackProgression::Continue
    });
    cleaned
}

/// iceoryx2 warns that it runs without a config file (its defaults are what we want) and
/// reports other details at lower levels; our processes print what matters themselves.
fn quiet() {
    set_log_level(LogLevel::Error);
}

/// A node for `role` (e.g. `rt-daemon-leg0`), without iceoryx2's own signal handling (the
/// processes handle SIGINT/SIGTERM themselves, to reach the safe state first).
pub fn node(role: &str) -> Result<Node<ipc::Service>, IpcError> {
    quiet();
    let node_name = NodeName::new(role).map_err(ipc_err("node name"))?;
    NodeBuilder::new()
        .name(&node_name)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(ipc_err("create the iceoryx2 node"))
}

/// The name of the daemon's node for `robot` (what [`daemon_alive`] looks for).
pub fn daemon_node_name(robot: &str) -> String {
    format!("rt-daemon-{robot}")
}

/// Whether a live process holds the daemon's node for `robot` (a status received from a
/// service whose daemon died is not an answer). `None` when the node list cannot be read.
pub fn daemon_alive(robot: &str) -> Option<bool> {
    quiet();
    let wanted = daemon_node_name(robot);
    let mut alive = false;
    Node::<ipc::Service>::list(Config::global_config(), |state| {
        if let NodeState::<ipc::Service>::Alive(view) = &state
            && view
                .details()
                .as_ref()
                .is_some_and(|d| d.name().as_str() == wanted)
        {
            alive = true;
            return CallbackProgression::Stop;
        }
        CallbackProgression::Continue
    })
    .ok()?;
    Some(alive)
}

/// iceoryx2's root directory (node and service files), from its global config.
pub fn root_path() -> std::path::PathBuf {
    std::path::PathBuf::from(Config::global_config().global.root_path().to_string())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::NameError;
    use std::error::Error;

    /// The cause travels as a typed value: a caller downcasts it, nobody parses text.
    #[test]
    fn an_ipc_error_keeps_its_cause_typed() {
        let Err(e) = name("", Service::Status) else {
            panic!("an empty robot name has no service name");
        };
        assert_eq!(e.to_string(), "service name");
        assert_eq!(e.cause::<NameError>(), Some(&NameError::RobotName));
        let source = e.source().expect("a source");
        assert_eq!(source.to_string(), NameError::RobotName.to_string());
        assert!(IpcError::check("a check of ours").source().is_none());
    }
}
