//! The hardware boundary: what the RT loop needs from the robot, whatever it is. Implemented by
//! the simulator ([`SimBackend`]), the CAN drives ([`crate::can::CanBackend`]) and test doubles.

use crate::sim::Simulator;
use controller_core::{Command, Sensors};

/// Where a rollout starts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StartPose {
    /// Standing at rest, base at `height_m`, foot at `leg_angle_rad` (jumps).
    Standing {
        /// Base height, m.
        height_m: f64,
        /// Leg angle, rad.
        leg_angle_rad: f64,
    },
    /// Hanging at rest with the leg at `leg_length_m`, the foot `drop_m` above the ground
    /// (hopping starts by falling into its first stance).
    Hanging {
        /// Leg length, m.
        leg_length_m: f64,
        /// Foot height above the ground, m.
        drop_m: f64,
    },
}

/// What the daemon wants of the motors' power stages, whatever the backend (for CAN the
/// master's `canopen::master::DriveRequest`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DriveRequest {
    /// Motors enabled, following the commands (the default).
    #[default]
    Enable,
    /// The operator's disable, a start or a reset awaiting enable: ramp to zero velocity, then
    /// disable the motors (power stage on, no torque: the leg is not held). A stop is not
    /// this: it holds the leg, drives enabled.
    Disable,
    /// E-stop: quick stop at once, zero velocity, held.
    QuickStop,
}

/// The robot as the RT loop sees it, one 1 ms tick at a time: read → (controller) → write →
/// advance.
pub trait Backend {
    /// The backend's error.
    /// Why a call failed. The loop does not tell errors apart: any error of `read`, `write`
    /// or `advance` aborts the rollout and latches the backend fault ([`Backend::fault_code`]
    /// says which, for the status), and an error of `prepare` refuses the rollout's start.
    type Error: std::error::Error;
    /// Whether this is a simulation (faults then end the rollout, not the daemon's service).
    const SIMULATED: bool;
    /// A copy of the backend's whole state, where it can have one (a simulation).
    type Snapshot: Copy;
    /// The state now, if the backend can be put back into it (`None` for hardware).
    fn snapshot(&self) -> Option<Self::Snapshot>;
    /// Puts the backend back into a snapshot's state.
    fn restore(&mut self, snapshot: &Self::Snapshot);
    /// Gets the robot into `pose` before a rollout, with the payload-compensation force
    /// `compensation_force_n`. The simulator resets its state; hardware leaves the motion to
    /// the daemon's start-pose gate (`daemon::motion`) and only checks it can.
    fn prepare(&mut self, pose: &StartPose, compensation_force_n: f64) -> Result<(), Self::Error>;
    /// This tick's sensor readings.
    fn read(&mut self) -> Result<Sensors, Self::Error>;
    /// This tick's motor-velocity command.
    fn write(&mut self, cmd: &Command) -> Result<(), Self::Error>;
    /// Lets one tick pass (the simulator integrates it; hardware waits for it).
    fn advance(&mut self) -> Result<(), Self::Error>;
    /// The operator's reset command: leave the backend's own safe state (the CAN master's
    /// fault), if it has one.
    fn reset(&mut self) {}
    /// A rollout's sensor-noise seed (the request's `noise_seed`): a simulation draws its
    /// noise from it from now on; hardware has its own noise and ignores it.
    fn reseed_noise(&mut self, _seed: u32) {}
    /// The backend's latched fault as a number for the status (0: none; for CAN the
    /// `MasterFault` code, kind in bits 8–15 and node in 0–7).
    fn fault_code(&self) -> u32 {
        0
    }
    /// The details of [`Backend::fault_code`], three words (zeros when none; for CAN
    /// `MasterFault::detail`: the SDO's object and abort code, the EMCY's code, register and
    /// bytes, a heartbeat's silence, …, which `MasterFault::from_parts` turns back into the
    /// fault with the code).
    fn fault_detail(&self) -> [u32; 3] {
        [0; 3]
    }
    /// What the faulted device itself reports about [`Backend::fault_code`], six words (zeros
    /// when none; for CAN canopen's `ErrorHistory::words`: the faulted drive's error history
    /// 0x1003, which the master reads over the cycles after a fault the drive signalled, so it
    /// grows while the fault is held). Word 0 is never 0 when there is one.
    fn fault_history(&self) -> [u32; 6] {
        [0; 6]
    }
    /// What the hip's and knee's drives said they are at their last boot, four words each
    /// (vendor id, product code, revision, firmware version; 0 where not read; zeros for a
    /// backend without devices). For the journal: a drive swapped for another firmware shows.
    fn identity(&self) -> [u32; 8] {
        [0; 8]
    }
    /// Input the backend counted and did not trust since start (saturating).
    fn untrusted_input(&self) -> u32 {
        0
    }
    /// Frames the backend lost since start: frames not sent because the transmit queue was
    /// full, plus receive overruns (each counts once), saturating; CAN only.
    fn frames_lost(&self) -> u32 {
        0
    }
    /// What the daemon wants of the motors from the next tick on (the CAN master's stop,
    /// e-stop and enable); the simulator has no power stages and ignores it.
    fn request_drives(&mut self, request: DriveRequest) {
        let _ = request;
    }
    /// Whether the motors are enabled and follow the commands (CAN: every drive in operation
    /// enabled with Enable requested); always for the simulator.
    fn drives_enabled(&self) -> bool {
        true
    }
    /// Whether the position counters kept counting since a stored calibration could have been
    /// taken (CAN: both drives kept power since a master configured them, heard before the
    /// boot's NMT reset, and none booted again since); `None` while not known yet. Always for
    /// the simulator, whose angles are absolute.
    fn counters_kept(&self) -> Option<bool> {
        Some(true)
    }
    /// How many times a drive was seen restarting its position counters while the backend ran
    /// (CAN: drives booting again); a calibration taken before is no longer good. 0 for the
    /// simulator.
    fn counter_restarts(&self) -> u32 {
        0
    }
}

