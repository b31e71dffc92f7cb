//! Expedited SDO (CiA 301): read and write one object of up to 4 bytes in a single exchange,
//! which is all the configuration of our nodes needs (modes, PDO mappings, heartbeat times).
//!
//! Every SDO frame has 8 bytes: a command byte, the index (little-endian), the sub-index and
//! 4 data bytes. The command byte's top three bits are the command specifier; for an
//! expedited transfer bit 1 (`e`) is set, bit 0 (`s`) says that bits 3..2 (`n`) give the
//! number of unused data bytes. Segmented and block transfers are refused with a typed error
//! (and, by a server, with an abort) rather than half-implemented.

use core::fmt;

use crate::cob::{Cob, NodeId};
use crate::frame::Frame;
use crate::od::{ObjectId, Value};

/// An SDO abort code (CiA 301 table 22), the reason an SDO transfer failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct AbortCode(pub u32);

impl AbortCode {
    /// 0x05030000: toggle bit not alternated (segmented transfers).
    pub const TOGGLE_BIT: AbortCode = AbortCode(0x0503_0000);
    /// 0x05040000: SDO protocol timed out.
    pub const TIMEOUT: AbortCode = AbortCode(0x0504_0000);
    /// 0x05040001: client/server command specifier not valid or unknown.
    pub const UNKNOWN_COMMAND: AbortCode = AbortCode(0x0504_0001);
    /// 0x06010000: unsupported access to an object.
    pub const UNSUPPORTED_ACCESS: AbortCode = AbortCode(0x0601_0000);
    /// 0x06010001: attempt to read a write-only object.
    pub const WRITE_ONLY: AbortCode = AbortCode(0x0601_0001);
    /// 0x06010002: attempt to write a read-only object.
    pub const READ_ONLY: AbortCode = AbortCode(0x0601_0002);
    /// 0x06020000: object does not exist in the object dictionary.
    pub const OBJECT_DOES_NOT_EXIST: AbortCode = AbortCode(0x0602_0000);
    /// 0x06040041: object cannot be mapped to the PDO.
    pub const CANNOT_MAP: AbortCode = AbortCode(0x0604_0041);
    /// 0x06040042: the number and length of the objects to be mapped would exceed the PDO
    /// length.
    pub const PDO_TOO_LONG: AbortCode = AbortCode(0x0604_0042);
    /// 0x06070010: data type does not match, length of service parameter does not match.
    pub const LENGTH_MISMATCH: AbortCode = AbortCode(0x0607_0010);
    /// 0x06090011: sub-index does not exist.
    pub const SUB_INDEX_DOES_NOT_EXIST: AbortCode = AbortCode(0x0609_0011);
    /// 0x06090030: invalid value for parameter (download only).
    pub const INVALID_VALUE: AbortCode = AbortCode(0x0609_0030);
    /// 0x08000000: general error.
    pub const GENERAL_ERROR: AbortCode = AbortCode(0x0800_0000);
    /// 0x08000022: data cannot be transferred or stored because of the present device state.
    pub const DEVICE_STATE: AbortCode = AbortCode(0x0800_0022);

    /// A short description of the named codes; `None` for the others.
    pub const fn description(self) -> Option<&'static str> {
        Some(match self {
            AbortCode::TOGGLE_BIT => "toggle bit not alternated",
            AbortCode::TIMEOUT => "SDO protocol timed out",
            AbortCode::UNKNOWN_COMMAND => "command specifier not valid or unknown",
            AbortCode::UNSUPPORTED_ACCESS => "unsupported access to an object",
            AbortCode::WRITE_ONLY => "attempt to read a write-only object",
            AbortCode::READ_ONLY => "attempt to write a read-only object",
            AbortCode::OBJECT_DOES_NOT_EXIST => "object does not exist",
            AbortCode::CANNOT_MAP => "object cannot be mapped to the PDO",
            AbortCode::PDO_TOO_LONG => "mapped objects would exceed the PDO length",
            AbortCode::LENGTH_MISMATCH => "data type or length does not match",
            AbortCode::SUB_INDEX_DOES_NOT_EXIST => "sub-index does not exist",
            AbortCode::INVALID_VALUE => "invalid value for parameter",
            AbortCode::GENERAL_ERROR => "general error",
            AbortCode::DEVICE_STATE => "not possible in the present device state",
            _ => return None,
        })
    }
}

