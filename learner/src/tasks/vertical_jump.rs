//! The vertical jump from rest (paper, section IV-A): terminal cost φ = 0.3·|Δx| − Δz (eq. 8,
//! with Δz of eq. 6 and Δx of eq. 7), no immediate or control cost; 10 parameters (5 Gaussians
//! per joint over t_N = 0.3 s, desired motor velocities), σ = 1.2 rad/s in simulation.

use super::{Evaluation, LearningTask, Metrics, jump, jump_dimensions, jump_layout, jump_range};
use crate::metrics::MetricsError;
use crate::pi2::Dimension;
use shm_schema::{Task, TaskSettings, TraceSample};

/// Cost given to an aborted jump: worse than any jump (real costs are a few tenths at most).
pub const FAILED_JUMP_COST: f64 = 1.0;

/// The vertical jump.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VerticalJumpTask {
    /// The request's settings (paper: z0 = 0.4 m, t_N = 0.3 s, no compensation force).
    pub settings: TaskSettings,
}

impl Default for VerticalJumpTask {
    fn default() -> Self {
        Self {
            settings: TaskSettings::for_task(Task::VerticalJump),
        }
    }
}

impl LearningTask for VerticalJumpTask {
    fn task(&self) -> Task {
        Task::VerticalJump
    }
    fn settings(&self) -> TaskSettings {
        self.settings
    }
    fn layout(&self) -> Vec<usize> {
        jump_layout()
    }
    fn dimensions(&self) -> Vec<Dimension> {
        jump_dimensions(self.settings.thrust_duration_s)
    }
    fn default_noise(&self) -> Vec<f64> {
        vec![1.2, 1.2]
    }
    fn range(&self, _dim: usize) -> (f64, f64) {
        jump_range()
    }
    fn evaluate(&self, samples: &[TraceSample]) -> Result<Evaluation, MetricsError> {
        let m = jump(samples)?;
        let n = self.dimensions()[0].basis.len();
        Ok(Evaluation {
            q: vec![0.0; n],
            phi: m.cost,
            metrics: Metrics::Jump(m),
        })
    }
    fn failed_cost(&self) -> f64 {
        FAILED_JUMP_COST
    }
}
