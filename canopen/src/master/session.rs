//! One node as the master sees it: its boot sequence (boot-up, the configuration SDOs, NMT
//! start, for a drive the CiA 402 walk to what the daemon requests) and what it last sent.

use crate::cia402::{Controlword, State, StateTracker};
use crate::cob::NodeId;
use crate::cyclic::{BasePositions, DrivePositions, ENCODER_PDO, drive_pdos};
use crate::od::{self, AbortConnection, ObjectId, Value};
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
    /// How often the SDO in flight has been sent again (0: its first try).
    pub sdo_retries: u8,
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
    /// The cycle whose receive window the last statusword arrived in (0: none yet). A
    /// statusword is news about the current controlword only if it arrived after the cycle the
    /// controlword was sent in ([`NodeSession::status_is_fresh`]).
    pub status_at: u64,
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
    /// A session for `node` with the configuration of can.md: for a drive heartbeat, the
    /// reaction to a lost master (0x6007 = quick stop, then 0x1016:01 = `master_consumer`, an
    /// entry of [`od::heartbeat_consumer_entry`]; 0 monitors nothing), mode 9, the four PDOs
    /// (statusword every `status_every` SYNCs); for the encoder its TPDO and heartbeat.
    ///
    /// 0x6007 goes before 0x1016: the drive starts to monitor the master with the first
    /// heartbeat after the 0x1016 write, and by then its reaction is the one we want.
    pub fn new(
        node: NodeId,
        kind: NodeKind,
        heartbeat_ms: u16,
        status_every: u8,
        master_consumer: u32,
    ) -> Self {
        let mut writes: heapless::Vec<(ObjectId, Value), MAX_WRITES> = heapless::Vec::new();
        let mut push = |w| {
            // capacity: 4 + 4 PDOs × at most 16 writes < 80
            let _ = writes.push(w);
        };
        push((od::HEARTBEAT_PRODUCER, Value::U16(heartbeat_ms)));
        match kind {
            NodeKind::Drive => {
                // Two's complement bits of the INTEGER16.
                let quick_stop = AbortConnection::QuickStop.code() as u16;
                push((od::ABORT_CONNECTION_OPTION, Value::U16(quick_stop)));
                push((
                    ObjectId::new(od::HEARTBEAT_CONSUMER, 1),
                    Value::U32(master_consumer),
                ));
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
            sdo_retries: 0,
            tracker: StateTracker::new(),
            controlword: None,
            fault_reset: false,
            fault_reset_until: 0,
            controlword_at: 0,
            status_at: 0,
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

    /// The drive's state as of a statusword sent after the current controlword took effect
    /// (`None` until one has arrived: a statusword from before may still show the state the
    /// controlword is moving it out of).
    pub fn status_is_fresh(&self) -> bool {
        self.status_at > self.controlword_at
    }

    /// The drive's state if [`NodeSession::status_is_fresh`].
    pub fn fresh_state(&self) -> Option<State> {
        if self.status_is_fresh() {
            self.tracker.state()
        } else {
            None
        }
    }

    /// Whether its cyclic TPDO is expected every SYNC now.
    pub fn sends_cyclic(&self) -> bool {
        self.phase >= Phase::Started
    }
}
