//! [`SocketBus`]: the [`CanBus`] of a Linux SocketCAN interface (`can0`, `vcan0`), through
//! the `socketcan` crate (feature `socketcan`).
//!
//! The socket is non-blocking: an empty receive queue is `Ok(None)`, a full transmit queue
//! (`EAGAIN`, or `ENOBUFS` from the interface's queue) is [`BusErrorKind::WouldBlock`].
//! Error frames are received (the error filter accepts every class) and come back as typed
//! errors: bus-off as [`SocketBusError::BusOff`], a controller's receive or transmit overflow
//! as [`SocketBusError::Overrun`], everything else as [`SocketBusError::ErrorFrame`] with the
//! kernel's class bits and data. Frames this crate does not represent (29-bit identifiers,
//! remote frames) are [`SocketBusError::Unsupported`], for the caller to count and go on.

use std::fmt;
use std::io;
use std::string::String;

use socketcan::errors::{CAN_ERR_BUSOFF, CAN_ERR_CRTL};
use socketcan::{
    CanDataFrame, CanFrame, CanSocket, EmbeddedFrame, Frame as _, Socket, SocketOptions, StandardId,
};

use crate::bus::{BusError, BusErrorKind, CanBus};
use crate::frame::{Frame, FrameError};

/// Controller problem detail (error frame data byte 1): receive buffer overflow.
const CRTL_RX_OVERFLOW: u8 = 0x01;
/// Controller problem detail: transmit buffer overflow.
const CRTL_TX_OVERFLOW: u8 = 0x02;
/// Every error class (linux/can/error.h `CAN_ERR_MASK`).
const ALL_ERROR_CLASSES: u32 = 0x1FFF_FFFF;

/// What went wrong on a SocketCAN interface.
#[derive(Debug)]
#[non_exhaustive]
pub enum SocketBusError {
    /// The interface could not be opened (no such interface, or no `AF_CAN` in the kernel:
    /// errno 97, "address family not supported").
    Open {
        /// The interface name.
        iface: String,
        /// The OS error.
        source: io::Error,
    },
    /// The socket could not be set up (non-blocking mode, error filter).
    Configure {
        /// The interface name.
        iface: String,
        /// What was being set.
        what: &'static str,
        /// The OS error.
        source: io::Error,
    },
    /// The transmit queue is full; try again.
    WouldBlock,
    /// The controller is bus-off (an error frame said so), or the interface is down.
    BusOff,
    /// The controller lost frames (receive or transmit buffer overflow).
    Overrun,
    /// Another error frame: the class bits of its identifier and its data.
    ErrorFrame {
        /// The error classes (`CAN_ERR_*` bits).
        class_bits: u32,
        /// The detail bytes.
        data: [u8; 8],
    },
    /// A frame this crate does not represent.
    Unsupported {
        /// Its raw identifier.
        id: u32,
        /// What it is ("29-bit identifier", "remote frame").
        what: &'static str,
    },
    /// A frame to send is malformed.
    InvalidFrame(FrameError),
    /// Sending failed.
    Send(io::Error),
    /// Receiving failed.
    Recv(io::Error),
}

impl fmt::Display for SocketBusError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SocketBusError::Open { iface, source } => {
                write!(f, "cannot open CAN interface `{iface}`: {source}")?;
                match source.raw_os_error() {
                    Some(EAFNOSUPPORT) => write!(
                        f,
                        " (this kernel has no SocketCAN; load the can and can-raw modules)"
                    ),
                    Some(ENODEV) => write!(
                        f,
                        " (no such interface; e.g. `ip link add dev {iface} type vcan && ip link set {iface} up`)"
                    ),
                    _ => Ok(()),
                }
            }
            SocketBusError::Configure {
                iface,
                what,
                source,
            } => write!(f, "CAN interface `{iface}`: cannot set {what}: {source}"),
            SocketBusError::WouldBlock => write!(f, "CAN transmit queue full"),
            SocketBusError::BusOff => write!(f, "CAN controller bus-off (or interface down)"),
            SocketBusError::Overrun => write!(f, "CAN controller lost frames (overflow)"),
            SocketBusError::ErrorFrame { class_bits, data } => {
                write!(
                    f,
                    "CAN error frame, classes {class_bits:#x}, data {data:02x?}"
                )
            }
            SocketBusError::Unsupported { id, what } => {
                write!(f, "CAN frame {id:#x} not supported: {what}")
            }
            SocketBusError::InvalidFrame(e) => write!(f, "invalid frame: {e}"),
            SocketBusError::Send(e) => write!(f, "CAN send failed: {e}"),
            SocketBusError::Recv(e) => write!(f, "CAN receive failed: {e}"),
        }
    }
}

