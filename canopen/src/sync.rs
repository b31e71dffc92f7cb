//! SYNC (COB-ID 0x080): the master's tick. Each drive samples on it and answers with its
//! synchronous TPDOs, and applies the synchronous RPDOs received before it.

use core::fmt;

use crate::cob::Cob;
use crate::frame::Frame;

/// A SYNC message: empty, or (CiA 301 with 0x1019 set) with a counter byte 1..=240.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct SyncMessage {
    /// The counter, if the producer sends one.
    pub counter: Option<u8>,
}

/// Why a SYNC frame is refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SyncError {
    /// The frame is not on COB-ID 0x080.
    WrongCob {
        /// The identifier found.
        id: u16,
    },
    /// A SYNC has 0 or 1 bytes.
    Length {
        /// The length found.
        found: u8,
    },
    /// A counter outside 1..=240.
    InvalidCounter {
        /// The byte.
        counter: u8,
    },
}

impl fmt::Display for SyncError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SyncError::WrongCob { id } => write!(f, "COB-ID {id:#05x} is not SYNC"),
            SyncError::Length { found } => write!(f, "SYNC with {found} bytes (0 or 1)"),
            SyncError::InvalidCounter { counter } => {
                write!(f, "SYNC counter {counter} is not in 1..=240")
            }
        }
    }
}

impl core::error::Error for SyncError {}

impl SyncMessage {
    /// The largest counter value.
    pub const MAX_COUNTER: u8 = 240;

    /// The frame.
    pub fn to_frame(self) -> Frame {
        match self.counter {
            None => Frame::from_array(Cob::Sync.id(), []),
            Some(counter) => Frame::from_array(Cob::Sync.id(), [counter]),
        }
    }

    /// Decodes a SYNC frame.
    pub fn from_frame(frame: &Frame) -> Result<SyncMessage, SyncError> {
        if frame.id != Cob::Sync.id() {
            return Err(SyncError::WrongCob { id: frame.id });
        }
        match *frame.payload() {
            [] => Ok(SyncMessage { counter: None }),
            [counter @ 1..=Self::MAX_COUNTER] => Ok(SyncMessage {
                counter: Some(counter),
            }),
            [counter] => Err(SyncError::InvalidCounter { counter }),
            _ => Err(SyncError::Length { found: frame.len }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sync_round_trips() {
        for sync in [
            SyncMessage { counter: None },
            SyncMessage { counter: Some(240) },
        ] {
            let frame = sync.to_frame();
            assert_eq!(frame.id, 0x080);
            assert_eq!(SyncMessage::from_frame(&frame), Ok(sync));
        }
        assert_eq!(SyncMessage::default().to_frame().len, 0);
    }

    #[test]
    fn bad_sync_is_refused() {
        let frame = |bytes: &[u8]| Frame::new(0x80, bytes).expect("valid frame");
        assert_eq!(
            SyncMessage::from_frame(&frame(&[0])),
            Err(SyncError::InvalidCounter { counter: 0 })
        );
        assert_eq!(
            SyncMessage::from_frame(&frame(&[241])),
            Err(SyncError::InvalidCounter { counter: 241 })
        );
        assert_eq!(
            SyncMessage::from_frame(&frame(&[1, 2])),
            Err(SyncError::Length { found: 2 })
        );
    }
}
