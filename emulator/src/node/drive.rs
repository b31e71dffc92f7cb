//! An emulated CiA 402 drive in cyclic synchronous velocity mode: NMT slave, SDO server, PDOs
//! on SYNC, the power state machine, EMCY, and the watchdog that stops the motor when the
//! master goes quiet.
//!
//! The physics stay outside: the caller samples its motor into [`DriveNode::set_io`] before
//! each SYNC is handed over, and drives its motor with [`DriveNode::output`] after it.

use heapless::Vec;

use canopen::bus::CanBus;
use canopen::cia402::{Controlword, DeviceCommand, State, TransitionError};
use canopen::cob::{Cob, NodeId, PdoNumber};
use canopen::cyclic::{KNEE, drive_pdos};
use canopen::emcy::Emcy;
use canopen::frame::Frame;
use canopen::message::DecodeError;
use canopen::nmt::{Heartbeat, Nmt, NmtCommand, NmtState};
use canopen::od::{self, AbortConnection, ObjectId, Value};
use canopen::pdo::{Direction, PdoParameters, Transmission};
use canopen::profile::DriveProfile;
use canopen::sdo::{self, AbortCode, ObjectDictionary};
use canopen::sync::SyncMessage;
use canopen::units::{Conversions, Joint, UnitsError};

use super::comm::Comm;
use super::drive_objects::{DriveObjects, drive_object_bits, epos2_object_bits};
use super::faults::{EMCY_PDO_LENGTH, FaultReason};
use super::objects::CommObjects;
use super::tpdo::TpdoState;
use super::{
    FaultInjection, InjectError, InjectedFault, IoError, MAX_TPDO_DELAY_CYCLES, Node,
    NodeInputError, NodeStats, Received,
};

/// 0x1000 of a CiA 402 servo drive: profile 402 (0x0192), additional information 0x0002.
const DEVICE_TYPE: u32 = 0x0002_0192;
/// 0x1018:02 of the emulated CiA 402 drives.
const PRODUCT_CODE: u32 = 0x0402_0001;
/// 0x1018:01–03 of an EPOS2 70/10 with software 0x2122: maxon's vendor id and the EDS's
/// product and revision numbers.
const EPOS2_IDENTITY: (u32, u32, u32) = (0x0000_00FB, 0x6420_0000, 0x2122_0000);
/// The EPOS2 70/10's current limit as ScarlETH's drives are commissioned, mA: the emulated
/// 0x6078 is the drive torque over the rated torque (the torque at this current), in mA.
const EPOS2_CURRENT_LIMIT_MA: f64 = 9400.0;

/// How an emulated drive is set up.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DriveConfig {
    /// Its node id (hip 1, knee 2).
    pub node: NodeId,
    /// Which joint it drives (its units).
    pub joint: Joint,
    /// Which drive it is: a maxon EPOS2 (its EDS's objects, velocity mode −2 in rpm, no SYNC
    /// watchdog of its own) or a CiA 402 drive in cyclic synchronous velocity.
    pub personality: DriveProfile,
    /// The conversions between SI units and bus values.
    pub conversions: Conversions,
    /// The watchdog: with operation enabled, no SYNC or no target-velocity RPDO for longer
    /// than this is a fault, µs. Default [`DriveConfig::DEFAULT_SYNC_TIMEOUT_US`] (20 ms, 20
    /// cycles); 0 switches it off (then only the heartbeat consumer, 0x1016 with 0x6007,
    /// stops a drive whose master is gone).
    pub sync_timeout_us: u64,
    /// The rated torque that 0x6077 is per mille of, Nm (positive; e.g. the model's maximum
    /// drive torque).
    pub rated_torque_nm: f64,
    /// The power-on TPDO2 (statusword) period in SYNCs, 1..=240 (the master rewrites it).
    pub status_every_n_syncs: u8,
}

impl DriveConfig {
    /// The default watchdog timeout, µs.
    pub const DEFAULT_SYNC_TIMEOUT_US: u64 = 20_000;

    /// A CiA 402 CSV drive with the default timeout, a rated torque of 1 Nm and the
    /// statusword every 10th SYNC at power-on; node 2 drives the knee, any other the hip.
    pub const fn new(node: NodeId, conversions: Conversions) -> DriveConfig {
        DriveConfig {
            node,
            joint: if node.get() == KNEE.get() {
                Joint::Knee
            } else {
                Joint::Hip
            },
            personality: DriveProfile::Cia402Csv,
            conversions,
            sync_timeout_us: Self::DEFAULT_SYNC_TIMEOUT_US,
            rated_torque_nm: 1.0,
            status_every_n_syncs: 10,
        }
    }

