//! One trace publisher per client: each client has its own trace service
//! (`<robot>/v<V>/rollout-trace/<client>`, shm-schema's `trace_service_name`), so a trace
//! reaches only the client that asked — locally and through a link tunnel, which discovers each
//! client's service like any other.
//!
//! The I/O thread opens a client's service and publisher when it first needs it for that client
//! (a buffer to lend for its request, a rejection, a trace to copy; never the RT thread), and closes it once the client is gone (no subscriber left on
//! its service: it exited, or it was killed and its resources were cleaned up) unless a request
//! of that client waits or runs; at most [`MAX_OUTLETS`] are open, the least recently used
//! one that no rollout writes into goes when another client comes. A publisher
//! loans samples for the longest trace (shm-schema's `TRACE_PORTS` says how much memory that
//! is per client).

use super::trace_lender::TracePublisher;
use iceoryx2::prelude::*;
use shm_schema::MAX_TRACE_SAMPLES;
use shm_schema::ipc::{IpcError, TraceService, ipc_err, trace_service};
use std::time::Instant;

/// Most clients whose trace publishers are kept open at once (shm-schema's `MAX_CLIENTS`).
pub const MAX_OUTLETS: usize = shm_schema::ipc::MAX_CLIENTS;

struct Outlet {
    client: u64,
    // the publisher before the service it belongs to (fields drop in order)
    publisher: TracePublisher,
    _service: TraceService,
    used: Instant,
}

/// The clients' trace publishers.
pub struct TraceOutlets<'n> {
    node: &'n Node<ipc::Service>,
    robot: String,
    open: Vec<Outlet>,
}

impl<'n> TraceOutlets<'n> {
    /// None open yet.
    pub fn new(node: &'n Node<ipc::Service>, robot: &str) -> Self {
        Self {
            node,
            robot: robot.into(),
            open: Vec::with_capacity(MAX_OUTLETS),
        }
    }

    /// The publisher of `client`'s traces, opened now if it is not yet; `keep` is a client
    /// whose publisher must stay open (the one a lent sample was loaned from).
    pub fn publisher(
        &mut self,
        client: u64,
        keep: Option<u64>,
    ) -> Result<&TracePublisher, IpcError> {
        if let Some(i) = self.open.iter().position(|o| o.client == client) {
            self.open[i].used = Instant::now();
            return Ok(&self.open[i].publisher);
        }
        if self.open.len() >= MAX_OUTLETS
            && let Some(i) = self
                .open
                .iter()
                .enumerate()
                .filter(|(_, o)| Some(o.client) != keep)
                .min_by_key(|(_, o)| o.used)
                .map(|(i, _)| i)
        {
            self.open.swap_remove(i);
        }
        let service = trace_service(self.node, &self.robot, client)?;
        let publisher = service
            .publisher_builder()
            .initial_max_slice_len(MAX_TRACE_SAMPLES)
            .allocation_strategy(AllocationStrategy::Static)
            // one lent to the trace slot, one for a rejection meanwhile
            .max_loaned_samples(2)
            .create()
            .map_err(ipc_err("trace publisher"))?;
        self.open.push(Outlet {
            client,
            publisher,
            _service: service,
            used: Instant::now(),
        });
        Ok(&self.open.last().expect("just pushed").publisher)
    }

    /// Whether `client`'s publisher is open and its service has no subscriber left (the client
    /// exited, or was killed and its resources were cleaned up).
    pub fn is_gone(&self, client: u64) -> bool {
        self.open
            .iter()
            .any(|o| o.client == client && o._service.dynamic_config().number_of_subscribers() == 0)
    }

    /// Closes the publishers of clients that are gone (no subscriber on their service), except
    /// those `keep` names (a request of theirs waits or runs, or a lent sample is theirs).
    pub fn close_unused(&mut self, keep: impl Fn(u64) -> bool) {
        self.open
            .retain(|o| keep(o.client) || o._service.dynamic_config().number_of_subscribers() > 0);
    }
}
