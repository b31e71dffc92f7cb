//! The daemon's CANopen master for the bus of can.md — pure: frames in ([`Master::receive`]),
//! frames out once per 1 ms cycle ([`Master::cycle`]), no I/O, no allocation, no clock but the
//! cycle count. The SocketCAN adapter and the RT loop call it; tests run it on the in-memory
//! bus against the emulator's nodes.
//!
//! Boot: NMT reset communication → each node's boot-up → its configuration SDOs (for the
//! drives those of their [`crate::profile`]: identity checks, heartbeat producer time, their
//! reaction to a lost master (0x6007 = quick stop) and their consumer time for the master's
//! heartbeat (0x1016:01), the mode of operation and the PDOs, with the signal PDOs of the
//! [`crate::sensor_map`]; for the sensor node, if the map has one, its heartbeat and signal
//! PDOs) → NMT start → the drives' CiA 402
//! walk to what the daemon requests ([`DriveRequest`]; operation enabled by default; controlword
//! on change, RPDO2). Then every cycle: RPDO1 (target velocity) to each drive and the SYNC; the
//! nodes answer with their TPDOs, and what arrived since the last SYNC is what
//! [`Master::readings`] shows.
//!
//! The master produces its own heartbeat (node [`MasterConfig::master_node`], every
//! [`MasterConfig::master_heartbeat_cycles`]) from its first cycle on, in every state, so that
//! a drive whose master is gone (the daemon killed, the cable cut) stops by itself after its
//! consumer time: the drive, not the PC, is the last line of defence.
//!
//! Disable and e-stop ([`Master::request_drives`]; the daemon's stop keeps `Enable` and holds
//! the leg): `Disable` ramps the target velocities to zero
//! over [`MasterConfig::stop_ramp_cycles`] and then disables operation (controlword 0x07);
//! `QuickStop` sends the quick stop (0x02) and zero velocity in the very cycle it is requested;
//! `Enable` walks the drives back to operation enabled. The master decides the next step of a
//! walk only on a statusword sent after its last controlword took effect, so a statusword
//! still in flight cannot make it take a stopped drive for an enabled one.
//!
//! Faults ([`MasterFault`]) — a heartbeat missing for its consumer time, an EMCY, a drive in
//! fault, a cyclic TPDO missing for the configured cycles, an SDO abort or timeout, a node
//! that reboots, a bus failure — are detected in the cycle they become true and put the
//! master into its safe state in the same cycle: zero target velocity and quick stop to every
//! started drive. Nothing leaves it but [`Master::reset_fault`] (the operator's reset), which
//! boots the bus again and sends the drives a fault reset. Frames that do not decode, PDOs of
//! unknown nodes, unexpected SDO responses and impossible statusword jumps are counted
//! ([`Counters`]) and never trusted.

mod fault;
mod session;

pub use fault::{Counters, MasterFault};
pub use session::{BootStep, NodeKind, NodeSession, Phase};

use crate::cia402::{Controlword, State, Step, toward_operation_enabled, toward_switched_on};
use crate::cob::{Cob, NodeId, PdoNumber};
use crate::cyclic::{ControlwordPdo, DriveStatus, HIP, KNEE, PdoLayout, TargetVelocity};
use crate::frame::Frame;
use crate::message::Message;
use crate::nmt::{Heartbeat, Nmt, NmtCommand, NmtState, NmtTarget};
use crate::od;
use crate::profile::{DriveProfile, DriveSettings};
use crate::sdo::{self, SdoRequest, SdoResponse};
pub use crate::sensor_map::Readings;
use crate::sensor_map::SensorMap;
use crate::sync::SyncMessage;

/// The master's settings (times in 1 ms cycles).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MasterConfig {
    /// Heartbeat producer time configured on every node, ms.
    pub heartbeat_ms: u16,
    /// A node's heartbeat may be missing this many cycles (its consumer time).
    pub heartbeat_timeout_cycles: u32,
    /// A started node's cyclic TPDO may be missing this many consecutive cycles.
    pub tpdo_timeout_cycles: u32,
    /// Longest wait for one SDO response, cycles.
    pub sdo_timeout_cycles: u32,
    /// An unanswered configuration SDO is sent again this many times before it is a
    /// [`MasterFault::SdoTimeout`]: a request or its answer lost on the bus (CiA 301 leaves
    /// retries to the client; the configuration writes are idempotent, so a repeat is safe).
    pub sdo_retries: u8,
    /// Longest boot, from the NMT reset to every drive in operation enabled (or where
    /// [`Master::request_drives`] wants it), cycles; the same bound applies to the walk after
    /// each new request. A drive that does not get there is [`MasterFault::BootTimeout`].
    pub boot_timeout_cycles: u32,
    /// The drives send their statusword every this many SYNCs.
    pub status_every: u8,
    /// The master's own node id: its heartbeat is 0x700 + id, and each drive's 0x1016:01
    /// monitors it.
    pub master_node: NodeId,
    /// The master's heartbeat period, cycles (= ms at 1 kHz); 0 produces none and configures
    /// no consumer on the drives (a drive then does not notice a dead master).
    pub master_heartbeat_cycles: u16,
    /// The drives' consumer time for the master's heartbeat, ms (0x1016:01): a drive that
    /// hears none for longer quick-stops (0x6007). Several master periods.
    pub drive_consumer_ms: u16,
    /// [`DriveRequest::Disable`] ramps the target velocities to zero over this many cycles,
    /// then disables operation in the next.
    pub stop_ramp_cycles: u32,
    /// What the drives are and how they are driven: the objects the master checks, writes
    /// and maps ([`crate::profile`]).
    pub profile: DriveProfile,
    /// The drives' quick stop deceleration, motor rpm per second (0x6085 where the profile
    /// writes it: the EPOS2's e-stop and its reaction to a lost master brake on it).
    pub quick_stop_rpm_per_s: u32,
    /// Where each signal comes from ([`crate::sensor_map`]); `None`: the profile's default
    /// map ([`SensorMap::for_profile`]).
    pub sensors: Option<SensorMap>,
    /// Cycles the master listens to the bus before its NMT reset, 0: none. A drive still
    /// producing heartbeats then (not a boot-up) kept the producer time a master configured,
    /// which a power cycle or a reset node sets back to its power-on 0: so it kept power, and
    /// its incremental encoder counters kept counting ([`Master::counters_kept`], what a stored
    /// calibration needs). Give it more than the heartbeat period a previous master configured.
    pub listen_cycles: u32,
}

