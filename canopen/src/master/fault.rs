//! What takes the master to its safe state, and what it only counts.

use crate::cob::NodeId;
use crate::od::ObjectId;
use crate::sdo::AbortCode;

/// A fault of the bus or a node: the master commands zero velocity and quick stop and stays
/// there until [`super::Master::reset_fault`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MasterFault {
    /// A node's heartbeat was missing for longer than its consumer time.
    HeartbeatLost(NodeId),
    /// A node sent an emergency message.
    Emcy {
        /// The producer.
        node: NodeId,
        /// Its error code.
        code: u16,
    },
    /// A drive reported the CiA 402 fault (or fault reaction) state.
    DriveFault(NodeId),
    /// A node's cyclic TPDO was missing for the configured number of cycles.
    TpdoMissing(NodeId),
    /// A node aborted a configuration SDO.
    SdoAborted {
        /// The server.
        node: NodeId,
        /// The object.
        object: ObjectId,
        /// The abort code.
        code: AbortCode,
    },
    /// A node did not answer a configuration SDO in time.
    SdoTimeout(NodeId),
    /// A node did not reach its operating state (boot-up, configuration, operation enabled)
    /// within the boot time.
    BootTimeout(NodeId),
    /// A configured node booted again (power loss, reset).
    NodeRebooted(NodeId),
    /// The bus failed (bus-off, a failing socket), reported by the adapter.
    Bus,
    /// An enabled drive left operation enabled by itself (its quick-stop input, STO, an
    /// internal stop): the master does not re-enable it without the operator's reset.
    DriveLeftOperation(NodeId),
}

impl MasterFault {
    /// The fault as a number for status words and logs: kind in bits 8–15, node in 0–7.
    pub fn code(&self) -> u32 {
        let (kind, node): (u32, Option<NodeId>) = match *self {
            MasterFault::HeartbeatLost(n) => (1, Some(n)),
            MasterFault::Emcy { node, .. } => (2, Some(node)),
            MasterFault::DriveFault(n) => (3, Some(n)),
            MasterFault::TpdoMissing(n) => (4, Some(n)),
            MasterFault::SdoAborted { node, .. } => (5, Some(node)),
            MasterFault::SdoTimeout(n) => (6, Some(n)),
            MasterFault::BootTimeout(n) => (7, Some(n)),
            MasterFault::NodeRebooted(n) => (8, Some(n)),
            MasterFault::Bus => (9, None),
            MasterFault::DriveLeftOperation(n) => (10, Some(n)),
        };
        kind << 8 | node.map_or(0, |n| u32::from(n.get()))
    }

    /// The kind's name (the inverse of [`MasterFault::code`]'s kind).
    pub fn kind_name(code: u32) -> &'static str {
        match code >> 8 {
            1 => "heartbeat lost",
            2 => "emergency message",
            3 => "drive fault",
            4 => "TPDO missing",
            5 => "SDO aborted",
            6 => "SDO timeout",
            7 => "boot timeout",
            8 => "node rebooted",
            9 => "bus failure",
            10 => "drive left operation enabled",
            _ => "none",
        }
    }
}

impl core::fmt::Display for MasterFault {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            MasterFault::HeartbeatLost(n) => write!(f, "{n}: heartbeat lost"),
            MasterFault::Emcy { node, code } => {
                write!(f, "{node}: emergency message, error code {code:#06x}")
            }
            MasterFault::DriveFault(n) => write!(f, "{n}: drive in fault state"),
            MasterFault::TpdoMissing(n) => write!(f, "{n}: cyclic TPDO missing"),
            MasterFault::SdoAborted { node, object, code } => {
                write!(f, "{node}: SDO to {object:?} aborted with {:#010x}", code.0)
            }
            MasterFault::SdoTimeout(n) => write!(f, "{n}: no SDO response"),
            MasterFault::BootTimeout(n) => write!(f, "{n}: did not become operational"),
            MasterFault::NodeRebooted(n) => write!(f, "{n}: booted again"),
            MasterFault::Bus => write!(f, "bus failure"),
            MasterFault::DriveLeftOperation(n) => {
                write!(f, "{n}: left operation enabled by itself")
            }
        }
    }
}

/// What came off the bus and was not trusted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Counters {
    /// Frames that did not decode (length, unknown COB-ID, bad payload).
    pub bad_frames: u32,
    /// PDOs (or other messages) from nodes the master does not know or did not configure.
    pub unconfigured: u32,
    /// SDO responses nobody asked for.
    pub unexpected_sdo: u32,
    /// Statuswords that jumped where the CiA 402 graph does not go.
    pub impossible_jumps: u32,
    /// Emergency messages received.
    pub emcy: u32,
    /// Cycles in which a node's cyclic TPDO did not arrive.
    pub tpdo_missed: u32,
    /// Configuration SDOs sent again after no answer came ([`super::MasterConfig::sdo_retries`]).
    pub sdo_retries: u32,
    /// SYNC cycles run.
    pub cycles: u64,
}
