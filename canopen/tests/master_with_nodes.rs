//! The daemon's master against the emulator's nodes on the in-memory bus: boot to operation
//! enabled, velocity commands and positions, every fault the master must catch (with the
//! cycles it takes), the safe state, and the explicit reset.

use canopen::bus::CanBus;
use canopen::cia402::State;
use canopen::cyclic::{BASE_ENCODER, HIP, KNEE};
use canopen::master::{Master, MasterConfig, MasterFault, MasterState};
use canopen::memory_bus::MemoryBus;
use canopen::node::{
    DriveConfig, DriveIo, DriveNode, EncoderConfig, EncoderIo, EncoderNode, InjectedFault, Node,
};
use canopen::units::{ConversionParams, Conversions};
use canopen::{Frame, NodeId};

type Bus = MemoryBus<5, 256>;

/// The master, the two drives, the encoder, and a plant: each motor integrates its target
/// velocity, the joint follows the motor, the base stands still.
struct Rig {
    master: Master,
    drives: [DriveNode; 2],
    encoder: EncoderNode,
    motor_rad: [f64; 2],
    now_us: u64,
}

fn conv() -> Conversions {
    Conversions::new(ConversionParams::EXAMPLE).expect("valid conversions")
}

impl Rig {
    fn new() -> Self {
        Self {
            master: Master::new(MasterConfig::default()),
            drives: [
                DriveNode::new(DriveConfig::new(HIP, conv())),
                DriveNode::new(DriveConfig::new(KNEE, conv())),
            ],
            encoder: EncoderNode::new(EncoderConfig {
                node: BASE_ENCODER,
                conversions: conv(),
            }),
            motor_rad: [0.0; 2],
            now_us: 0,
        }
    }

    fn drive(&mut self, node: NodeId) -> &mut DriveNode {
        let i = usize::from(node != HIP);
        &mut self.drives[i]
    }

    /// One 1 ms cycle on `bus` (endpoint 0 the master, 1–3 the nodes).
    fn cycle(&mut self, bus: &Bus) {
        self.now_us += 1000;
        let mut m = bus.endpoint(0).expect("master endpoint");
        while let Some(f) = m.try_recv().expect("no overrun") {
            self.master.receive(&f);
        }
        self.master
            .cycle(&mut |f: Frame| m.try_send(&f).expect("room on the bus"));
        for (i, d) in self.drives.iter_mut().enumerate() {
            let out = d.output();
            if out.enabled {
                self.motor_rad[i] += out.target_velocity_radps * 1e-3;
            }
            d.set_io(&DriveIo {
                motor_position_rad: self.motor_rad[i],
                joint_position_rad: self.motor_rad[i],
                motor_velocity_radps: out.target_velocity_radps,
                torque_nm: 0.0,
            })
            .expect("in range");
            let mut e = bus.endpoint(i + 1).expect("drive endpoint");
            while let Some(f) = e.try_recv().expect("no overrun") {
                let _ = d.on_frame(&f, self.now_us);
            }
            d.poll(self.now_us, &mut e).expect("room on the bus");
        }
        self.encoder
            .set_io(&EncoderIo { x_m: 0.0, z_m: 0.4 })
            .expect("in range");
        let mut e = bus.endpoint(3).expect("encoder endpoint");
        while let Some(f) = e.try_recv().expect("no overrun") {
            let _ = self.encoder.on_frame(&f, self.now_us);
        }
        self.encoder
            .poll(self.now_us, &mut e)
            .expect("room on the bus");
    }

    /// Cycles until the master is operational; how many it took.
    fn boot(&mut self, bus: &Bus) -> usize {
        for k in 1..=2000 {
            self.cycle(bus);
            if self.master.state() == MasterState::Operational {
                return k;
            }
        }
        panic!("no boot: {:?}", self.master.state());
    }

