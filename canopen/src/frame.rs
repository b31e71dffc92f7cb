//! The classic CAN data frame as this crate sees it: an 11-bit identifier and up to 8 bytes.
//!
//! The fields are public so that a bus adapter (SocketCAN, the in-memory bus) can fill them
//! without ceremony; that also means a frame can be malformed (an identifier above 0x7FF, a
//! length above 8). Every decoder in this crate checks both, so such a frame is a typed error,
//! never a panic or an out-of-bounds read. Remote frames are not represented: CANopen
//! discourages them and none of our nodes uses them.

use core::fmt;

/// The largest 11-bit identifier.
pub const MAX_ID: u16 = 0x7FF;

/// A classic CAN data frame with an 11-bit identifier (the COB-ID).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Frame {
    /// The 11-bit identifier (COB-ID), 0..=0x7FF.
    pub id: u16,
    /// The number of data bytes, 0..=8.
    pub len: u8,
    /// The data bytes; only the first `len` carry meaning (the rest are zero when this crate
    /// builds the frame).
    pub data: [u8; 8],
}

/// Why a frame cannot be built or is malformed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FrameError {
    /// The identifier does not fit in 11 bits.
    IdOutOfRange {
        /// The identifier found.
        id: u16,
    },
    /// More than 8 data bytes.
    TooLong {
        /// The length found.
        len: usize,
    },
}

impl fmt::Display for FrameError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            FrameError::IdOutOfRange { id } => {
                write!(f, "CAN identifier {id:#x} does not fit in 11 bits")
            }
            FrameError::TooLong { len } => {
                write!(f, "{len} data bytes, a classic CAN frame carries at most 8")
            }
        }
    }
}

impl core::error::Error for FrameError {}

impl Frame {
    /// A frame with identifier `id` and the bytes of `payload`.
    pub fn new(id: u16, payload: &[u8]) -> Result<Frame, FrameError> {
        if id > MAX_ID {
            return Err(FrameError::IdOutOfRange { id });
        }
        if payload.len() > 8 {
            return Err(FrameError::TooLong { len: payload.len() });
        }
        let mut data = [0; 8];
        data[..payload.len()].copy_from_slice(payload);
        Ok(Frame {
            id,
            // Cannot truncate: checked to be at most 8 above.
            len: payload.len() as u8,
            data,
        })
    }

    /// A frame from a fixed-size array; the length is checked at compile time. The identifier is
    /// masked to 11 bits (the crate only calls this with identifiers from [`crate::Cob::id`],
    /// which always fit).
    pub(crate) fn from_array<const N: usize>(id: u16, bytes: [u8; N]) -> Frame {
        const { assert!(N <= 8, "a classic CAN frame carries at most 8 bytes") };
        let mut data = [0; 8];
        data[..N].copy_from_slice(&bytes);
        Frame {
            id: id & MAX_ID,
            // Cannot truncate: N <= 8 is asserted at compile time.
            len: N as u8,
            data,
        }
    }

    /// A frame from a payload (which always fits); the identifier is masked to 11 bits as in
    /// [`Frame::from_array`].
    pub(crate) fn from_payload(id: u16, payload: &Payload) -> Frame {
        Frame {
            id: id & MAX_ID,
            len: payload.len,
            data: payload.data,
        }
    }

    /// Checks the identifier and the length.
    pub fn validate(&self) -> Result<(), FrameError> {
        if self.id > MAX_ID {
            return Err(FrameError::IdOutOfRange { id: self.id });
        }
        if self.len > 8 {
            return Err(FrameError::TooLong {
                len: usize::from(self.len),
            });
        }
        Ok(())
    }

    /// The data bytes that carry meaning: the first `len`, at most 8 even when `len` claims more
    /// (call [`Frame::validate`] to refuse such a frame).
    pub fn payload(&self) -> &[u8] {
        &self.data[..usize::from(self.len.min(8))]
    }
}

/// Up to 8 data bytes without an identifier: a PDO's content before its COB-ID is chosen.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Payload {
    len: u8,
    data: [u8; 8],
}

impl Payload {
    /// The bytes of `bytes`, or [`FrameError::TooLong`].
    pub fn new(bytes: &[u8]) -> Result<Payload, FrameError> {
        let frame = Frame::new(0, bytes)?;
        Ok(Payload {
            len: frame.len,
            data: frame.data,
        })
    }

    /// The first `len` bytes of `data` (all 8 if `len` is larger), the rest zeroed.
    pub(crate) fn from_prefix(mut data: [u8; 8], len: usize) -> Payload {
        let len = len.min(8);
        data[len..].fill(0);
        Payload {
            // Cannot truncate: at most 8.
            len: len as u8,
            data,
        }
    }

    /// The data bytes of a frame (at most 8 even if its `len` claims more).
    pub fn of(frame: &Frame) -> Payload {
        let bytes = frame.payload();
        let mut data = [0; 8];
        data[..bytes.len()].copy_from_slice(bytes);
        Payload {
            // Cannot truncate: `payload()` has at most 8 bytes.
            len: bytes.len() as u8,
            data,
        }
    }

    /// The bytes.
    pub fn as_slice(&self) -> &[u8] {
        &self.data[..usize::from(self.len)]
    }

    /// The frame with identifier `id`.
    pub fn to_frame(&self, id: u16) -> Result<Frame, FrameError> {
        Frame::new(id, self.as_slice())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn new_checks_id_and_length() {
        assert_eq!(
            Frame::new(0x800, &[]),
            Err(FrameError::IdOutOfRange { id: 0x800 })
        );
        assert_eq!(
            Frame::new(0x100, &[0; 9]),
            Err(FrameError::TooLong { len: 9 })
        );
        let frame = Frame::new(0x7FF, &[1, 2, 3]).expect("valid frame");
        assert_eq!(frame.payload(), &[1, 2, 3]);
        assert_eq!(frame.data, [1, 2, 3, 0, 0, 0, 0, 0]);
    }

    #[test]
    fn a_lying_length_is_clamped_and_refused() {
        let frame = Frame {
            id: 0x181,
            len: 200,
            data: [7; 8],
        };
        assert_eq!(frame.payload().len(), 8);
        assert_eq!(frame.validate(), Err(FrameError::TooLong { len: 200 }));
    }
}
