//! A master boots two CiA 402 drives on the in-memory bus the way the daemon will on the
//! robot: NMT reset communication, boot-up, SDO configuration (mode 9, PDO mappings,
//! heartbeat), NMT start, controlwords until operation enabled, then velocity commands on SYNC.
//! The drives are built from the crate's pieces the way the emulator's will be.
//!
//! This guards the whole protocol path at once: if a codec, the PDO configuration sequence,
//! the node-side checks or the 402 helpers disagree, the boot stalls or a count is off.

use canopen::bus::CanBus;
use canopen::cia402::toward_operation_enabled;
use canopen::cia402::{Controlword, Drive, ObserveError, State, StateTracker, Step};
use canopen::cyclic::{
    ControlwordPdo, DrivePositions, DriveStatus, HIP, KNEE, PdoLayout, TargetVelocity, drive_pdos,
};
use canopen::memory_bus::MemoryBus;
use canopen::nmt::{Heartbeat, Nmt, NmtCommand, NmtState, NmtTarget};
use canopen::od;
use canopen::pdo::{Direction, PdoConfig, PdoParameters, Transmission};
use canopen::sdo::{self, AbortCode, ObjectDictionary, SdoRequest, SdoTransferError};
use canopen::sync::SyncMessage;
use canopen::{Cob, Frame, Message, NodeId, ObjectId, PdoNumber, Value};

/// The statusword is sent every this many SYNCs.
const STATUS_EVERY: u8 = 10;
const HEARTBEAT_MS: u16 = 100;

// ---------------------------------------------------------------------------------------
// The drive: NMT slave, SDO server, PDOs on SYNC, the 402 state machine.

struct TestDrive {
    node: NodeId,
    nmt: NmtState,
    drive: Drive,
    mode: u8,
    heartbeat_ms: u16,
    /// RPDO1, RPDO2, TPDO1, TPDO2.
    pdos: [PdoParameters; 4],
    /// Synchronous RPDO data received since the last SYNC, applied on the next.
    pending: [Option<heapless::Vec<u32, 8>>; 2],
    target_velocity: i32,
    position: i32,
    syncs: u32,
    refused_controlwords: u32,
}

/// Which objects a drive can map, and with how many bits.
fn drive_object_bits(object: ObjectId) -> Option<u8> {
    match object {
        od::TARGET_VELOCITY | od::POSITION_ACTUAL | od::ADDITIONAL_POSITION_ACTUAL => Some(32),
        od::CONTROLWORD | od::STATUSWORD => Some(16),
        _ => None,
    }
}

impl TestDrive {
    fn new(node: NodeId) -> TestDrive {
        // Power-on defaults unlike ours (the CiA 402 habit: controlword in, statusword out),
        // so that the master's configuration has to rewrite them.
        let default_rx = PdoConfig {
            direction: Direction::Receive,
            number: PdoNumber::One,
            mapping: ControlwordPdo::MAPPING,
            transmission: Transmission::Event,
        };
        let default_tx = PdoConfig {
            direction: Direction::Transmit,
            mapping: DriveStatus::MAPPING,
            ..default_rx
        };
        let pdo = |direction, number| {
            let base = match direction {
                Direction::Receive => default_rx,
                Direction::Transmit => default_tx,
            };
            let config = PdoConfig { number, ..base };
            PdoParameters::new(node, &config, true)
        };
        let mut drive = Drive::new();
        drive.initialised();
        TestDrive {
            node,
            nmt: NmtState::PreOperational,
            drive,
            mode: 0,
            heartbeat_ms: 0,
            pdos: [
                pdo(Direction::Receive, PdoNumber::One),
                pdo(Direction::Receive, PdoNumber::Two),
                pdo(Direction::Transmit, PdoNumber::One),
                pdo(Direction::Transmit, PdoNumber::Two),
            ],
            pending: [None, None],
            target_velocity: 0,
            position: 0,
            syncs: 0,
            refused_controlwords: 0,
        }
    }

    fn pdo_slot(index: u16) -> Option<(usize, bool)> {
        // (slot, is the communication parameter)
        match index {
            0x1400 => Some((0, true)),
            0x1401 => Some((1, true)),
            0x1600 => Some((0, false)),
            0x1601 => Some((1, false)),
            0x1800 => Some((2, true)),
            0x1801 => Some((3, true)),
            0x1A00 => Some((2, false)),
            0x1A01 => Some((3, false)),
            _ => None,
        }
    }

