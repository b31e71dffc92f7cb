//! Object dictionary addresses (index, sub-index) of the objects our bus uses, and the values
//! an expedited SDO carries.

use core::fmt;

/// An object dictionary entry: index and sub-index (the SDO "multiplexer").
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct ObjectId {
    /// The 16-bit index.
    pub index: u16,
    /// The sub-index (0 for simple variables).
    pub sub: u8,
}

impl ObjectId {
    /// An entry.
    pub const fn new(index: u16, sub: u8) -> ObjectId {
        ObjectId { index, sub }
    }
}

impl fmt::Display for ObjectId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:#06x}:{:02x}", self.index, self.sub)
    }
}

/// A value of 1, 2 or 4 bytes, little-endian on the bus (CiA 301). Signed objects travel as
/// their two's-complement bits: `Value::U32(target_velocity as u32)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Value {
    /// UNSIGNED8 / INTEGER8 / BOOLEAN.
    U8(u8),
    /// UNSIGNED16 / INTEGER16.
    U16(u16),
    /// UNSIGNED32 / INTEGER32.
    U32(u32),
}

impl Value {
    /// The number of bytes.
    pub const fn byte_len(self) -> u8 {
        match self {
            Value::U8(_) => 1,
            Value::U16(_) => 2,
            Value::U32(_) => 4,
        }
    }

    /// The value zero-extended to 32 bits.
    pub const fn as_u32(self) -> u32 {
        match self {
            Value::U8(v) => v as u32,
            Value::U16(v) => v as u32,
            Value::U32(v) => v,
        }
    }

    /// The 4 data bytes of an expedited SDO, little-endian, unused ones zero.
    pub const fn to_le_bytes(self) -> [u8; 4] {
        self.as_u32().to_le_bytes()
    }
}

// Communication profile (CiA 301).
/// 0x1016:n heartbeat consumer time: `node << 16 | time_ms` (UNSIGNED32), sub 0 the count.
pub const HEARTBEAT_CONSUMER: u16 = 0x1016;
/// 0x1017:00 heartbeat producer time in ms (UNSIGNED16); 0 disables the heartbeat.
pub const HEARTBEAT_PRODUCER: ObjectId = ObjectId::new(0x1017, 0);
/// 0x1400 + n: RPDO n+1 communication parameter.
pub const RPDO_COMMUNICATION: u16 = 0x1400;
/// 0x1600 + n: RPDO n+1 mapping parameter.
pub const RPDO_MAPPING: u16 = 0x1600;
/// 0x1800 + n: TPDO n+1 communication parameter.
pub const TPDO_COMMUNICATION: u16 = 0x1800;
/// 0x1A00 + n: TPDO n+1 mapping parameter.
pub const TPDO_MAPPING: u16 = 0x1A00;

// Drive profile (CiA 402).
/// 0x6040 controlword (UNSIGNED16).
pub const CONTROLWORD: ObjectId = ObjectId::new(0x6040, 0);
/// 0x6041 statusword (UNSIGNED16).
pub const STATUSWORD: ObjectId = ObjectId::new(0x6041, 0);
/// 0x6060 modes of operation (INTEGER8); 9 is cyclic synchronous velocity.
pub const MODES_OF_OPERATION: ObjectId = ObjectId::new(0x6060, 0);
/// 0x6061 modes of operation display (INTEGER8).
pub const MODES_OF_OPERATION_DISPLAY: ObjectId = ObjectId::new(0x6061, 0);
/// 0x6064 position actual value (INTEGER32), motor encoder counts.
pub const POSITION_ACTUAL: ObjectId = ObjectId::new(0x6064, 0);
/// 0x606C velocity actual value (INTEGER32), drive velocity units.
pub const VELOCITY_ACTUAL: ObjectId = ObjectId::new(0x606C, 0);
/// 0x6077 torque actual value (INTEGER16), per mille of rated torque.
pub const TORQUE_ACTUAL: ObjectId = ObjectId::new(0x6077, 0);
/// 0x60E4:01 additional position actual value 1 (INTEGER32), the joint-side encoder of the
/// SEA. 0x60E4 is an array (sub 0 the count), so the value is sub-index 1, not 0.
pub const ADDITIONAL_POSITION_ACTUAL: ObjectId = ObjectId::new(0x60E4, 1);
/// 0x60FF target velocity (INTEGER32), drive velocity units.
pub const TARGET_VELOCITY: ObjectId = ObjectId::new(0x60FF, 0);
/// The value of [`MODES_OF_OPERATION`] for cyclic synchronous velocity.
pub const MODE_CYCLIC_SYNCHRONOUS_VELOCITY: u8 = 9;

// Encoder profile (CiA 406).
/// 0x6004 position value (single-channel encoders).
pub const POSITION_VALUE: ObjectId = ObjectId::new(0x6004, 0);
/// 0x6020:01 position value of channel 1 of a multi-sensor encoder: base x. A two-axis
/// interface cannot report both axes in the single 0x6004, so x and z use the multi-sensor
/// array (see the crate README).
pub const BASE_X_POSITION: ObjectId = ObjectId::new(0x6020, 1);
/// 0x6020:02 position value of channel 2 of a multi-sensor encoder: base z.
pub const BASE_Z_POSITION: ObjectId = ObjectId::new(0x6020, 2);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_are_little_endian() {
        assert_eq!(Value::U8(0x12).to_le_bytes(), [0x12, 0, 0, 0]);
        assert_eq!(Value::U16(0x1234).to_le_bytes(), [0x34, 0x12, 0, 0]);
        assert_eq!(
            Value::U32(0x1234_5678).to_le_bytes(),
            [0x78, 0x56, 0x34, 0x12]
        );
        assert_eq!(Value::U32((-1i32) as u32).as_u32(), u32::MAX);
    }
}
