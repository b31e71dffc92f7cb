//! The CAN emulator: a robot on the bus that isn't there (`design/can.md`). Two CiA 402
//! drives and the CiA 406 base encoder from [`crate::node`] in front of the simulator, so
//! that the daemon's whole hardware path — SocketCAN, CANopen, the RT loop — runs without
//! the robot, and faults can be injected.
//!
//! **The master's SYNC is the clock.** On every SYNC the emulator samples the simulator into
//! the nodes' TPDOs, hands the SYNC to the nodes (which apply the RPDOs received since the
//! last one and queue their TPDOs), then advances the simulator by one 1 ms tick with the
//! drives' target velocities (zero unless in operation enabled). The emulated robot is thus
//! deterministic however slow the machine (inside QEMU TCG wall-clock timing means nothing),
//! and it stands still while no SYNC comes. Wall-clock time only drives the heartbeats, the
//! drives' SYNC watchdog and their heartbeat consumer, which stop the motors when the master
//! goes silent: the process polls its nodes on its own clock whether SYNCs come or not. A
//! drive's reaction to the master's lost heartbeat (0x6007) is reported as
//! [`Event::MasterLost`], with the time since the master's last heartbeat and last frame.
//!
//! [`Emulator`] is pure (frames and times in, frames out through any [`CanBus`]);
//! [`run_on_socketcan`] is the process loop of `leg-emulator`.

mod event;
pub mod fault_spec;
mod runner;
#[cfg(test)]
mod tests;

pub use event::Event;
pub use fault_spec::{FaultSpec, FaultSpecError};
pub use runner::{RunError, run_on_socketcan};

use crate::node::{
    ConnectionLoss, DriveConfig, DriveIo, DriveNode, EncoderConfig, EncoderIo, EncoderNode,
    FaultReason, InjectError, IoError, Node, Received,
};
use canopen::bus::CanBus;
use canopen::cia402::State;
use canopen::cyclic::{BASE_ENCODER, HIP, KNEE};
use canopen::nmt::{NmtCommand, NmtState};
use canopen::profile::DriveProfile;
use canopen::sensor_map::{SensorMap, Signal, SignalSource, drive_of, epos2_analog_input};
use canopen::sync::SyncMessage;
use canopen::units::{BaseAxis, ConversionParams, Conversions, ConversionsError};
use canopen::{Frame, NodeId};
use controller_core::Command;

use rt_daemon::backend::{Backend, SimBackend, SimError, StartPose};
use rt_daemon::sim::model::Model;
use rt_daemon::sim::{SimOptions, Simulator};

/// Where the emulated robot starts: standing at rest, base at 0.4 m, leg vertical.
pub const START_POSE: StartPose = StartPose::Standing {
    height_m: 0.4,
    leg_angle_rad: 0.0,
};

/// How the emulator is set up.
#[derive(Debug, Clone)]
pub struct EmulatorConfig {
    /// The simulated leg.
    pub model: Model,
    /// The payload-compensation force, N (`None`: the model's).
    pub compensation_force_n: Option<f64>,
    /// The drives' SYNC/RPDO watchdog, µs (default 20 ms; 0 = off, so that only the heartbeat
    /// consumer stops a drive whose master is gone).
    pub sync_timeout_us: u64,
    /// Bus units (the master must use the same).
    pub conversions: ConversionParams,
    /// Which drives the hip and knee are (the master's profile must match).
    pub personality: DriveProfile,
    /// Where the sensors are wired (the master's map must match); `None`: the
    /// personality's default map. The emulator wires each motor and joint encoder to its own
    /// drive, the base to the CiA 406 node's channels 1 (x) and 2 (z) or to a drive's analog
    /// inputs; a sensor node no signal names is not on the bus.
    pub sensors: Option<SensorMap>,
    /// The faults to inject.
    pub faults: Vec<FaultSpec>,
    /// When, after both drives first reach operation enabled, µs.
    pub fault_after_us: u64,
    /// Nodes left out (never on the bus: another device or stack plays them).
    pub absent: Vec<NodeId>,
    /// The drives kept power since a master configured their heartbeat producer to this
    /// many ms (no boot-up at start, heartbeats from the start: a daemon restarted on a
    /// powered robot); `None`: just powered on.
    pub kept_power_heartbeat_ms: Option<u16>,
}

