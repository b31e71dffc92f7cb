//! The run directory of a learning session: the learned policy, the learning curve, the
//! summary, the initial and learned rollout traces, and the figures (SVG). Every file is
//! written to a temporary name and renamed, so a killed run never leaves a half-written file.

use crate::client::DaemonClient;
use crate::learn::{SessionConfig, SessionResult, converged_at_rollout};
use crate::plot::{Series, line_chart};
use shm_schema::{RolloutRequest, Task, TraceSample, phase};
use std::path::Path;
use std::time::Duration;

/// Writes `text` to `dir/name` atomically.
pub fn write_atomic(dir: &Path, name: &str, text: &str) -> std::io::Result<()> {
    let tmp = dir.join(format!(".{name}.tmp"));
    std::fs::write(&tmp, text)?;
    std::fs::rename(&tmp, dir.join(name))
}

fn trace_csv(t: &[TraceSample]) -> String {
    let mut s = String::from(
        "t,phase,contact,x,z,x_foot,z_foot,tau_spring_hip,tau_spring_knee,w_des_hip,w_des_knee\n",
    );
    for x in t {
        s.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{}\n",
            x.t_s,
            x.phase,
            x.contact,
            x.base_m[0],
            x.base_m[1],
            x.foot_m[0],
            x.foot_m[1],
            x.spring_torque_nm[0],
            x.spring_torque_nm[1],
            x.w_des_radps[0],
            x.w_des_radps[1]
        ));
    }
    s
}

/// Base height from the start of the thrust, (t − t_thrust, z).
fn base_height(t: &[TraceSample]) -> Vec<(f64, f64)> {
    let t0 = t
        .iter()
        .find(|s| s.phase == phase::THRUST)
        .map_or(0.0, |s| s.t_s);
    t.iter()
        .filter(|s| s.t_s >= t0 - 0.1 && s.t_s <= t0 + 1.0)
        .map(|s| (s.t_s - t0, s.base_m[1]))
        .collect()
}

fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len().max(1) as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n;
    (m, var.sqrt())
}