impl fmt::Display for AbortCode {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.description() {
            Some(text) => write!(f, "SDO abort {:#010x} ({text})", self.0),
            None => write!(f, "SDO abort {:#010x}", self.0),
        }
    }
}

/// A client's (the master's) request, on 0x600 + node id.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SdoRequest {
    /// Initiate download, expedited: write `value` to `object`.
    Download {
        /// The entry.
        object: ObjectId,
        /// The value, 1, 2 or 4 bytes.
        value: Value,
    },
    /// Initiate upload: read `object`.
    Upload {
        /// The entry.
        object: ObjectId,
    },
    /// Abort the transfer of `object` (e.g. after a timeout).
    Abort {
        /// The entry.
        object: ObjectId,
        /// Why.
        code: AbortCode,
    },
}

/// A server's (the node's) response, on 0x580 + node id.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SdoResponse {
    /// Initiate download response: the write of `object` succeeded.
    Download {
        /// The entry.
        object: ObjectId,
    },
    /// Initiate upload response, expedited: the value of `object`.
    Upload {
        /// The entry.
        object: ObjectId,
        /// The value, 1, 2 or 4 bytes.
        value: Value,
    },
    /// The transfer of `object` was aborted.
    Abort {
        /// The entry.
        object: ObjectId,
        /// Why.
        code: AbortCode,
    },
}

/// Why an SDO frame is refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SdoError {
    /// The frame is not on the SDO COB-ID of this direction.
    WrongCob {
        /// The identifier found.
        id: u16,
    },
    /// An SDO frame has exactly 8 bytes.
    Length {
        /// The length found.
        found: u8,
    },
    /// A command specifier that is not defined for this direction.
    UnknownCommand {
        /// The command byte.
        command: u8,
    },
    /// A segmented or block transfer (defined by CiA 301, not supported here).
    NotExpedited {
        /// The command byte.
        command: u8,
    },
    /// An expedited transfer without the size indicated (`s` = 0).
    SizeNotIndicated {
        /// The command byte.
        command: u8,
    },
    /// An expedited transfer of 3 bytes (we only have 1-, 2- and 4-byte objects).
    UnsupportedSize {
        /// The number of bytes.
        size: u8,
    },
}

impl fmt::Display for SdoError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SdoError::WrongCob { id } => {
                write!(f, "COB-ID {id:#05x} is not an SDO of this direction")
            }
            SdoError::Length { found } => write!(f, "SDO frame with {found} bytes (8)"),
            SdoError::UnknownCommand { command } => {
                write!(f, "unknown SDO command specifier in {command:#04x}")
            }
            SdoError::NotExpedited { command } => {
                write!(
                    f,
                    "SDO command {command:#04x} is segmented or block, not expedited"
                )
            }
            SdoError::SizeNotIndicated { command } => {
                write!(f, "expedited SDO {command:#04x} does not indicate its size")
            }
            SdoError::UnsupportedSize { size } => {
                write!(f, "expedited SDO of {size} bytes (1, 2 or 4 supported)")
            }
        }
    }
}

impl core::error::Error for SdoError {}

impl SdoError {
    /// The abort code a server answers this error with.
    pub const fn abort_code(self) -> AbortCode {
        match self {
            SdoError::WrongCob { .. } | SdoError::Length { .. } => AbortCode::GENERAL_ERROR,
            SdoError::UnknownCommand { .. }
            | SdoError::NotExpedited { .. }
            | SdoError::SizeNotIndicated { .. } => AbortCode::UNKNOWN_COMMAND,
            SdoError::UnsupportedSize { .. } => AbortCode::LENGTH_MISMATCH,
        }
    }
}

