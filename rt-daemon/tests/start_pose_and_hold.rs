//! The leg outside a rollout and at its start, on the simulator with the leg left where it is
//! (`SimStart::AsLeft`, as a robot would be): the start-pose gate brings a folded leg to the
//! jump's start posture at the motion rate and then jumps as a placed leg does; a blocked leg is
//! rejected with its error and never gets a thrust; a hop started standing is rejected at once
//! (its hanging start is the operator's); the held leg stays where it is; stand, lower and jog
//! stay within their rate and the joint ranges, tick by tick.

use controller_core::Joints;
use controller_core::jump::INITIAL_JUMP_THETA;
use controller_core::motion::Joint;
use controller_core::safety::SafetyLimits;
use rt_daemon::backend::{SimBackend, SimStart};
use rt_daemon::daemon::executor::{Executor, RobotParams, TickOutcome};
use rt_daemon::daemon::motion::{Goal, MotionConfig};
use rt_daemon::sim::model::Model;
use rt_daemon::sim::{SimOptions, Simulator};
use shm_schema::{
    MAX_TRACE_SAMPLES, MotionKind, Outcome, RejectReason, Rejection, RolloutRequest, Task,
    TraceSample, phase,
};

/// An executor on `model` whose leg stands with the base at `z_m` and is left there.
fn standing_at(model: Model, z_m: f64, motion: MotionConfig) -> Executor<SimBackend> {
    let options = SimOptions::for_model(&model);
    let mut sim = Simulator::new(model, options, Default::default());
    let state = sim.standing_state(z_m, 0.0).expect("reachable");
    sim.reset(state);
    let mut backend = SimBackend::new(sim);
    backend.start = SimStart::AsLeft;
    Executor::new(backend, RobotParams::default(), MAX_TRACE_SAMPLES).with_motion(motion)
}

/// What a rollout did, tick by tick.
struct Run {
    result: TickOutcome,
    samples: Vec<TraceSample>,
    /// Joint velocities and angles of the ticks the gate moved the leg.
    gate: Vec<([f64; 2], Joints)>,
}

fn run(exec: &mut Executor<SimBackend>, task: Task, params: &[f64]) -> Run {
    let req = RolloutRequest::new(task, 1, params)
        .validate()
        .expect("valid");
    exec.start(&req).expect("starts");
    let mut samples = vec![TraceSample::default(); MAX_TRACE_SAMPLES];
    let mut gate = Vec::new();
    loop {
        let out = exec.tick(&mut samples).expect("ticks");
        // a tick the gate moved the leg in (the gate is still there after it)
        if exec.motion_status().0 == MotionKind::StartPose {
            let s = exec.last_sensors();
            gate.push(([s.joint_vel_radps.hip, s.joint_vel_radps.knee], s.joint_rad));
        }
        if let TickOutcome::Finished { samples: n, .. } = out {
            samples.truncate(n);
            return Run {
                result: out,
                samples,
                gate,
            };
        }
    }
}

fn jump_height(samples: &[TraceSample]) -> f64 {
    let z0 = samples
        .iter()
        .find(|s| s.phase == phase::THRUST)
        .expect("a thrust")
        .base_m[1];
    samples.iter().map(|s| s.base_m[1]).fold(f64::MIN, f64::max) - z0
}

#[test]
fn a_folded_leg_is_brought_to_the_start_posture_slowly_and_then_jumps_as_a_placed_one() {
    let motion = MotionConfig::default();
    // placed at the start pose: the gate passes on the first tick
    let mut placed = standing_at(Model::default_model(), 0.4, motion);
    let at_pose = run(&mut placed, Task::VerticalJump, &INITIAL_JUMP_THETA);
    assert_eq!(at_pose.gate.len(), 0, "a placed leg waits at no gate");
    // folded: base 8 cm low
    let mut folded = standing_at(Model::default_model(), 0.32, motion);
    let moved = run(&mut folded, Task::VerticalJump, &INITIAL_JUMP_THETA);
    assert!(
        matches!(
            moved.result,
            TickOutcome::Finished {
                outcome: Outcome::Completed,
                ..
            }
        ),
        "{:?}",
        moved.result
    );
    let fastest = moved
        .gate
        .iter()
        .flat_map(|(v, _)| v.iter().map(|w| w.abs()))
        .fold(0.0, f64::max);
    let (h0, h1) = (jump_height(&at_pose.samples), jump_height(&moved.samples));
    println!(
        "gate: {} ticks, fastest joint {fastest:.3} rad/s (rate {} rad/s); jump from the pose {:.1} mm, after the gate {:.1} mm",
        moved.gate.len(),
        motion.limits.rate_radps,
        h0 * 1e3,
        h1 * 1e3
    );
    assert!(moved.gate.len() > 50, "the gate moved the leg");
    assert!(
        fastest <= 1.25 * motion.limits.rate_radps,
        "the approach ran at {fastest} rad/s"
    );
    // the thrust started at the posture: the same jump within a few per cent
    assert!((h1 - h0).abs() <= 0.05 * h0, "{h0} vs {h1}");
}