impl EmulatorConfig {
    /// The defaults for `model`: its compensation force, CiA 402 CSV drives with a 20 ms
    /// watchdog and the example conversions of [`ConversionParams::EXAMPLE`], no faults.
    pub fn new(model: Model) -> EmulatorConfig {
        EmulatorConfig {
            model,
            compensation_force_n: None,
            sync_timeout_us: DriveConfig::DEFAULT_SYNC_TIMEOUT_US,
            conversions: ConversionParams::EXAMPLE,
            personality: DriveProfile::Cia402Csv,
            sensors: None,
            faults: Vec::new(),
            fault_after_us: 0,
            absent: Vec::new(),
            kept_power_heartbeat_ms: None,
        }
    }

    /// The robot's drives, as `deploy/leg0.toml` has them: EPOS2s without a SYNC watchdog,
    /// the conversions of [`ConversionParams::EPOS2_SCARLETH`].
    pub fn epos2(model: Model) -> EmulatorConfig {
        EmulatorConfig {
            sync_timeout_us: 0,
            conversions: ConversionParams::EPOS2_SCARLETH,
            personality: DriveProfile::Epos2,
            ..EmulatorConfig::new(model)
        }
    }
}

/// Why the emulator cannot start or go on.
#[derive(Debug, thiserror::Error)]
pub enum EmulatorError {
    /// The conversion parameters are invalid.
    #[error("bus unit conversions: {0}")]
    Conversions(#[from] ConversionsError),
    /// The compensation force is not finite.
    #[error("the compensation force must be finite, got {0}")]
    InvalidForce(f64),
    /// The start pose is out of reach, or the simulation diverged.
    #[error("simulator: {0}")]
    Sim(#[from] SimError),
    /// A signal of the sensor map is wired where the emulator has no such sensor.
    #[error(
        "the emulator cannot wire `{}` to {} {}: {why}",
        signal.name(),
        at.node,
        at.object
    )]
    Wiring {
        /// The signal.
        signal: Signal,
        /// Where the map has it.
        at: SignalSource,
        /// What the emulator can do instead.
        why: &'static str,
    },
}

/// A base value beyond an analog input's INTEGER16.
fn analog_range(mv: i32) -> canopen::units::UnitsError {
    canopen::units::UnitsError::OutOfRange {
        quantity: "base position at an analog input (INTEGER16, mV)",
        bus_value: f64::from(mv),
    }
}

/// Where the base signals go in the emulated robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum BaseWire {
    /// The CiA 406 node's channels.
    Encoder,
    /// A drive's analog input (hip 0, knee 1; input 0 or 1).
    Analog { drive: usize, input: usize },
}

/// Checks that the emulator can produce `map`, and where the base signals go.
fn wiring(map: &SensorMap, personality: DriveProfile) -> Result<[BaseWire; 2], EmulatorError> {
    for signal in Signal::ALL {
        let source = map.source(signal);
        let wrong = |why| {
            Err(EmulatorError::Wiring {
                signal,
                at: source,
                why,
            })
        };
        if let Some(joint) = signal.joint() {
            let object = if signal.is_motor() {
                canopen::od::POSITION_ACTUAL
            } else {
                personality.joint_position()
            };
            if source.node != drive_of(joint) || source.object != object {
                return wrong(
                    "each motor encoder is at its drive's 0x6064 and each joint encoder at its \
                     drive's joint encoder object of the profile",
                );
            }
        }
    }
    let mut wires = [BaseWire::Encoder; 2];
    for axis in BaseAxis::ALL {
        let signal = match axis {
            BaseAxis::X => Signal::BaseX,
            BaseAxis::Z => Signal::BaseZ,
        };
        let source = map.source(signal);
        let channel = match axis {
            BaseAxis::X => canopen::od::BASE_X_POSITION,
            BaseAxis::Z => canopen::od::BASE_Z_POSITION,
        };
        wires[axis.index()] = if source.node == HIP || source.node == KNEE {
            let drive = usize::from(source.node == KNEE);
            let input = (1..=2u8).find(|n| epos2_analog_input(*n) == source.object);
            match (input, personality) {
                (Some(n), DriveProfile::Epos2) => BaseWire::Analog {
                    drive,
                    input: usize::from(n - 1),
                },
                _ => {
                    return Err(EmulatorError::Wiring {
                        signal,
                        at: source,
                        why: "a base signal on a drive is at an EPOS2's analog input 0x207C:01/02",
                    });
                }
            }
        } else if source.object == channel {
            BaseWire::Encoder
        } else {
            return Err(EmulatorError::Wiring {
                signal,
                at: source,
                why: "the emulated CiA 406 node has x at 0x6020:01 and z at 0x6020:02",
            });
        };
    }
    Ok(wires)
}