    fn controlword(&mut self, bits: u16) {
        if self.drive.on_controlword(Controlword(bits)).is_err() {
            self.refused_controlwords += 1;
        }
    }

    fn write_mapped(&mut self, object: ObjectId, value: u32) {
        match object {
            od::TARGET_VELOCITY => self.target_velocity = value as i32,
            // Cannot truncate: mapped with 16 bits.
            od::CONTROLWORD => self.controlword(value as u16),
            _ => {}
        }
    }

    fn handle(&mut self, frame: &Frame, out: &mut impl FnMut(Frame)) {
        // The SDO server answers even what it cannot decode (with an abort).
        if Cob::from_id(frame.id) == Ok(Cob::SdoRx(self.node)) {
            if let Some(response) = sdo::serve(self, frame.payload()) {
                out(response.to_frame(self.node));
            }
            return;
        }
        let Ok(message) = Message::decode(frame) else {
            return;
        };
        match message {
            Message::Nmt(Nmt { command, target }) if target.addresses(self.node) => {
                self.nmt = self.nmt.after(command);
                if self.nmt == NmtState::BootUp {
                    if command == NmtCommand::ResetNode {
                        *self = TestDrive::new(self.node);
                    }
                    out(Heartbeat {
                        node: self.node,
                        state: NmtState::BootUp,
                    }
                    .to_frame());
                    self.nmt = NmtState::PreOperational;
                }
            }
            Message::Rpdo { payload, .. } if self.nmt == NmtState::Operational => {
                for slot in 0..2 {
                    let p = self.pdos[slot];
                    if !p.is_valid() || p.cob_id() != frame.id {
                        continue;
                    }
                    let Ok(values) = p.mapping().unpack(payload.as_slice()) else {
                        return;
                    };
                    if p.transmission() == Some(Transmission::Event) {
                        for (entry, value) in p.mapping().entries().iter().zip(values) {
                            self.write_mapped(entry.object, value);
                        }
                    } else {
                        self.pending[slot] = Some(values);
                    }
                }
            }
            Message::Sync(_) if self.nmt == NmtState::Operational => self.on_sync(out),
            _ => {}
        }
    }

    fn on_sync(&mut self, out: &mut impl FnMut(Frame)) {
        for slot in 0..2 {
            if let Some(values) = self.pending[slot].take() {
                let p = self.pdos[slot];
                for (entry, value) in p.mapping().entries().iter().zip(values) {
                    self.write_mapped(entry.object, value);
                }
            }
        }
        if self.drive.state() == State::OperationEnabled {
            self.position = self.position.wrapping_add(self.target_velocity / 1000);
        }
        for slot in 2..4 {
            let p = self.pdos[slot];
            let Some(Transmission::EverySync(n)) = p.transmission() else {
                continue;
            };
            if !p.is_valid() || !self.syncs.is_multiple_of(u32::from(n)) {
                continue;
            }
            let values: heapless::Vec<u32, 8> = p
                .mapping()
                .entries()
                .iter()
                .map(|e| self.read(e.object).map(Value::as_u32).unwrap_or(0))
                .collect();
            let payload = p.mapping().pack(&values).expect("the OD's values fit");
            out(payload.to_frame(p.cob_id()).expect("a valid COB-ID"));
        }
        self.syncs += 1;
    }
}

impl ObjectDictionary for TestDrive {
    fn read(&mut self, object: ObjectId) -> Result<Value, AbortCode> {
        if let Some((slot, communication)) = Self::pdo_slot(object.index) {
            let p = &self.pdos[slot];
            return if communication {
                p.read_communication(object.sub)
            } else {
                p.read_mapping(object.sub)
            };
        }
        match object {
            od::STATUSWORD => Ok(Value::U16(self.drive.statusword())),
            od::MODES_OF_OPERATION | od::MODES_OF_OPERATION_DISPLAY => Ok(Value::U8(self.mode)),
            od::HEARTBEAT_PRODUCER => Ok(Value::U16(self.heartbeat_ms)),
            od::TARGET_VELOCITY => Ok(Value::U32(self.target_velocity as u32)),
            od::POSITION_ACTUAL => Ok(Value::U32(self.position as u32)),
            od::ADDITIONAL_POSITION_ACTUAL => Ok(Value::U32((self.position / 100) as u32)),
            _ if object.index == 0x6060 || object.index == 0x1017 => {
                Err(AbortCode::SUB_INDEX_DOES_NOT_EXIST)
            }
            _ => Err(AbortCode::OBJECT_DOES_NOT_EXIST),
        }
    }

