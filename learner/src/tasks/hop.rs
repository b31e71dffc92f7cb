//! Periodic hopping (paper, section V): 7 parameters — touchdown leg length l_td, the virtual
//! spring stiffness c_z(η) as 5 Gaussians over η ∈ \[−1, 1\], the zero spring length l0_z.
//! One rollout is 10 hops; the last 6 are evaluated. The immediate cost is the positive motor
//! power in stance (eq. 13), integrated per η bin and averaged over the evaluated hops (the
//! paper's "costs of each jump averaged and mapped on η"); the terminal cost is
//! 12·10³·min(h_foot − ĥ_foot, 0)² with ĥ_foot = 0.16 m (eq. 14), averaged over the hops. The
//! total Σq + φ is the mean positive motor work per step plus the clearance penalty.
//!
//! Exploration noise: 300 N/m per stiffness weight (the paper); for the two lengths, which the
//! paper does not give, 1 cm: l_td changes by 5.7 cm over the paper's session, and a 1 cm
//! change of l0_z moves the foot clearance by about 1–2 cm on our model, so larger noise drops
//! most rollouts below ĥ_foot.

use super::{Evaluation, LearningTask, Metrics};
use crate::features::basis_matrix;
use crate::metrics::{MIN_FOOT_CLEARANCE_M, MetricsError, hop_metrics_of, hops};
use crate::pi2::Dimension;
use controller_core::basis::GaussianBasis;
use controller_core::hop::STIFFNESS_BASIS;
use shm_schema::{SettingsRange, Task, TaskSettings, TraceSample};

/// η bins of the phase axis over \[−1, 1\].
pub const ETA_BINS: usize = 20;
/// Hops evaluated (the last ones of the rollout).
pub const EVALUATED_HOPS: usize = 6;
/// Cost of an aborted hopping rollout (a fall: well above the clearance penalty of a hop that
/// does not leave the ground, 12e3·0.16² ≈ 307).
pub const FAILED_HOP_COST: f64 = 500.0;

/// Periodic hopping.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HopTask;

/// The η-bin of `eta` (clamped to \[−1, 1\]).
fn bin(eta: f64) -> usize {
    let x = (eta.clamp(-1.0, 1.0) + 1.0) / 2.0 * ETA_BINS as f64;
    (x as usize).min(ETA_BINS - 1)
}

/// Bin centres η_i.
pub fn eta_centres() -> Vec<f64> {
    (0..ETA_BINS)
        .map(|i| -1.0 + (i as f64 + 0.5) * 2.0 / ETA_BINS as f64)
        .collect()
}

impl LearningTask for HopTask {
    fn task(&self) -> Task {
        Task::Hop
    }
    fn settings(&self) -> TaskSettings {
        TaskSettings::for_task(Task::Hop)
    }
    fn layout(&self) -> Vec<usize> {
        vec![1, STIFFNESS_BASIS, 1]
    }
    fn dimensions(&self) -> Vec<Dimension> {
        let basis = GaussianBasis::new(-1.0, 1.0, STIFFNESS_BASIS).expect("a valid η basis");
        let scalar = Dimension {
            basis: vec![vec![1.0]; ETA_BINS],
            control_cost: 0.0,
        };
        vec![
            scalar.clone(),
            Dimension {
                basis: basis_matrix(&basis, &eta_centres()),
                control_cost: 0.0,
            },
            scalar,
        ]
    }
    fn default_noise(&self) -> Vec<f64> {
        vec![0.01, 300.0, 0.01]
    }
    fn range(&self, dim: usize) -> (f64, f64) {
        if dim == 1 {
            SettingsRange::HOP_STIFFNESS_N_PER_M
        } else {
            SettingsRange::HOP_LENGTH_M
        }
    }
    fn evaluate(&self, samples: &[TraceSample]) -> Result<Evaluation, MetricsError> {
        let wanted = self.settings().hops as usize;
        let all = hops(samples);
        let m = hop_metrics_of(&all, wanted, wanted.saturating_sub(EVALUATED_HOPS))?;
        let eval = &all[wanted.saturating_sub(EVALUATED_HOPS)..wanted];
        let n = eval.len().max(1) as f64;
        let mut q = vec![0.0; ETA_BINS];
        for h in eval {
            let (a, b) = h.stance;
            let dt = if b > a + 1 {
                samples[a + 1].t_s - samples[a].t_s
            } else {
                1e-3
            };
            for s in &samples[a..b] {
                let p = s.motor_power_w[0].max(0.0) + s.motor_power_w[1].max(0.0);
                q[bin(s.eta)] += p * dt / n;
            }
        }
        let phi = eval
            .iter()
            .map(|h| 12e3 * (h.foot_clearance_m - MIN_FOOT_CLEARANCE_M).min(0.0).powi(2))
            .sum::<f64>()
            / n;
        Ok(Evaluation {
            q,
            phi,
            metrics: Metrics::Hop(m),
        })
    }
    fn failed_cost(&self) -> f64 {
        FAILED_HOP_COST
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shm_schema::phase;

    /// 10 hand-made hops: each stance 4 ticks at η = −0.9, −0.3, 0.3, 0.9 with 10 W + 5 W
    /// (and a negative power that does not count), flights reaching 0.15 m then 0.2 m
    /// alternately.
    #[test]
    fn eq_13_per_eta_bin_and_eq_14_on_hand_made_hops() {
        let mut v = Vec::new();
        for k in 0..11 {
            for eta in [-0.9, -0.3, 0.3, 0.9] {
                v.push(TraceSample {
                    t_s: v.len() as f64 * 1e-3,
                    phase: phase::STANCE,
                    motor_power_w: [10.0, if eta > 0.0 { 5.0 } else { -5.0 }],
                    eta,
                    ..Default::default()
                });
            }
            let apex = if k % 2 == 0 { 0.15 } else { 0.2 };
            v.push(TraceSample {
                t_s: v.len() as f64 * 1e-3,
                phase: phase::HOP_FLIGHT,
                foot_m: [0.0, apex],
                ..Default::default()
            });
        }
        let e = HopTask.evaluate(&v).expect("ten hops");
        assert!((e.q[bin(-0.9)] - 0.010).abs() < 1e-12);
        assert!((e.q[bin(-0.3)] - 0.010).abs() < 1e-12);
        assert!((e.q[bin(0.3)] - 0.015).abs() < 1e-12);
        assert!((e.q[bin(0.9)] - 0.015).abs() < 1e-12);
        assert!((e.q.iter().sum::<f64>() - 0.050).abs() < 1e-12);
        // hops 4..10: three at 0.15 m (1 cm short) and three at 0.2 m
        let phi = 12e3 * 0.01f64.powi(2) * 3.0 / 6.0;
        assert!((e.phi - phi).abs() < 1e-12, "{}", e.phi);
        let Metrics::Hop(m) = e.metrics else {
            panic!("hop metrics")
        };
        assert!((m.cost - e.cost()).abs() < 1e-12);
        assert_eq!(m.evaluated_steps, 6);
    }

    #[test]
    fn bins_cover_the_eta_range() {
        assert_eq!(bin(-1.0), 0);
        assert_eq!(bin(-5.0), 0);
        assert_eq!(bin(1.0), ETA_BINS - 1);
        assert_eq!(bin(0.0), ETA_BINS / 2);
        assert_eq!(eta_centres().len(), ETA_BINS);
    }
}
