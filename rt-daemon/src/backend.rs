//! The hardware boundary: what the RT loop needs from the robot, whatever it is. Implemented by
//! the simulator ([`SimBackend`]), later by the CAN backend and by test doubles.

use crate::sim::Simulator;
use controller_core::{Command, Sensors};

/// What kind of failure a backend reports, so that the loop can react without knowing the
/// backend.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum BackendErrorKind {
    /// The simulation's state became non-finite.
    Diverged,
    /// The bus or a device failed.
    Bus,
    /// A device did not answer in time.
    Timeout,
}

/// A backend's error.
pub trait BackendError: std::error::Error {
    /// Its kind.
    fn kind(&self) -> BackendErrorKind;
}

/// The robot as the RT loop sees it, one 1 ms tick at a time: read → (controller) → write →
/// advance.
pub trait Backend {
    /// The backend's error.
    type Error: BackendError;
    /// This tick's sensor readings.
    fn read(&mut self) -> Result<Sensors, Self::Error>;
    /// This tick's motor-velocity command.
    fn write(&mut self, cmd: &Command) -> Result<(), Self::Error>;
    /// Lets one tick pass (the simulator integrates it; hardware waits for it).
    fn advance(&mut self) -> Result<(), Self::Error>;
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
}

impl BackendError for SimError {
    fn kind(&self) -> BackendErrorKind {
        BackendErrorKind::Diverged
    }
}

/// The in-process simulator as a backend.
#[derive(Debug, Clone)]
pub struct SimBackend {
    /// The simulator (public: tests and the daemon reset and inspect it).
    pub sim: Simulator,
}

impl SimBackend {
    /// Wraps a simulator.
    pub fn new(sim: Simulator) -> Self {
        Self { sim }
    }
}

impl Backend for SimBackend {
    type Error = SimError;

    fn read(&mut self) -> Result<Sensors, SimError> {
        Ok(self.sim.sensors())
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