/// The simulator's error.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum SimError {
    /// The state became NaN or infinite.
    #[error("the simulation diverged (non-finite state) at t = {time_ms} ms")]
    Diverged {
        /// When, ms.
        time_ms: u64,
    },
    /// The start pose is out of the leg's reach.
    #[error("the start pose is out of the leg's reach")]
    Unreachable,
}

/// Where the simulated leg is when a rollout starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SimStart {
    /// Placed at the task's start pose, at rest (learning: every rollout starts the same).
    #[default]
    Placed,
    /// Left where the last tick put it, as a robot would be (the start-pose gate then brings
    /// it to the start posture, or rejects the rollout).
    AsLeft,
}

/// The in-process simulator as a backend.
#[derive(Debug, Clone)]
pub struct SimBackend {
    /// The simulator (public: tests and the daemon reset and inspect it).
    pub sim: Simulator,
    /// Where a rollout starts.
    pub start: SimStart,
}

impl SimBackend {
    /// Wraps a simulator that places the leg at each rollout's start pose.
    pub fn new(sim: Simulator) -> Self {
        Self {
            sim,
            start: SimStart::Placed,
        }
    }
}

impl Backend for SimBackend {
    type Error = SimError;
    const SIMULATED: bool = true;
    type Snapshot = crate::sim::SimSnapshot;

    fn snapshot(&self) -> Option<Self::Snapshot> {
        Some(self.sim.snapshot())
    }

    fn restore(&mut self, snapshot: &Self::Snapshot) {
        self.sim.restore(snapshot);
    }

    fn prepare(&mut self, pose: &StartPose, compensation_force_n: f64) -> Result<(), SimError> {
        self.sim.set_compensation_force(compensation_force_n);
        if self.start == SimStart::AsLeft {
            return Ok(());
        }
        let state = match *pose {
            StartPose::Standing {
                height_m,
                leg_angle_rad,
            } => self
                .sim
                .standing_state(height_m, leg_angle_rad)
                .ok_or(SimError::Unreachable)?,
            StartPose::Hanging {
                leg_length_m,
                drop_m,
            } => {
                let q = self
                    .sim
                    .model()
                    .geometry()
                    .inverse(leg_length_m, 0.0)
                    .map_err(|_| SimError::Unreachable)?;
                crate::sim::State {
                    z: leg_length_m + drop_m,
                    joint: q,
                    motor: q,
                    ..Default::default()
                }
            }
        };
        self.sim.reset(state);
        Ok(())
    }

    fn read(&mut self) -> Result<Sensors, SimError> {
        Ok(self.sim.sensors())
    }

    fn reseed_noise(&mut self, seed: u32) {
        self.sim.reseed_noise(seed);
    }

    fn write(&mut self, cmd: &Command) -> Result<(), SimError> {
        self.sim.set_command(*cmd);
        Ok(())
    }

    fn advance(&mut self) -> Result<(), SimError> {
        self.sim.tick();
        if self.sim.state().is_finite() {
            Ok(())
        } else {
            Err(SimError::Diverged {
                time_ms: (self.sim.time_s() * 1e3).round() as u64,
            })
        }
    }
}