    /// Cycles until the master faults (at most `limit`); the fault and the cycles.
    fn until_fault(&mut self, bus: &Bus, limit: usize) -> (MasterFault, usize) {
        for k in 1..=limit {
            self.cycle(bus);
            if let Some(f) = self.master.fault() {
                return (f, k);
            }
        }
        panic!("no fault within {limit} cycles: {:?}", self.master.state());
    }
}

#[test]
fn boots_commands_velocities_and_reads_positions() {
    let bus = Bus::new();
    let mut rig = Rig::new();
    let cycles = rig.boot(&bus);
    assert!(cycles < 200, "booted in {cycles} cycles");
    for d in &rig.drives {
        assert_eq!(d.state(), State::OperationEnabled);
    }
    // 2 rad/s on the hip for 100 ms: 0.2 rad, read back through the TPDOs
    let v = conv().velocity_to_drive(2.0).expect("fits");
    rig.master.set_target_velocity([v, 0]);
    for _ in 0..100 {
        rig.cycle(&bus);
    }
    let r = rig.master.readings();
    let hip = r.drives[0].expect("hip positions");
    let rad = conv().motor_counts_to_rad(hip.position_actual);
    assert!((rad - 0.2).abs() < 0.01, "{rad}");
    assert!(r.base.is_some());
    assert_eq!(rig.master.fault(), None);
    assert_eq!(rig.master.counters().impossible_jumps, 0);
}

#[test]
fn garbage_is_counted_and_changes_nothing() {
    let bus = Bus::new();
    let mut rig = Rig::new();
    rig.boot(&bus);
    let before = *rig.master.counters();
    for (id, bytes) in [
        (0x100u16, &[1u8][..]),                       // unknown COB-ID
        (0x181, &[1, 2, 3][..]),                      // hip TPDO1 of the wrong length
        (0x189, &[0; 8][..]),                         // a TPDO of a node nobody configured
        (0x701, &[0x05, 0][..]),                      // a heartbeat of the wrong length
        (0x581, &[0x60, 0, 0x10, 0, 0, 0, 0, 0][..]), // an SDO answer nobody asked for
    ] {
        rig.master
            .receive(&Frame::new(id, bytes).expect("a valid frame"));
    }
    let after = *rig.master.counters();
    assert_eq!(
        after.bad_frames + after.unconfigured + after.unexpected_sdo,
        before.bad_frames + before.unconfigured + before.unexpected_sdo + 5
    );
    rig.cycle(&bus);
    assert_eq!(rig.master.state(), MasterState::Operational);
}

/// Injects `fault` on `node` and checks the master's fault within `cycles` cycles, the safe
/// state on the drives that still listen, and that only the reset leaves it.
fn fault_case(node: NodeId, fault: InjectedFault, expect: fn(MasterFault) -> bool, cycles: usize) {
    let bus = Bus::new();
    let mut rig = Rig::new();
    rig.boot(&bus);
    let now = rig.now_us;
    let v = conv().velocity_to_drive(1.0).expect("fits");
    rig.master.set_target_velocity([v, v]);
    rig.cycle(&bus);
    if node == BASE_ENCODER {
        rig.encoder.inject(fault, now).expect("injected");
    } else {
        rig.drive(node).inject(fault, now).expect("injected");
    }
    let (f, k) = rig.until_fault(&bus, cycles);
    assert!(expect(f), "{f:?}");
    // the safe state: the next cycles command zero velocity and quick stop
    for _ in 0..3 {
        rig.cycle(&bus);
    }
    for (i, d) in rig.drives.iter().enumerate() {
        let silent =
            node != BASE_ENCODER && usize::from(node != HIP) == i && fault == InjectedFault::Silent;
        if !silent {
            assert!(
                !d.output().enabled || d.output().target_velocity_radps == 0.0,
                "drive {i} still moves: {:?}",
                d.output()
            );
            assert_ne!(d.state(), State::OperationEnabled, "drive {i}");
        }
    }
    for _ in 0..500 {
        rig.cycle(&bus);
    }
    assert_eq!(rig.master.fault(), Some(f), "nothing but a reset clears it");
    // the reset: back to operation enabled once the node behaves
    if node == BASE_ENCODER {
        rig.encoder.clear_injections();
    } else {
        rig.drive(node).clear_injections();
    }
    rig.master.reset_fault();
    let back = rig.boot(&bus);
    assert!(back < 500, "{back}");
    eprintln!(
        "{fault:?} on {node}: {f} after {k} cycles; operational again {back} cycles after the reset"
    );
}

