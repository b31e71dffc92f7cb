//! What every node does the same way: its NMT state, boot-up and heartbeat, the heartbeat
//! consumer's watch over other nodes, the queue of frames to send, the SYNC count of the
//! TPDOs, and the fault injections that act on the traffic (silence, no heartbeat, late
//! TPDOs).
//!
//! Nothing here blocks or allocates: frames wait in fixed-size queues until
//! [`Comm::flush`] hands them to the bus, and a full queue drops the frame and counts it.

use heapless::{Deque, Vec};

use crate::node::NodeStats;
use crate::node::faults::FaultInjection;
use crate::node::objects::{CommObjects, HEARTBEAT_CONSUMERS};
use canopen::bus::{BusErrorKind, CanBus};
use canopen::cob::NodeId;
use canopen::emcy::Emcy;
use canopen::frame::Frame;
use canopen::nmt::{Heartbeat, NmtState};

/// Frames waiting for the bus.
const OUTBOX: usize = 32;
/// TPDOs held back by an injected delay.
const DELAY_LINE: usize = 2 * super::MAX_TPDO_DELAY_CYCLES as usize + 64;

/// The shared communication state of a node.
#[derive(Debug, Clone)]
pub(crate) struct Comm {
    node: NodeId,
    nmt: NmtState,
    /// When the next heartbeat is due; `None`: send one at the next poll (after a boot-up or
    /// a change of 0x1017).
    heartbeat_due_us: Option<u64>,
    /// Per 0x1016 entry: the last heartbeat seen (monitoring starts with the first) and
    /// whether the loss was already reported.
    consumers: [(Option<u64>, bool); HEARTBEAT_CONSUMERS],
    outbox: Deque<Frame, OUTBOX>,
    /// TPDOs and the SYNC count at which they go out.
    delay_line: Deque<(u32, Frame), DELAY_LINE>,
    /// SYNCs received while operational, since the last NMT start.
    syncs: u32,
    pub faults: FaultInjection,
    pub stats: NodeStats,
}

impl Comm {
    /// A node that has just initialised: its boot-up message is queued, it is
    /// pre-operational.
    pub fn new(node: NodeId) -> Comm {
        let mut comm = Comm {
            node,
            nmt: NmtState::PreOperational,
            heartbeat_due_us: None,
            consumers: [(None, false); HEARTBEAT_CONSUMERS],
            outbox: Deque::new(),
            delay_line: Deque::new(),
            syncs: 0,
            faults: FaultInjection::default(),
            stats: NodeStats::default(),
        };
        comm.boot_up();
        comm
    }

    pub fn nmt(&self) -> NmtState {
        self.nmt
    }

    /// After initialisation or a reset: boot-up message, pre-operational, timers restarted,
    /// late TPDOs forgotten.
    pub fn boot_up(&mut self) {
        self.nmt = NmtState::PreOperational;
        self.heartbeat_due_us = None;
        self.consumers = [(None, false); HEARTBEAT_CONSUMERS];
        self.delay_line.clear();
        self.syncs = 0;
        self.queue(
            Heartbeat {
                node: self.node,
                state: NmtState::BootUp,
            }
            .to_frame(),
        );
    }

    /// A non-reset NMT state change (start, stop, enter pre-operational).
    pub fn set_nmt(&mut self, state: NmtState) {
        if state == NmtState::Operational && self.nmt != NmtState::Operational {
            self.syncs = 0;
        }
        self.nmt = state;
    }

    /// The boot-up message queued at power-on is dropped (a node that did not just power on).
    pub fn forget_boot_up(&mut self) {
        self.outbox.clear();
    }

    /// 0x1017 changed: the next heartbeat goes out at once, then with the new period.
    pub fn heartbeat_period_changed(&mut self) {
        self.heartbeat_due_us = None;
    }

    /// Queues a frame; a full queue drops it (counted).
    pub fn queue(&mut self, frame: Frame) {
        if self.outbox.push_back(frame).is_err() {
            self.stats.frames_dropped = self.stats.frames_dropped.saturating_add(1);
        }
    }

    /// Queues an emergency, unless the node is stopped (CiA 301: no EMCY in stopped).
    pub fn queue_emcy(&mut self, emcy: &Emcy) {
        if self.nmt != NmtState::Stopped {
            self.queue(emcy.to_frame(self.node));
            self.stats.emcys_sent = self.stats.emcys_sent.saturating_add(1);
        }
    }