#[test]
fn a_blocked_leg_is_rejected_with_its_error_and_never_gets_a_thrust() {
    let mut model = Model::default_model();
    // the knee cannot extend past −1.6 rad: the jump's start posture (−1.29) is out of reach
    model.joint_stops.knee_max_rad = -1.6;
    let motion = MotionConfig {
        start_timeout_s: 2.0,
        ..MotionConfig::default()
    };
    let mut exec = standing_at(model, 0.3, motion);
    let q0 = exec.backend.sim.state().joint;
    assert!(q0.knee < -1.6, "starts folded: {q0:?}");
    let out = run(&mut exec, Task::VerticalJump, &INITIAL_JUMP_THETA);
    let TickOutcome::Finished {
        outcome: Outcome::Rejected,
        samples: 0,
        rejection: Some(r),
        ..
    } = out.result
    else {
        panic!("{:?}", out.result);
    };
    assert_eq!(r.reason, RejectReason::StartPoseNotReached);
    let (hip, knee) = Rejection::pair(r.detail);
    println!("rejected: {r}");
    // the knee short of its target by the stop's distance (the posture's −1.415 rad against
    // the stop at −1.6), and the gate gave up at its time limit
    assert!((knee - (1.6 - 1.415)).abs() < 0.03, "knee error {knee}");
    assert!(hip.abs() < 1.0, "hip error {hip}");
    assert_eq!(out.gate.len(), 2000);
    assert!(out.samples.is_empty(), "nothing was played");
}

#[test]
fn a_hop_started_standing_is_rejected_at_once_with_what_to_do() {
    let mut exec = standing_at(Model::default_model(), 0.4, MotionConfig::default());
    let out = run(
        &mut exec,
        Task::Hop,
        &controller_core::hop::INITIAL_HOP_THETA,
    );
    let TickOutcome::Finished {
        outcome: Outcome::Rejected,
        rejection: Some(r),
        ..
    } = out.result
    else {
        panic!("{:?}", out.result);
    };
    assert_eq!(r.reason, RejectReason::HangingStartMissing);
    assert!(r.to_string().contains("hang the leg"), "{r}");
    assert!(out.gate.len() <= 1, "rejected on its first tick");
}

/// Ticks of the held leg until the operator's motion arrived (and `settle` ticks more), each
/// tick's joints checked against the ranges and the rate: the setpoint keeps the rate exactly
/// (controller-core's tests), the leg follows it within 30 % (lowering under its weight is the
/// worst, about 24 %).
fn follow(exec: &mut Executor<SimBackend>, rate: f64, settle: usize) -> usize {
    let ranges = SafetyLimits::default();
    let mut ticks = 0;
    let mut fastest: f64 = 0.0;
    let mut after = 0;
    while after < settle {
        exec.hold_tick(true).expect("ticks");
        let s = exec.last_sensors();
        for (v, q, (lo, hi)) in [
            (s.joint_vel_radps.hip, s.joint_rad.hip, ranges.hip_range_rad),
            (
                s.joint_vel_radps.knee,
                s.joint_rad.knee,
                ranges.knee_range_rad,
            ),
        ] {
            fastest = fastest.max(v.abs());
            assert!(v.abs() <= 1.3 * rate, "tick {ticks}: {v} rad/s");
            assert!(q > lo && q < hi, "tick {ticks}: {q} rad outside the range");
        }
        ticks += 1;
        assert!(ticks < 20_000, "never arrived");
        if exec.motion_status().1 {
            after += 1;
        }
    }
    println!("fastest joint {fastest:.3} rad/s (setpoint rate {rate} rad/s)");
    ticks
}