/// Writes the run directory of vertical-jump sessions (one or more, same settings, seeds
/// `cfg.seed`, `cfg.seed + 1`, …); returns the summary JSON. With several sessions the curve,
/// the figure and the summary give means and standard deviations over them, like the paper's
/// Fig. 4; the policy and the learned trace are those of the session with the lowest final cost.
pub fn write_vertical_jump(
    dir: &Path,
    client: &mut DaemonClient,
    initial: &[f64],
    results: &[SessionResult],
    cfg: &SessionConfig,
    wall_s: f64,
) -> anyhow::Result<serde_json::Value> {
    std::fs::create_dir_all(dir)?;
    let finals: Vec<&crate::learn::CurvePoint> = results
        .iter()
        .map(|r| {
            r.curve
                .last()
                .ok_or_else(|| anyhow::anyhow!("an empty learning curve"))
        })
        .collect::<Result<_, _>>()?;
    let firsts: Vec<&crate::learn::CurvePoint> = results
        .iter()
        .map(|r| {
            r.curve
                .first()
                .ok_or_else(|| anyhow::anyhow!("an empty learning curve"))
        })
        .collect::<Result<_, _>>()?;
    let best = (0..results.len())
        .min_by(|&a, &b| finals[a].metrics.cost.total_cmp(&finals[b].metrics.cost))
        .ok_or_else(|| anyhow::anyhow!("no session"))?;
    let result = &results[best];
    let last = finals[best];
    let fmt_list = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    write_atomic(
        dir,
        "policy.toml",
        &format!(
            "# learned with PI² (learner vertical-jump); the best of {} session(s)\ntask = \"vertical-jump\"\nparameters = [{}]\ndescription = \"hip then knee desired motor velocities (rad/s) at 5 basis centres over the 0.3 s thrust\"\n\n[provenance]\nrollouts = {}\nupdates = {}\nnoise_radps = {}\nseed = {}\ncost = {}\njump_height_m = {}\ntouchdown_offset_m = {}\n",
            results.len(),
            fmt_list(&result.theta),
            result.rollouts,
            cfg.updates,
            cfg.noise,
            cfg.seed + best as u64,
            last.metrics.cost,
            last.metrics.jump_height_m,
            last.metrics.touchdown_offset_m
        ),
    )?;
    let points = results.iter().map(|r| r.curve.len()).min().unwrap_or(0);
    let mut csv =
        String::from("update,rollouts,cost_mean,cost_std,jump_height_mean_m,jump_height_std_m");
    for k in 0..results.len() {
        csv.push_str(&format!(",cost_session{k}"));
    }
    csv.push('\n');
    let mut mean_curve = Vec::with_capacity(points);
    let mut upper = Vec::with_capacity(points);
    let mut lower = Vec::with_capacity(points);
    for i in 0..points {
        let costs: Vec<f64> = results.iter().map(|r| r.curve[i].metrics.cost).collect();
        let heights: Vec<f64> = results
            .iter()
            .map(|r| r.curve[i].metrics.jump_height_m)
            .collect();
        let ((cm, cs), (hm, hs)) = (mean_std(&costs), mean_std(&heights));
        let p = &results[0].curve[i];
        csv.push_str(&format!("{},{},{cm},{cs},{hm},{hs}", p.update, p.rollouts));
        for c in &costs {
            csv.push_str(&format!(",{c}"));
        }
        csv.push('\n');
        mean_curve.push((p.rollouts as f64, cm));
        upper.push((p.rollouts as f64, cm + cs));
        lower.push((p.rollouts as f64, cm - cs));
    }
    write_atomic(dir, "learning_curve.csv", &csv)?;

    // the initial and the (best) learned jump, traced in full
    let timeout = Duration::from_secs(60);
    let initial_trace = client
        .rollout(RolloutRequest::new(Task::VerticalJump, 0, initial), timeout)?
        .samples;
    let learned_trace = client
        .rollout(
            RolloutRequest::new(Task::VerticalJump, 0, &result.theta),
            timeout,
        )?
        .samples;
    write_atomic(dir, "trace_initial.csv", &trace_csv(&initial_trace))?;
    write_atomic(dir, "trace_learned.csv", &trace_csv(&learned_trace))?;

    let title = format!(
        "Cost of the noiseless rollout after each update, {} session(s) (cf. Fig. 4)",
        results.len()
    );
    let mut series = vec![Series {
        label: "mean",
        points: &mean_curve,
        color: "#1f77b4",
    }];
    if results.len() > 1 {
        series.push(Series {
            label: "mean + std",
            points: &upper,
            color: "#9ecae1",
        });
        series.push(Series {
            label: "mean − std",
            points: &lower,
            color: "#9ecae1",
        });
    }
    write_atomic(
        dir,
        "cost.svg",
        &line_chart(&title, "rollouts", "cost φ = 0.3|Δx| − Δz", &series),
    )?;
    let (a, b) = (base_height(&initial_trace), base_height(&learned_trace));
    write_atomic(
        dir,
        "jump.svg",
        &line_chart(
            "Initial and learned jump (cf. Fig. 5)",
            "time from thrust start [s]",
            "base height z [m]",
            &[
                Series {
                    label: "initial",
                    points: &a,
                    color: "#7f7f7f",
                },
                Series {
                    label: "learned",
                    points: &b,
                    color: "#d62728",
                },
            ],
        ),
    )?;
    let metric = |pts: &[&crate::learn::CurvePoint], f: fn(&crate::metrics::JumpMetrics) -> f64| {
        mean_std(&pts.iter().map(|p| f(&p.metrics)).collect::<Vec<_>>())
    };
    let means = |pts: &[&crate::learn::CurvePoint]| {
        serde_json::json!({
            "cost": metric(pts, |m| m.cost).0,
            "jump_height_m": metric(pts, |m| m.jump_height_m).0,
            "touchdown_offset_m": metric(pts, |m| m.touchdown_offset_m).0,
            "countermovement_depth_m": metric(pts, |m| m.countermovement_depth_m).0,
            "peak_spring_energy_j": metric(pts, |m| m.peak_spring_energy_j).0,
            "t_lift_off_s": metric(pts, |m| m.t_lift_off_s).0,
        })
    };
    let converged: Vec<f64> = results
        .iter()
        .map(|r| converged_at_rollout(&r.curve) as f64)
        .collect();
    let summary = serde_json::json!({
        "task": "vertical-jump",
        "initial": means(&firsts),
        "final": means(&finals),
        "final_std": {
            "cost": metric(&finals, |m| m.cost).1,
            "jump_height_m": metric(&finals, |m| m.jump_height_m).1,
            "touchdown_offset_m": metric(&finals, |m| m.touchdown_offset_m).1,
            "countermovement_depth_m": metric(&finals, |m| m.countermovement_depth_m).1,
        },
        "rollouts": result.rollouts,
        "updates": cfg.updates,
        "converged_at_rollout": mean_std(&converged).0,
        "converged_at_rollout_max": converged.iter().cloned().fold(0.0, f64::max),
        "wall_s": wall_s,
        "sessions": results.len(),
        "seed": cfg.seed,
    });
    write_atomic(
        dir,
        "summary.json",
        &serde_json::to_string_pretty(&summary)?,
    )?;
    Ok(summary)
}
