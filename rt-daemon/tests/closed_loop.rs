//! The controllers of `controller-core` in closed loop with the simulator, as the daemon will
//! run them (no IPC yet): the hand-made initial jump jumps, flies, lands and settles; the
//! hopping controller hops ten times with bounded drift; η rises from −1 to +1 in every stance.

use controller_core::hop::{HopConfig, initial_hop_policy};
use controller_core::jump::{JumpConfig, JumpPhase, initial_jump_policy};
use controller_core::safety::Faults;
use rt_daemon::backend::SimBackend;
use rt_daemon::rollout::{Sample, hop_phase_code, hop_rollout, jump_phase_code, jump_rollout};
use rt_daemon::sim::model::Model;
use rt_daemon::sim::{SimOptions, Simulator};

fn backend() -> SimBackend {
    let model = Model::default_model();
    let options = SimOptions::for_model(&model);
    SimBackend::new(Simulator::new(model, options, Default::default()))
}

#[test]
fn initial_jump_lifts_off_near_the_end_of_the_thrust_and_lands() {
    let cfg = JumpConfig::default();
    assert_eq!(cfg.start_height_m, 0.4);
    let mut samples = Vec::new();
    let out = jump_rollout(
        &mut backend(),
        cfg,
        initial_jump_policy(cfg.thrust_duration_s),
        5000,
        &mut samples,
    )
    .expect("runs");
    let r = out.record;
    println!(
        "jump: z0 {:.4} m, lift-off at {:.3} s, height {:.1} mm, offset {:.1} mm, {} ticks",
        r.z0_m,
        r.t_lift_off_s,
        r.jump_height_m() * 1e3,
        r.touchdown_offset_m() * 1e3,
        out.ticks
    );
    assert_eq!(out.faults, Faults::NONE);
    assert!((r.z0_m - 0.4).abs() < 0.01, "started at z0 = {}", r.z0_m);
    assert!(r.lift_off, "no lift-off during the thrust");
    assert!(
        r.t_lift_off_s > 0.8 * cfg.thrust_duration_s,
        "lift-off at {} s is not near the end",
        r.t_lift_off_s
    );
    assert!(
        r.jump_height_m() > 0.02,
        "jump height {} m",
        r.jump_height_m()
    );
    assert!(r.touchdown, "never landed");
    assert_eq!(
        out.final_phase,
        JumpPhase::Done,
        "not done after {} ticks",
        out.ticks
    );
    // it flew: the foot was off the ground during the flight phase
    let flight = jump_phase_code(JumpPhase::Flight);
    assert!(
        samples
            .iter()
            .filter(|s| s.phase == flight)
            .any(|s| s.foot_m.1 > 0.01)
    );
    // it never fell: the base stays well above the foot, the joints inside their range
    assert!(
        samples.iter().all(|s| s.base_m.1 - s.foot_m.1 > 0.25),
        "the base came down to the ground"
    );
    assert!(
        samples
            .iter()
            .all(|s| s.joint_rad.knee < -0.05 && s.joint_rad.knee > -2.7)
    );
    // and it settled standing, foot on the ground
    let last = samples.last().expect("samples");
    assert!(
        last.base_m.1 > 0.3 && last.foot_m.1.abs() < 0.005,
        "ended at z {} foot {}",
        last.base_m.1,
        last.foot_m.1
    );
    let tail = &samples[samples.len() - 50..];
    let moving = tail
        .iter()
        .map(|s| s.joint_vel_radps.knee.abs())
        .fold(0.0, f64::max);
    assert!(moving < 0.5, "still moving: knee {moving} rad/s");
}

fn stances(samples: &[Sample]) -> Vec<&[Sample]> {
    let stance = hop_phase_code(controller_core::hop::HopPhase::Stance);
    let mut out = Vec::new();
    let mut i = 0;
    while i < samples.len() {
        if samples[i].phase == stance {
            let j = (i..samples.len())
                .find(|&j| samples[j].phase != stance)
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
    let mut samples = Vec::new();
    let out = hop_rollout(
        &mut backend(),
        HopConfig::default(),
        initial_hop_policy(),
        10,
        0.1,
        20_000,
        &mut samples,
    )
    .expect("runs");
    assert_eq!(out.faults, Faults::NONE);
    assert!(out.steps.len() >= 10, "only {} hops", out.steps.len());
    let steps = &out.steps[..10];
    assert!(steps.iter().all(|s| s.complete));
    let drift = samples.iter().map(|s| s.base_m.0.abs()).fold(0.0, f64::max);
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
    // the base never came down to the ground
    assert!(samples.iter().all(|s| s.base_m.1 - s.foot_m.1 > 0.2));
}

#[test]
fn locomotion_time_rises_from_minus_one_to_one_over_each_stance() {
    let mut samples = Vec::new();
    hop_rollout(
        &mut backend(),
        HopConfig::default(),
        initial_hop_policy(),
        10,
        0.1,
        20_000,
        &mut samples,
    )
    .expect("runs");
    let st = stances(&samples);
    assert!(st.len() >= 10, "{} stances", st.len());
    for (k, s) in st[..10].iter().enumerate() {
        let eta: Vec<f64> = s.iter().map(|x| x.eta).collect();
        let first = eta[0];
        let last = *eta.last().expect("samples");
        let worst_drop = eta.windows(2).map(|w| w[0] - w[1]).fold(0.0, f64::max);
        assert!(first < -0.9, "stance {k} starts at η = {first}");
        assert!(last > 0.9, "stance {k} ends at η = {last}");
        assert!(worst_drop < 0.02, "stance {k}: η fell by {worst_drop}");
        // it passes through the bottom (η ≈ 0) where the base is lowest
        let lowest = s
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.base_m.1.total_cmp(&b.1.base_m.1))
            .map(|(i, _)| i);
        let eta_at_bottom = eta[lowest.expect("samples")];
        assert!(
            eta_at_bottom.abs() < 0.15,
            "stance {k}: η = {eta_at_bottom} at the lowest point"
        );
    }
}