const CS_ABORT: u8 = 0x80;
const EXPEDITED: u8 = 0x02;
const SIZE_INDICATED: u8 = 0x01;

/// The 8 bytes of an SDO frame.
fn bytes(command: u8, object: ObjectId, data: [u8; 4]) -> [u8; 8] {
    let [lo, hi] = object.index.to_le_bytes();
    [
        command, lo, hi, object.sub, data[0], data[1], data[2], data[3],
    ]
}

/// The command byte of an expedited transfer with the size indicated.
const fn expedited_command(specifier: u8, value: Value) -> u8 {
    specifier | ((4 - value.byte_len()) << 2) | EXPEDITED | SIZE_INDICATED
}

/// The 8 bytes of a frame, or a length error.
fn eight(payload: &[u8], len: u8) -> Result<[u8; 8], SdoError> {
    payload
        .try_into()
        .map_err(|_| SdoError::Length { found: len })
}

fn object_of(b: &[u8; 8]) -> ObjectId {
    ObjectId::new(u16::from_le_bytes([b[1], b[2]]), b[3])
}

fn data_of(b: &[u8; 8]) -> [u8; 4] {
    [b[4], b[5], b[6], b[7]]
}

/// The value of an expedited transfer's command byte and data.
fn expedited_value(command: u8, data: [u8; 4]) -> Result<Value, SdoError> {
    if command & EXPEDITED == 0 {
        return Err(SdoError::NotExpedited { command });
    }
    if command & SIZE_INDICATED == 0 {
        return Err(SdoError::SizeNotIndicated { command });
    }
    match 4 - ((command >> 2) & 0x3) {
        1 => Ok(Value::U8(data[0])),
        2 => Ok(Value::U16(u16::from_le_bytes([data[0], data[1]]))),
        4 => Ok(Value::U32(u32::from_le_bytes(data))),
        size => Err(SdoError::UnsupportedSize { size }),
    }
}

impl SdoRequest {
    /// The entry the request is about.
    pub const fn object(&self) -> ObjectId {
        match *self {
            SdoRequest::Download { object, .. }
            | SdoRequest::Upload { object }
            | SdoRequest::Abort { object, .. } => object,
        }
    }

    /// The 8 data bytes.
    pub fn encode(&self) -> [u8; 8] {
        match *self {
            SdoRequest::Download { object, value } => {
                bytes(expedited_command(0x20, value), object, value.to_le_bytes())
            }
            SdoRequest::Upload { object } => bytes(0x40, object, [0; 4]),
            SdoRequest::Abort { object, code } => bytes(CS_ABORT, object, code.0.to_le_bytes()),
        }
    }

    /// Decodes the data bytes of a request. Reserved bits of the command byte are ignored, as
    /// CiA 301 asks of a receiver.
    pub fn decode(payload: &[u8]) -> Result<SdoRequest, SdoError> {
        // Cannot truncate: a longer slice is refused as `Length` whatever the value says.
        let b = eight(payload, payload.len().min(255) as u8)?;
        let object = object_of(&b);
        let command = b[0];
        match command >> 5 {
            1 => Ok(SdoRequest::Download {
                object,
                value: expedited_value(command, data_of(&b))?,
            }),
            2 => Ok(SdoRequest::Upload { object }),
            4 => Ok(SdoRequest::Abort {
                object,
                code: AbortCode(u32::from_le_bytes(data_of(&b))),
            }),
            // Download segment, upload segment, block download, block upload.
            0 | 3 | 5 | 6 => Err(SdoError::NotExpedited { command }),
            _ => Err(SdoError::UnknownCommand { command }),
        }
    }

    /// The frame to node `node` (COB-ID 0x600 + id).
    pub fn to_frame(&self, node: NodeId) -> Frame {
        Frame::from_array(Cob::SdoRx(node).id(), self.encode())
    }

