//! A CAN fault reaches the operator with its cause (issue 21: "a fault from a refused SDO and
//! from an EMCY each show the object / code, and a heartbeat loss the node and the time since
//! its last heartbeat, in `ctl status --json`"): the daemon's CAN backend against the
//! emulator's EPOS2 nodes on the in-memory bus, each fault taken the daemon's way — the
//! backend's code and details latched in the RT thread's shared state, read back as the I/O
//! thread publishes them in the status, and turned into `ctl status`'s report. An EMCY's fault
//! also brings the drive's error history (0x1003, issue 21: "on a fault the drive's 0x1003
//! history"), which the master reads in the cycles after it and the RT thread follows.
//!
//! (`tests/vcan_daemon.rs` checks the same fields through the real processes on SocketCAN, in
//! the QEMU guest of `scripts/vm-can-test`.)

use canopen::bus::CanBus;
use canopen::cyclic::{BASE_ENCODER, HIP, KNEE};
use canopen::master::{MasterConfig, MasterState};
use canopen::memory_bus::{Endpoint, MemoryBus};
use canopen::profile::DriveProfile;
use canopen::units::{ConversionParams, Conversions};
use controller_core::Command;
use emulator::node::{
    DriveConfig, DriveIo, DriveNode, EncoderConfig, EncoderIo, EncoderNode, InjectedFault, Node,
};
use rt_daemon::backend::Backend;
use rt_daemon::can::CanBackend;
use rt_daemon::ctl::report::Report;
use rt_daemon::daemon::rt::Shared;
use shm_schema::{CommandStats, LoopStats, Mode, ModeReason, SCHEMA_VERSION, Status};

type Bus = MemoryBus<4, 256>;
type B<'b> = CanBackend<Endpoint<'b, 4, 256>>;

fn scarleth() -> Conversions {
    Conversions::new(ConversionParams::EPOS2_SCARLETH).expect("valid")
}

/// The robot's EPOS2 drives and its base encoder, motors that integrate their commands.
struct Nodes {
    drives: [DriveNode; 2],
    encoder: EncoderNode,
    motor: [f64; 2],
    now_us: u64,
}

impl Nodes {
    fn new(conv: Conversions) -> Self {
        Self {
            drives: [HIP, KNEE].map(|n| DriveNode::new(DriveConfig::epos2(n, conv))),
            encoder: EncoderNode::new(EncoderConfig {
                node: BASE_ENCODER,
                conversions: conv,
            }),
            motor: [0.0; 2],
            now_us: 0,
        }
    }

    fn cycle(&mut self, bus: &Bus) {
        self.now_us += 1000;
        for (i, d) in self.drives.iter_mut().enumerate() {
            let out = d.output();
            if out.enabled {
                self.motor[i] += out.target_velocity_radps * 1e-3;
            }
            d.set_io(&DriveIo {
                motor_position_rad: self.motor[i],
                joint_position_rad: self.motor[i],
                motor_velocity_radps: out.target_velocity_radps,
                torque_nm: 0.0,
            })
            .expect("in range");
            let mut e = bus.endpoint(i + 1).expect("endpoint");
            while let Some(f) = e.try_recv().expect("no overrun") {
                let _ = d.on_frame(&f, self.now_us);
            }
            d.poll(self.now_us, &mut e).expect("room");
        }
        self.encoder
            .set_io(&EncoderIo { x_m: 0.0, z_m: 0.4 })
            .expect("in range");
        let mut e = bus.endpoint(3).expect("endpoint");
        while let Some(f) = e.try_recv().expect("no overrun") {
            let _ = self.encoder.on_frame(&f, self.now_us);
        }
        self.encoder.poll(self.now_us, &mut e).expect("room");
    }
}

/// RT ticks (read, write, advance, as the loop does) until the backend reports a fault, at
/// most 3000; latches it in `shared` as the RT thread does. Panics without one.
fn run_until_fault<'b>(b: &mut B<'b>, nodes: &mut Nodes, bus: &'b Bus, shared: &Shared) {
    for _ in 0..3000 {
        let r = b.read().map(|_| ());
        if r.is_err() {
            shared.set_backend_fault(b.fault_code(), b.fault_detail());
            shared.follow_backend_fault_history(b);
            return;
        }
        b.write(&Command::SAFE).expect("no fault");
        b.advance().expect("no fault");
        nodes.cycle(bus);
    }
    panic!("no fault in 3000 ticks: {:?}", b.master().state());
}