/// What was last reported, to tell changes.
#[derive(Debug, Clone, Copy)]
struct Seen {
    nmt: [NmtState; 3],
    drive: [State; 2],
    fault: [Option<FaultReason>; 2],
    connection_loss: [Option<ConnectionLoss>; 2],
    enabled: bool,
}

/// The emulated robot: nodes and simulator.
#[derive(Debug)]
pub struct Emulator {
    backend: SimBackend,
    drives: [DriveNode; 2],
    encoder: EncoderNode,
    conversions: Conversions,
    base_wires: [BaseWire; 2],
    faults: Vec<FaultSpec>,
    fault_after_us: u64,
    enabled_at_us: Option<u64>,
    injected: bool,
    seen: Seen,
    events: Vec<Event>,
    syncs: u64,
    /// When the last frame arrived from the bus (the master's, when it is the only other
    /// device), µs.
    last_frame_us: Option<u64>,
}

impl Emulator {
    /// Nodes just powered on, the leg standing at rest as
    /// `SimBackend::prepare(START_POSE, F)` leaves it.
    pub fn new(config: EmulatorConfig) -> Result<Emulator, EmulatorError> {
        let force = config
            .compensation_force_n
            .unwrap_or(config.model.compensation_force_n);
        if !force.is_finite() {
            return Err(EmulatorError::InvalidForce(force));
        }
        let conversions = Conversions::new(config.conversions)?;
        let map = config
            .sensors
            .unwrap_or(SensorMap::for_profile(config.personality));
        let base_wires = wiring(&map, config.personality)?;
        let encoder_node = map.sensor_node().unwrap_or(BASE_ENCODER);
        let mut absent = config.absent.clone();
        if map.sensor_node().is_none() && !absent.contains(&BASE_ENCODER) {
            // no signal on a sensor node: the robot has none
            absent.push(BASE_ENCODER);
        }
        let rated_torque_nm = config.model.drive.tau_max_nm;
        let options = SimOptions::for_model(&config.model);
        let mut backend =
            SimBackend::new(Simulator::new(config.model, options, Default::default()));
        backend.prepare(&START_POSE, force)?;
        let drive = |node| {
            let d = DriveNode::new(DriveConfig {
                sync_timeout_us: config.sync_timeout_us,
                rated_torque_nm,
                personality: config.personality,
                ..DriveConfig::new(node, conversions)
            });
            match config.kept_power_heartbeat_ms {
                Some(ms) => d.kept_power(ms),
                None => d,
            }
        };
        let drives = [drive(HIP), drive(KNEE)];
        let encoder = EncoderNode::new(EncoderConfig {
            node: encoder_node,
            conversions,
        });
        let seen = Seen {
            nmt: [
                drives[0].nmt_state(),
                drives[1].nmt_state(),
                encoder.nmt_state(),
            ],
            drive: [drives[0].state(), drives[1].state()],
            fault: [None; 2],
            connection_loss: [None; 2],
            enabled: false,
        };
        let events = [HIP, KNEE, encoder_node]
            .into_iter()
            .filter(|n| !absent.contains(n))
            .map(|node| Event::BootUp { node })
            .collect();
        let mut emulator = Emulator {
            backend,
            drives,
            encoder,
            conversions,
            base_wires,
            faults: config.faults,
            fault_after_us: config.fault_after_us,
            enabled_at_us: None,
            injected: false,
            seen,
            events,
            syncs: 0,
            last_frame_us: None,
        };
        // an absent node is one that is silent from power-on: it never answers, never boots
        for &node in &absent {
            let _ = emulator.inject(
                FaultSpec {
                    node,
                    fault: crate::node::InjectedFault::Silent,
                },
                0,
            );
        }
        Ok(emulator)
    }

