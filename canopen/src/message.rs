//! Any frame off the bus, decoded into what it means.
//!
//! This is the single entry point for received frames: the COB-ID picks the codec, the codec
//! checks the length and the content, and whatever does not fit is a [`DecodeError`] that says
//! which layer refused it. PDO contents stay raw here, because their layout is whatever the
//! node was configured with (see [`crate::pdo`]).

use core::fmt;

use crate::cob::{Cob, CobError, NodeId, PdoNumber};
use crate::emcy::{Emcy, EmcyError};
use crate::frame::{Frame, FrameError, Payload};
use crate::nmt::{Heartbeat, Nmt, NmtError};
use crate::sdo::{SdoError, SdoRequest, SdoResponse};
use crate::sync::{SyncError, SyncMessage};

/// A decoded frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Message {
    /// An NMT command.
    Nmt(Nmt),
    /// A SYNC.
    Sync(SyncMessage),
    /// An emergency of a node.
    Emcy {
        /// The producer.
        node: NodeId,
        /// The message.
        emcy: Emcy,
    },
    /// A transmit PDO of a node (node → master), its bytes as sent.
    Tpdo {
        /// Which PDO.
        number: PdoNumber,
        /// The producer.
        node: NodeId,
        /// The bytes.
        payload: Payload,
    },
    /// A receive PDO of a node (master → node), its bytes as sent.
    Rpdo {
        /// Which PDO.
        number: PdoNumber,
        /// The consumer.
        node: NodeId,
        /// The bytes.
        payload: Payload,
    },
    /// An SDO response of a node's server.
    SdoResponse {
        /// The server.
        node: NodeId,
        /// The response.
        response: SdoResponse,
    },
    /// An SDO request to a node's server.
    SdoRequest {
        /// The server.
        node: NodeId,
        /// The request.
        request: SdoRequest,
    },
    /// A heartbeat or boot-up message.
    Heartbeat(Heartbeat),
}

/// Why a frame was not decoded, by layer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DecodeError {
    /// The frame itself is malformed (identifier or length).
    Frame(FrameError),
    /// The COB-ID is unknown.
    Cob(CobError),
    /// A bad NMT or heartbeat frame.
    Nmt(NmtError),
    /// A bad SYNC.
    Sync(SyncError),
    /// A bad SDO frame.
    Sdo(SdoError),
    /// A bad EMCY.
    Emcy(EmcyError),
}

impl fmt::Display for DecodeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DecodeError::Frame(e) => e.fmt(f),
            DecodeError::Cob(e) => e.fmt(f),
            DecodeError::Nmt(e) => e.fmt(f),
            DecodeError::Sync(e) => e.fmt(f),
            DecodeError::Sdo(e) => e.fmt(f),
            DecodeError::Emcy(e) => e.fmt(f),
        }
    }
}

impl core::error::Error for DecodeError {}

macro_rules! from_layer {
    ($($error:ident => $variant:ident),*) => {
        $(impl From<$error> for DecodeError {
            fn from(error: $error) -> DecodeError {
                DecodeError::$variant(error)
            }
        })*
    };
}

from_layer!(FrameError => Frame, CobError => Cob, NmtError => Nmt, SyncError => Sync,
    SdoError => Sdo, EmcyError => Emcy);

impl Message {
    /// Decodes any frame. Never panics, whatever the frame holds.
    pub fn decode(frame: &Frame) -> Result<Message, DecodeError> {
        frame.validate()?;
        Ok(match Cob::from_id(frame.id)? {
            Cob::Nmt => Message::Nmt(Nmt::from_frame(frame)?),
            Cob::Sync => Message::Sync(SyncMessage::from_frame(frame)?),
            Cob::Emcy(_) => {
                let (node, emcy) = Emcy::from_frame(frame)?;
                Message::Emcy { node, emcy }
            }
            Cob::Tpdo(number, node) => Message::Tpdo {
                number,
                node,
                payload: Payload::of(frame),
            },
            Cob::Rpdo(number, node) => Message::Rpdo {
                number,
                node,
                payload: Payload::of(frame),
            },
            Cob::SdoTx(_) => {
                let (node, response) = SdoResponse::from_frame(frame)?;
                Message::SdoResponse { node, response }
            }
            Cob::SdoRx(_) => {
                let (node, request) = SdoRequest::from_frame(frame)?;
                Message::SdoRequest { node, request }
            }
            Cob::Heartbeat(_) => Message::Heartbeat(Heartbeat::from_frame(frame)?),
        })
    }