    /// Decodes a request frame: the addressed node and the request.
    pub fn from_frame(frame: &Frame) -> Result<(NodeId, SdoRequest), SdoError> {
        let Ok(Cob::SdoRx(node)) = Cob::from_id(frame.id) else {
            return Err(SdoError::WrongCob { id: frame.id });
        };
        if frame.len != 8 {
            return Err(SdoError::Length { found: frame.len });
        }
        Ok((node, SdoRequest::decode(frame.payload())?))
    }
}

impl SdoResponse {
    /// The entry the response is about.
    pub const fn object(&self) -> ObjectId {
        match *self {
            SdoResponse::Download { object }
            | SdoResponse::Upload { object, .. }
            | SdoResponse::Abort { object, .. } => object,
        }
    }

    /// The 8 data bytes.
    pub fn encode(&self) -> [u8; 8] {
        match *self {
            SdoResponse::Download { object } => bytes(0x60, object, [0; 4]),
            SdoResponse::Upload { object, value } => {
                bytes(expedited_command(0x40, value), object, value.to_le_bytes())
            }
            SdoResponse::Abort { object, code } => bytes(CS_ABORT, object, code.0.to_le_bytes()),
        }
    }

    /// Decodes the data bytes of a response.
    pub fn decode(payload: &[u8]) -> Result<SdoResponse, SdoError> {
        // Cannot truncate: a longer slice is refused as `Length` whatever the value says.
        let b = eight(payload, payload.len().min(255) as u8)?;
        let object = object_of(&b);
        let command = b[0];
        match command >> 5 {
            3 => Ok(SdoResponse::Download { object }),
            2 => Ok(SdoResponse::Upload {
                object,
                value: expedited_value(command, data_of(&b))?,
            }),
            4 => Ok(SdoResponse::Abort {
                object,
                code: AbortCode(u32::from_le_bytes(data_of(&b))),
            }),
            // Upload segment, download segment, block download, block upload.
            0 | 1 | 5 | 6 => Err(SdoError::NotExpedited { command }),
            _ => Err(SdoError::UnknownCommand { command }),
        }
    }

    /// The frame from node `node` (COB-ID 0x580 + id).
    pub fn to_frame(&self, node: NodeId) -> Frame {
        Frame::from_array(Cob::SdoTx(node).id(), self.encode())
    }

    /// Decodes a response frame: the answering node and the response.
    pub fn from_frame(frame: &Frame) -> Result<(NodeId, SdoResponse), SdoError> {
        let Ok(Cob::SdoTx(node)) = Cob::from_id(frame.id) else {
            return Err(SdoError::WrongCob { id: frame.id });
        };
        if frame.len != 8 {
            return Err(SdoError::Length { found: frame.len });
        }
        Ok((node, SdoResponse::decode(frame.payload())?))
    }
}

/// The objects an SDO server exposes.
pub trait ObjectDictionary {
    /// The value of `object`, or why it cannot be read.
    fn read(&mut self, object: ObjectId) -> Result<Value, AbortCode>;
    /// Stores `value` in `object`, or says why not (a wrong size is
    /// [`AbortCode::LENGTH_MISMATCH`]).
    fn write(&mut self, object: ObjectId, value: Value) -> Result<(), AbortCode>;
}

/// The server side: answers the data bytes of one request frame from `od`.
///
/// A request the server cannot decode is answered with an abort (with the multiplexer of the
/// frame when it has one); a client's abort is answered with nothing.
pub fn serve(od: &mut impl ObjectDictionary, payload: &[u8]) -> Option<SdoResponse> {
    let request = match SdoRequest::decode(payload) {
        Ok(request) => request,
        Err(error) => {
            let object = match payload {
                [_, lo, hi, sub, ..] => ObjectId::new(u16::from_le_bytes([*lo, *hi]), *sub),
                _ => ObjectId::new(0, 0),
            };
            return Some(SdoResponse::Abort {
                object,
                code: error.abort_code(),
            });
        }
    };
    Some(match request {
        SdoRequest::Download { object, value } => match od.write(object, value) {
            Ok(()) => SdoResponse::Download { object },
            Err(code) => SdoResponse::Abort { object, code },
        },
        SdoRequest::Upload { object } => match od.read(object) {
            Ok(value) => SdoResponse::Upload { object, value },
            Err(code) => SdoResponse::Abort { object, code },
        },
        SdoRequest::Abort { .. } => return None,
    })
}