/// The master's node id by default: 127, the highest CANopen node id. Devices ship with low
/// ids and are numbered up from 1 on a bus (ours: 1–3), so the top of the range stays clear
/// of any drive or sensor added later; several commercial masters use it for the same reason.
pub const DEFAULT_MASTER_NODE: NodeId = match NodeId::new(NodeId::MAX) {
    Ok(node) => node,
    Err(_) => panic!("127 is a node id"),
};

impl Default for MasterConfig {
    /// Heartbeats every 100 ms, lost after 250 ms; a TPDO may miss 2 cycles (the fault is
    /// raised in the third); SDO answers within 100 ms, a request sent at most 4 times (on a
    /// bus losing 5 % of its frames an exchange fails 1 time in 10, all four 1 in 10⁴);
    /// boot within 5 s; statusword every 10th
    /// SYNC (the bus budget of can.md).
    ///
    /// The master's heartbeat: node 127 every 10 ms, the drives' consumer time 50 ms. A drive
    /// whose master died thus stops within 50 ms (plus its poll): at the leg's motor speeds
    /// (up to ~20 rad/s) 50 ms is about one radian, already a lot, and shorter periods buy
    /// little — 10 ms costs 0.65 % of the bus (65 bits each, worst-case stuffing), 5 lost or
    /// late heartbeats in a row are needed for a false stop, and the RT thread that sends them
    /// runs every 1 ms. Stop ramp 200 ms (the leg's motors decelerate from full speed well
    /// within it).
    fn default() -> Self {
        Self {
            heartbeat_ms: 100,
            heartbeat_timeout_cycles: 250,
            tpdo_timeout_cycles: 2,
            sdo_timeout_cycles: 100,
            sdo_retries: 3,
            boot_timeout_cycles: 5000,
            status_every: 10,
            master_node: DEFAULT_MASTER_NODE,
            master_heartbeat_cycles: 10,
            drive_consumer_ms: 50,
            stop_ramp_cycles: 200,
            profile: DriveProfile::Epos2,
            quick_stop_rpm_per_s: DEFAULT_QUICK_STOP_RPM_PER_S,
            sensors: None,
            listen_cycles: 0,
        }
    }
}

/// The drives' quick stop deceleration by default, motor rpm/s: 10 rad/s at the knee joint
/// (the drives' limit; 10 743 motor rpm through its 112.5 gear) stops in about 20 ms, 11 mm of
/// foot travel at full speed. Well within what an EPOS2 70/10 at 9.4 A brakes the rotor with
/// (the deceleration limit is the current limit: the drive brakes no harder than its current
/// allows, and a following error is not raised in quick stop).
pub const DEFAULT_QUICK_STOP_RPM_PER_S: u32 = 500_000;

impl MasterConfig {
    /// The defaults with drives of `profile`.
    pub fn for_profile(profile: DriveProfile) -> Self {
        Self {
            profile,
            ..Self::default()
        }
    }

    /// The sensor map in use: the configured one, or the profile's default.
    pub fn sensor_map(&self) -> SensorMap {
        self.sensors.unwrap_or(SensorMap::for_profile(self.profile))
    }

    /// What the profile needs to build a drive's boot.
    pub fn drive_settings(&self) -> DriveSettings {
        DriveSettings {
            heartbeat_ms: self.heartbeat_ms,
            status_every: self.status_every,
            master_consumer: self.drive_consumer_entry(),
            quick_stop_rpm_per_s: self.quick_stop_rpm_per_s,
        }
    }

    /// The 0x1016:01 entry the master writes on each drive (0: no monitoring, when the master
    /// produces no heartbeat).
    pub fn drive_consumer_entry(&self) -> u32 {
        if self.master_heartbeat_cycles == 0 {
            0
        } else {
            od::heartbeat_consumer_entry(self.master_node.get(), self.drive_consumer_ms)
        }
    }
}

/// What the daemon wants of the drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DriveRequest {
    /// Walk to operation enabled and stay there (the default of a new master).
    #[default]
    Enable,
    /// Stop: ramp the target velocity to zero over `MasterConfig::stop_ramp_cycles`, then
    /// disable operation (controlword 0x07, switched on), and hold there.
    Disable,
    /// E-stop: quick stop (controlword, bit 2 low) in the very cycle it is requested, zero
    /// velocity, and hold there.
    QuickStop,
}

/// A stop ramp in progress: the velocities it started from, and the ramp cycles run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Ramp {
    from: [i32; 2],
    cycles: u32,
}

/// What the master reports about the bus as a whole.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MasterState {
    /// Booting and configuring the nodes, or the drives still on the way to what is
    /// requested (also during a stop ramp).
    Booting,
    /// Every drive in operation enabled with [`DriveRequest::Enable`] requested, every node
    /// sending.
    Operational,
    /// Booted and started, the drives held short of operation enabled because
    /// [`DriveRequest::Disable`] (every drive switched on) or [`DriveRequest::QuickStop`]
    /// (quick stop active or switch on disabled) is requested.
    Standby,
    /// In the safe state after a fault.
    Fault(MasterFault),
}