    /// A SYNC arrived while operational: the TPDOs whose delay is over go out, and the
    /// SYNC's index (0 for the first after NMT start) is returned for the transmission types.
    pub fn on_sync(&mut self) -> u32 {
        let index = self.syncs;
        self.syncs = self.syncs.wrapping_add(1);
        while let Some(&(release, frame)) = self.delay_line.front() {
            if release > index {
                break;
            }
            self.delay_line.pop_front();
            self.queue(frame);
        }
        index
    }

    /// Queues a TPDO built on SYNC `index`, late by the injected delay if there is one.
    pub fn queue_tpdo(&mut self, index: u32, frame: Frame) {
        let delay = self.faults.tpdo_delay_cycles;
        if delay == 0 && self.delay_line.is_empty() {
            self.queue(frame);
            return;
        }
        // Behind any still-delayed frame, so that the order on the bus stays the order built.
        let release = index.wrapping_add(u32::from(delay));
        if self.delay_line.push_back((release, frame)).is_err() {
            self.stats.frames_dropped = self.stats.frames_dropped.saturating_add(1);
        }
    }

    /// A heartbeat (or boot-up) of `node` arrived.
    pub fn heartbeat_seen(&mut self, objects: &CommObjects, node: NodeId, now_us: u64) {
        for (slot, id, _) in objects.heartbeat_consumers() {
            if id == node.get() {
                self.consumers[slot] = (Some(now_us), false);
            }
        }
    }

    /// Whether `node` is monitored by an 0x1016 entry.
    pub fn monitors(objects: &CommObjects, node: NodeId) -> bool {
        objects
            .heartbeat_consumers()
            .any(|(_, id, _)| id == node.get())
    }

    /// The heartbeat due now (if any), and the monitored nodes whose heartbeat has just been
    /// lost, each with the time of its last heartbeat, µs.
    pub fn tick(
        &mut self,
        objects: &CommObjects,
        now_us: u64,
    ) -> Vec<(u8, u64), HEARTBEAT_CONSUMERS> {
        let period_us = u64::from(objects.heartbeat_producer_ms()) * 1000;
        if period_us == 0 {
            self.heartbeat_due_us = None;
        } else if self.heartbeat_due_us.is_none_or(|due| now_us >= due) {
            if !self.faults.no_heartbeat {
                let heartbeat = Heartbeat {
                    node: self.node,
                    state: self.nmt,
                };
                self.queue(heartbeat.to_frame());
            }
            // From the due time, not from now, so that a late poll does not drift the period;
            // after a poll more than a period late, from now.
            let next = match self.heartbeat_due_us {
                Some(due) if due + period_us > now_us => due + period_us,
                _ => now_us + period_us,
            };
            self.heartbeat_due_us = Some(next);
        }
        let mut lost = Vec::new();
        let mut active = [false; HEARTBEAT_CONSUMERS];
        for (slot, node, ms) in objects.heartbeat_consumers() {
            active[slot] = true;
            let (seen, reported) = &mut self.consumers[slot];
            if let Some(at) = *seen
                && !*reported
                && now_us.saturating_sub(at) > u64::from(ms) * 1000
            {
                *reported = true;
                // Cannot overflow: one per entry.
                let _ = lost.push((node, at));
            }
        }
        for (slot, on) in active.iter().enumerate() {
            if !on {
                self.consumers[slot] = (None, false);
            }
        }
        lost
    }

    /// Whether queued frames wait for room on the bus.
    pub fn has_unsent(&self) -> bool {
        !self.outbox.is_empty()
    }

    /// Hands the queued frames to the bus until it is empty or the bus would block (the
    /// rest waits for the next call). A silent node drops them instead.
    pub fn flush<B: CanBus>(&mut self, bus: &mut B) -> Result<(), B::Error> {
        if self.faults.silent {
            let silenced = self.outbox.len();
            self.outbox.clear();
            self.stats.frames_silenced = self
                .stats
                .frames_silenced
                .saturating_add(u32::try_from(silenced).unwrap_or(u32::MAX));
            return Ok(());
        }
        while let Some(frame) = self.outbox.front() {
            match bus.try_send(frame) {
                Ok(()) => {
                    self.outbox.pop_front();
                    self.stats.frames_sent = self.stats.frames_sent.saturating_add(1);
                }
                Err(e) if canopen::bus::BusError::kind(&e) == BusErrorKind::WouldBlock => {
                    return Ok(());
                }
                Err(e) => return Err(e),
            }
        }
        Ok(())
    }
}
