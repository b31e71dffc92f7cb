//! The controllers of `controller-core` in closed loop with the simulator, through the same
//! executor the daemon's RT loop runs (no IPC here): the hand-made initial jump jumps, flies,
//! lands and settles; the hopping controller hops ten times with bounded drift; η rises from
//! −1 to +1 in every stance.

use controller_core::hop::INITIAL_HOP_THETA;
use controller_core::jump::{INITIAL_JUMP_THETA, JumpConfig};
use controller_core::safety::Faults;
use rt_daemon::backend::SimBackend;
use rt_daemon::daemon::executor::{RobotParams, phase};
use rt_daemon::rollout::{self, RolloutResult};
use rt_daemon::sim::model::Model;
use rt_daemon::sim::{SimOptions, Simulator};
use shm_schema::{Outcome, RolloutRequest, Task, TraceSample};

fn run(task: Task, params: &[f64]) -> RolloutResult {
    let model = Model::default_model();
    let options = SimOptions::for_model(&model);
    let backend = SimBackend::new(Simulator::new(model, options, Default::default()));
    rollout::run(
        backend,
        RobotParams::default(),
        &RolloutRequest::new(task, 1, params),
    )
    .expect("runs")
}

#[test]
fn initial_jump_lifts_off_near_the_end_of_the_thrust_and_lands() {
    let cfg = JumpConfig::default();
    assert_eq!(cfg.start_height_m, 0.4);
    let out = run(Task::VerticalJump, &INITIAL_JUMP_THETA);
    let r = out.jump.expect("a jump record");
    println!(
        "jump: z0 {:.4} m, lift-off at {:.3} s, height {:.1} mm, offset {:.1} mm, {} ticks",
        r.z0_m,
        r.t_lift_off_s,
        r.jump_height_m() * 1e3,
        r.touchdown_offset_m() * 1e3,
        out.samples.len()
    );
    assert_eq!(
        out.outcome,
        Outcome::Completed,
        "the jump controller never reached Done"
    );
    assert_eq!(out.faults, Faults::NONE);
    assert!((r.z0_m - 0.4).abs() < 0.01, "started at z0 = {}", r.z0_m);
    // near the end of the thrust: the foot leaves the ground within the last fifth of the
    // policy or just after it, while the springs unwind
    assert!(r.left_ground, "never left the ground");
    let t_n = cfg.thrust_duration_s;
    assert!(
        r.t_lift_off_s > 0.8 * t_n && r.t_lift_off_s < 1.15 * t_n,
        "lift-off at {} s is not near the end of the {t_n} s thrust",
        r.t_lift_off_s
    );
    assert!(
        r.jump_height_m() > 0.02,
        "jump height {} m",
        r.jump_height_m()
    );
    assert!(r.touchdown, "never landed");
    let s = &out.samples;
    // it flew: the foot was off the ground during the flight phase
    assert!(
        s.iter()
            .filter(|x| x.phase == phase::FLIGHT)
            .any(|x| x.foot_m[1] > 0.01)
    );
    // it never fell: the base stays well above the foot, the knee inside its range
    assert!(
        s.iter().all(|x| x.base_m[1] - x.foot_m[1] > 0.25),
        "the base came down to the ground"
    );
    assert!(
        s.iter()
            .all(|x| x.joint_rad[1] < -0.05 && x.joint_rad[1] > -2.7)
    );
    // and it settled standing, foot on the ground
    let last = s.last().expect("samples");
    assert!(
        last.base_m[1] > 0.3 && last.foot_m[1].abs() < 0.005,
        "ended at z {} foot {}",
        last.base_m[1],
        last.foot_m[1]
    );
    let moving = s[s.len() - 50..]
        .iter()
        .map(|x| x.joint_vel_radps[1].abs())
        .fold(0.0, f64::max);
    assert!(moving < 0.5, "still moving: knee {moving} rad/s");
}

fn stances(samples: &[TraceSample]) -> Vec<&[TraceSample]> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < samples.len() {
        if samples[i].phase == phase::STANCE {
            let j = (i..samples.len())
                .find(|&j| samples[j].phase != phase::STANCE)
                .unwrap_or(samples.len());
            out.push(&samples[i..j]);
            i = j;
        } else {
            i += 1;
        }
    }
    out
}

#[test]
fn hopping_controller_hops_ten_times_with_bounded_drift() {
    let out = run(Task::Hop, &INITIAL_HOP_THETA);
    assert_eq!(out.outcome, Outcome::Completed);
    assert_eq!(out.faults, Faults::NONE);
    assert!(
        out.hop_steps.len() >= 10,
        "only {} hops",
        out.hop_steps.len()
    );
    let steps = &out.hop_steps[..10];
    assert!(steps.iter().all(|s| s.complete));
    let drift = out
        .samples
        .iter()
        .map(|s| s.base_m[0].abs())
        .fold(0.0, f64::max);
    let clearance = steps[4..]
        .iter()
        .map(|s| s.foot_clearance_m)
        .fold(f64::MAX, f64::min);
    let work: f64 = steps[4..].iter().map(|s| s.motor_work_j).sum::<f64>() / 6.0;
    println!(
        "hopping: max |x| {drift:.3} m, min foot clearance (hops 5–10) {clearance:.3} m, work {work:.2} J/step"
    );
    assert!(drift < 0.3, "drifted {drift} m");
    assert!(clearance > 0.1, "foot clearance {clearance} m");
    assert!(work > 0.0);
    assert!(
        out.samples.iter().all(|s| s.base_m[1] - s.foot_m[1] > 0.2),
        "the base came down to the ground"
    );
}

#[test]
fn locomotion_time_rises_from_minus_one_to_one_over_each_stance() {
    let out = run(Task::Hop, &INITIAL_HOP_THETA);
    let st = stances(&out.samples);
    assert!(st.len() >= 10, "{} stances", st.len());
    let mut worst = 0.0f64;
    for (k, s) in st[..10].iter().enumerate() {
        let eta: Vec<f64> = s.iter().map(|x| x.eta).collect();
        let (first, last) = (eta[0], *eta.last().expect("samples"));
        let drop = eta.windows(2).map(|w| w[0] - w[1]).fold(0.0, f64::max);
        worst = worst.max(drop);
        assert!(first < -0.9, "stance {k} starts at η = {first}");
        assert!(last > 0.9, "stance {k} ends at η = {last}");
        assert!(drop < 0.02, "stance {k}: η fell by {drop}");
        // it passes through the bottom (η ≈ 0) where the base is lowest
        let lowest = s
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.base_m[1].total_cmp(&b.1.base_m[1]))
            .map(|(i, _)| i);
        let eta_at_bottom = eta[lowest.expect("samples")];
        assert!(
            eta_at_bottom.abs() < 0.15,
            "stance {k}: η = {eta_at_bottom} at the lowest point"
        );
    }
    println!("η: largest tick-to-tick decrease over ten stances {worst:.2e}");
}