/// The entries 0x1003 holds at most on the drives we know (the EPOS2's EDS: 5).
pub const HISTORY_ENTRIES: usize = 5;

/// A drive's error history (0x1003), read by the master after a fault the drive itself
/// signalled (an EMCY, its fault state, leaving operation enabled).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ErrorHistory {
    /// The drive.
    pub node: NodeId,
    /// 0x1003:00 as read: how many errors the drive holds (`None` until read).
    pub count: Option<u8>,
    /// 0x1003:01.. as read, newest first (CiA 301: the error code in the low 16 bits, the
    /// manufacturer's detail in the high 16); `len` of them are valid.
    pub entries: [u32; HISTORY_ENTRIES],
    /// How many of `entries` were read.
    pub len: u8,
    /// The read is over: all entries read, or the drive refused or did not answer (`None`
    /// count then means it has no history, or is gone).
    pub done: bool,
}

impl ErrorHistory {
    fn new(node: NodeId) -> Self {
        Self {
            node,
            count: None,
            entries: [0; HISTORY_ENTRIES],
            len: 0,
            done: false,
        }
    }

    /// The next sub-index to read, if any.
    fn next_sub(&self) -> Option<u8> {
        if self.done {
            return None;
        }
        match self.count {
            None => Some(0),
            // Cannot truncate: at most 5.
            Some(c) if self.len < c.min(HISTORY_ENTRIES as u8) => Some(self.len + 1),
            Some(_) => None,
        }
    }

    /// The entries read.
    pub fn read(&self) -> &[u32] {
        &self.entries[..usize::from(self.len).min(HISTORY_ENTRIES)]
    }

    /// Bit of word 0 of [`ErrorHistory::words`]: 0x1003:00 was read (the count in bits 8–15
    /// is the drive's, not a placeholder).
    pub const COUNT_READ: u32 = 1 << 25;

    /// Bit of word 0 of [`ErrorHistory::words`]: the read is over ([`ErrorHistory::done`]).
    pub const DONE: u32 = 1 << 24;

    /// The history as six plain words, for shared memory and files (the daemon's status and
    /// state file): word 0 is the node id (bits 0–7), the count (bits 8–15, 0 until read),
    /// `len` (bits 16–23), [`ErrorHistory::DONE`] and [`ErrorHistory::COUNT_READ`]; words
    /// 1–5 the entries. Word 0 is never 0 (a node id is not), so all zeros mean "no history";
    /// [`ErrorHistory::from_words`] turns them back.
    ///
    /// (The count has a flag of its own rather than a reserved value: a drive that answers
    /// 0x1003:00 with 255 is shown as it answered.)
    pub fn words(&self) -> [u32; 1 + HISTORY_ENTRIES] {
        let mut w = [0; 1 + HISTORY_ENTRIES];
        w[0] = u32::from(self.node.get())
            | u32::from(self.count.unwrap_or(0)) << 8
            | u32::from(self.len) << 16
            | if self.done { Self::DONE } else { 0 }
            | if self.count.is_some() {
                Self::COUNT_READ
            } else {
                0
            };
        w[1..].copy_from_slice(&self.entries);
        w
    }

    /// The history of [`ErrorHistory::words`]; `None` for word 0 without a valid node id (all
    /// zeros: no history). Any other bit pattern is a history: `len` is capped at
    /// [`HISTORY_ENTRIES`], bits 26–31 of word 0 are ignored.
    pub fn from_words(words: [u32; 1 + HISTORY_ENTRIES]) -> Option<ErrorHistory> {
        // Cannot truncate: masked to 8 bits.
        let byte = |shift: u32| (words[0] >> shift & 0xFF) as u8;
        let node = NodeId::new(byte(0)).ok()?;
        let mut entries = [0; HISTORY_ENTRIES];
        entries.copy_from_slice(&words[1..]);
        Some(ErrorHistory {
            node,
            count: (words[0] & Self::COUNT_READ != 0).then(|| byte(8)),
            entries,
            // Cannot truncate: at most 5.
            len: byte(16).min(HISTORY_ENTRIES as u8),
            done: words[0] & Self::DONE != 0,
        })
    }
}

/// 0x1003, the pre-defined error field.
const ERROR_HISTORY: u16 = 0x1003;

/// The master of the hip (node 1), the knee (node 2) and the sensor node of the sensor map
/// (the base encoder, node 3, by default).
#[derive(Debug, Clone)]
pub struct Master {
    config: MasterConfig,
    map: SensorMap,
    nodes: heapless::Vec<NodeSession, 3>,
    readings: Readings,
    reset_sent: bool,
    started: bool,
    sync_sent: bool,
    boot_started_at: u64,
    now: u64,
    fault: Option<MasterFault>,
    counters: Counters,
    target: [i32; 2],
    /// The target velocities sent in the last cycle.
    sent: [i32; 2],
    request: DriveRequest,
    ramp: Option<Ramp>,
    /// The drives reached what was requested since the boot or the last request (the boot or
    /// walk timeout no longer applies).
    arrived: bool,
    /// The cycle of the next own heartbeat.
    heartbeat_next: u64,
    /// The faulted drive's error history, while or once read; and the cycle of the upload
    /// in flight.
    history: Option<(ErrorHistory, Option<u64>)>,
    /// Each drive's heartbeat (not a boot-up) was heard before the NMT reset.
    heard: [bool; 2],
    /// A drive sent a boot-up before the NMT reset (it has just been powered on).
    booted_unasked: bool,
    /// Whether the drives kept power since a master last configured them
    /// ([`Master::counters_kept`]); `None` while listening.
    kept: Option<bool>,
    /// The cycle the listen began (0, or the operator's reset).
    listen_from: u64,
    /// Drives seen booting again while the bus ran, since the master was made (kept across
    /// the operator's resets).
    reboots: u32,
}