#[test]
fn the_held_leg_stays_and_stand_lower_and_jog_keep_their_rate_and_ranges() {
    let motion = MotionConfig::default();
    let mut exec = standing_at(Model::default_model(), 0.4, motion);
    let drift_of = |exec: &mut Executor<SimBackend>, held: bool| {
        let tick = |exec: &mut Executor<SimBackend>| {
            if held {
                exec.hold_tick(true).expect("ticks");
            } else {
                exec.still().expect("ticks");
            }
        };
        tick(exec);
        let q0 = exec.last_sensors().joint_rad;
        for _ in 0..3000 {
            tick(exec);
        }
        let q = exec.last_sensors().joint_rad;
        (q.hip - q0.hip).abs().max((q.knee - q0.knee).abs())
    };
    let held = drift_of(&mut exec, true);
    // on the simulator the drives' velocity loop holds a motor at zero velocity without
    // drifting (a real one drifts under the springs' load): here the comparison only shows the
    // position loop does not move the leg more than that
    let mut unheld = standing_at(Model::default_model(), 0.4, motion);
    let zero_velocity = drift_of(&mut unheld, false);
    println!(
        "3 s standing: joints moved {held:.4} rad held, {zero_velocity:.4} rad at zero velocity"
    );
    assert!(
        held < 0.01 && held < 2.0 * zero_velocity,
        "held: {held} rad"
    );
    assert_eq!(exec.motion_status().0, MotionKind::Hold);

    exec.set_goal(Goal::Lower);
    let ticks = follow(&mut exec, motion.limits.rate_radps, 1500);
    let s = *exec.last_sensors();
    println!(
        "lowered in {ticks} ticks to {:?}, base z {:.3} m",
        s.joint_rad, s.z_m
    );
    assert!((s.joint_rad.knee - motion.rest_rad.knee).abs() < 0.05);
    assert!((s.joint_rad.hip - motion.rest_rad.hip).abs() < 0.05);
    assert_eq!(exec.motion_status().0, MotionKind::Lower);

    exec.set_goal(Goal::Stand);
    follow(&mut exec, motion.limits.rate_radps, 1500);
    let s = *exec.last_sensors();
    println!("stood to {:?}, base z {:.3} m", s.joint_rad, s.z_m);
    assert!((s.joint_rad.knee - motion.stand_rad.knee).abs() < 0.05);
    assert!((s.z_m - 0.4).abs() < 0.02, "base at {}", s.z_m);

    let before = s.joint_rad;
    exec.set_goal(Goal::Jog {
        joint: Joint::Knee,
        velocity_radps: -0.3,
        duration_s: 1.0,
    });
    follow(&mut exec, 0.3, 1500);
    let after = exec.last_sensors().joint_rad;
    println!("jogged the knee: {before:?} → {after:?}");
    assert!(((after.knee - before.knee) + 0.3).abs() < 0.05);
    // the hip held, but on the ground the knee's motion moves the body and the hip with it
    assert!((after.hip - before.hip).abs() < 0.1);
}

/// A stop in flight: the hold takes the leg over while it moves, brakes it at the slow-motion
/// motor speed without feeding forward the springs' momentary load, and holds it once at rest.
#[test]
fn a_leg_stopped_in_flight_is_braked_slowly_and_held_at_rest() {
    let motion = MotionConfig::default();
    let mut exec = standing_at(Model::default_model(), 0.4, motion);
    let req = RolloutRequest::new(Task::VerticalJump, 1, &INITIAL_JUMP_THETA)
        .validate()
        .expect("valid");
    exec.start(&req).expect("starts");
    let mut samples = vec![TraceSample::default(); MAX_TRACE_SAMPLES];
    let mut i = 0;
    loop {
        exec.tick(&mut samples).expect("ticks");
        if samples[i].phase == phase::FLIGHT {
            break;
        }
        i += 1;
        assert!(i < 5000, "never flew");
    }
    // the stop
    exec.abort();
    let mut fastest: f64 = 0.0;
    let mut held_at = None;
    for k in 0..5000 {
        let faults = exec.hold_tick(true).expect("ticks");
        assert!(!faults.any(), "tick {k}: {faults:?}");
        let s = exec.last_sensors();
        // after the drives' own response to the new command (their velocity loop, ≈ 30 Hz)
        if k >= 100 {
            fastest = fastest
                .max(s.motor_vel_radps.hip.abs())
                .max(s.motor_vel_radps.knee.abs());
        }
        if held_at.is_none() && exec.motion_status().1 {
            held_at = Some(k);
        }
    }
    let s = exec.last_sensors();
    println!(
        "stopped in flight: motors at most {fastest:.2} rad/s from 0.1 s after the stop, held after {held_at:?} ms, base z {:.3} m",
        s.z_m
    );
    assert!(held_at.is_some(), "never came to rest and held");
    assert!(s.joint_vel_radps.hip.abs() < 0.05 && s.joint_vel_radps.knee.abs() < 0.05);
    // the motors were moving at the stop (the jump's flight posture, up to the drives' 10
    // rad/s), then no faster than the slow motions' motor speed plus what the landing's impact
    // pushes through the springs (3.9 against 3 rad/s measured)
    assert!(fastest <= 1.5 * motion.limits.max_motor_radps, "{fastest}");
}

/// A stand sent while the drives walk up (not yet following) is taken once they follow.
#[test]
fn a_motion_sent_before_the_drives_follow_is_taken_when_they_do() {
    let mut exec = standing_at(Model::default_model(), 0.35, MotionConfig::default());
    exec.set_goal(Goal::Stand);
    for _ in 0..20 {
        exec.hold_tick(false).expect("ticks");
    }
    assert_eq!(exec.motion_status().0, MotionKind::None);
    exec.hold_tick(true).expect("ticks");
    assert_eq!(exec.motion_status().0, MotionKind::Stand);
}
