//! The iceoryx2 services of one robot, opened with the same settings by both sides (feature
//! `ipc`). Only publish-subscribe and events: they also cross hosts over a tunnel.

use crate::{
    Command, RolloutRequest, Service, Status, TraceHeader, TraceSample, service_name,
    trace_service_name,
};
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
/// Traces a client's subscriber can hold before the oldest is dropped. Each client has its
/// own trace service and receives only the traces of its own requests, one per request: at
/// most this many outstanding (the learner's pool keeps two through a link, one on the robot
/// PC, where the second slot holds the late trace of a request it gave up on).
pub const TRACE_QUEUE: usize = 2;
/// Most operator commands (`rt-daemon ctl`) connected to one robot at once: their own
/// service, so that clients holding every slot of the command service cannot lock the
/// operator out.
pub const MAX_OPERATORS: usize = 2;
/// Most clients (learners, operator tools) per robot.
pub const MAX_CLIENTS: usize = 4;
/// Ports on a client's trace service: the client and the daemon, and a link tunnel's pair
/// where the client is on another host. The daemon's publisher there loans samples for the
/// longest trace: about (2 · (TRACE_QUEUE + 1) + 2) · MAX_TRACE_SAMPLES · 168 B ≈ 20 MB per
/// client the daemon serves (it loans two: one lent to the rollout being written, one for a
/// rejection meanwhile).
pub const TRACE_PORTS: usize = 2;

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

/// Opens a service, or creates it too when `create`.
///
/// An existing service is opened with `$open` — the types and the pattern only, no settings
/// required — and only a missing one is created, with `$full`, our settings; with `$exact`
/// (the daemon) an existing one must offer at least our settings. So a process of
/// ours can use a service another side created with other settings: a link tunnel's mirror of
/// the daemon's service on a workstation is created with that host's iceoryx2 defaults
/// (`[defaults.publish-subscribe]` / `[defaults.event]`), not with ours
/// (`deploy/link/README.md`). Both builders are evaluated afresh for each attempt.
macro_rules! open {
    ($full:expr, $open:expr, $create:expr, $exact:expr, $what:literal, $not_found:path, $exists:path) => {{
        let opened = if $exact { $full.open() } else { $open.open() };
        match opened {
            Ok(s) => Ok(s),
            Err($not_found) if $create => match $full.create() {
                Ok(s) => Ok(s),
                // created meanwhile by another process
                Err($exists) => $open.open().map_err(ipc_err($what)),
                Err(e) => Err(ipc_err($what)(e)),
            },
            Err($not_found) => return Err(OpenExistingError::NotFound),
            Err(e) => Err(ipc_err($what)(e)),
        }
    }};
}

impl Services {
    /// Opens (or creates) every service of `robot`, as a client: an existing service is
    /// taken with whatever settings it has (a link tunnel's mirror on a workstation).
    pub fn open(node: &Node<ipc::Service>, robot: &str) -> Result<Self, IpcError> {
        Self::open_or_create(node, robot, false)
    }

    /// As [`Services::open`], for the daemon: an existing service must offer at least the
    /// daemon's settings (queue depths, subscriber slots for every client and operator, the
    /// status history), or the daemon does not start — a mirror a link tunnel made on the robot
    /// PC before the daemon ran has the host's iceoryx2 defaults, not these
    /// (`deploy/link/iceoryx2-robot.toml`).
    pub fn open_for_daemon(node: &Node<ipc::Service>, robot: &str) -> Result<Self, IpcError> {
        Self::open_or_create(node, robot, true)
    }