    /// The frame.
    pub fn to_frame(&self) -> Frame {
        match self {
            Message::Nmt(nmt) => nmt.to_frame(),
            Message::Sync(sync) => sync.to_frame(),
            Message::Emcy { node, emcy } => emcy.to_frame(*node),
            Message::Tpdo {
                number,
                node,
                payload,
            } => Frame::from_payload(Cob::Tpdo(*number, *node).id(), payload),
            Message::Rpdo {
                number,
                node,
                payload,
            } => Frame::from_payload(Cob::Rpdo(*number, *node).id(), payload),
            Message::SdoResponse { node, response } => response.to_frame(*node),
            Message::SdoRequest { node, request } => request.to_frame(*node),
            Message::Heartbeat(heartbeat) => heartbeat.to_frame(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::nmt::{NmtCommand, NmtState, NmtTarget};
    use crate::od::ObjectId;
    use proptest::prelude::*;

    #[test]
    fn every_kind_decodes() {
        let node = NodeId::new(1).expect("valid node id");
        let messages = [
            Message::Nmt(Nmt {
                command: NmtCommand::Start,
                target: NmtTarget::All,
            }),
            Message::Sync(SyncMessage { counter: None }),
            Message::Emcy {
                node,
                emcy: Emcy {
                    error_code: 0x8130,
                    error_register: 0x11,
                    manufacturer: [0; 5],
                },
            },
            Message::Tpdo {
                number: PdoNumber::One,
                node,
                payload: Payload::new(&[1, 2, 3, 4, 5, 6, 7, 8]).expect("8 bytes"),
            },
            Message::Rpdo {
                number: PdoNumber::Two,
                node,
                payload: Payload::new(&[0x0F, 0]).expect("2 bytes"),
            },
            Message::SdoResponse {
                node,
                response: SdoResponse::Download {
                    object: ObjectId::new(0x6060, 0),
                },
            },
            Message::SdoRequest {
                node,
                request: SdoRequest::Upload {
                    object: ObjectId::new(0x6041, 0),
                },
            },
            Message::Heartbeat(Heartbeat {
                node,
                state: NmtState::PreOperational,
            }),
        ];
        for message in messages {
            assert_eq!(Message::decode(&message.to_frame()), Ok(message));
        }
    }

    #[test]
    fn errors_name_their_layer() {
        let frame = |id, bytes: &[u8]| Frame::new(id, bytes).expect("valid frame");
        assert_eq!(
            Message::decode(&frame(0x100, &[])),
            Err(DecodeError::Cob(CobError::Unknown { id: 0x100 }))
        );
        assert_eq!(
            Message::decode(&frame(0x081, &[0])),
            Err(DecodeError::Emcy(EmcyError::Length { found: 1 }))
        );
        assert_eq!(
            Message::decode(&frame(0x581, &[0x60])),
            Err(DecodeError::Sdo(SdoError::Length { found: 1 }))
        );
        let lying = Frame {
            id: 0x181,
            len: 9,
            data: [0; 8],
        };
        assert_eq!(
            Message::decode(&lying),
            Err(DecodeError::Frame(FrameError::TooLong { len: 9 }))
        );
    }

    proptest! {
        #[test]
        fn decode_never_panics_and_round_trips(id in 0u16..0x900, len in any::<u8>(), data in any::<[u8; 8]>()) {
            let frame = Frame { id, len, data };
            if let Ok(message) = Message::decode(&frame) {
                // What decodes re-encodes to the same identifier and length; the bytes too,
                // except for reserved bits an SDO decoder ignores.
                let again = message.to_frame();
                prop_assert_eq!((again.id, again.len), (frame.id, frame.len));
                prop_assert_eq!(Message::decode(&again), Ok(message));
            }
        }
    }
}
