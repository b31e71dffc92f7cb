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

/// Writes the run directory of a vertical-jump session; returns the summary JSON.
pub fn write_vertical_jump(
    dir: &Path,
    client: &mut DaemonClient,
    initial: &[f64],
    result: &SessionResult,
    cfg: &SessionConfig,
    wall_s: f64,
) -> anyhow::Result<serde_json::Value> {
    std::fs::create_dir_all(dir)?;
    let first = result
        .curve
        .first()
        .ok_or_else(|| anyhow::anyhow!("an empty learning curve"))?;
    let last = result
        .curve
        .last()
        .ok_or_else(|| anyhow::anyhow!("an empty learning curve"))?;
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
            "# learned with PI² (learner vertical-jump)\ntask = \"vertical-jump\"\nparameters = [{}]\ndescription = \"hip then knee desired motor velocities (rad/s) at 5 basis centres over the 0.3 s thrust\"\n\n[provenance]\nrollouts = {}\nupdates = {}\nnoise_radps = {}\nseed = {}\ncost = {}\njump_height_m = {}\ntouchdown_offset_m = {}\n",
            fmt_list(&result.theta),
            result.rollouts,
            cfg.updates,
            cfg.noise,
            cfg.seed,
            last.metrics.cost,
            last.metrics.jump_height_m,
            last.metrics.touchdown_offset_m
        ),
    )?;
    let mut csv = String::from(
        "update,rollouts,cost,jump_height_m,touchdown_offset_m,countermovement_depth_m\n",
    );
    for p in &result.curve {
        csv.push_str(&format!(
            "{},{},{},{},{},{}\n",
            p.update,
            p.rollouts,
            p.metrics.cost,
            p.metrics.jump_height_m,
            p.metrics.touchdown_offset_m,
            p.metrics.countermovement_depth_m
        ));
    }
    write_atomic(dir, "learning_curve.csv", &csv)?;

    // the initial and the learned jump, traced in full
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

    let cost: Vec<(f64, f64)> = result
        .curve
        .iter()
        .map(|p| (p.rollouts as f64, p.metrics.cost))
        .collect();
    write_atomic(
        dir,
        "cost.svg",
        &line_chart(
            "Cost of the noiseless rollout after each update (cf. Fig. 4)",
            "rollouts",
            "cost φ = 0.3|Δx| − Δz",
            &[Series {
                label: "vertical jump",
                points: &cost,
                color: "#1f77b4",
            }],
        ),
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
    let summary = serde_json::json!({
        "task": "vertical-jump",
        "initial": first.metrics,
        "final": last.metrics,
        "rollouts": result.rollouts,
        "updates": cfg.updates,
        "converged_at_rollout": converged_at_rollout(&result.curve),
        "wall_s": wall_s,
        "sessions": 1,
        "seed": cfg.seed,
    });
    write_atomic(
        dir,
        "summary.json",
        &serde_json::to_string_pretty(&summary)?,
    )?;
    Ok(summary)
}