#[test]
/// Silenced after cycle c: the TPDO answering SYNC c still arrives; the answers to SYNC c+1,
/// c+2, c+3 are missing, and the third (tpdo_timeout_cycles = 2 tolerated) is the fault, found
/// in cycle c+4 and answered with the safe state in the same cycle.
fn a_silent_drive_is_a_missing_tpdo_on_the_third_missed_cycle() {
    fault_case(
        KNEE,
        InjectedFault::Silent,
        |f| f == MasterFault::TpdoMissing(KNEE),
        4,
    );
}

#[test]
fn a_silent_encoder_is_a_missing_tpdo() {
    fault_case(
        BASE_ENCODER,
        InjectedFault::Silent,
        |f| f == MasterFault::TpdoMissing(BASE_ENCODER),
        4,
    );
}

#[test]
fn an_emergency_message_faults_at_once() {
    fault_case(
        HIP,
        InjectedFault::Emcy { error_code: 0x2310 },
        |f| {
            f == MasterFault::Emcy {
                node: HIP,
                code: 0x2310,
            }
        },
        2,
    );
}

#[test]
fn a_stopped_heartbeat_is_lost_after_its_consumer_time() {
    fault_case(
        KNEE,
        InjectedFault::NoHeartbeat,
        |f| f == MasterFault::HeartbeatLost(KNEE),
        400,
    );
}

#[test]
fn late_tpdos_are_missing_tpdos() {
    fault_case(
        HIP,
        InjectedFault::DelayTpdo { cycles: 5 },
        |f| f == MasterFault::TpdoMissing(HIP),
        4,
    );
}

#[test]
fn a_bus_failure_is_the_safe_state() {
    let bus = Bus::new();
    let mut rig = Rig::new();
    rig.boot(&bus);
    rig.master.bus_failed();
    assert_eq!(rig.master.fault(), Some(MasterFault::Bus));
    rig.cycle(&bus);
    rig.cycle(&bus);
    for d in &rig.drives {
        assert_ne!(d.state(), State::OperationEnabled);
    }
}

#[test]
fn a_drive_that_leaves_operation_enabled_is_not_re_enabled() {
    let bus = Bus::new();
    let mut rig = Rig::new();
    rig.boot(&bus);
    let v = conv().velocity_to_drive(1.0).expect("fits");
    rig.master.set_target_velocity([v, v]);
    // someone else on the bus (a quick-stop input, a second tool) stops the knee
    let mut other = bus.endpoint(4).expect("a fifth endpoint");
    let stop = canopen::cyclic::ControlwordPdo {
        controlword: canopen::cia402::Controlword::QUICK_STOP.0,
    };
    use canopen::cyclic::PdoLayout;
    other
        .try_send(&stop.encode().to_frame(0x302).expect("a valid RPDO2"))
        .expect("sent");
    let (f, k) = rig.until_fault(&bus, 30);
    assert_eq!(f, MasterFault::DriveLeftOperation(KNEE), "after {k} cycles");
    for _ in 0..200 {
        rig.cycle(&bus);
    }
    assert_ne!(
        rig.drives[1].state(),
        State::OperationEnabled,
        "not re-enabled"
    );
    assert_eq!(rig.master.fault(), Some(f));
}

#[test]
fn a_reset_without_a_fault_changes_nothing() {
    let bus = Bus::new();
    let mut rig = Rig::new();
    rig.boot(&bus);
    rig.master.reset_fault();
    for _ in 0..50 {
        rig.cycle(&bus);
        assert_eq!(rig.master.state(), MasterState::Operational);
    }
    for d in &rig.drives {
        assert_eq!(d.state(), State::OperationEnabled);
    }
}
