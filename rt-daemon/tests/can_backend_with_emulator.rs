//! The daemon's CAN backend against the emulator, in one process on the in-memory bus (the
//! same code the QEMU tests run over vcan, without the guest's timing): boot and hold, and
//! every injected fault arriving as the right backend fault with the robot's default timeouts.

use canopen::NodeId;
use canopen::cyclic::{BASE_ENCODER, HIP, KNEE};
use canopen::master::MasterConfig;
use canopen::memory_bus::MemoryBus;
use canopen::node::InjectedFault;
use canopen::units::{ConversionParams, Conversions};
use controller_core::Command;
use rt_daemon::backend::Backend;
use rt_daemon::can::CanBackend;
use rt_daemon::emulator::{Emulator, EmulatorConfig, FaultSpec};
use rt_daemon::sim::model::Model;

type Bus = MemoryBus<2, 512>;

/// Runs `cycles` ticks of backend + emulator; the first backend error's fault code.
fn run(
    b: &mut CanBackend<canopen::memory_bus::Endpoint<'_, 2, 512>>,
    emu: &mut Emulator,
    bus: &Bus,
    now_us: &mut u64,
    cycles: usize,
) -> Option<(u32, usize)> {
    let mut e = bus.endpoint(1).expect("emulator endpoint");
    let mut first = None;
    for k in 0..cycles {
        let r = b.read();
        if r.is_err() && first.is_none() {
            first = Some((b.fault_code(), k));
        }
        b.write(&Command::SAFE).expect("write");
        b.advance().expect("advance");
        *now_us += 1000;
        while let Some(f) = canopen::bus::CanBus::try_recv(&mut e).expect("no overrun") {
            emu.on_frame(&f, *now_us).expect("the emulator goes on");
        }
        emu.poll(*now_us, &mut e).expect("room on the bus");
    }
    first
}

fn setup(faults: Vec<FaultSpec>) -> (Emulator, MasterConfig) {
    let mut cfg = EmulatorConfig::new(Model::default_model());
    cfg.faults = faults;
    cfg.fault_after_us = 500_000;
    (
        Emulator::new(cfg).expect("an emulator"),
        MasterConfig::default(),
    )
}

fn conv() -> Conversions {
    Conversions::new(ConversionParams::EXAMPLE).expect("valid")
}

#[test]
fn boots_and_holds_without_faults() {
    let bus = Bus::new();
    let (mut emu, mcfg) = setup(vec![]);
    let mut b = CanBackend::new(bus.endpoint(0).expect("endpoint"), conv(), mcfg);
    let mut now = 0;
    assert_eq!(run(&mut b, &mut emu, &bus, &mut now, 3000), None);
    assert_eq!(b.fault_code(), 0);
    let s = b.read().expect("sensors");
    assert!((s.z_m - 0.4).abs() < 0.05, "{s:?}");
}

fn fault_case(node: NodeId, fault: InjectedFault, kind: u32) {
    let bus = Bus::new();
    let (mut emu, mcfg) = setup(vec![FaultSpec { node, fault }]);
    let mut b = CanBackend::new(bus.endpoint(0).expect("endpoint"), conv(), mcfg);
    let mut now = 0;
    let (code, at) = run(&mut b, &mut emu, &bus, &mut now, 3000).expect("a fault");
    assert_eq!(
        (code >> 8, code & 0xFF),
        (kind, u32::from(node.get())),
        "{fault:?} on {node}: code {code:#06x} after {at} cycles"
    );
}

#[test]
fn a_silent_knee() {
    fault_case(KNEE, InjectedFault::Silent, 4);
}

#[test]
fn a_hip_without_heartbeat() {
    fault_case(HIP, InjectedFault::NoHeartbeat, 1);
}

#[test]
fn an_emergency_of_the_hip() {
    fault_case(HIP, InjectedFault::Emcy { error_code: 0x2310 }, 2);
}

#[test]
fn late_encoder_tpdos() {
    fault_case(BASE_ENCODER, InjectedFault::DelayTpdo { cycles: 50 }, 4);
}

#[test]
fn an_absent_node_never_boots_and_the_master_says_which() {
    let bus = Bus::new();
    let mut cfg = EmulatorConfig::new(Model::default_model());
    cfg.absent = vec![KNEE];
    let mut emu = Emulator::new(cfg).expect("an emulator");
    let mut b = CanBackend::new(
        bus.endpoint(0).expect("endpoint"),
        conv(),
        MasterConfig::default(),
    );
    let mut now = 0;
    let (code, at) = run(&mut b, &mut emu, &bus, &mut now, 6000).expect("a boot timeout");
    assert_eq!((code >> 8, code & 0xFF), (7, 2), "code {code:#06x}");
    assert!(at >= 5000, "after the 5 s boot time: {at}");
}