/// Why a response does not complete a request.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SdoTransferError {
    /// The server aborted the transfer.
    Aborted {
        /// The entry.
        object: ObjectId,
        /// Why.
        code: AbortCode,
    },
    /// The response is about another entry, or of the wrong kind (an upload response to a
    /// download), or answers a client abort (which expects no answer).
    Unexpected {
        /// What was asked.
        request: SdoRequest,
        /// What came back.
        response: SdoResponse,
    },
}

impl fmt::Display for SdoTransferError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SdoTransferError::Aborted { object, code } => write!(f, "{object}: {code}"),
            SdoTransferError::Unexpected { request, response } => {
                write!(f, "response {response:?} does not answer {request:?}")
            }
        }
    }
}

impl core::error::Error for SdoTransferError {}

/// The client side: whether `response` completes `request`; the value read for an upload,
/// `None` for a download.
pub fn check_response(
    request: &SdoRequest,
    response: &SdoResponse,
) -> Result<Option<Value>, SdoTransferError> {
    let unexpected = SdoTransferError::Unexpected {
        request: *request,
        response: *response,
    };
    if request.object() != response.object() {
        return Err(unexpected);
    }
    match (request, response) {
        (_, SdoResponse::Abort { object, code }) => Err(SdoTransferError::Aborted {
            object: *object,
            code: *code,
        }),
        (SdoRequest::Download { .. }, SdoResponse::Download { .. }) => Ok(None),
        (SdoRequest::Upload { .. }, SdoResponse::Upload { value, .. }) => Ok(Some(*value)),
        _ => Err(unexpected),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const MODE: ObjectId = ObjectId::new(0x6060, 0);
    const HEARTBEAT: ObjectId = ObjectId::new(0x1017, 0);
    const MAPPING: ObjectId = ObjectId::new(0x1A00, 1);

    #[test]
    fn known_request_bytes() {
        let cases = [
            (
                SdoRequest::Download {
                    object: MODE,
                    value: Value::U8(9),
                },
                [0x2F, 0x60, 0x60, 0x00, 0x09, 0, 0, 0],
            ),
            (
                SdoRequest::Download {
                    object: HEARTBEAT,
                    value: Value::U16(100),
                },
                [0x2B, 0x17, 0x10, 0x00, 0x64, 0, 0, 0],
            ),
            (
                SdoRequest::Download {
                    object: MAPPING,
                    value: Value::U32(0x6064_0020),
                },
                [0x23, 0x00, 0x1A, 0x01, 0x20, 0x00, 0x64, 0x60],
            ),
            (
                SdoRequest::Upload { object: MODE },
                [0x40, 0x60, 0x60, 0x00, 0, 0, 0, 0],
            ),
            (
                SdoRequest::Abort {
                    object: MODE,
                    code: AbortCode::TIMEOUT,
                },
                [0x80, 0x60, 0x60, 0x00, 0x00, 0x00, 0x04, 0x05],
            ),
        ];
        for (request, bytes) in cases {
            assert_eq!(request.encode(), bytes, "{request:?}");
            assert_eq!(SdoRequest::decode(&bytes), Ok(request));
        }
    }

    #[test]
    fn known_response_bytes() {
        let cases = [
            (
                SdoResponse::Download { object: MODE },
                [0x60, 0x60, 0x60, 0x00, 0, 0, 0, 0],
            ),
            (
                SdoResponse::Upload {
                    object: MODE,
                    value: Value::U8(9),
                },
                [0x4F, 0x60, 0x60, 0x00, 0x09, 0, 0, 0],
            ),
            (
                SdoResponse::Upload {
                    object: ObjectId::new(0x6041, 0),
                    value: Value::U16(0x0237),
                },
                [0x4B, 0x41, 0x60, 0x00, 0x37, 0x02, 0, 0],
            ),
            (
                SdoResponse::Upload {
                    object: ObjectId::new(0x6064, 0),
                    value: Value::U32(-2i32 as u32),
                },
                [0x43, 0x64, 0x60, 0x00, 0xFE, 0xFF, 0xFF, 0xFF],
            ),
            (
                SdoResponse::Abort {
                    object: ObjectId::new(0x2000, 0),
                    code: AbortCode::OBJECT_DOES_NOT_EXIST,
                },
                [0x80, 0x00, 0x20, 0x00, 0x00, 0x00, 0x02, 0x06],
            ),
            (
                SdoResponse::Abort {
                    object: ObjectId::new(0x6060, 7),
                    code: AbortCode::SUB_INDEX_DOES_NOT_EXIST,
                },
                [0x80, 0x60, 0x60, 0x07, 0x11, 0x00, 0x09, 0x06],
            ),
        ];
        for (response, bytes) in cases {
            assert_eq!(response.encode(), bytes, "{response:?}");
            assert_eq!(SdoResponse::decode(&bytes), Ok(response));
        }
    }

    #[test]
    fn abort_codes_are_named() {
        assert_eq!(AbortCode::OBJECT_DOES_NOT_EXIST.0, 0x0602_0000);
        assert_eq!(AbortCode::SUB_INDEX_DOES_NOT_EXIST.0, 0x0609_0011);
        assert_eq!(AbortCode::GENERAL_ERROR.0, 0x0800_0000);
        assert_eq!(AbortCode::TIMEOUT.0, 0x0504_0000);
        assert_eq!(AbortCode::UNSUPPORTED_ACCESS.0, 0x0601_0000);
        assert_eq!(AbortCode(0x1234).description(), None);
    }

    #[test]
    fn bad_requests_are_typed_errors() {
        let m = [0x60, 0x60, 0x00, 0, 0, 0, 0];
        let with = |command: u8| {
            let mut b = [0; 8];
            b[0] = command;
            b[1..].copy_from_slice(&m);
            b
        };
        assert_eq!(
            SdoRequest::decode(&with(0x27)),
            Err(SdoError::UnsupportedSize { size: 3 })
        );
        assert_eq!(
            SdoRequest::decode(&with(0x22)),
            Err(SdoError::SizeNotIndicated { command: 0x22 })
        );
        assert_eq!(
            SdoRequest::decode(&with(0x21)),
            Err(SdoError::NotExpedited { command: 0x21 })
        );
        assert_eq!(
            SdoRequest::decode(&with(0xE0)),
            Err(SdoError::UnknownCommand { command: 0xE0 })
        );
        assert_eq!(
            SdoRequest::decode(&[0x40, 0x60, 0x60]),
            Err(SdoError::Length { found: 3 })
        );
        assert_eq!(
            SdoResponse::decode(&with(0x41)),
            Err(SdoError::NotExpedited { command: 0x41 })
        );
    }

    #[test]
    fn frames_carry_the_node() {
        let node = NodeId::new(2).expect("valid node id");
        let request = SdoRequest::Upload { object: MODE };
        let frame = request.to_frame(node);
        assert_eq!(frame.id, 0x602);
        assert_eq!(SdoRequest::from_frame(&frame), Ok((node, request)));
        assert_eq!(
            SdoResponse::from_frame(&frame),
            Err(SdoError::WrongCob { id: 0x602 })
        );
        let short = Frame::new(0x582, &[0x60, 0x60, 0x60, 0]).expect("valid frame");
        assert_eq!(
            SdoResponse::from_frame(&short),
            Err(SdoError::Length { found: 4 })
        );
    }

    struct OneObject(u8);

    impl ObjectDictionary for OneObject {
        fn read(&mut self, object: ObjectId) -> Result<Value, AbortCode> {
            match (object.index, object.sub) {
                (0x6060, 0) => Ok(Value::U8(self.0)),
                (0x6060, _) => Err(AbortCode::SUB_INDEX_DOES_NOT_EXIST),
                _ => Err(AbortCode::OBJECT_DOES_NOT_EXIST),
            }
        }

        fn write(&mut self, object: ObjectId, value: Value) -> Result<(), AbortCode> {
            self.read(object)?;
            match value {
                Value::U8(v) => {
                    self.0 = v;
                    Ok(())
                }
                _ => Err(AbortCode::LENGTH_MISMATCH),
            }
        }
    }

    #[test]
    fn server_and_client_agree() {
        let mut od = OneObject(0);
        let write = SdoRequest::Download {
            object: MODE,
            value: Value::U8(9),
        };
        let response = serve(&mut od, &write.encode()).expect("a download is answered");
        assert_eq!(check_response(&write, &response), Ok(None));
        let read = SdoRequest::Upload { object: MODE };
        let response = serve(&mut od, &read.encode()).expect("an upload is answered");
        assert_eq!(check_response(&read, &response), Ok(Some(Value::U8(9))));
        // A wrong size, a missing object, a missing sub-index: aborts.
        let wide = SdoRequest::Download {
            object: MODE,
            value: Value::U32(9),
        };
        let response = serve(&mut od, &wide.encode()).expect("answered");
        assert_eq!(
            check_response(&wide, &response),
            Err(SdoTransferError::Aborted {
                object: MODE,
                code: AbortCode::LENGTH_MISMATCH
            })
        );
        let missing = SdoRequest::Upload {
            object: ObjectId::new(0x2000, 0),
        };
        let response = serve(&mut od, &missing.encode()).expect("answered");
        assert!(matches!(
            response,
            SdoResponse::Abort {
                code: AbortCode::OBJECT_DOES_NOT_EXIST,
                ..
            }
        ));
        // A segmented request is aborted with the frame's multiplexer.
        let segmented = [0x21, 0x17, 0x10, 0x00, 4, 0, 0, 0];
        assert_eq!(
            serve(&mut od, &segmented),
            Some(SdoResponse::Abort {
                object: HEARTBEAT,
                code: AbortCode::UNKNOWN_COMMAND
            })
        );
        // A client abort gets no answer.
        let abort = SdoRequest::Abort {
            object: MODE,
            code: AbortCode::TIMEOUT,
        };
        assert_eq!(serve(&mut od, &abort.encode()), None);
        // A response about another object does not complete the request.
        let other = SdoResponse::Download { object: HEARTBEAT };
        assert!(matches!(
            check_response(&write, &other),
            Err(SdoTransferError::Unexpected { .. })
        ));
    }

    fn value() -> impl Strategy<Value = Value> {
        prop_oneof![
            any::<u8>().prop_map(Value::U8),
            any::<u16>().prop_map(Value::U16),
            any::<u32>().prop_map(Value::U32),
        ]
    }

    proptest! {
        #[test]
        fn round_trips(index in any::<u16>(), sub in any::<u8>(), value in value(), code in any::<u32>()) {
            let object = ObjectId::new(index, sub);
            for request in [
                SdoRequest::Download { object, value },
                SdoRequest::Upload { object },
                SdoRequest::Abort { object, code: AbortCode(code) },
            ] {
                prop_assert_eq!(SdoRequest::decode(&request.encode()), Ok(request));
            }
            for response in [
                SdoResponse::Download { object },
                SdoResponse::Upload { object, value },
                SdoResponse::Abort { object, code: AbortCode(code) },
            ] {
                prop_assert_eq!(SdoResponse::decode(&response.encode()), Ok(response));
            }
        }

        #[test]
        fn decode_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..12)) {
            let _ = SdoRequest::decode(&bytes);
            let _ = SdoResponse::decode(&bytes);
            let _ = serve(&mut OneObject(0), &bytes);
        }
    }
}