impl Master {
    /// A master that boots the bus on its first cycle.
    pub fn new(config: MasterConfig) -> Self {
        let map = config.sensor_map();
        let settings = config.drive_settings();
        let mut nodes = heapless::Vec::new();
        for node in map.nodes() {
            let kind = if node == HIP || node == KNEE {
                NodeKind::Drive
            } else {
                NodeKind::Encoder
            };
            // capacity: the map has at most three nodes
            let _ = nodes.push(NodeSession::new(
                node,
                kind,
                config.profile,
                &settings,
                &map,
            ));
        }
        Self {
            config,
            map,
            nodes,
            readings: Readings::default(),
            reset_sent: false,
            started: false,
            sync_sent: false,
            boot_started_at: 0,
            now: 0,
            fault: None,
            counters: Counters::default(),
            target: [0; 2],
            sent: [0; 2],
            request: DriveRequest::Enable,
            ramp: None,
            arrived: false,
            heartbeat_next: 1,
            history: None,
            heard: [false; 2],
            booted_unasked: false,
            kept: None,
            listen_from: 0,
            reboots: 0,
        }
    }

    /// Drives seen booting again while the bus ran (a power cycle, a reset node), since the
    /// master was made: each restarted its encoder counters from 0.
    pub fn reboots(&self) -> u32 {
        self.reboots
    }

    /// Whether both drives kept power (and so their incremental encoder counters) since a
    /// master last configured them: heard producing heartbeats in the listen before this
    /// boot's NMT reset ([`MasterConfig::listen_cycles`]), no boot-up then, and none since (a
    /// drive that booted again counts from 0 again). `None` while listening; `Some(false)`
    /// without a listen.
    pub fn counters_kept(&self) -> Option<bool> {
        self.kept
    }

    /// The error history (0x1003) of the drive whose own fault holds the master in its safe
    /// state, as far as it has been read (`None` for other faults and without one). Read once
    /// per fault, one entry per cycle, after the fault's safe state went out.
    pub fn error_history(&self) -> Option<&ErrorHistory> {
        self.history.as_ref().map(|(h, _)| h)
    }

    /// The state of the bus.
    pub fn state(&self) -> MasterState {
        if let Some(f) = self.fault {
            MasterState::Fault(f)
        } else if !self.at_goal() {
            MasterState::Booting
        } else if self.request == DriveRequest::Enable {
            MasterState::Operational
        } else {
            MasterState::Standby
        }
    }

    /// Whether every node is where the request wants it (and no stop ramp is running).
    fn at_goal(&self) -> bool {
        self.started
            && self
                .ramp
                .is_none_or(|r| r.cycles >= self.config.stop_ramp_cycles)
            && self.nodes.iter().all(|n| self.node_at_goal(n))
    }

    fn node_at_goal(&self, n: &NodeSession) -> bool {
        reached(self.request, n)
    }

    /// What the daemon wants of the drives. Takes effect in the next `cycle` (the same RT
    /// tick when called before it). Asking for what is already requested changes nothing (a
    /// running stop ramp goes on). A request made in the safe state is kept for after the
    /// reset.
    pub fn request_drives(&mut self, r: DriveRequest) {
        if r == self.request {
            return;
        }
        self.ramp = match (self.request, r) {
            (DriveRequest::Enable, DriveRequest::Disable) => Some(Ramp {
                from: self.sent,
                cycles: 0,
            }),
            _ => None,
        };
        self.request = r;
        self.arrived = false;
        self.boot_started_at = self.now;
    }

    /// What is requested of the drives.
    pub fn drive_request(&self) -> DriveRequest {
        self.request
    }

    /// The fault that holds the master in its safe state, if any.
    pub fn fault(&self) -> Option<MasterFault> {
        self.fault
    }

    /// The counts of untrusted input.
    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// The node sessions (hip, knee, and the sensor node if the map has one).
    pub fn nodes(&self) -> &[NodeSession] {
        &self.nodes
    }

    /// The sensor map the master reads the signals by.
    pub fn sensor_map(&self) -> &SensorMap {
        &self.map
    }

    /// The latest signals, bus values.
    pub fn readings(&self) -> Readings {
        self.readings
    }

    /// The target velocities (drive units) the next cycle sends, hip then knee; ignored
    /// (zero is sent) unless operational.
    pub fn set_target_velocity(&mut self, target: [i32; 2]) {
        self.target = target;
    }

    /// The adapter's bus failed (bus-off, socket error): the safe state.
    pub fn bus_failed(&mut self) {
        self.raise(MasterFault::Bus);
    }

    /// The operator's reset: leaves the safe state, boots the bus again and resets the
    /// drives' faults. The drive request stays (a reset after an e-stop boots the drives to
    /// quick stop, not to operation enabled); the master's heartbeat keeps its period.
    ///
    /// Without a fault it does nothing (a reset never reboots a working bus under a rollout).
    /// A drive that reports fault after the reboot (it may have faulted unheard, e.g. by its
    /// own watchdog while it was cut off) gets exactly one fault reset: a controlword with bit 7
    /// low, then the rising edge. If it is still or again in fault after that, it is a new
    /// [`MasterFault::DriveFault`], not another automatic reset.
    pub fn reset_fault(&mut self) {
        if self.fault.is_none() {
            return;
        }
        let counters = self.counters;
        let now = self.now;
        let request = self.request;
        let heartbeat_next = self.heartbeat_next;
        let reboots = self.reboots;
        *self = Master::new(self.config);
        self.counters = counters;
        self.now = now;
        self.listen_from = now;
        self.reboots = reboots;
        self.request = request;
        self.heartbeat_next = heartbeat_next;
        for n in &mut self.nodes {
            n.fault_reset = n.kind == NodeKind::Drive;
        }
    }

