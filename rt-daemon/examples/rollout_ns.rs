//! Times whole rollouts of the initial policies in process (no IPC, no pacing): the compute
//! floor of a rollout, to set beside `scripts/bench-rollouts`. Prints one JSON line.

use rt_daemon::backend::SimBackend;
use rt_daemon::daemon::executor::RobotParams;
use rt_daemon::rollout;
use rt_daemon::sim::model::Model;
use rt_daemon::sim::{SimOptions, Simulator};
use shm_schema::{RolloutRequest, Task};
use std::time::Instant;

fn main() {
    let model = Model::default_model();
    let options = SimOptions::for_model(&model);
    let mut out = Vec::new();
    for task in [Task::VerticalJump, Task::Hop] {
        let params = match task {
            Task::Hop => controller_core::hop::INITIAL_HOP_THETA.to_vec(),
            _ => controller_core::jump::INITIAL_JUMP_THETA.to_vec(),
        };
        let req = RolloutRequest::new(task, 1, &params);
        let n = 50;
        let t0 = Instant::now();
        let mut ticks = 0;
        for _ in 0..n {
            let backend =
                SimBackend::new(Simulator::new(model.clone(), options, Default::default()));
            ticks += rollout::run(backend, RobotParams::default(), &req)
                .expect("runs")
                .samples
                .len();
        }
        let us = t0.elapsed().as_secs_f64() * 1e6 / n as f64;
        out.push(format!(
            "\"{}\": {{\"rollout_us\": {us:.1}, \"ticks\": {}, \"ns_per_tick\": {:.1}}}",
            task.name(),
            ticks / n,
            us * 1e3 / (ticks / n) as f64
        ));
    }
    println!("{{{}}}", out.join(", "));
}
