//! The hardware backend: the two CiA 402 drives and the base encoder on a CANopen bus
//! (`design/can.md`). [`CanBackend`] is the thin adapter between the RT loop's [`Backend`]
//! calls and `canopen`'s pure [`Master`](canopen::master::Master), over any non-blocking
//! [`CanBus`](canopen::bus::CanBus) — SocketCAN on the robot, the in-memory bus in tests.
//!
//! [`Backend`]: crate::backend::Backend

mod backend;
mod sensors;

pub use backend::{CanBackend, CanBackendError};
pub use sensors::SensorEstimator;
