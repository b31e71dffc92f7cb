//! A CAN bus in memory, for tests: several endpoints on one broadcast medium, fixed-size
//! queues, no allocation, no std.
//!
//! A frame sent by one endpoint is queued at every other endpoint (a CAN controller does not
//! receive its own frames), in the order of the `try_send` calls; arbitration by identifier
//! is not modelled. A full receive queue drops the frame for that endpoint only and reports
//! the loss once as [`MemoryBusError::Overrun`], as a controller's overrun would be. An
//! endpoint can be muted to inject a node that falls silent.

use core::cell::{Cell, RefCell};
use core::fmt;

use heapless::Deque;

use crate::bus::{BusError, BusErrorKind, CanBus};
use crate::frame::{Frame, FrameError};

/// The shared medium with `ENDPOINTS` endpoints, each with a receive queue of `DEPTH` frames.
pub struct MemoryBus<const ENDPOINTS: usize, const DEPTH: usize> {
    queues: [RefCell<Deque<Frame, DEPTH>>; ENDPOINTS],
    lost: [Cell<u32>; ENDPOINTS],
    muted: [Cell<bool>; ENDPOINTS],
    delivered: Cell<u64>,
}

impl<const ENDPOINTS: usize, const DEPTH: usize> Default for MemoryBus<ENDPOINTS, DEPTH> {
    fn default() -> Self {
        Self::new()
    }
}

impl<const ENDPOINTS: usize, const DEPTH: usize> fmt::Debug for MemoryBus<ENDPOINTS, DEPTH> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("MemoryBus")
            .field("endpoints", &ENDPOINTS)
            .field("depth", &DEPTH)
            .field("frames_sent", &self.delivered.get())
            .finish()
    }
}

/// Why a memory-bus operation failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MemoryBusError {
    /// Frames were dropped at this endpoint because its queue was full.
    Overrun {
        /// How many since the last report.
        lost: u32,
    },
    /// The frame to send is malformed.
    InvalidFrame(FrameError),
    /// The bus is in use by a re-entrant call (cannot happen single-threaded; reported rather
    /// than panicking).
    Busy,
}

impl fmt::Display for MemoryBusError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            MemoryBusError::Overrun { lost } => write!(f, "{lost} frames lost to a full queue"),
            MemoryBusError::InvalidFrame(e) => write!(f, "invalid frame: {e}"),
            MemoryBusError::Busy => write!(f, "memory bus busy"),
        }
    }
}

impl core::error::Error for MemoryBusError {}

impl BusError for MemoryBusError {
    fn kind(&self) -> BusErrorKind {
        match self {
            MemoryBusError::Overrun { .. } => BusErrorKind::Overrun,
            MemoryBusError::InvalidFrame(_) | MemoryBusError::Busy => BusErrorKind::Other,
        }
    }
}

impl<const ENDPOINTS: usize, const DEPTH: usize> MemoryBus<ENDPOINTS, DEPTH> {
    /// An idle bus.
    pub fn new() -> Self {
        MemoryBus {
            queues: core::array::from_fn(|_| RefCell::new(Deque::new())),
            lost: core::array::from_fn(|_| Cell::new(0)),
            muted: core::array::from_fn(|_| Cell::new(false)),
            delivered: Cell::new(0),
        }
    }

    /// Endpoint `index` (0..ENDPOINTS); several handles to one endpoint share its queue.
    pub fn endpoint(&self, index: usize) -> Option<Endpoint<'_, ENDPOINTS, DEPTH>> {
        (index < ENDPOINTS).then_some(Endpoint { bus: self, index })
    }

    /// Mutes (or unmutes) an endpoint: what it sends is silently dropped.
    pub fn set_muted(&self, index: usize, muted: bool) {
        if let Some(cell) = self.muted.get(index) {
            cell.set(muted);
        }
    }

    /// The number of frames that went onto the bus.
    pub fn frames_sent(&self) -> u64 {
        self.delivered.get()
    }

    /// The number of frames waiting at endpoint `index`.
    pub fn pending(&self, index: usize) -> usize {
        self.queues
            .get(index)
            .and_then(|q| q.try_borrow().ok().map(|q| q.len()))
            .unwrap_or(0)
    }
}