    /// The simulator.
    pub fn simulator(&self) -> &Simulator {
        &self.backend.sim
    }

    /// The hip (1) or knee (2) drive.
    pub fn drive(&self, node: NodeId) -> Option<&DriveNode> {
        self.drives.iter().find(|d| d.node_id() == node)
    }

    /// The base encoder.
    pub fn encoder(&self) -> &EncoderNode {
        &self.encoder
    }

    /// Whether some node's frames wait for room on the bus (see [`Node::has_unsent`]).
    pub fn has_unsent(&self) -> bool {
        self.drives.iter().any(Node::has_unsent) || self.encoder.has_unsent()
    }

    /// SYNCs handled, i.e. simulator ticks.
    pub fn syncs(&self) -> u64 {
        self.syncs
    }

    /// The events since the last call.
    pub fn take_events(&mut self) -> Vec<Event> {
        std::mem::take(&mut self.events)
    }

    /// Handles one frame off the bus, received at `now_us`.
    pub fn on_frame(&mut self, frame: &Frame, now_us: u64) -> Result<(), EmulatorError> {
        self.last_frame_us = Some(now_us);
        let sync = SyncMessage::from_frame(frame).is_ok();
        if sync {
            self.sample()?;
        }
        for drive in &mut self.drives {
            let result = drive.on_frame(frame, now_us);
            note(&mut self.events, drive.node_id(), result);
        }
        let result = self.encoder.on_frame(frame, now_us);
        note(&mut self.events, self.encoder.node_id(), result);
        if sync {
            self.advance()?;
        }
        self.after(now_us);
        Ok(())
    }

    /// Lets time pass to `now_us` and sends what the nodes queued.
    pub fn poll<B: CanBus>(&mut self, now_us: u64, bus: &mut B) -> Result<(), B::Error> {
        self.after(now_us);
        let mut result = Ok(());
        for drive in &mut self.drives {
            result = result.and(drive.poll(now_us, bus));
        }
        result = result.and(self.encoder.poll(now_us, bus));
        self.after(now_us);
        result
    }

    /// The simulator's sensors into the nodes' objects.
    fn sample(&mut self) -> Result<(), EmulatorError> {
        let s = self.backend.read()?;
        let torque = self.backend.sim.drive_torque();
        let per_drive = [
            (
                s.motor_rad.hip,
                s.joint_rad.hip,
                s.motor_vel_radps.hip,
                torque.hip,
            ),
            (
                s.motor_rad.knee,
                s.joint_rad.knee,
                s.motor_vel_radps.knee,
                torque.knee,
            ),
        ];
        for (drive, (motor, joint, velocity, torque)) in self.drives.iter_mut().zip(per_drive) {
            let io = DriveIo {
                motor_position_rad: motor,
                joint_position_rad: joint,
                motor_velocity_radps: velocity,
                torque_nm: torque,
            };
            if let Err(error) = drive.set_io(&io) {
                self.events.push(Event::Io {
                    node: drive.node_id(),
                    error,
                });
            }
        }
        let mut analog = [[0i16; 2]; 2];
        for (axis, m) in [(BaseAxis::X, s.x_m), (BaseAxis::Z, s.z_m)] {
            let BaseWire::Analog { drive, input } = self.base_wires[axis.index()] else {
                continue;
            };
            let node = self.drives[drive].node_id();
            match self.conversions.base_m_to_counts(axis, m) {
                Ok(v) => {
                    // Cannot truncate: clamped to the INTEGER16's range.
                    analog[drive][input] = v.clamp(i32::from(i16::MIN), i32::from(i16::MAX)) as i16;
                    if i16::try_from(v).is_err() {
                        // past the INTEGER16 it reads at its end (the 0–5 V input range of
                        // the real drive is not modelled)
                        let error = IoError::from(analog_range(v));
                        self.events.push(Event::Io { node, error });
                    }
                }
                Err(e) => self.events.push(Event::Io {
                    node,
                    error: IoError::from(e),
                }),
            }
        }
        for (drive, mv) in self.drives.iter_mut().zip(analog) {
            drive.set_analog_inputs(mv);
        }
        let base = EncoderIo {
            x_m: s.x_m,
            z_m: s.z_m,
        };
        if let Err(error) = self.encoder.set_io(&base) {
            self.events.push(Event::Io {
                node: self.encoder.node_id(),
                error,
            });
        }
        Ok(())
    }