    fn raise(&mut self, f: MasterFault) {
        if matches!(f, MasterFault::NodeRebooted(_)) {
            // its counters start from 0 again
            self.kept = Some(false);
            self.reboots = self.reboots.saturating_add(1);
        }
        if self.fault.is_none() {
            self.fault = Some(f);
            let signalled_by_the_drive = matches!(
                f,
                MasterFault::Emcy { .. }
                    | MasterFault::DriveFault(_)
                    | MasterFault::DriveLeftOperation(_)
            );
            if let Some(node) = f.node()
                && signalled_by_the_drive
                && self.nodes.iter().any(|n| {
                    // a drive that booted after our reset (a fault latched before the boot
                    // holds the bus as it is: nothing is sent until the reset)
                    n.node == node && n.kind == NodeKind::Drive && n.phase >= Phase::Configuring
                })
            {
                self.history = Some((ErrorHistory::new(node), None));
            }
        }
    }

    /// One step of reading the faulted drive's error history: an upload when none is in
    /// flight, giving up on one unanswered for the SDO timeout.
    fn read_history(&mut self, out: &mut impl FnMut(Frame)) {
        let now = self.now;
        let timeout = u64::from(self.config.sdo_timeout_cycles);
        let Some((h, sent)) = &mut self.history else {
            return;
        };
        if let Some(at) = *sent {
            if now.saturating_sub(at) > timeout {
                h.done = true;
                *sent = None;
            }
            return;
        }
        match h.next_sub() {
            Some(sub) => {
                let request = SdoRequest::Upload {
                    object: od::ObjectId::new(ERROR_HISTORY, sub),
                };
                out(request.to_frame(h.node));
                *sent = Some(now);
            }
            None => h.done = true,
        }
    }

    /// An SDO answer from `node` about 0x1003, if the history read waits for it; whether it
    /// was taken.
    fn history_answer(&mut self, node: NodeId, response: &SdoResponse) -> bool {
        let Some((h, sent)) = &mut self.history else {
            return false;
        };
        let object = response.object();
        if h.node != node || object.index != ERROR_HISTORY || sent.is_none() {
            return false;
        }
        let expected = h.next_sub();
        *sent = None;
        match *response {
            SdoResponse::Upload { value, .. } if Some(object.sub) == expected => {
                if object.sub == 0 {
                    // Cannot truncate: 0x1003:00 is an UNSIGNED8.
                    h.count = Some(value.as_u32().min(255) as u8);
                } else if let Some(slot) = h.entries.get_mut(usize::from(object.sub) - 1) {
                    *slot = value.as_u32();
                    h.len = object.sub;
                }
            }
            // refused (a drive without a history) or an answer to something else: done
            _ => h.done = true,
        }
        true
    }

    fn session(&mut self, node: NodeId) -> Option<&mut NodeSession> {
        self.nodes.iter_mut().find(|n| n.node == node)
    }

    /// One received frame.
    pub fn receive(&mut self, frame: &Frame) {
        let Ok(message) = Message::decode(frame) else {
            bump(&mut self.counters.bad_frames);
            return;
        };
        let now = self.now;
        let reset_sent = self.reset_sent;
        match message {
            Message::Heartbeat(Heartbeat { node, state }) => {
                if !reset_sent && (node == HIP || node == KNEE) {
                    // the listen before the reset: a heartbeat is a drive that kept its
                    // configuration, a boot-up one that has just been powered on
                    if state == NmtState::BootUp {
                        self.booted_unasked = true;
                    } else {
                        self.heard[usize::from(node != HIP)] = true;
                    }
                }
                let Some(n) = self.session(node) else {
                    bump(&mut self.counters.unconfigured);
                    return;
                };
                n.last_heartbeat = Some(now);
                if state == NmtState::BootUp {
                    if !reset_sent {
                        // a power-on boot-up from before our NMT reset: the one after it counts
                        return;
                    }
                    n.tracker.reset();
                    match n.phase {
                        Phase::AwaitBootUp => n.phase = Phase::Configuring,
                        Phase::Configuring => {
                            // it reset its communication objects: configure it from the start
                            n.next_step = 0;
                            n.outstanding = None;
                            n.sdo_retries = 0;
                        }
                        _ => self.raise(MasterFault::NodeRebooted(node)),
                    }
                }
            }
            Message::SdoResponse { node, response } => {
                if self.history_answer(node, &response) {
                    return;
                }
                let Some(n) = self.session(node) else {
                    bump(&mut self.counters.unconfigured);
                    return;
                };
                let Some((request, _)) = n.outstanding.take() else {
                    bump(&mut self.counters.unexpected_sdo);
                    return;
                };
                match sdo::check_response(&request, &response) {
                    Ok(read) => {
                        if let (Some(BootStep::Check(check)), Some(value)) =
                            (n.current_step(), read)
                        {
                            if !check.accepts(value.as_u32()) {
                                self.raise(MasterFault::WrongDevice {
                                    node,
                                    object: check.object,
                                    expected: check.expected,
                                    found: value.as_u32(),
                                });
                                return;
                            }
                            // a repeated boot (after a reboot-up) reads again: keep the last
                            if let Some(slot) =
                                n.identity.iter_mut().find(|(o, _)| *o == check.object)
                            {
                                slot.1 = value.as_u32();
                            } else {
                                let _ = n.identity.push((check.object, value.as_u32()));
                            }
                        }
                        n.sdo_retries = 0;
                        n.next_step += 1;
                        if n.next_step >= n.steps.len() {
                            n.phase = Phase::Configured;
                        }
                    }
                    Err(sdo::SdoTransferError::Aborted { .. }) if matches!(n.current_step(), Some(BootStep::Check(c)) if c.mask == 0) =>
                    {
                        // read for the record only: a drive without it boots on
                        n.sdo_retries = 0;
                        n.next_step += 1;
                        if n.next_step >= n.steps.len() {
                            n.phase = Phase::Configured;
                        }
                    }
                    Err(sdo::SdoTransferError::Aborted { object, code }) => {
                        self.raise(MasterFault::SdoAborted { node, object, code });
                    }
                    Err(_) => {
                        // an answer to something else: not ours to trust, ask again
                        n.outstanding = None;
                        bump(&mut self.counters.unexpected_sdo);
                    }
                }
            }
            Message::Tpdo {
                number,
                node,
                payload,
            } => self.tpdo(number, node, payload.as_slice()),
            Message::Emcy { node, emcy } => {
                if self.session(node).is_none() {
                    bump(&mut self.counters.unconfigured);
                    return;
                }
                bump(&mut self.counters.emcy);
                if emcy.error_code != 0 {
                    self.raise(MasterFault::Emcy {
                        node,
                        code: emcy.error_code,
                        register: emcy.error_register,
                        manufacturer: emcy.manufacturer,
                    });
                }
            }
            // our own traffic echoed, or another master's: not for us
            Message::Nmt(_)
            | Message::Sync(_)
            | Message::Rpdo { .. }
            | Message::SdoRequest { .. } => {}
        }
    }

