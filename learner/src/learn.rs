//! A learning session of the vertical jump with PI² (paper, section IV-A): time-based policy
//! (M = 5 normalised Gaussians per joint over the 0.3 s thrust), terminal cost φ = 0.3·|Δx| − Δz
//! (eq. 8), exploration noise σ = 1.2 rad/s per parameter, K = 10 new rollouts per update plus
//! the 5 best of the previous update with their noise recomputed (the first update runs
//! K + 5 new rollouts), and after each update one noiseless rollout of the new mean, which is
//! the learning curve. The other tasks of the paper follow in issue 4.

use crate::client::{ClientError, DaemonClient};
use crate::features::basis_matrix;
use crate::metrics::{JumpMetrics, jump_metrics};
use crate::pi2::{self, Dimension, Rollout};
use controller_core::basis::GaussianBasis;
use rand::{RngExt, SeedableRng};
use shm_schema::{Outcome, RolloutRequest, Task, TaskSettings};
use std::time::Duration;

/// Settings of a session.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SessionConfig {
    /// PI² updates.
    pub updates: usize,
    /// New rollouts per update, K.
    pub rollouts: usize,
    /// Best rollouts of the previous update reused.
    pub reuse: usize,
    /// Exploration noise σ per parameter, rad/s.
    pub noise: f64,
    /// Seed of the exploration noise.
    pub seed: u64,
    /// Wait for one trace at most this long.
    pub timeout: Duration,
}

impl Default for SessionConfig {
    /// The paper's simulation settings: 30 updates (15 + 29·10 = 305 rollouts), K = 10, 5 reused,
    /// σ = 1.2 rad/s.
    fn default() -> Self {
        Self {
            updates: 30,
            rollouts: 10,
            reuse: 5,
            noise: 1.2,
            seed: 1,
            timeout: Duration::from_secs(60),
        }
    }
}

/// One point of the learning curve: the noiseless rollout after an update.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct CurvePoint {
    /// Update number (0: the initial policy).
    pub update: usize,
    /// Rollouts run so far (exploration rollouts, not counting the noiseless ones).
    pub rollouts: usize,
    /// The noiseless rollout's metrics and cost.
    pub metrics: JumpMetrics,
}

/// The result of a session.
#[derive(Debug, Clone)]
pub struct SessionResult {
    /// The learned parameters (hip then knee).
    pub theta: Vec<f64>,
    /// The learning curve, from the initial policy on.
    pub curve: Vec<CurvePoint>,
    /// Exploration rollouts run.
    pub rollouts: usize,
}