// The OS error is part of the message, so it is not also a `source()` (which would print it
// twice in an error chain).
impl std::error::Error for SocketBusError {}

/// errno values the messages and kinds depend on (Linux).
const EAFNOSUPPORT: i32 = 97;
const ENODEV: i32 = 19;
const ENOBUFS: i32 = 105;
const ENETDOWN: i32 = 100;

impl BusError for SocketBusError {
    fn kind(&self) -> BusErrorKind {
        match self {
            SocketBusError::WouldBlock => BusErrorKind::WouldBlock,
            SocketBusError::BusOff => BusErrorKind::BusOff,
            SocketBusError::Overrun => BusErrorKind::Overrun,
            SocketBusError::ErrorFrame { .. }
            | SocketBusError::Unsupported { .. }
            | SocketBusError::InvalidFrame(_) => BusErrorKind::Frame,
            _ => BusErrorKind::Other,
        }
    }
}

/// A non-blocking raw CAN socket on one interface.
#[derive(Debug)]
pub struct SocketBus {
    socket: CanSocket,
    iface: String,
}

impl SocketBus {
    /// Opens `iface`, non-blocking, receiving error frames of every class.
    pub fn open(iface: &str) -> Result<SocketBus, SocketBusError> {
        let socket = CanSocket::open(iface).map_err(|source| SocketBusError::Open {
            iface: iface.into(),
            source,
        })?;
        let configure = |what, result: io::Result<()>| {
            result.map_err(|source| SocketBusError::Configure {
                iface: iface.into(),
                what,
                source,
            })
        };
        configure("non-blocking mode", socket.set_nonblocking(true))?;
        configure(
            "the error filter",
            socket.set_error_filter(ALL_ERROR_CLASSES),
        )?;
        Ok(SocketBus {
            socket,
            iface: iface.into(),
        })
    }

    /// The interface name.
    pub fn iface(&self) -> &str {
        &self.iface
    }

    /// Waits until a frame (or an error frame) can be received, at most `timeout`; whether
    /// one can. A frame's arrival wakes the caller at once (poll(2) on the socket), where a
    /// sleep between non-blocking reads would wait out its timer first. An interrupted wait is
    /// `Ok(false)`.
    pub fn wait_readable(&self, timeout: std::time::Duration) -> Result<bool, SocketBusError> {
        use std::os::fd::AsRawFd;
        let mut fd = libc::pollfd {
            fd: self.socket.as_raw_fd(),
            events: libc::POLLIN,
            revents: 0,
        };
        // at least 1 ms unless zero: poll counts whole milliseconds
        let ms = timeout.as_nanos().div_ceil(1_000_000).min(i32::MAX as u128) as i32;
        // SAFETY: `fd` is one valid pollfd for the duration of the call, and the count says one.
        let n = unsafe { libc::poll(&mut fd, 1, ms) };
        if n < 0 {
            let e = io::Error::last_os_error();
            return if e.kind() == io::ErrorKind::Interrupted {
                Ok(false)
            } else {
                Err(SocketBusError::Recv(e))
            };
        }
        if fd.revents & (libc::POLLHUP | libc::POLLNVAL) != 0 {
            // not on a raw CAN socket that is open; an error, so that no caller spins on it
            return Err(SocketBusError::Recv(io::Error::other(std::format!(
                "poll on `{}`: revents {:#x}",
                self.iface,
                fd.revents
            ))));
        }
        Ok(n > 0 && fd.revents & (libc::POLLIN | libc::POLLERR) != 0)
    }
}