    fn tpdo(&mut self, number: PdoNumber, node: NodeId, bytes: &[u8]) {
        let now = self.now;
        let Some(i) = self.nodes.iter().position(|n| n.node == node) else {
            bump(&mut self.counters.unconfigured);
            return;
        };
        let n = &mut self.nodes[i];
        if n.phase < Phase::Started {
            bump(&mut self.counters.unconfigured);
            return;
        }
        match (n.kind, number) {
            (NodeKind::Drive, PdoNumber::Two) => match DriveStatus::decode(bytes) {
                Ok(s) => match n
                    .tracker
                    .observe(s.statusword)
                    .inspect(|_| n.status_at = now)
                {
                    Ok(State::Fault | State::FaultReactionActive)
                        if !(n.fault_reset
                            && (n.fault_reset_until == 0 || self.now <= n.fault_reset_until)) =>
                    {
                        self.raise(MasterFault::DriveFault(node));
                    }
                    Ok(state) if n.phase == Phase::Ready && state != State::OperationEnabled => {
                        self.raise(MasterFault::DriveLeftOperation(node));
                    }
                    Ok(_) => {}
                    Err(crate::cia402::ObserveError::ImpossibleTransition { .. }) => {
                        bump(&mut self.counters.impossible_jumps);
                    }
                    Err(_) => bump(&mut self.counters.bad_frames),
                },
                Err(_) => bump(&mut self.counters.bad_frames),
            },
            _ => {
                let at = SensorMap::signal_pdo_numbers(node)
                    .iter()
                    .position(|x| *x == number);
                match self.map.decode(node, number, bytes, &mut self.readings) {
                    Ok(true) => {
                        // Cannot truncate: 0 or 1.
                        let bit = 1 << at.unwrap_or(0) as u8;
                        n.tpdo_seen |= bit;
                        n.tpdo_ever |= bit;
                        n.tpdo_started = true;
                    }
                    Ok(false) => bump(&mut self.counters.unconfigured),
                    Err(_) => bump(&mut self.counters.bad_frames),
                }
            }
        }
    }

    /// Checks the timeouts of this cycle (what should have arrived since the last SYNC).
    fn check(&mut self) {
        let now = self.now;
        let boot_started_at = self.boot_started_at;
        let c = self.config;
        let mut found = None;
        for n in &mut self.nodes {
            // counted from its first TPDO after the start (a slow drive's first answer is
            // bounded by the boot timeout)
            if n.sends_cyclic() && self.sync_sent && n.tpdo_started {
                if n.tpdo_seen == n.tpdo_expected {
                    n.tpdo_missing = 0;
                } else {
                    bump(&mut n.tpdo_missing);
                    bump(&mut self.counters.tpdo_missed);
                }
                if n.tpdo_missing > c.tpdo_timeout_cycles {
                    found = found.or(Some(MasterFault::TpdoMissing(n.node)));
                }
            }
            n.tpdo_seen = 0;
            if n.phase >= Phase::Configured {
                let last = n.last_heartbeat.unwrap_or(boot_started_at);
                let silent = now.saturating_sub(last);
                if silent > u64::from(c.heartbeat_timeout_cycles) {
                    found = found.or(Some(MasterFault::HeartbeatLost {
                        node: n.node,
                        silent_ms: u32::try_from(silent).unwrap_or(u32::MAX),
                    }));
                }
            }
            if let Some((request, at)) = n.outstanding
                && now.saturating_sub(at) > u64::from(c.sdo_timeout_cycles)
            {
                if n.sdo_retries < c.sdo_retries {
                    // lost on the way there or back: the transmit below sends it again
                    n.outstanding = None;
                    n.sdo_retries += 1;
                    bump(&mut self.counters.sdo_retries);
                } else {
                    found = found.or(Some(MasterFault::SdoTimeout {
                        node: n.node,
                        object: request.object(),
                    }));
                }
            }
        }
        // a boot (or a walk after a request) that takes too long: the node furthest behind is
        // the one to blame
        if self.at_goal() {
            self.arrived = true;
        }
        if self.reset_sent
            && !self.arrived
            && now.saturating_sub(self.boot_started_at) > u64::from(c.boot_timeout_cycles)
            && let Some(late) = self
                .nodes
                .iter()
                .filter(|n| !self.node_at_goal(n))
                .min_by_key(|n| n.phase)
        {
            found = found.or(Some(MasterFault::BootTimeout(late.node)));
        }
        if let Some(f) = found {
            self.raise(f);
        }
    }