    fn write(&mut self, object: ObjectId, value: Value) -> Result<(), AbortCode> {
        if let Some((slot, communication)) = Self::pdo_slot(object.index) {
            let p = &mut self.pdos[slot];
            return if communication {
                p.write_communication(object.sub, value)
            } else {
                p.write_mapping(object.sub, value, drive_object_bits)
            };
        }
        match (object, value) {
            (od::MODES_OF_OPERATION, Value::U8(od::MODE_CYCLIC_SYNCHRONOUS_VELOCITY)) => {
                self.mode = od::MODE_CYCLIC_SYNCHRONOUS_VELOCITY;
                Ok(())
            }
            (od::MODES_OF_OPERATION, Value::U8(_)) => Err(AbortCode::INVALID_VALUE),
            (od::HEARTBEAT_PRODUCER, Value::U16(ms)) => {
                self.heartbeat_ms = ms;
                Ok(())
            }
            (od::CONTROLWORD, Value::U16(bits)) => {
                self.controlword(bits);
                Ok(())
            }
            (od::MODES_OF_OPERATION | od::HEARTBEAT_PRODUCER | od::CONTROLWORD, _) => {
                Err(AbortCode::LENGTH_MISMATCH)
            }
            (od::STATUSWORD | od::POSITION_ACTUAL | od::ADDITIONAL_POSITION_ACTUAL, _) => {
                Err(AbortCode::READ_ONLY)
            }
            _ => Err(AbortCode::OBJECT_DOES_NOT_EXIST),
        }
    }
}

// ---------------------------------------------------------------------------------------
// The master: one boot sequence per drive, then the cycle.

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    AwaitBootUp,
    Configuring,
    Configured,
    Enabling,
    Enabled,
}

struct DriveSession {
    node: NodeId,
    phase: Phase,
    writes: heapless::Vec<(ObjectId, Value), 80>,
    next_write: usize,
    outstanding: Option<SdoRequest>,
    tracker: StateTracker,
    controlword: Option<Controlword>,
    positions: Option<DrivePositions>,
}

impl DriveSession {
    fn new(node: NodeId) -> DriveSession {
        let mut writes = heapless::Vec::new();
        let mut push = |object, value| writes.push((object, value)).expect("room for the writes");
        push(
            od::MODES_OF_OPERATION,
            Value::U8(od::MODE_CYCLIC_SYNCHRONOUS_VELOCITY),
        );
        push(od::HEARTBEAT_PRODUCER, Value::U16(HEARTBEAT_MS));
        for pdo in drive_pdos(STATUS_EVERY) {
            for (object, value) in pdo.sdo_writes(node) {
                push(object, value);
            }
        }
        DriveSession {
            node,
            phase: Phase::AwaitBootUp,
            writes,
            next_write: 0,
            outstanding: None,
            tracker: StateTracker::new(),
            controlword: None,
            positions: None,
        }
    }
}

#[derive(Default)]
struct Counters {
    bad_frames: u32,
    unconfigured_pdos: u32,
    aborts: heapless::Vec<SdoTransferError, 8>,
    impossible_jumps: u32,
}

struct TestMaster {
    drives: [DriveSession; 2],
    started: bool,
    counters: Counters,
    target_velocity: i32,
}

impl TestMaster {
    fn new() -> TestMaster {
        TestMaster {
            drives: [DriveSession::new(HIP), DriveSession::new(KNEE)],
            started: false,
            counters: Counters::default(),
            target_velocity: 0,
        }
    }

    fn session(&mut self, node: NodeId) -> Option<&mut DriveSession> {
        self.drives.iter_mut().find(|d| d.node == node)
    }