/// The typed error of an error frame.
fn error_frame(class_bits: u32, data: [u8; 8]) -> SocketBusError {
    if class_bits & CAN_ERR_BUSOFF != 0 {
        SocketBusError::BusOff
    } else if class_bits & CAN_ERR_CRTL != 0 && data[1] & (CRTL_RX_OVERFLOW | CRTL_TX_OVERFLOW) != 0
    {
        SocketBusError::Overrun
    } else {
        SocketBusError::ErrorFrame { class_bits, data }
    }
}

/// Our frame of a received data frame.
fn from_data(frame: &CanDataFrame) -> Result<Frame, SocketBusError> {
    let id = frame.raw_id();
    if frame.is_extended() {
        return Err(SocketBusError::Unsupported {
            id,
            what: "29-bit identifier",
        });
    }
    // Cannot truncate: a standard identifier has 11 bits.
    Frame::new(id as u16, frame.data()).map_err(SocketBusError::InvalidFrame)
}

impl CanBus for SocketBus {
    type Error = SocketBusError;

    fn try_send(&mut self, frame: &Frame) -> Result<(), SocketBusError> {
        frame.validate().map_err(SocketBusError::InvalidFrame)?;
        let id = StandardId::new(frame.id).ok_or(SocketBusError::InvalidFrame(
            FrameError::IdOutOfRange { id: frame.id },
        ))?;
        let data = CanDataFrame::new(id, frame.payload()).ok_or(SocketBusError::InvalidFrame(
            FrameError::TooLong {
                len: usize::from(frame.len),
            },
        ))?;
        match self.socket.write_frame(&data) {
            Ok(()) => Ok(()),
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => Err(SocketBusError::WouldBlock),
            Err(e) if e.raw_os_error() == Some(ENOBUFS) => Err(SocketBusError::WouldBlock),
            Err(e) if e.raw_os_error() == Some(ENETDOWN) => Err(SocketBusError::BusOff),
            Err(e) => Err(SocketBusError::Send(e)),
        }
    }

    fn try_recv(&mut self) -> Result<Option<Frame>, SocketBusError> {
        match self.socket.read_frame() {
            Ok(CanFrame::Data(frame)) => from_data(&frame).map(Some),
            Ok(CanFrame::Remote(frame)) => Err(SocketBusError::Unsupported {
                id: frame.raw_id(),
                what: "remote frame",
            }),
            Ok(CanFrame::Error(frame)) => {
                let mut data = [0; 8];
                let bytes = frame.data();
                let n = bytes.len().min(8);
                data[..n].copy_from_slice(&bytes[..n]);
                Err(error_frame(frame.error_bits(), data))
            }
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::WouldBlock | io::ErrorKind::Interrupted
                ) =>
            {
                Ok(None)
            }
            Err(e) if e.raw_os_error() == Some(ENETDOWN) => Err(SocketBusError::BusOff),
            Err(e) => Err(SocketBusError::Recv(e)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::string::ToString;

    #[test]
    fn opening_a_missing_interface_names_it() {
        // This host has no AF_CAN (errno 97) or no such interface (errno 19): either way the
        // error says which interface and why.
        let error = SocketBus::open("emu-test-can9").expect_err("no such CAN interface here");
        let message = error.to_string();
        assert!(message.contains("`emu-test-can9`"), "{message}");
        assert!(matches!(error, SocketBusError::Open { .. }), "{error:?}");
        assert_eq!(error.kind(), BusErrorKind::Other);
    }

    #[test]
    fn error_frames_are_typed() {
        assert!(matches!(
            error_frame(CAN_ERR_BUSOFF, [0; 8]),
            SocketBusError::BusOff
        ));
        assert!(matches!(
            error_frame(CAN_ERR_CRTL, [0, CRTL_RX_OVERFLOW, 0, 0, 0, 0, 0, 0]),
            SocketBusError::Overrun
        ));
        let other = error_frame(CAN_ERR_CRTL, [0, 0x04, 0, 0, 0, 0, 0, 0]);
        assert!(matches!(
            other,
            SocketBusError::ErrorFrame {
                class_bits: CAN_ERR_CRTL,
                ..
            }
        ));
        assert_eq!(
            other.kind(),
            BusErrorKind::Frame,
            "counted, not a bus failure"
        );
        assert_eq!(SocketBusError::BusOff.kind(), BusErrorKind::BusOff);
    }
}