/// The RT thread's ticks while the fault is held (`Executor::hold`: read, the safe command,
/// advance), following the backend's error history into `shared` each tick as the RT loop
/// does, until the history's read is over; at most 100 ticks. How many it took.
fn hold_until_history_read<'b>(
    b: &mut B<'b>,
    nodes: &mut Nodes,
    bus: &'b Bus,
    shared: &Shared,
) -> usize {
    for tick in 1..=100 {
        b.read().expect("the fault is reported once");
        b.write(&Command::SAFE).expect("held");
        b.advance().expect("held");
        shared.follow_backend_fault_history(b);
        nodes.cycle(bus);
        if shared.backend_fault_history()[0] & canopen::master::ErrorHistory::DONE != 0 {
            return tick;
        }
    }
    panic!(
        "the history was not read in 100 ticks: {:?}",
        b.master().error_history()
    );
}

/// Ticks until the master is operational.
fn boot<'b>(b: &mut B<'b>, nodes: &mut Nodes, bus: &'b Bus) {
    for _ in 0..1000 {
        b.read().expect("no fault during the boot");
        b.write(&Command::SAFE).expect("no fault");
        b.advance().expect("no fault");
        nodes.cycle(bus);
        if b.master().state() == MasterState::Operational {
            return;
        }
    }
    panic!("no boot: {:?}", b.master().state());
}

/// `ctl status --json`'s `backend_fault` for the status the I/O thread publishes from `shared`
/// (the fault fields as io.rs fills them; the rest a faulted daemon's).
fn ctl_json(shared: &Shared) -> serde_json::Value {
    let (backend_fault, backend_fault_detail) = shared.backend_fault();
    let status = Status {
        schema_version: SCHEMA_VERSION,
        mode: Mode::Fault as u32,
        faults: rt_daemon::daemon::daemon_faults::BACKEND,
        realtime_priority: 0,
        heartbeat: 1,
        rollouts: 0,
        rejected: 0,
        current_request_id: 0,
        backend_fault,
        backend_untrusted: 0,
        backend_frames_lost: 0,
        reason: ModeReason::Backend as u32,
        traces_copied: 0,
        uptime_ms: 1000,
        drives_enabled: 0,
        backend_fault_detail,
        backend_fault_history: shared.backend_fault_history(),
        motion: 0,
        motion_arrived: 0,
        joint_rad: [f64::NAN; 2],
        base_m: [f64::NAN; 2],
        motion_target_rad: [f64::NAN; 2],
        calibration: 0,
        calibration_refusal: 0,
        calibration_seq: 0,
        reserved: 0,
        calibrated_unix_ms: 0,
        calibration_offsets_rad: [0.0; 4],
        range_fault_rad: f64::NAN,
        stats: LoopStats::default(),
        commands: CommandStats::default(),
    };
    status.validate().expect("a valid status");
    let r = Report::new("leg0", &status);
    assert!(r.faulted);
    let v: serde_json::Value = serde_json::from_str(&r.json()).expect("JSON");
    // the text output says the same
    let text = v["backend_fault"]["text"]
        .as_str()
        .expect("a text")
        .to_owned();
    assert!(r.text().contains(&text), "{}", r.text());
    v["backend_fault"].clone()
}

/// The drives refuse the CSV profile's mode 9: the SDO's object and abort code.
#[test]
fn a_refused_sdo_shows_its_object_and_abort_code() {
    let bus = Bus::new();
    let mut b = CanBackend::new(
        bus.endpoint(0).expect("endpoint"),
        scarleth(),
        MasterConfig::for_profile(DriveProfile::Cia402Csv),
    );
    let mut nodes = Nodes::new(scarleth());
    let shared = Shared::new(1);
    run_until_fault(&mut b, &mut nodes, &bus, &shared);
    let f = ctl_json(&shared);
    assert_eq!(f["kind"], "SDO aborted", "{f}");
    assert_eq!(f["object"], "0x6060:00", "{f}");
    assert_eq!(f["abort_code"], 0x0609_0030, "{f}");
    assert_eq!(f["abort_text"], "invalid value for parameter", "{f}");
    assert_eq!(
        f["code"].as_u64(),
        Some(5 << 8 | f["node"].as_u64().expect("a node"))
    );
    let text = f["text"].as_str().expect("a text");
    assert!(
        text.contains("SDO to 0x6060:00 refused") && text.contains("0x06090030"),
        "{text}"
    );
    // a refusal is the master's finding, not the drive's: no history is read
    assert!(f.get("error_history").is_none(), "{f}");
    assert_eq!(b.fault_history(), [0; 6]);
}