    fn receive(&mut self, frame: &Frame) {
        let message = match Message::decode(frame) {
            Ok(message) => message,
            Err(_) => {
                self.counters.bad_frames += 1;
                return;
            }
        };
        match message {
            Message::Heartbeat(Heartbeat { node, state }) => {
                if let Some(d) = self.session(node) {
                    if state == NmtState::BootUp {
                        d.tracker.reset();
                        if d.phase == Phase::AwaitBootUp {
                            d.phase = Phase::Configuring;
                        }
                    }
                } else {
                    self.counters.bad_frames += 1;
                }
            }
            Message::SdoResponse { node, response } => {
                let Some(d) = self.session(node) else {
                    self.counters.bad_frames += 1;
                    return;
                };
                let Some(request) = d.outstanding.take() else {
                    self.counters.bad_frames += 1;
                    return;
                };
                match sdo::check_response(&request, &response) {
                    Ok(_) => {
                        d.next_write += 1;
                        if d.next_write == d.writes.len() {
                            d.phase = Phase::Configured;
                        }
                    }
                    Err(error) => {
                        let _ = self.counters.aborts.push(error);
                    }
                }
            }
            Message::Tpdo {
                number,
                node,
                payload,
            } => {
                let Some(d) = self.drives.iter_mut().find(|d| d.node == node) else {
                    self.counters.unconfigured_pdos += 1;
                    return;
                };
                match number {
                    PdoNumber::One => match DrivePositions::decode(payload.as_slice()) {
                        Ok(positions) => d.positions = Some(positions),
                        Err(_) => self.counters.bad_frames += 1,
                    },
                    PdoNumber::Two => match DriveStatus::decode(payload.as_slice()) {
                        Ok(status) => match d.tracker.observe(status.statusword) {
                            Ok(_) => {}
                            Err(ObserveError::ImpossibleTransition { .. }) => {
                                self.counters.impossible_jumps += 1;
                            }
                            Err(ObserveError::Statusword(_)) => self.counters.bad_frames += 1,
                        },
                        Err(_) => self.counters.bad_frames += 1,
                    },
                    _ => self.counters.unconfigured_pdos += 1,
                }
            }
            _ => {}
        }
    }

    /// One cycle's output, in the order the daemon sends it: SDO requests while
    /// configuring, NMT start once every drive is configured, then the RPDOs and the SYNC.
    fn cycle(&mut self, out: &mut impl FnMut(Frame)) {
        for d in &mut self.drives {
            if d.phase == Phase::Configuring && d.outstanding.is_none() {
                let (object, value) = d.writes[d.next_write];
                let request = SdoRequest::Download { object, value };
                out(request.to_frame(d.node));
                d.outstanding = Some(request);
            }
        }
        if !self.started && self.drives.iter().all(|d| d.phase == Phase::Configured) {
            out(Nmt {
                command: NmtCommand::Start,
                target: NmtTarget::All,
            }
            .to_frame());
            self.started = true;
            for d in &mut self.drives {
                d.phase = Phase::Enabling;
            }
            return;
        }
        if !self.started {
            return;
        }
        for d in &mut self.drives {
            if let Some(state) = d.tracker.state() {
                let wanted = match toward_operation_enabled(state) {
                    Step::Send(controlword) => Some(controlword),
                    Step::Enabled => {
                        d.phase = Phase::Enabled;
                        None
                    }
                    Step::Wait | Step::Fault => None,
                };
                if let Some(controlword) = wanted
                    && d.controlword != Some(controlword)
                {
                    let pdo = ControlwordPdo {
                        controlword: controlword.0,
                    };
                    let id = Cob::Rpdo(PdoNumber::Two, d.node).id();
                    out(pdo.encode().to_frame(id).expect("valid RPDO"));
                    d.controlword = Some(controlword);
                }
            }
            let velocity = TargetVelocity {
                target_velocity: if d.phase == Phase::Enabled {
                    self.target_velocity
                } else {
                    0
                },
            };
            let id = Cob::Rpdo(PdoNumber::One, d.node).id();
            out(velocity.encode().to_frame(id).expect("valid RPDO"));
        }
        out(SyncMessage::default().to_frame());
    }
}

// ---------------------------------------------------------------------------------------

/// Endpoint 0 the master, 1 and 2 the drives, 3 a source of garbage.
type Bus = MemoryBus<4, 64>;

fn run_cycles(bus: &Bus, master: &mut TestMaster, drives: &mut [TestDrive; 2], cycles: usize) {
    let mut master_end = bus.endpoint(0).expect("endpoint 0");
    for _ in 0..cycles {
        while let Some(frame) = master_end.try_recv().expect("no overrun") {
            master.receive(&frame);
        }
        master.cycle(&mut |frame| master_end.try_send(&frame).expect("sent"));
        for (i, drive) in drives.iter_mut().enumerate() {
            let mut end = bus.endpoint(i + 1).expect("drive endpoint");
            let mut replies: heapless::Vec<Frame, 16> = heapless::Vec::new();
            while let Some(frame) = end.try_recv().expect("no overrun") {
                drive.handle(&frame, &mut |reply| {
                    replies.push(reply).expect("room for replies");
                });
            }
            for reply in &replies {
                end.try_send(reply).expect("sent");
            }
        }
    }
}