    /// An EPOS2: as [`DriveConfig::new`], without a SYNC watchdog (an EPOS2 has none: only
    /// its heartbeat consumer stops it when the master is gone).
    pub const fn epos2(node: NodeId, conversions: Conversions) -> DriveConfig {
        DriveConfig {
            personality: DriveProfile::Epos2,
            sync_timeout_us: 0,
            ..DriveConfig::new(node, conversions)
        }
    }
}

/// What the drive measures, in SI units (motor angle and velocity on the joint side of the
/// gear, as the controller sees them).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DriveIo {
    /// Motor angle, rad (→ 0x6064).
    pub motor_position_rad: f64,
    /// Joint angle from the SEA's output encoder, rad (→ 0x60E4:01).
    pub joint_position_rad: f64,
    /// Motor velocity, rad/s (→ 0x606C).
    pub motor_velocity_radps: f64,
    /// Drive torque, Nm (→ 0x6077, per mille of the rated torque).
    pub torque_nm: f64,
}

/// What the drive does with its motor.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DriveOutput {
    /// The target velocity in force, rad/s (joint side); 0 unless enabled.
    pub target_velocity_radps: f64,
    /// Operation enabled in cyclic synchronous velocity mode: the motor follows the target.
    /// Otherwise it holds still.
    pub enabled: bool,
}

/// What a drive did when a heartbeat it monitors (0x1016) stopped: the 0x6007 reaction.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ConnectionLoss {
    /// The node whose heartbeat stopped (for our drives: the master).
    pub node: u8,
    /// When its last heartbeat arrived, µs (the drive's clock).
    pub last_heartbeat_us: u64,
    /// When the drive found it lost and reacted, µs: the first poll after the consumer time.
    pub at_us: u64,
    /// The reaction, 0x6007 at that moment. It is carried out only with operation enabled
    /// (a drive without torque has nothing to stop); the EMCY 0x8130 goes out in any state.
    pub reaction: AbortConnection,
    /// The CiA 402 state after it.
    pub state: State,
}

/// An emulated CiA 402 drive.
#[derive(Debug, Clone)]
pub struct DriveNode {
    config: DriveConfig,
    comm: Comm,
    objects: DriveObjects,
    power_on: DriveObjects,
    tpdo: TpdoState,
    /// Synchronous RPDO data received since the last SYNC, per RPDO.
    pending: [Option<Vec<u32, 8>>; 4],
    /// The watchdog's last SYNC and target-velocity RPDO (reset when operation is enabled).
    last_sync_us: u64,
    last_rpdo_us: u64,
    fault: Option<FaultReason>,
    connection_loss: Option<ConnectionLoss>,
}

impl DriveNode {
    /// The same drive as one that kept power since a master configured its heartbeat producer
    /// to `heartbeat_ms` and then went away (a daemon restarted on a powered robot): no boot-up
    /// on the bus, heartbeats from the start. (The emulated encoders read absolute angles, as
    /// after a calibration; a real drive's count from where it was at power-on.)
    pub fn kept_power(mut self, heartbeat_ms: u16) -> DriveNode {
        self.comm.forget_boot_up();
        let _ = self.objects.comm.write(
            canopen::od::ObjectId::new(0x1017, 0),
            Value::U16(heartbeat_ms),
        );
        self
    }