/// An over-current on the knee: the EMCY's code, register and manufacturer bytes.
#[test]
fn an_emcy_shows_its_code_and_register() {
    let bus = Bus::new();
    let mut b = CanBackend::new(
        bus.endpoint(0).expect("endpoint"),
        scarleth(),
        MasterConfig::default(),
    );
    let mut nodes = Nodes::new(scarleth());
    boot(&mut b, &mut nodes, &bus);
    nodes.drives[1]
        .inject(InjectedFault::Emcy { error_code: 0x2310 }, nodes.now_us)
        .expect("injected");
    let shared = Shared::new(1);
    run_until_fault(&mut b, &mut nodes, &bus, &shared);
    let f = ctl_json(&shared);
    assert_eq!(
        (f["kind"].as_str(), f["node"].as_u64()),
        (Some("emergency message"), Some(2))
    );
    assert_eq!(f["emcy"]["code"], 0x2310, "{f}");
    assert_eq!(f["emcy"]["code_text"], "continuous over-current", "{f}");
    assert_eq!(
        f["emcy"]["register"],
        u64::from(nodes.drives[1].error_register()),
        "{f}"
    );
    assert_eq!(
        f["emcy"]["manufacturer"],
        serde_json::json!([0, 0, 0, 0, 0])
    );
    let text = f["text"].as_str().expect("a text");
    assert!(
        text.contains("node 2: emergency message, error code 0x2310"),
        "{text}"
    );
    // the history is latched with the fault, not read yet (the safe state goes out first)
    assert_eq!(f["error_history"]["node"], 2, "{f}");
    assert_eq!(f["error_history"]["complete"], false, "{f}");

    // the drive keeps the EMCY's code in its 0x1003; the master reads the count and the
    // entry, one SDO a cycle, each answered in the next
    let ticks = hold_until_history_read(&mut b, &mut nodes, &bus, &shared);
    assert!(ticks <= 10, "{ticks} ticks");
    let f = ctl_json(&shared);
    let h = &f["error_history"];
    assert_eq!(
        (
            h["node"].as_u64(),
            h["count"].as_u64(),
            h["complete"].as_bool()
        ),
        (Some(2), Some(1), Some(true)),
        "{f}"
    );
    assert_eq!(
        h["entries"],
        serde_json::json!([
            {"code": 0x2310, "text": "continuous over-current", "detail": 0, "raw": 0x2310}
        ]),
        "{f}"
    );
    // also the journal's line (io.rs logs a complete history's text)
    assert_eq!(
        h["text"],
        "drive node 2 error history (0x1003, 1 of 1): 0x2310 continuous over-current"
    );
    // the fault itself is as it was
    assert_eq!(f["emcy"]["code"], 0x2310, "{f}");
    // nothing more is read, and the history stays with the fault until a reset
    let kept = shared.backend_fault_history();
    for _ in 0..20 {
        b.read().expect("held");
        b.write(&Command::SAFE).expect("held");
        b.advance().expect("held");
        shared.follow_backend_fault_history(&b);
        nodes.cycle(&bus);
    }
    assert_eq!(shared.backend_fault_history(), kept);
    assert_eq!(shared.latched().backend_fault_history, kept);
    // the operator's reset, as the RT thread takes it (the fault's bit latched, as the loop
    // latches it beside the code)
    shared.faults.fetch_or(
        rt_daemon::daemon::daemon_faults::BACKEND,
        std::sync::atomic::Ordering::AcqRel,
    );
    rt_daemon::daemon::rt::apply_commands(rt_daemon::daemon::handoff::CommandFlags::RESET, &shared);
    b.reset();
    shared.follow_backend_fault_history(&b);
    assert_eq!(shared.backend_fault_history(), [0; 6]);
    assert_eq!(b.fault_history(), [0; 6]);
}

/// The hip stops its heartbeat: the node and how long it had been silent.
#[test]
fn a_heartbeat_loss_shows_the_node_and_its_silence() {
    let bus = Bus::new();
    let config = MasterConfig::default();
    let mut b = CanBackend::new(bus.endpoint(0).expect("endpoint"), scarleth(), config);
    let mut nodes = Nodes::new(scarleth());
    boot(&mut b, &mut nodes, &bus);
    nodes.drives[0]
        .inject(InjectedFault::NoHeartbeat, nodes.now_us)
        .expect("injected");
    let shared = Shared::new(1);
    run_until_fault(&mut b, &mut nodes, &bus, &shared);
    let f = ctl_json(&shared);
    assert_eq!(
        (f["kind"].as_str(), f["node"].as_u64()),
        (Some("heartbeat lost"), Some(1))
    );
    // raised in the first cycle past the consumer time
    let silent = f["silent_ms"].as_u64().expect("silent_ms");
    assert_eq!(
        silent,
        u64::from(config.heartbeat_timeout_cycles) + 1,
        "{f}"
    );
    assert_eq!(
        f["text"],
        format!("node 1: heartbeat lost (none for {silent} ms)")
    );
    assert!(f.get("object").is_none() && f.get("emcy").is_none(), "{f}");
    // a silent drive is not asked for its history
    assert!(f.get("error_history").is_none(), "{f}");
}
