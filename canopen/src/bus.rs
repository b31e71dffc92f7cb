//! The boundary to a CAN bus: non-blocking send and receive of [`Frame`]s.
//!
//! The RT thread must never block on the bus, so both calls return at once: a full transmit
//! queue is an error of kind [`BusErrorKind::WouldBlock`], an empty receive queue is
//! `Ok(None)`. SocketCAN (in the daemon), the in-memory bus (in tests) and test doubles
//! implement the trait alike.

use crate::frame::Frame;

/// What went wrong on a bus, in categories a master can act on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum BusErrorKind {
    /// The transmit queue is full; try again next cycle.
    WouldBlock,
    /// Frames were lost before they could be received.
    Overrun,
    /// The controller is bus-off (or the interface is down).
    BusOff,
    /// One received frame that is not ours to use (an error frame short of bus-off, a remote
    /// or 29-bit frame of another device, a malformed frame): count it and read on.
    Frame,
    /// Anything else (a failing socket …).
    Other,
}

/// An error of a [`CanBus`].
pub trait BusError: core::fmt::Debug {
    /// Its category.
    fn kind(&self) -> BusErrorKind;
}

/// A CAN bus endpoint.
pub trait CanBus {
    /// The error of this bus.
    type Error: BusError;

    /// Queues `frame` for transmission without waiting.
    fn try_send(&mut self, frame: &Frame) -> Result<(), Self::Error>;

    /// The next received frame, `None` if there is none now.
    fn try_recv(&mut self) -> Result<Option<Frame>, Self::Error>;
}