/// One node's connection to a [`MemoryBus`].
#[derive(Debug, Clone, Copy)]
pub struct Endpoint<'bus, const ENDPOINTS: usize, const DEPTH: usize> {
    bus: &'bus MemoryBus<ENDPOINTS, DEPTH>,
    index: usize,
}

impl<const ENDPOINTS: usize, const DEPTH: usize> Endpoint<'_, ENDPOINTS, DEPTH> {
    /// The endpoint's index.
    pub fn index(&self) -> usize {
        self.index
    }
}

impl<const ENDPOINTS: usize, const DEPTH: usize> CanBus for Endpoint<'_, ENDPOINTS, DEPTH> {
    type Error = MemoryBusError;

    fn try_send(&mut self, frame: &Frame) -> Result<(), MemoryBusError> {
        frame.validate().map_err(MemoryBusError::InvalidFrame)?;
        if self.bus.muted[self.index].get() {
            return Ok(());
        }
        for (other, queue) in self.bus.queues.iter().enumerate() {
            if other == self.index {
                continue;
            }
            let mut queue = queue.try_borrow_mut().map_err(|_| MemoryBusError::Busy)?;
            if queue.push_back(*frame).is_err() {
                let lost = &self.bus.lost[other];
                lost.set(lost.get().saturating_add(1));
            }
        }
        self.bus.delivered.set(self.bus.delivered.get() + 1);
        Ok(())
    }

    fn try_recv(&mut self) -> Result<Option<Frame>, MemoryBusError> {
        let lost = self.bus.lost[self.index].replace(0);
        if lost > 0 {
            return Err(MemoryBusError::Overrun { lost });
        }
        let mut queue = self.bus.queues[self.index]
            .try_borrow_mut()
            .map_err(|_| MemoryBusError::Busy)?;
        Ok(queue.pop_front())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(id: u16) -> Frame {
        Frame::new(id, &[id as u8]).expect("valid frame")
    }

    #[test]
    fn broadcast_in_order_not_to_self() {
        let bus: MemoryBus<3, 4> = MemoryBus::new();
        let mut a = bus.endpoint(0).expect("endpoint 0");
        let mut b = bus.endpoint(1).expect("endpoint 1");
        let mut c = bus.endpoint(2).expect("endpoint 2");
        assert!(bus.endpoint(3).is_none());
        a.try_send(&frame(0x80)).expect("sent");
        b.try_send(&frame(0x181)).expect("sent");
        assert_eq!(a.try_recv(), Ok(Some(frame(0x181))));
        assert_eq!(a.try_recv(), Ok(None));
        assert_eq!(b.try_recv(), Ok(Some(frame(0x80))));
        assert_eq!(c.try_recv(), Ok(Some(frame(0x80))));
        assert_eq!(c.try_recv(), Ok(Some(frame(0x181))));
        assert_eq!(c.try_recv(), Ok(None));
        assert_eq!(bus.frames_sent(), 2);
    }

    #[test]
    fn overrun_and_mute_and_bad_frames() {
        let bus: MemoryBus<2, 2> = MemoryBus::new();
        let mut a = bus.endpoint(0).expect("endpoint 0");
        let mut b = bus.endpoint(1).expect("endpoint 1");
        for id in 1..=3 {
            a.try_send(&frame(0x180 + id))
                .expect("sending never blocks");
        }
        assert_eq!(bus.pending(1), 2);
        let overrun = b.try_recv();
        assert_eq!(overrun, Err(MemoryBusError::Overrun { lost: 1 }));
        assert_eq!(overrun.map_err(|e| e.kind()), Err(BusErrorKind::Overrun));
        assert_eq!(b.try_recv(), Ok(Some(frame(0x181))));
        assert_eq!(b.try_recv(), Ok(Some(frame(0x182))));
        bus.set_muted(0, true);
        a.try_send(&frame(0x184))
            .expect("a muted node's send succeeds");
        assert_eq!(b.try_recv(), Ok(None));
        let bad = Frame {
            id: 0x900,
            len: 0,
            data: [0; 8],
        };
        assert!(matches!(
            b.try_send(&bad),
            Err(MemoryBusError::InvalidFrame(_))
        ));
    }
}
