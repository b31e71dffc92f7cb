//! The executor keeps the end of a jump's prepare phase (it does not depend on the policy) and
//! starts later jumps with the same settings from there. Guards that this is only an
//! optimisation: the trace of a jump started from the cache is bit for bit the trace of the
//! same jump prepared from scratch, for another policy than the one that filled the cache.

use rt_daemon::backend::SimBackend;
use rt_daemon::daemon::executor::{Executor, RobotParams, TickOutcome};
use rt_daemon::sim::model::Model;
use rt_daemon::sim::{SimOptions, Simulator};
use shm_schema::{MAX_TRACE_SAMPLES, RolloutRequest, Task, TraceSample};

fn executor(model: &Model) -> Executor<SimBackend> {
    let options = SimOptions::for_model(model);
    Executor::new(
        SimBackend::new(Simulator::new(model.clone(), options, Default::default())),
        RobotParams::default(),
        MAX_TRACE_SAMPLES,
    )
}

fn jump(exec: &mut Executor<SimBackend>, params: &[f64]) -> Vec<TraceSample> {
    let req = RolloutRequest::new(Task::VerticalJump, 1, params)
        .validate()
        .expect("valid");
    let mut samples = vec![TraceSample::default(); MAX_TRACE_SAMPLES];
    exec.start(&req).expect("starts");
    loop {
        if let TickOutcome::Finished { samples: n, .. } = exec.tick(&mut samples).expect("ticks") {
            samples.truncate(n);
            return samples;
        }
    }
}

fn bits(t: &[TraceSample]) -> Vec<u64> {
    t.iter()
        .flat_map(|s| {
            [
                s.t_s.to_bits(),
                s.base_m[1].to_bits(),
                s.joint_rad[1].to_bits(),
                s.w_des_radps[0].to_bits(),
                u64::from(s.phase),
            ]
        })
        .collect()
}

#[test]
fn a_jump_from_the_cached_prepare_phase_is_bit_identical() {
    for model in [Model::default_model(), Model::hardware_twin()] {
        let initial = controller_core::jump::INITIAL_JUMP_THETA;
        let mut other = initial;
        other[3] += 1.5;
        other[8] -= 2.0;
        let mut cached = executor(&model);
        let _ = jump(&mut cached, &initial);
        let settings = RolloutRequest::new(Task::VerticalJump, 1, &initial).settings;
        assert!(
            cached.has_prepared(&settings),
            "{}: the first jump filled no cache",
            model.name
        );
        let from_cache = jump(&mut cached, &other);
        let fresh = jump(&mut executor(&model), &other);
        assert_eq!(from_cache.len(), fresh.len(), "{}", model.name);
        assert_eq!(
            bits(&from_cache),
            bits(&fresh),
            "{}: the cached start changed the trace",
            model.name
        );
        // other settings do not use it
        let mut lower = RolloutRequest::new(Task::VerticalJump, 1, &initial).settings;
        lower.start_height_m = 0.35;
        assert!(!cached.has_prepared(&lower));
    }
}