/// Why a session failed.
#[derive(Debug, thiserror::Error)]
pub enum LearnError {
    /// The daemon could not be reached, or stopped answering.
    #[error(transparent)]
    Client(#[from] ClientError),
    /// The daemon rejected a policy (a bug: the learner only sends valid ones).
    #[error("the daemon rejected a rollout: {0}")]
    Rejected(String),
    /// PI² failed.
    #[error(transparent)]
    Pi2(#[from] pi2::Pi2Error),
    /// The settings are unusable.
    #[error("{0}")]
    Config(String),
}

/// Cost given to a rollout that was aborted (a fault) or produced no metrics: worse than any
/// jump (the costs are a few tenths at most).
pub const FAILED_ROLLOUT_COST: f64 = 1.0;

/// Runs one rollout of `params`; its metrics, or `None` if it was aborted.
pub fn evaluate(
    client: &mut DaemonClient,
    params: &[f64],
    timeout: Duration,
) -> Result<Option<JumpMetrics>, LearnError> {
    let request = RolloutRequest::new(Task::VerticalJump, 0, params);
    let r = client.rollout_with(
        request,
        timeout,
        |_, outcome, rejection, samples| match outcome {
            Outcome::Completed => Ok(jump_metrics(samples, [70.0, 70.0]).ok()),
            Outcome::Aborted => Ok(None),
            Outcome::Rejected => {
                Err(rejection.map_or_else(|| "no reason".to_string(), |r| r.to_string()))
            }
        },
    )?;
    r.map_err(LearnError::Rejected)
}

fn cost(m: &Option<JumpMetrics>) -> f64 {
    m.map_or(FAILED_ROLLOUT_COST, |m| m.cost)
}

fn normal(rng: &mut rand::rngs::StdRng) -> f64 {
    // Box–Muller on (0, 1]
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random::<f64>();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// Learns the vertical jump from `initial` (10 parameters). `progress` sees every curve point.
pub fn learn_vertical_jump(
    client: &mut DaemonClient,
    initial: &[f64],
    cfg: &SessionConfig,
    mut progress: impl FnMut(&CurvePoint),
) -> Result<SessionResult, LearnError> {
    const PER_JOINT: usize = 5;
    if initial.len() != 2 * PER_JOINT {
        return Err(LearnError::Config(format!(
            "the vertical jump has 10 parameters, {} given",
            initial.len()
        )));
    }
    if cfg.rollouts == 0 || cfg.updates == 0 || !(cfg.noise.is_finite() && cfg.noise > 0.0) {
        return Err(LearnError::Config(
            "updates and rollouts must be positive, the noise positive and finite".into(),
        ));
    }
    let t_n = TaskSettings::for_task(Task::VerticalJump).thrust_duration_s;
    let basis = GaussianBasis::new(0.0, t_n, PER_JOINT)
        .map_err(|e| LearnError::Config(format!("{e:?}")))?;
    let steps = (t_n / 1e-3).round() as usize;
    let phases: Vec<f64> = (0..steps).map(|i| i as f64 * 1e-3).collect();
    let g = basis_matrix(&basis, &phases);
    let dims = vec![
        Dimension {
            basis: g.clone(),
            control_cost: 0.0,
        },
        Dimension {
            basis: g,
            control_cost: 0.0,
        },
    ];
    let mut theta = vec![initial[..PER_JOINT].to_vec(), initial[PER_JOINT..].to_vec()];
    let mut rng = rand::rngs::StdRng::seed_from_u64(cfg.seed);
    let flat = |t: &[Vec<f64>]| -> Vec<f64> { t.iter().flatten().copied().collect() };
    let clamp = |v: f64| {
        v.clamp(
            -shm_schema::SettingsRange::JUMP_VELOCITY_RADPS,
            shm_schema::SettingsRange::JUMP_VELOCITY_RADPS,
        )
    };

    let mut curve = Vec::with_capacity(cfg.updates + 1);
    let m0 = evaluate(client, &flat(&theta), cfg.timeout)?;
    let point = |update, rollouts, m: Option<JumpMetrics>| -> Option<CurvePoint> {
        m.map(|metrics| CurvePoint {
            update,
            rollouts,
            metrics,
        })
    };
    let p0 = point(0, 0, m0)
        .ok_or_else(|| LearnError::Config("the initial policy's rollout failed".into()))?;
    progress(&p0);
    curve.push(p0);

    // the previous update's rollouts: (executed parameters per dimension, cost)
    let mut previous: Vec<(Vec<Vec<f64>>, f64)> = Vec::new();
    let mut run = 0usize;
    for u in 1..=cfg.updates {
        let fresh = if u == 1 {
            cfg.rollouts + cfg.reuse
        } else {
            cfg.rollouts
        };
        let mut set: Vec<(Vec<Vec<f64>>, f64)> = Vec::with_capacity(fresh + cfg.reuse);
        for _ in 0..fresh {
            let executed: Vec<Vec<f64>> = theta
                .iter()
                .map(|d| {
                    d.iter()
                        .map(|t| clamp(t + cfg.noise * normal(&mut rng)))
                        .collect()
                })
                .collect();
            let m = evaluate(client, &flat(&executed), cfg.timeout)?;
            run += 1;
            set.push((executed, cost(&m)));
        }
        let costs: Vec<f64> = previous.iter().map(|p| p.1).collect();
        for k in pi2::select_reuse(&costs, cfg.reuse) {
            set.push(previous[k].clone());
        }
        let rollouts: Vec<Rollout> = set
            .iter()
            .map(|(executed, c)| Rollout {
                eps: pi2::recompute_noise(executed, &theta),
                q: vec![0.0; steps],
                phi: *c,
            })
            .collect();
        let upd = pi2::update(&theta, &dims, &rollouts, pi2::H)?;
        theta = upd
            .theta
            .iter()
            .map(|d| d.iter().map(|v| clamp(*v)).collect())
            .collect();
        previous = set;
        let m = evaluate(client, &flat(&theta), cfg.timeout)?;
        let p = match point(u, run, m) {
            Some(p) => p,
            // a mean whose noiseless rollout faults: record it as failed, keep learning
            None => CurvePoint {
                update: u,
                rollouts: run,
                metrics: JumpMetrics {
                    cost: FAILED_ROLLOUT_COST,
                    ..curve[0].metrics
                },
            },
        };
        progress(&p);
        curve.push(p);
    }
    Ok(SessionResult {
        theta: flat(&theta),
        curve,
        rollouts: run,
    })
}

/// The rollout count at which the learning curve first comes within 5 % of its total
/// improvement of the final cost and stays there.
pub fn converged_at_rollout(curve: &[CurvePoint]) -> usize {
    let (Some(first), Some(last)) = (curve.first(), curve.last()) else {
        return 0;
    };
    let band = 0.05 * (first.metrics.cost - last.metrics.cost).abs();
    let mut at = last.rollouts;
    for p in curve.iter().rev() {
        if (p.metrics.cost - last.metrics.cost).abs() <= band {
            at = p.rollouts;
        } else {
            break;
        }
    }
    at
}