    /// One 1 ms tick with the drives' target velocities.
    fn advance(&mut self) -> Result<(), EmulatorError> {
        let [hip, knee] = self
            .drives
            .each_ref()
            .map(|d| d.output().target_velocity_radps);
        self.backend.write(&Command::new(hip, knee))?;
        self.backend.advance()?;
        self.syncs += 1;
        Ok(())
    }

    /// Reports changes, and runs the fault schedule.
    fn after(&mut self, now_us: u64) {
        let nmt = [
            self.drives[0].nmt_state(),
            self.drives[1].nmt_state(),
            self.encoder.nmt_state(),
        ];
        let ids = [HIP, KNEE, BASE_ENCODER];
        for ((node, state), seen) in ids.into_iter().zip(nmt).zip(&mut self.seen.nmt) {
            if state != *seen {
                *seen = state;
                self.events.push(Event::Nmt { node, state });
            }
        }
        for (i, drive) in self.drives.iter().enumerate() {
            let node = drive.node_id();
            if drive.fault() != self.seen.fault[i] {
                self.seen.fault[i] = drive.fault();
                if let Some(reason) = drive.fault() {
                    self.events.push(Event::Fault { node, reason });
                }
            }
            if let Some(loss) = drive.connection_loss()
                && self.seen.connection_loss[i] != Some(loss)
            {
                self.seen.connection_loss[i] = Some(loss);
                self.events.push(Event::MasterLost {
                    node,
                    loss,
                    since_last_frame_us: self.last_frame_us.map(|t| loss.at_us.saturating_sub(t)),
                    target_velocity_radps: drive.output().target_velocity_radps,
                });
            }
            if drive.state() != self.seen.drive[i] {
                self.seen.drive[i] = drive.state();
                self.events.push(Event::DriveState {
                    node,
                    state: drive.state(),
                });
            }
        }
        let enabled = self
            .drives
            .iter()
            .all(|d| d.state() == State::OperationEnabled);
        if enabled && !self.seen.enabled && self.enabled_at_us.is_none() {
            self.enabled_at_us = Some(now_us);
            self.events.push(Event::Enabled { at_us: now_us });
        }
        self.seen.enabled = enabled;
        if let Some(at) = self.enabled_at_us
            && !self.injected
            && now_us >= at.saturating_add(self.fault_after_us)
        {
            self.injected = true;
            for spec in self.faults.clone() {
                match self.inject(spec, now_us) {
                    Ok(()) => self.events.push(Event::Injected(spec)),
                    Err(error) => self.events.push(Event::InjectRefused { spec, error }),
                }
            }
        }
    }

    /// Injects one fault now.
    pub fn inject(&mut self, spec: FaultSpec, now_us: u64) -> Result<(), InjectError> {
        if spec.node == BASE_ENCODER {
            return self.encoder.inject(spec.fault, now_us);
        }
        match self.drives.iter_mut().find(|d| d.node_id() == spec.node) {
            Some(drive) => drive.inject(spec.fault, now_us),
            None => Ok(()),
        }
    }
}

/// Reports a refused frame.
fn note(
    events: &mut Vec<Event>,
    node: NodeId,
    result: Result<Received, crate::node::NodeInputError>,
) {
    match result {
        Ok(Received::Nmt(NmtCommand::ResetNode | NmtCommand::ResetCommunication)) => {
            events.push(Event::BootUp { node });
        }
        Ok(_) => {}
        Err(error) => events.push(Event::BadFrame { node, error }),
    }
}