    /// A drive that has just powered on: boot-up message queued, pre-operational, switch on
    /// disabled, no mode, the PDOs of `design/can.md` as its defaults.
    pub fn new(config: DriveConfig) -> DriveNode {
        let status_every = config.status_every_n_syncs.clamp(1, 240);
        let comm_objects = match config.personality {
            DriveProfile::Cia402Csv => CommObjects::new(
                config.node,
                DEVICE_TYPE,
                PRODUCT_CODE,
                4,
                &drive_pdos(status_every),
                drive_object_bits,
            ),
            // the EDS's power-on PDOs: RPDO1–4 valid with controlword mappings, TPDO1 the
            // statusword (bit 30 set), TPDO2–4 not valid
            DriveProfile::Epos2 => {
                let (vendor, product, revision) = EPOS2_IDENTITY;
                CommObjects::new(
                    config.node,
                    DEVICE_TYPE,
                    product,
                    4,
                    &epos2_power_on_pdos(),
                    epos2_object_bits,
                )
                .with_identity(vendor, product, revision)
                .with_tpdo_cob_flags(1 << 30)
            }
        };
        // the encoders as commissioned: a quarter of the configured quadrature counts
        let units = config.conversions.params().joints[config.joint.index()];
        // Cannot truncate in practice: encoders have far fewer than 2^32 lines.
        let lines = |counts: f64| libm::round(counts / 4.0) as u32;
        let objects = DriveObjects::new(
            config.personality,
            comm_objects,
            (
                lines(units.motor_counts_per_rev),
                lines(units.joint_counts_per_rev),
            ),
        );
        DriveNode {
            config,
            comm: Comm::new(config.node),
            objects,
            power_on: objects,
            tpdo: TpdoState::default(),
            pending: Default::default(),
            last_sync_us: 0,
            last_rpdo_us: 0,
            fault: None,
            connection_loss: None,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &DriveConfig {
        &self.config
    }

    /// The CiA 402 state.
    pub fn state(&self) -> State {
        self.objects.drive.state()
    }

    /// The statusword (0x6041) it reports.
    pub fn statusword(&self) -> u16 {
        self.objects.statusword()
    }

    /// Modes of operation (0x6060): for the CSV drive 0 until set, 9 for cyclic synchronous
    /// velocity; for the EPOS2 1 at power-on, 0xFE (−2) in velocity mode.
    pub fn mode(&self) -> u8 {
        self.objects.mode
    }

    /// The last fault's reason, until a fault reset or reset node.
    pub fn fault(&self) -> Option<FaultReason> {
        self.fault
    }

    /// The latest reaction to a lost heartbeat since power-on, if there was one.
    pub fn connection_loss(&self) -> Option<ConnectionLoss> {
        self.connection_loss
    }

    /// The error register (0x1001).
    pub fn error_register(&self) -> u8 {
        self.objects.comm.error_register
    }

    /// One of its PDOs' parameters (`None` for RPDOs it does not have).
    pub fn pdo(&self, direction: Direction, number: PdoNumber) -> Option<&PdoParameters> {
        let i = usize::from(number.index());
        match direction {
            Direction::Receive => self.objects.comm.rpdos().get(i),
            Direction::Transmit => self.objects.comm.tpdos().get(i),
        }
    }

    /// Reads an object as an SDO upload would.
    pub fn read_object(&mut self, object: ObjectId) -> Result<Value, AbortCode> {
        self.objects.read(object)
    }

    /// The sensor values for the next TPDOs. All four convert or none is taken.
    pub fn set_io(&mut self, io: &DriveIo) -> Result<(), IoError> {
        let c = &self.config.conversions;
        let j = self.config.joint;
        let position = c.motor_rad_to_counts(j, io.motor_position_rad)?;
        let joint = c.joint_rad_to_counts(j, io.joint_position_rad)?;
        let velocity = c.velocity_to_drive(j, io.motor_velocity_radps)?;
        let scale = match self.config.personality {
            DriveProfile::Cia402Csv => 1000.0,
            DriveProfile::Epos2 => EPOS2_CURRENT_LIMIT_MA,
        };
        let torque = torque_scaled(io.torque_nm, self.config.rated_torque_nm, scale)?;
        let o = &mut self.objects;
        o.position_actual = position;
        o.additional_position_actual = joint;
        o.velocity_actual = velocity;
        o.torque_actual = torque;
        Ok(())
    }

    /// The values at the EPOS2's analog inputs 1 and 2 (0x207C:01/02), mV: what the sensor
    /// map wires to them. A CSV drive has no analog inputs; there they are kept and unseen.
    pub fn set_analog_inputs(&mut self, mv: [i16; 2]) {
        self.objects.analog_inputs = mv;
    }

    /// What the motor does now.
    pub fn output(&self) -> DriveOutput {
        let enabled = self.objects.follows_target();
        let target_velocity_radps = if enabled {
            self.config
                .conversions
                .velocity_from_drive(self.config.joint, self.objects.target_velocity)
        } else {
            0.0
        };
        DriveOutput {
            target_velocity_radps,
            enabled,
        }
    }

    /// The watchdog: an enabled drive without SYNC or target velocity for too long faults.
    fn watch(&mut self, now_us: u64) {
        let timeout = self.config.sync_timeout_us;
        if self.state() != State::OperationEnabled || timeout == 0 {
            return;
        }
        if now_us.saturating_sub(self.last_sync_us) > timeout {
            self.raise(FaultReason::SyncTimeout);
        } else if self.watches_rpdo() && now_us.saturating_sub(self.last_rpdo_us) > timeout {
            self.raise(FaultReason::RpdoTimeout);
        }
    }

    /// Whether a valid RPDO carries the target velocity (else only the SYNC is watched).
    fn watches_rpdo(&self) -> bool {
        self.objects.comm.rpdos().iter().any(maps_target_velocity)
    }

    /// Fault (transitions 13 + 14: the reaction, zero velocity, is immediate), error register,
    /// EMCY.
    fn raise(&mut self, reason: FaultReason) {
        let drive = &mut self.objects.drive;
        drive.fault();
        drive.fault_reaction_done();
        self.objects.target_velocity = 0;
        self.pending = Default::default();
        self.objects.comm.error_register |= reason.register_bits();
        self.objects.record_error(reason.emcy(0).error_code);
        self.fault = Some(reason);
        self.comm
            .queue_emcy(&reason.emcy(self.objects.comm.error_register));
    }

    /// A monitored heartbeat (0x1016) stopped: the reaction of 0x6007 if operation is enabled
    /// (quick stop: transition 11, the motor to zero velocity, quick stop active and there it
    /// stays, 0x605A = 6; disable voltage: transition 9; fault signal: the fault state), and in
    /// every case the EMCY 0x8130 with the node in its first manufacturer byte.
    fn connection_lost(&mut self, node: u8, last_heartbeat_us: u64, now_us: u64) {
        let reason = FaultReason::HeartbeatLost { node };
        let reaction = self.objects.abort_connection;
        let enabled = self.state() == State::OperationEnabled;
        let command = match reaction {
            AbortConnection::QuickStop => Some(DeviceCommand::QuickStop),
            AbortConnection::DisableVoltage => Some(DeviceCommand::DisableVoltage),
            AbortConnection::Fault | AbortConnection::NoAction => None,
        };
        if enabled && reaction == AbortConnection::Fault {
            // raise() sends the EMCY
            self.raise(reason);
        } else {
            if enabled && let Some(command) = command {
                // Cannot fail: both commands have a transition from operation enabled.
                let _ = self.objects.drive.command(command);
                self.objects.target_velocity = 0;
                self.pending = Default::default();
            }
            // reported, not latched: no fault state, nothing for a fault reset to clear
            let register = self.objects.comm.error_register | reason.register_bits();
            self.comm.queue_emcy(&reason.emcy(register));
        }
        self.connection_loss = Some(ConnectionLoss {
            node,
            last_heartbeat_us,
            at_us: now_us,
            reaction,
            state: self.state(),
        });
    }

    /// The conservative reading of the EPOS2 (it has no 0x605A to configure it, and its
    /// firmware specification could not be read): once a quick stop has braked the motor, the
    /// drive leaves quick stop active by itself for switch on disabled, power stage off
    /// (transition 12). The emulated ramp is a step, so that is the next SYNC or poll after
    /// the quick stop.
    fn epos2_quick_stop_done(&mut self) {
        if self.config.personality == DriveProfile::Epos2 && self.state() == State::QuickStopActive
        {
            // Cannot fail: disable voltage has a transition from quick stop active.
            let _ = self.objects.drive.command(DeviceCommand::DisableVoltage);
        }
    }

    /// Runs the state machine on a controlword written since the last look.
    fn process_controlword(&mut self, now_us: u64) -> Result<(), TransitionError> {
        let Some(bits) = self.objects.take_controlword() else {
            return Ok(());
        };
        let before = self.state();
        let result = self.objects.drive.on_controlword(Controlword(bits));
        let after = self.state();
        if after == State::OperationEnabled && before != State::OperationEnabled {
            self.last_sync_us = now_us;
            self.last_rpdo_us = now_us;
        }
        if before == State::OperationEnabled && after != State::OperationEnabled {
            self.objects.target_velocity = 0;
        }
        if before == State::Fault && after != State::Fault {
            // Fault reset: the errors are gone (CiA 301: EMCY "error reset").
            self.fault = None;
            self.objects.comm.error_register = 0;
            self.comm.queue_emcy(&Emcy {
                error_code: 0,
                error_register: 0,
                manufacturer: [0; 5],
            });
        }
        if result.is_err() {
            self.comm.stats.refused_controlwords =
                self.comm.stats.refused_controlwords.saturating_add(1);
        }
        result.map(|_| ())
    }

    fn on_nmt(&mut self, command: NmtCommand) {
        match command {
            NmtCommand::ResetNode => {
                self.objects = self.power_on;
                self.fault = None;
                self.reset_communication_state();
            }
            NmtCommand::ResetCommunication => {
                self.objects.comm.reset_communication();
                self.reset_communication_state();
            }
            NmtCommand::Start | NmtCommand::Stop | NmtCommand::PreOperational => {
                if command == NmtCommand::Start {
                    self.tpdo.clear();
                }
                self.comm.set_nmt(self.comm.nmt().after(command));
            }
        }
    }

    fn reset_communication_state(&mut self) {
        self.pending = Default::default();
        self.tpdo.clear();
        self.comm.boot_up();
    }

    fn on_sync(&mut self, now_us: u64) -> Result<(), NodeInputError> {
        self.last_sync_us = now_us;
        self.comm.stats.syncs = self.comm.stats.syncs.saturating_add(1);
        let index = self.comm.on_sync();
        for (slot, pending) in self.pending.iter_mut().enumerate() {
            let (Some(values), Some(p)) = (pending.take(), self.objects.comm.rpdos().get(slot))
            else {
                continue;
            };
            let entries = *p.mapping();
            for (entry, value) in entries.entries().iter().zip(values) {
                self.objects.write_mapped(entry.object, value);
            }
        }
        let refused = self.process_controlword(now_us);
        self.epos2_quick_stop_done();
        let objects = &self.objects;
        self.tpdo
            .on_sync(&mut self.comm, objects.comm.tpdos(), index, |o| {
                objects.mapped_value(o)
            });
        refused.map_err(NodeInputError::Controlword)
    }

    fn on_rpdo(
        &mut self,
        slot: usize,
        frame: &Frame,
        now_us: u64,
    ) -> Result<Received, NodeInputError> {
        let Some(&p) = self.objects.comm.rpdos().get(slot) else {
            return Ok(Received::NotForMe);
        };
        let number = PdoNumber::ALL[slot];
        if self.comm.nmt() != NmtState::Operational {
            return Ok(Received::Ignored);
        }
        let values = match p.mapping().unpack(frame.payload()) {
            Ok(values) => values,
            Err(error) => {
                self.comm.queue_emcy(&Emcy {
                    error_code: EMCY_PDO_LENGTH,
                    error_register: self.objects.comm.error_register,
                    manufacturer: [0; 5],
                });
                return Err(NodeInputError::Rpdo { number, error });
            }
        };
        if maps_target_velocity(&p) {
            self.last_rpdo_us = now_us;
        }
        match p.transmission() {
            Some(Transmission::Event) | None => {
                for (entry, value) in p.mapping().entries().iter().zip(values) {
                    self.objects.write_mapped(entry.object, value);
                }
                self.process_controlword(now_us)
                    .map_err(NodeInputError::Controlword)?;
            }
            Some(_) => self.pending[slot] = Some(values),
        }
        Ok(Received::Rpdo(number))
    }

    fn on_sdo(&mut self, frame: &Frame, now_us: u64) -> Result<Received, NodeInputError> {
        if self.comm.nmt() == NmtState::Stopped {
            return Ok(Received::Ignored);
        }
        let heartbeat_ms = self.objects.comm.heartbeat_producer_ms();
        if let Some(response) = sdo::serve(&mut self.objects, frame.payload()) {
            self.comm.queue(response.to_frame(self.config.node));
        }
        self.comm.stats.sdo_requests = self.comm.stats.sdo_requests.saturating_add(1);
        if self.objects.comm.heartbeat_producer_ms() != heartbeat_ms {
            self.comm.heartbeat_period_changed();
        }
        self.process_controlword(now_us)
            .map_err(NodeInputError::Controlword)?;
        Ok(Received::Sdo)
    }

    fn handle(&mut self, frame: &Frame, now_us: u64) -> Result<Received, NodeInputError> {
        frame.validate().map_err(DecodeError::Frame)?;
        let node = self.config.node;
        if frame.id == Cob::Nmt.id() {
            let nmt = Nmt::from_frame(frame).map_err(DecodeError::Nmt)?;
            if !nmt.target.addresses(node) {
                return Ok(Received::NotForMe);
            }
            self.on_nmt(nmt.command);
            return Ok(Received::Nmt(nmt.command));
        }
        if frame.id == Cob::Sync.id() {
            SyncMessage::from_frame(frame).map_err(DecodeError::Sync)?;
            // The SYNC consumer runs in pre-operational too (the watchdog sees the master
            // alive); PDOs only in operational.
            match self.comm.nmt() {
                NmtState::Operational => {}
                NmtState::PreOperational => {
                    self.last_sync_us = now_us;
                    return Ok(Received::Ignored);
                }
                NmtState::Stopped | NmtState::BootUp => return Ok(Received::Ignored),
            }
            self.on_sync(now_us)?;
            return Ok(Received::Sync);
        }
        if frame.id == Cob::SdoRx(node).id() {
            return self.on_sdo(frame, now_us);
        }
        let rpdo = self
            .objects
            .comm
            .rpdos()
            .iter()
            .position(|p| p.is_valid() && p.cob_id() == frame.id);
        if let Some(slot) = rpdo {
            return self.on_rpdo(slot, frame, now_us);
        }
        if let Ok(Cob::Heartbeat(other)) = Cob::from_id(frame.id)
            && Comm::monitors(&self.objects.comm, other)
        {
            Heartbeat::from_frame(frame).map_err(DecodeError::Nmt)?;
            self.comm.heartbeat_seen(&self.objects.comm, other, now_us);
            return Ok(Received::Heartbeat(other));
        }
        Ok(Received::NotForMe)
    }
}

/// Whether an RPDO is valid and carries the target velocity.
fn maps_target_velocity(p: &PdoParameters) -> bool {
    p.is_valid()
        && p.mapping().entries().iter().any(|e| {
            e.object == od::TARGET_VELOCITY || e.object == canopen::profile::EPOS2_VELOCITY_SETTING
        })
}

/// The EPOS2's power-on PDOs (EDS): RPDO1 {0x6040}, RPDO2 {0x6040, 0x6060}, RPDO3 {0x6040,
/// 0x607A}, RPDO4 {0x6040, 0x60FF}, all valid and asynchronous; TPDO1 {0x6041}. 0x607A is
/// not emulated, so RPDO3 stands with the controlword alone.
fn epos2_power_on_pdos() -> [canopen::pdo::PdoConfig; 5] {
    use canopen::pdo::{MappedObject, PdoConfig, PdoMapping};
    let map = |objects: &[MappedObject]| PdoMapping::new(objects).unwrap_or(PdoMapping::EMPTY);
    let cw = MappedObject::new(od::CONTROLWORD, 16);
    let pdo = |direction, number, mapping| PdoConfig {
        direction,
        number,
        mapping,
        transmission: Transmission::Event,
    };
    [
        pdo(Direction::Receive, PdoNumber::One, map(&[cw])),
        pdo(
            Direction::Receive,
            PdoNumber::Two,
            map(&[cw, MappedObject::new(od::MODES_OF_OPERATION, 8)]),
        ),
        pdo(Direction::Receive, PdoNumber::Three, map(&[cw])),
        pdo(
            Direction::Receive,
            PdoNumber::Four,
            map(&[cw, MappedObject::new(od::TARGET_VELOCITY, 32)]),
        ),
        pdo(
            Direction::Transmit,
            PdoNumber::One,
            map(&[MappedObject::new(od::STATUSWORD, 16)]),
        ),
    ]
}

/// 0x6077 (CSV: per mille of the rated torque, `scale` 1000) or the EPOS2's 0x6078 (mA at
/// the rated torque's current, `scale` 9400), rounded, saturated to the INTEGER16 range.
///
/// Not in [`canopen::units`] (which has no torque yet): the master does not read torque.
fn torque_scaled(torque_nm: f64, rated_torque_nm: f64, scale: f64) -> Result<i16, UnitsError> {
    let quantity = "torque";
    if !(torque_nm.is_finite() && rated_torque_nm.is_finite() && rated_torque_nm > 0.0) {
        return Err(UnitsError::NotFinite { quantity });
    }
    let permille = libm::round(torque_nm / rated_torque_nm * scale);
    // Cannot truncate: clamped to the i16 range.
    Ok(permille.clamp(f64::from(i16::MIN), f64::from(i16::MAX)) as i16)
}

impl Node for DriveNode {
    fn node_id(&self) -> NodeId {
        self.config.node
    }

    fn nmt_state(&self) -> NmtState {
        self.comm.nmt()
    }

    fn on_frame(&mut self, frame: &Frame, now_us: u64) -> Result<Received, NodeInputError> {
        self.comm.stats.frames_received = self.comm.stats.frames_received.saturating_add(1);
        self.watch(now_us);
        if self.comm.faults.silent {
            return Ok(Received::Ignored);
        }
        let result = self.handle(frame, now_us);
        if result.is_err() {
            self.comm.stats.bad_frames = self.comm.stats.bad_frames.saturating_add(1);
        }
        result
    }

    fn poll<B: CanBus>(&mut self, now_us: u64, bus: &mut B) -> Result<(), B::Error> {
        self.epos2_quick_stop_done();
        self.watch(now_us);
        for (node, last_heartbeat_us) in self.comm.tick(&self.objects.comm, now_us) {
            self.connection_lost(node, last_heartbeat_us, now_us);
        }
        let objects = &self.objects;
        self.tpdo
            .on_poll(&mut self.comm, objects.comm.tpdos(), |o| {
                objects.mapped_value(o)
            });
        self.comm.flush(bus)
    }

    fn inject(&mut self, fault: InjectedFault, _now_us: u64) -> Result<(), InjectError> {
        let faults = &mut self.comm.faults;
        match fault {
            InjectedFault::Silent => faults.silent = true,
            InjectedFault::NoHeartbeat => faults.no_heartbeat = true,
            InjectedFault::DelayTpdo { cycles } => {
                if cycles == 0 || cycles > MAX_TPDO_DELAY_CYCLES {
                    return Err(InjectError::DelayOutOfRange { cycles });
                }
                faults.tpdo_delay_cycles = cycles;
            }
            InjectedFault::Emcy { error_code: 0 } => return Err(InjectError::ErrorResetCode),
            InjectedFault::Emcy { error_code } => {
                self.raise(FaultReason::Injected { error_code });
            }
        }
        Ok(())
    }

    fn clear_injections(&mut self) {
        self.comm.faults = FaultInjection::default();
    }

    fn injections(&self) -> FaultInjection {
        self.comm.faults
    }

    fn stats(&self) -> NodeStats {
        self.comm.stats
    }

    fn has_unsent(&self) -> bool {
        self.comm.has_unsent()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use canopen::cyclic::HIP;
    use canopen::units::ConversionParams;

    fn config() -> DriveConfig {
        let conversions = Conversions::new(ConversionParams::EXAMPLE).expect("valid example");
        DriveConfig::new(HIP, conversions)
    }

    #[test]
    fn torque_is_per_mille_of_rated() {
        assert_eq!(torque_scaled(0.5, 2.0, 1000.0), Ok(250));
        assert_eq!(torque_scaled(-1e9, 1.0, 1000.0), Ok(i16::MIN));
        assert!(torque_scaled(f64::NAN, 1.0, 1000.0).is_err());
    }

    #[test]
    fn io_converts_all_or_nothing() {
        let mut node = DriveNode::new(config());
        let io = DriveIo {
            motor_position_rad: 1.0,
            joint_position_rad: -0.5,
            motor_velocity_radps: 1.0,
            torque_nm: 0.25,
        };
        assert_eq!(node.set_io(&io), Ok(()));
        assert_eq!(
            node.read_object(od::VELOCITY_ACTUAL),
            Ok(Value::U32(65_190))
        );
        assert_eq!(node.read_object(od::TORQUE_ACTUAL), Ok(Value::U16(250)));
        let bad = DriveIo {
            motor_velocity_radps: f64::INFINITY,
            ..io
        };
        assert!(node.set_io(&bad).is_err());
        assert_eq!(
            node.read_object(od::VELOCITY_ACTUAL),
            Ok(Value::U32(65_190))
        );
        assert_eq!(node.output(), DriveOutput::default());
    }
}