    /// One 1 ms cycle: checks what arrived since the last SYNC, then sends this cycle's
    /// frames through `out` (its own heartbeat when due, configuration SDOs, NMT,
    /// controlwords, RPDOs, the SYNC).
    pub fn cycle(&mut self, out: &mut impl FnMut(Frame)) {
        self.now += 1;
        self.counters.cycles = self.counters.cycles.saturating_add(1);
        self.check();
        let period = u64::from(self.config.master_heartbeat_cycles);
        if period > 0 && self.now >= self.heartbeat_next {
            // the state of the network it runs: pre-operational until its NMT start
            let state = if self.started {
                NmtState::Operational
            } else {
                NmtState::PreOperational
            };
            out(Heartbeat {
                node: self.config.master_node,
                state,
            }
            .to_frame());
            self.heartbeat_next = self.now + period;
        }
        // a fault latched before the first cycle (a bus failure, an EMCY) holds the bus as it
        // is: no NMT reset, no boot, until the operator's reset
        if self.fault.is_some() {
            self.safe_state(out);
            self.read_history(out);
            return;
        }
        if !self.reset_sent {
            // listening first (the drives' heartbeats say whether they kept power)
            if self.now <= self.listen_from + u64::from(self.config.listen_cycles)
                && self.kept.is_none()
            {
                return;
            }
            self.kept
                .get_or_insert(self.heard == [true; 2] && !self.booted_unasked);
            out(Nmt {
                command: NmtCommand::ResetCommunication,
                target: NmtTarget::All,
            }
            .to_frame());
            self.reset_sent = true;
            self.boot_started_at = self.now;
            return;
        }
        let now = self.now;
        for n in &mut self.nodes {
            if n.phase == Phase::Configuring
                && n.outstanding.is_none()
                && let Some(request) = n.next_sdo()
            {
                out(request.to_frame(n.node));
                n.outstanding = Some((request, now));
            }
        }
        if !self.started {
            if self.nodes.iter().all(|n| n.phase == Phase::Configured) {
                out(Nmt {
                    command: NmtCommand::Start,
                    target: NmtTarget::All,
                }
                .to_frame());
                self.started = true;
                for n in &mut self.nodes {
                    n.phase = match n.kind {
                        NodeKind::Drive => Phase::Started,
                        NodeKind::Encoder => Phase::Ready,
                    };
                }
            }
            return;
        }
        let resend_after = 3 * u64::from(self.config.status_every.max(1));
        let request = self.request;
        let ramp_len = self.config.stop_ramp_cycles;
        // this cycle's place on the stop ramp: (the velocities it started from, 1..=ramp_len)
        let ramp = match &mut self.ramp {
            Some(r) if r.cycles < ramp_len => {
                r.cycles += 1;
                Some((r.from, r.cycles))
            }
            _ => None,
        };
        // the target only with every node ready and every signal arrived: never a command
        // on sensors that are not all the robot's
        let all_ready = self
            .nodes
            .iter()
            .all(|n| n.phase == Phase::Ready && n.signals_complete());
        for i in 0..2 {
            let n = &mut self.nodes[i];
            // an enabled drive stays enabled with Enable requested and during the stop ramp;
            // otherwise the master moves it, and it is no longer one that must stay enabled
            let was_ready = n.phase == Phase::Ready;
            let hold = was_ready && (request == DriveRequest::Enable || ramp.is_some());
            let step = if hold {
                None
            } else if was_ready {
                // in operation enabled (it faults otherwise, see `tpdo`): stop it in this cycle
                Some(match request {
                    DriveRequest::QuickStop => Step::Send(Controlword::QUICK_STOP),
                    _ => toward_switched_on(State::OperationEnabled),
                })
            } else {
                match request {
                    DriveRequest::Enable => n.fresh_state().map(toward_operation_enabled),
                    DriveRequest::Disable => n.fresh_state().map(toward_switched_on),
                    // at once, whatever the last statusword said, unless the drive is in
                    // fault (a fault reset may be due)
                    DriveRequest::QuickStop => match n.tracker.state() {
                        Some(State::Fault | State::FaultReactionActive) => {
                            n.fresh_state().map(toward_switched_on)
                        }
                        _ => Some(Step::Send(Controlword::QUICK_STOP)),
                    },
                }
            };
            let wanted = match step {
                _ if hold => Some(Controlword::ENABLE_OPERATION),
                Some(Step::Send(cw)) => Some(cw),
                Some(Step::Enabled) => {
                    n.phase = Phase::Ready;
                    n.fault_reset = false;
                    Some(Controlword::ENABLE_OPERATION)
                }
                Some(Step::Fault) if n.fault_reset && n.fault_reset_until == 0 => {
                    // the operator's reset, once: bit 7 low first, then the rising edge
                    if n.controlword == Some(Controlword::DISABLE_VOLTAGE) {
                        n.fault_reset_until = now + resend_after;
                        Some(Controlword::FAULT_RESET)
                    } else {
                        Some(Controlword::DISABLE_VOLTAGE)
                    }
                }
                Some(Step::Fault) => {
                    if n.fault_reset && now > n.fault_reset_until {
                        // the reset did not clear it: a fault again
                        self.fault = self.fault.or(Some(MasterFault::DriveFault(n.node)));
                    }
                    None
                }
                Some(Step::Wait) | None => None,
            };
            if was_ready && !hold {
                n.phase = Phase::Started;
            }
            // holding an enabled drive enabled (during the ramp too) is where it should be
            let settled = hold || reached(request, n);
            if settled && request != DriveRequest::Enable {
                n.fault_reset = false;
            }
            if let Some(cw) = wanted {
                // on change, and again while the drive has not followed it (a lost frame); an
                // e-stop's quick stop every cycle until a statusword shows the drive stopped (a
                // frame the adapter could not send must not delay it by `resend_after`)
                let stale = now.saturating_sub(n.controlword_at) > resend_after && !settled;
                let estop = cw == Controlword::QUICK_STOP && !settled;
                if n.controlword != Some(cw) || stale {
                    send_controlword(n.node, cw, out);
                    n.controlword = Some(cw);
                    n.controlword_at = now;
                } else if estop {
                    // the same word again: a statusword since its first sending still counts
                    // as the answer to it
                    send_controlword(n.node, cw, out);
                }
            }
            let v = match ramp {
                Some((from, k)) if hold => ramp_velocity(from[i], k, ramp_len),
                _ if hold && request == DriveRequest::Enable && all_ready => self.target[i],
                _ => 0,
            };
            send_velocity(n.node, v, out);
            self.sent[i] = v;
        }
        out(SyncMessage::default().to_frame());
        self.sync_sent = true;
    }