fn boot(bus: &Bus) -> (TestMaster, [TestDrive; 2]) {
    let mut master = TestMaster::new();
    let mut drives = [TestDrive::new(HIP), TestDrive::new(KNEE)];
    bus.endpoint(0)
        .expect("endpoint 0")
        .try_send(
            &Nmt {
                command: NmtCommand::ResetCommunication,
                target: NmtTarget::All,
            }
            .to_frame(),
        )
        .expect("sent");
    // Garbage on the bus while booting: an unknown COB-ID, a heartbeat of the wrong length,
    // a TPDO from a node nobody configured. Counted, never trusted.
    let mut garbage = bus.endpoint(3).expect("endpoint 3");
    for (id, bytes) in [
        (0x100, &[1u8][..]),
        (0x701, &[5, 0][..]),
        (0x189, &[0; 8][..]),
    ] {
        garbage
            .try_send(&Frame::new(id, bytes).expect("valid frame"))
            .expect("sent");
    }
    run_cycles(bus, &mut master, &mut drives, 150);
    (master, drives)
}

#[test]
fn master_boots_two_drives_to_operation_enabled() {
    let bus = Bus::new();
    let (mut master, mut drives) = boot(&bus);

    for (session, drive) in master.drives.iter().zip(&drives) {
        assert_eq!(session.phase, Phase::Enabled, "{}", session.node);
        assert_eq!(drive.drive.state(), State::OperationEnabled);
        assert_eq!(drive.nmt, NmtState::Operational);
        assert_eq!(drive.mode, od::MODE_CYCLIC_SYNCHRONOUS_VELOCITY);
        assert_eq!(drive.heartbeat_ms, HEARTBEAT_MS);
        assert_eq!(drive.pdos[0].mapping(), &TargetVelocity::MAPPING);
        assert_eq!(drive.pdos[2].mapping(), &DrivePositions::MAPPING);
        assert_eq!(
            drive.pdos[3].transmission(),
            Some(Transmission::EverySync(STATUS_EVERY))
        );
        assert_eq!(drive.refused_controlwords, 0);
    }
    assert_eq!(master.counters.bad_frames, 2);
    assert_eq!(master.counters.unconfigured_pdos, 1);
    assert!(master.counters.aborts.is_empty());
    assert_eq!(master.counters.impossible_jumps, 0);

    // Velocity commands take effect on the SYNC after they arrive; positions come back.
    master.target_velocity = 5000;
    run_cycles(&bus, &mut master, &mut drives, 10);
    for (session, drive) in master.drives.iter().zip(&drives) {
        assert_eq!(drive.target_velocity, 5000);
        let positions = session.positions.expect("TPDO1 every SYNC");
        assert!(positions.position_actual > 0, "{positions:?}");
        assert_eq!(positions.position_actual, drive.position - 5);
    }
}

/// One SDO exchange between the master's endpoint and the hip.
fn ask(
    bus: &Bus,
    hip: &mut TestDrive,
    request: SdoRequest,
) -> Result<Option<Value>, SdoTransferError> {
    let mut master_end = bus.endpoint(0).expect("endpoint 0");
    let mut drive_end = bus.endpoint(1).expect("endpoint 1");
    while master_end.try_recv().expect("no overrun").is_some() {}
    master_end.try_send(&request.to_frame(HIP)).expect("sent");
    while let Some(frame) = drive_end.try_recv().expect("no overrun") {
        hip.handle(&frame, &mut |reply| {
            drive_end.try_send(&reply).expect("sent")
        });
    }
    let reply = master_end.try_recv().expect("no overrun").expect("a reply");
    let Ok(Message::SdoResponse { node, response }) = Message::decode(&reply) else {
        panic!("not an SDO response: {reply:?}");
    };
    assert_eq!(node, HIP);
    sdo::check_response(&request, &response)
}

