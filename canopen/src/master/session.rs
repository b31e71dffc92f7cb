//! One node as the master sees it: its boot sequence (boot-up, the configuration SDOs, NMT
//! start, for a drive the CiA 402 walk to operation enabled) and what it last sent.

use crate::cia402::{Controlword, StateTracker};
use crate::cob::NodeId;
use crate::cyclic::{BasePositions, DrivePositions, ENCODER_PDO, drive_pdos};
use crate::od::{self, ObjectId, Value};
use crate::sdo::SdoRequest;

/// What a node is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NodeKind {
    /// A CiA 402 drive (hip or knee).
    Drive,
    /// The CiA 406 base encoder.
    Encoder,
}

/// Where a node is in its boot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Phase {
    /// Waiting for its boot-up message after the NMT reset.
    AwaitBootUp,
    /// Writing its configuration SDOs.
    Configuring,
    /// Configured, waiting for the others before NMT start.
    Configured,
    /// NMT started; a drive walks the 402 graph, the encoder is done.
    Started,
    /// A drive in operation enabled (the encoder: started and sending).
    Ready,
}

/// The most SDO writes one node's configuration takes.
pub const MAX_WRITES: usize = 80;

/// One node's session.
#[derive(Debug, Clone)]
pub struct NodeSession {
    /// The node.
    pub node: NodeId,
    /// Drive or encoder.
    pub kind: NodeKind,
    /// Where it is.
    pub phase: Phase,
    /// Its configuration.
    pub writes: heapless::Vec<(ObjectId, Value), MAX_WRITES>,
    /// The next write to send.
    pub next_write: usize,
    /// The SDO in flight and the cycle it was sent in.
    pub outstanding: Option<(SdoRequest, u64)>,
    /// The drive's CiA 402 state, from its statuswords.
    pub tracker: StateTracker,
    /// The last controlword sent.
    pub controlword: Option<Controlword>,
    /// Send a fault reset once (set by an explicit reset for a drive found in fault).
    pub fault_reset: bool,
    /// The cycle until which a Fault statusword is expected after the fault reset was sent
    /// (0: not sent yet).
    pub fault_reset_until: u64,
    /// The cycle the current controlword was sent in.
    pub controlword_at: u64,
    /// Its first cyclic TPDO after the NMT start arrived (missing ones count from then on).
    pub tpdo_started: bool,
    /// Cycle of the last heartbeat.
    pub last_heartbeat: Option<u64>,
    /// The cyclic TPDO arrived since the last SYNC.
    pub tpdo_seen: bool,
    /// Consecutive cycles without it.
    pub tpdo_missing: u32,
    /// A drive's last positions.
    pub positions: Option<DrivePositions>,
    /// The encoder's last positions.
    pub base: Option<BasePositions>,
}

impl NodeSession {
    /// A session for `node` with the configuration of can.md: for a drive mode 9, heartbeat,
    /// the four PDOs (statusword every `status_every` SYNCs); for the encoder its TPDO and
    /// heartbeat.
    pub fn new(node: NodeId, kind: NodeKind, heartbeat_ms: u16, status_every: u8) -> Self {
        let mut writes: heapless::Vec<(ObjectId, Value), MAX_WRITES> = heapless::Vec::new();
        let mut push = |w| {
            // capacity: 2 + 4 PDOs × at most 16 writes < 80
            let _ = writes.push(w);
        };
        push((od::HEARTBEAT_PRODUCER, Value::U16(heartbeat_ms)));
        match kind {
            NodeKind::Drive => {
                push((
                    od::MODES_OF_OPERATION,
                    Value::U8(od::MODE_CYCLIC_SYNCHRONOUS_VELOCITY),
                ));
                for pdo in drive_pdos(status_every) {
                    for w in pdo.sdo_writes(node) {
                        push(w);
                    }
                }
            }
            NodeKind::Encoder => {
                for w in ENCODER_PDO.sdo_writes(node) {
                    push(w);
                }
            }
        }
        Self {
            node,
            kind,
            phase: Phase::AwaitBootUp,
            writes,
            next_write: 0,
            outstanding: None,
            tracker: StateTracker::new(),
            controlword: None,
            fault_reset: false,
            fault_reset_until: 0,
            controlword_at: 0,
            tpdo_started: false,
            last_heartbeat: None,
            tpdo_seen: false,
            tpdo_missing: 0,
            positions: None,
            base: None,
        }
    }

    /// The next configuration SDO, if one is due.
    pub fn next_sdo(&self) -> Option<SdoRequest> {
        let (object, value) = *self.writes.get(self.next_write)?;
        Some(SdoRequest::Download { object, value })
    }

    /// Whether its cyclic TPDO is expected every SYNC now.
    pub fn sends_cyclic(&self) -> bool {
        self.phase >= Phase::Started
    }
}