    /// Zero velocity and quick stop to every started drive, and the SYNC that applies it.
    fn safe_state(&mut self, out: &mut impl FnMut(Frame)) {
        if !self.started {
            return;
        }
        // the quick stop every cycle, so that a lost frame cannot leave a drive running
        for n in self.nodes.iter_mut().filter(|n| n.kind == NodeKind::Drive) {
            send_controlword(n.node, Controlword::QUICK_STOP, out);
            n.controlword = Some(Controlword::QUICK_STOP);
            send_velocity(n.node, 0, out);
        }
        out(SyncMessage::default().to_frame());
        self.sync_sent = true;
    }
}

/// Whether a node is where `request` wants it (each of its signal PDOs arrived at least once
/// since the start, and): the sensor node started, a drive in operation
/// enabled (Enable), switched on (Disable), quick stop active or switch on disabled (QuickStop),
/// as of a statusword sent after the master's last controlword.
fn reached(request: DriveRequest, n: &NodeSession) -> bool {
    // every signal of the node has arrived once: until then the sensors are not the robot's
    if !n.signals_complete() {
        return false;
    }
    if n.kind == NodeKind::Encoder || request == DriveRequest::Enable {
        return n.phase == Phase::Ready;
    }
    matches!(
        (request, n.fresh_state()),
        (DriveRequest::Disable, Some(State::SwitchedOn))
            | (
                DriveRequest::QuickStop,
                Some(State::QuickStopActive | State::SwitchOnDisabled)
            )
    )
}

/// Cycle `k` (1..=`len`) of a ramp from `from` to zero over `len` cycles: `from · (len − k) /
/// len`, rounded toward zero (so cycle `len` sends 0).
fn ramp_velocity(from: i32, k: u32, len: u32) -> i32 {
    if len == 0 {
        return 0;
    }
    let left = i64::from(len.saturating_sub(k));
    // Cannot truncate: |from · left / len| ≤ |from|.
    (i64::from(from) * left / i64::from(len)) as i32
}

/// One more of an untrusted count, saturating: a bus can send more bad frames than a `u32`
/// holds (at 1 Mbit/s in about 40 days), and an overflow check must not panic the RT thread.
fn bump(count: &mut u32) {
    *count = count.saturating_add(1);
}

fn send_controlword(node: NodeId, cw: Controlword, out: &mut impl FnMut(Frame)) {
    let id = Cob::Rpdo(PdoNumber::Two, node).id();
    if let Ok(f) = (ControlwordPdo { controlword: cw.0 }).encode().to_frame(id) {
        out(f);
    }
}

fn send_velocity(node: NodeId, v: i32, out: &mut impl FnMut(Frame)) {
    let id = Cob::Rpdo(PdoNumber::One, node).id();
    if let Ok(f) = (TargetVelocity { target_velocity: v })
        .encode()
        .to_frame(id)
    {
        out(f);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The untrusted counts saturate at `u32::MAX` instead of panicking (the dev and test
    /// profiles check overflow): set close, then driven past it.
    #[test]
    fn counters_saturate() {
        let mut m = Master::new(MasterConfig::default());
        m.counters.bad_frames = u32::MAX - 1;
        m.counters.unconfigured = u32::MAX;
        m.counters.cycles = u64::MAX;
        let garbage = Frame::new(0x100, &[1]).expect("a valid frame");
        let stranger = Frame::new(0x189, &[0; 8]).expect("a TPDO of node 9");
        for _ in 0..3 {
            m.receive(&garbage);
            m.receive(&stranger);
        }
        m.cycle(&mut |_| {});
        assert_eq!(m.counters().bad_frames, u32::MAX);
        assert_eq!(m.counters().unconfigured, u32::MAX);
        assert_eq!(m.counters().cycles, u64::MAX);
    }

    #[test]
    fn the_ramp_is_linear_and_ends_at_zero() {
        assert_eq!(ramp_velocity(1000, 1, 4), 750);
        assert_eq!(ramp_velocity(-1000, 3, 4), -250);
        assert_eq!(ramp_velocity(i32::MIN, 1, 2), i32::MIN / 2);
        assert_eq!(ramp_velocity(7, 4, 4), 0);
        assert_eq!(ramp_velocity(7, 9, 4), 0);
        assert_eq!(ramp_velocity(7, 1, 0), 0);
    }
}