#[test]
fn sdo_aborts_and_impossible_jumps_are_reported() {
    let bus = Bus::new();
    let (mut master, mut drives) = boot(&bus);
    let hip = &mut drives[0];
    let aborted = |request: SdoRequest, code| {
        Err(SdoTransferError::Aborted {
            object: request.object(),
            code,
        })
    };

    // Remapping TPDO2 to three 32-bit objects: locked while the PDO is valid, then too long.
    let tpdo2_map = |sub| ObjectId::new(0x1A01, sub);
    let write = |object, value| SdoRequest::Download { object, value };
    let lock = write(tpdo2_map(0), Value::U8(0));
    assert_eq!(ask(&bus, hip, lock), aborted(lock, AbortCode::DEVICE_STATE));
    let disable = write(ObjectId::new(0x1801, 1), Value::U32(0x8000_0282));
    assert_eq!(ask(&bus, hip, disable), Ok(None));
    assert_eq!(ask(&bus, hip, lock), Ok(None));
    for sub in 1..=3 {
        let entry = write(tpdo2_map(sub), Value::U32(0x6064_0020));
        assert_eq!(ask(&bus, hip, entry), Ok(None));
    }
    let unmappable = write(tpdo2_map(4), Value::U32(0x6060_0008));
    assert_eq!(
        ask(&bus, hip, unmappable),
        aborted(unmappable, AbortCode::CANNOT_MAP)
    );
    let three = write(tpdo2_map(0), Value::U8(3));
    assert_eq!(
        ask(&bus, hip, three),
        aborted(three, AbortCode::PDO_TOO_LONG)
    );
    // Missing objects and sub-indices, read-only objects, wrong sizes, segmented transfers.
    let missing = SdoRequest::Upload {
        object: ObjectId::new(0x1A02, 0),
    };
    assert_eq!(
        ask(&bus, hip, missing),
        aborted(missing, AbortCode::OBJECT_DOES_NOT_EXIST)
    );
    let sub = SdoRequest::Upload {
        object: ObjectId::new(0x6060, 3),
    };
    assert_eq!(
        ask(&bus, hip, sub),
        aborted(sub, AbortCode::SUB_INDEX_DOES_NOT_EXIST)
    );
    let read_only = write(od::STATUSWORD, Value::U16(0));
    assert_eq!(
        ask(&bus, hip, read_only),
        aborted(read_only, AbortCode::READ_ONLY)
    );
    let wide = write(od::MODES_OF_OPERATION, Value::U32(9));
    assert_eq!(
        ask(&bus, hip, wide),
        aborted(wide, AbortCode::LENGTH_MISMATCH)
    );
    let read_mode = SdoRequest::Upload {
        object: od::MODES_OF_OPERATION_DISPLAY,
    };
    assert_eq!(ask(&bus, hip, read_mode), Ok(Some(Value::U8(9))));
    let mut segmented = Frame::new(0x601, &[0x21, 0x17, 0x10, 0, 4, 0, 0, 0]).expect("valid");
    let mut master_end = bus.endpoint(0).expect("endpoint 0");
    let mut drive_end = bus.endpoint(1).expect("endpoint 1");
    master_end.try_send(&segmented).expect("sent");
    segmented = drive_end
        .try_recv()
        .expect("no overrun")
        .expect("the request");
    hip.handle(&segmented, &mut |reply| {
        drive_end.try_send(&reply).expect("sent")
    });
    let reply = master_end
        .try_recv()
        .expect("no overrun")
        .expect("an abort");
    assert_eq!(
        canopen::sdo::SdoResponse::from_frame(&reply),
        Ok((
            HIP,
            canopen::sdo::SdoResponse::Abort {
                object: od::HEARTBEAT_PRODUCER,
                code: AbortCode::UNKNOWN_COMMAND
            }
        ))
    );

    // A forged statusword claiming the hip is not ready to switch on after operation
    // enabled is an impossible jump; one matching no state is bad input. Neither is trusted.
    let forged = |statusword: u16| {
        DriveStatus { statusword }
            .encode()
            .to_frame(Cob::Tpdo(PdoNumber::Two, HIP).id())
            .expect("valid frame")
    };
    master.receive(&forged(State::NotReadyToSwitchOn.statusword()));
    assert_eq!(master.counters.impossible_jumps, 1);
    assert_eq!(
        master.drives[0].tracker.state(),
        Some(State::OperationEnabled)
    );
    master.receive(&forged(0x0001));
    assert_eq!(master.counters.bad_frames, 3);

    // A quick stop on RPDO2 takes the hip out of operation; the tracker follows it.
    let quick_stop = ControlwordPdo {
        controlword: Controlword::QUICK_STOP.0,
    }
    .encode()
    .to_frame(Cob::Rpdo(PdoNumber::Two, HIP).id())
    .expect("valid frame");
    hip.handle(&quick_stop, &mut |_| {});
    assert_eq!(hip.drive.state(), State::QuickStopActive);
    master.receive(&forged(hip.drive.statusword()));
    assert_eq!(
        master.drives[0].tracker.state(),
        Some(State::QuickStopActive)
    );
    assert_eq!(master.counters.impossible_jumps, 1);
}