    fn open_or_create(
        node: &Node<ipc::Service>,
        robot: &str,
        exact: bool,
    ) -> Result<Self, IpcError> {
        match Self::open_with(node, robot, true, exact) {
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
        exact: bool,
    ) -> Result<Self, OpenExistingError> {
        use iceoryx2::service::builder::event::EventCreateError as EC;
        use iceoryx2::service::builder::event::EventOpenError as E;
        use iceoryx2::service::builder::publish_subscribe::PublishSubscribeCreateError as C;
        use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenError as P;
        let request_name = name(robot, Service::RolloutRequest)?;
        let request = open!(
            node.service_builder(&request_name)
                .publish_subscribe::<RolloutRequest>()
                .max_publishers(MAX_CLIENTS)
                // the daemon and a link tunnel (which subscribes to every service it bridges);
                // one daemon per robot is guarded by the operator service's one subscriber
                .max_subscribers(2)
                .subscriber_max_buffer_size(REQUEST_QUEUE)
                .history_size(0),
            node.service_builder(&request_name)
                .publish_subscribe::<RolloutRequest>(),
            create,
            exact,
            "open the rollout-request service",
            P::DoesNotExist,
            C::AlreadyExists
        )?;
        let status = status_service(node, robot, create, exact)?;
        let command_name = name(robot, Service::Command)?;
        let command = open!(
            node.service_builder(&command_name)
                .publish_subscribe::<Command>()
                .max_publishers(MAX_CLIENTS)
                .max_subscribers(2)
                .subscriber_max_buffer_size(COMMAND_QUEUE)
                .history_size(0),
            node.service_builder(&command_name)
                .publish_subscribe::<Command>(),
            create,
            exact,
            "open the command service",
            P::DoesNotExist,
            C::AlreadyExists
        )?;
        let operator = operator_service(node, robot, create)?;
        let operator_wake = operator_wake_service(node, robot, create)?;
        let daemon_wake_name = name(robot, Service::DaemonWake)?;
        let daemon_wake = open!(
            node.service_builder(&daemon_wake_name)
                .event()
                .max_notifiers(MAX_CLIENTS)
                .max_listeners(2),
            node.service_builder(&daemon_wake_name).event(),
            create,
            exact,
            "open the daemon-wake event",
            E::DoesNotExist,
            EC::AlreadyExists
        )?;
        let client_wake_name = name(robot, Service::ClientWake)?;
        let client_wake = open!(
            node.service_builder(&client_wake_name)
                .event()
                .max_notifiers(2)
                .max_listeners(MAX_CLIENTS),
            node.service_builder(&client_wake_name).event(),
            create,
            exact,
            "open the client-wake event",
            E::DoesNotExist,
            EC::AlreadyExists
        )?;
        Ok(Self {
            request,
            status,
            command,
            operator,
            daemon_wake,
            operator_wake,
            client_wake,
        })
    }
}

/// A client's trace service (daemon → that client only).
pub type TraceService = publish_subscribe::PortFactory<ipc::Service, [TraceSample], TraceHeader>;

/// Opens (or creates) the trace service of client `client_id` of `robot`
/// ([`crate::trace_service_name`]). The client opens it before its first request; the daemon
/// when a request of that client arrives.
pub fn trace_service(
    node: &Node<ipc::Service>,
    robot: &str,
    client_id: u64,
) -> Result<TraceService, IpcError> {
    use iceoryx2::service::builder::publish_subscribe::PublishSubscribeCreateError as C;
    use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenError as P;
    let n = trace_service_name(robot, client_id).map_err(ipc_err("service name"))?;
    let n = ServiceName::new(n.as_str()).map_err(ipc_err("service name"))?;
    let typed = || {
        node.service_builder(&n)
            .publish_subscribe::<[TraceSample]>()
            .user_header::<TraceHeader>()
    };
    let r: Result<TraceService, OpenExistingError> = (|| {
        open!(
            typed()
                .max_publishers(TRACE_PORTS)
                .max_subscribers(TRACE_PORTS)
                .subscriber_max_buffer_size(TRACE_QUEUE)
                .subscriber_max_borrowed_samples(1)
                .history_size(0),
            typed(),
            true,
            false,
            "open a client's rollout-trace service",
            P::DoesNotExist,
            C::AlreadyExists
        )
        .map_err(OpenExistingError::Ipc)
    })();
    r.map_err(|e| match e {
        OpenExistingError::Ipc(e) => e,
        OpenExistingError::NotFound => IpcError::check("open a client's rollout-trace service"),
    })
}

fn status_service(
    node: &Node<ipc::Service>,
    robot: &str,
    create: bool,
    exact: bool,
) -> Result<publish_subscribe::PortFactory<ipc::Service, Status, ()>, OpenExistingError> {
    use iceoryx2::service::builder::publish_subscribe::PublishSubscribeCreateError as C;
    use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenError as P;
    let n = name(robot, Service::Status)?;
    let s = open!(
        node.service_builder(&n)
            .publish_subscribe::<Status>()
            .max_publishers(2)
            // the operator command reads the status even when every client's slot is taken
            .max_subscribers(MAX_CLIENTS + MAX_OPERATORS)
            .subscriber_max_buffer_size(2)
            .history_size(1),
        node.service_builder(&n).publish_subscribe::<Status>(),
        create,
        exact,
        "open the status service",
        P::DoesNotExist,
        C::AlreadyExists
    )?;
    Ok(s)
}

fn operator_service(
    node: &Node<ipc::Service>,
    robot: &str,
    create: bool,
) -> Result<publish_subscribe::PortFactory<ipc::Service, Command, ()>, OpenExistingError> {
    use iceoryx2::service::builder::publish_subscribe::PublishSubscribeCreateError as C;
    use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenError as P;
    let n = name(robot, Service::Operator)?;
    let s = open!(
        node.service_builder(&n)
            .publish_subscribe::<Command>()
            .max_publishers(MAX_OPERATORS)
            // the daemon alone: a second daemon for the robot cannot subscribe (the daemon's
            // single-instance guard), and no link tunnel can bridge it while the daemon runs
            .max_subscribers(1)
            .subscriber_max_buffer_size(COMMAND_QUEUE)
            .history_size(0),
        // opened as created: the single subscriber is what guards one daemon per robot
        node.service_builder(&n)
            .publish_subscribe::<Command>()
            .max_subscribers(1),
        create,
        false,
        "open the operator service",
        P::DoesNotExist,
        C::AlreadyExists
    )?;
    Ok(s)
}

fn operator_wake_service(
    node: &Node<ipc::Service>,
    robot: &str,
    create: bool,
) -> Result<event::PortFactory<ipc::Service>, OpenExistingError> {
    use iceoryx2::service::builder::event::EventCreateError as EC;
    use iceoryx2::service::builder::event::EventOpenError as E;
    let n = name(robot, Service::OperatorWake)?;
    let s = open!(
        node.service_builder(&n)
            .event()
            .max_notifiers(MAX_OPERATORS)
            .max_listeners(1),
        node.service_builder(&n).event(),
        create,
        false,
        "open the operator-wake event",
        E::DoesNotExist,
        EC::AlreadyExists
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
            status: status_service(node, robot, false, false)?,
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
