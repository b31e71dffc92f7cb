//! One rollout on the simulator outside the daemon (tools and tests): the same [`Executor`]
//! the RT loop runs, driven to completion without pacing or IPC.

use crate::backend::SimBackend;
use crate::daemon::executor::{Executor, RobotParams, StartError, TickOutcome};
use controller_core::hop::HopStep;
use controller_core::jump::JumpRecord;
use controller_core::safety::Faults;
use shm_schema::{MAX_TRACE_SAMPLES, Outcome, Rejection, RolloutRequest, TraceSample};

/// A finished rollout.
#[derive(Debug, Clone)]
pub struct RolloutResult {
    /// How it ended.
    pub outcome: Outcome,
    /// Faults the controller latched.
    pub faults: Faults,
    /// One sample per tick.
    pub samples: Vec<TraceSample>,
    /// For jumps: what the controller recorded.
    pub jump: Option<JumpRecord>,
    /// For hopping: the controller's step records.
    pub hop_steps: Vec<HopStep>,
}

/// Why a rollout could not run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum RolloutError {
    /// The request is invalid.
    #[error("the request was rejected: {0}")]
    Rejected(Rejection),
    /// It could not start.
    #[error(transparent)]
    Start(#[from] StartError),
    /// The simulation failed.
    #[error(transparent)]
    Sim(#[from] crate::backend::SimError),
}

/// Runs `request` on `backend` with the controllers' nominal `robot` parameters.
pub fn run(
    backend: SimBackend,
    robot: RobotParams,
    request: &RolloutRequest,
) -> Result<RolloutResult, RolloutError> {
    let req = request.validate().map_err(RolloutError::Rejected)?;
    let mut exec = Executor::new(backend, robot, MAX_TRACE_SAMPLES);
    let mut samples = vec![TraceSample::default(); MAX_TRACE_SAMPLES];
    exec.start(&req)?;
    loop {
        if let TickOutcome::Finished {
            outcome,
            faults,
            samples: n,
            rejection,
        } = exec.tick(&mut samples)?
        {
            if let Some(r) = rejection {
                return Err(RolloutError::Rejected(r));
            }
            samples.truncate(n);
            return Ok(RolloutResult {
                outcome,
                faults,
                samples,
                jump: exec.last_jump_record().copied(),
                hop_steps: exec.last_hop_steps().to_vec(),
            });
        }
    }
}
