//! Whether the drives kept power since a master last configured them (what a stored joint
//! calibration needs: the drives' encoder counters are incremental and start from 0 at power-on),
//! against the emulator's EPOS2s on the in-memory bus: drives just powered on produce no
//! heartbeat (0x1017 is 0 at power-on) and the master listening before its NMT reset finds
//! them "not kept"; a second master on the same drives (a daemon restart) hears the heartbeats
//! the first configured and finds them kept; a drive powered off and on between the two is
//! "not kept"; a drive that boots again while the bus runs is "not kept" from then on.

mod common;

use canopen::bus::CanBus;
use canopen::cyclic::{BASE_ENCODER, HIP, KNEE};
use canopen::master::{Master, MasterConfig, MasterState};
use canopen::memory_bus::MemoryBus;
use canopen::units::{ConversionParams, Conversions};
use canopen::{Frame, Message};
use emulator::node::{DriveConfig, DriveNode, EncoderConfig, EncoderNode};

type Bus = MemoryBus<4, 256>;

fn conv() -> Conversions {
    Conversions::new(ConversionParams::EPOS2_SCARLETH).expect("valid conversions")
}

fn epos2(node: canopen::cob::NodeId) -> DriveNode {
    DriveNode::new(DriveConfig::epos2(node, conv()))
}

fn config() -> MasterConfig {
    MasterConfig {
        listen_cycles: 250,
        ..MasterConfig::default()
    }
}

struct Rig {
    master: Master,
    drives: [DriveNode; 2],
    encoder: EncoderNode,
    motor_rad: [f64; 2],
    now_us: u64,
}

impl Rig {
    fn powered_on() -> Self {
        Self {
            master: Master::new(config()),
            drives: [HIP, KNEE].map(epos2),
            encoder: EncoderNode::new(EncoderConfig {
                node: BASE_ENCODER,
                conversions: conv(),
            }),
            motor_rad: [0.0; 2],
            now_us: 0,
        }
    }

    fn cycle(&mut self, bus: &Bus) {
        self.now_us += 1000;
        let mut m = bus.endpoint(0).expect("master endpoint");
        while let Some(f) = m.try_recv().expect("no overrun") {
            self.master.receive(&f);
        }
        self.master.cycle(&mut |f: Frame| {
            m.try_send(&f).expect("room on the bus");
        });
        common::nodes_turn(
            bus,
            &mut self.drives,
            &mut self.encoder,
            &mut self.motor_rad,
            self.now_us,
        );
    }

    /// Cycles until the bus is up (drives at switched on: the master's default request after
    /// `new` is Enable, so operational); the counters' verdict on the way.
    fn boot(&mut self, bus: &Bus) -> Option<bool> {
        for k in 1..=3000 {
            self.cycle(bus);
            if k <= 250 {
                assert_eq!(self.master.counters_kept(), None, "listening at cycle {k}");
            }
            if self.master.state() == MasterState::Operational {
                return self.master.counters_kept();
            }
            assert_eq!(self.master.fault(), None, "cycle {k}");
        }
        panic!("no boot: {:?}", self.master.state());
    }
}

#[test]
fn drives_just_powered_on_are_not_kept_and_a_restarted_master_finds_them_kept() {
    let bus = Bus::new();
    let mut rig = Rig::powered_on();
    assert_eq!(rig.boot(&bus), Some(false), "power-on: no heartbeat yet");
    // the daemon restarts: a new master on the same drives, which produce the heartbeat the
    // first one configured
    rig.master = Master::new(config());
    assert_eq!(rig.boot(&bus), Some(true));
    // the knee's drive is powered off and on while no master runs
    rig.drives[1] = epos2(KNEE);
    rig.master = Master::new(config());
    assert_eq!(rig.boot(&bus), Some(false));
}

#[test]
fn without_a_listen_nothing_is_kept() {
    let bus = Bus::new();
    let mut rig = Rig::powered_on();
    rig.boot(&bus);
    rig.master = Master::new(MasterConfig::default());
    for _ in 0..3000 {
        rig.cycle(&bus);
        if rig.master.state() == MasterState::Operational {
            break;
        }
    }
    assert_eq!(rig.master.counters_kept(), Some(false));
}

#[test]
fn a_drive_that_boots_again_while_the_bus_runs_is_not_kept_from_then_on() {
    let bus = Bus::new();
    let mut rig = Rig::powered_on();
    rig.boot(&bus);
    rig.master = Master::new(config());
    assert_eq!(rig.boot(&bus), Some(true));
    // a boot-up of the hip's drive on the bus, as after its power came back
    let bootup = canopen::nmt::Heartbeat {
        node: HIP,
        state: canopen::nmt::NmtState::BootUp,
    }
    .to_frame();
    assert!(matches!(
        Message::decode(&bootup),
        Ok(Message::Heartbeat(_))
    ));
    assert_eq!(rig.master.reboots(), 0);
    rig.master.receive(&bootup);
    assert_eq!(rig.master.counters_kept(), Some(false));
    assert_eq!(rig.master.reboots(), 1);
    assert!(rig.master.fault().is_some(), "a reboot is a fault");
    // the operator's reset listens again: the rebooted drive's heartbeat is off (its power-on
    // value), so the counters still count as not kept
    rig.drives[0] = epos2(HIP);
    rig.master.reset_fault();
    assert_eq!(rig.boot(&bus), Some(false));
    assert_eq!(rig.master.reboots(), 1, "kept across the reset");
}

#[test]
fn drives_that_kept_power_are_heard_on_the_first_boot() {
    let bus = Bus::new();
    let mut rig = Rig::powered_on();
    rig.drives = [HIP, KNEE].map(|n| epos2(n).kept_power(100));
    assert_eq!(rig.boot(&bus), Some(true));
}
