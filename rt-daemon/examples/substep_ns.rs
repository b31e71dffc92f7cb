//! Times simulator substeps with the foot in contact and prints one JSON line,
//! `{"ns_per_step": …, "substep_s": …, "steps": …, "contact_fraction": …}`: our half of
//! `scripts/bench-sim-vs-mujoco`.
//!
//! The leg stands on the ground with both drives holding (ω_des = 0), so every timed substep
//! computes contact, springs, stops and the drives. Median of 5 repeats from the same state.

use rt_daemon::sim::model::Model;
use rt_daemon::sim::{SimOptions, Simulator};
use std::time::Instant;

fn arg(args: &[String], name: &str, default: f64) -> f64 {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .map(|v| {
            v.parse()
                .unwrap_or_else(|_| panic!("{name} needs a number, got {v}"))
        })
        .unwrap_or(default)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let dt = arg(&args, "--substep-s", 2.5e-4);
    let steps = arg(&args, "--steps", 200_000.0) as usize;
    let model = Model::default_model();
    let options = SimOptions {
        substep_s: dt,
        ..SimOptions::for_model(&model)
    };
    let probe = Simulator::new(model.clone(), options, Default::default());
    let start = probe.standing_state(0.4, 0.0).expect("a reachable posture");
    let mut sim = Simulator::new(model, options, start);
    for _ in 0..(0.5 / dt) as usize {
        sim.substep();
    }
    let settled = sim.clone();
    let mut times = Vec::new();
    let mut in_contact = 0usize;
    for _ in 0..5 {
        sim = settled.clone();
        let t0 = Instant::now();
        for _ in 0..steps {
            sim.substep();
        }
        times.push(t0.elapsed().as_nanos() as f64 / steps as f64);
        std::hint::black_box(sim.state());
    }
    sim = settled;
    for _ in 0..steps {
        sim.substep();
        in_contact += usize::from(sim.normal_force_n() > 0.0);
    }
    times.sort_by(f64::total_cmp);
    println!(
        "{{\"ns_per_step\": {:.2}, \"substep_s\": {dt}, \"steps\": {steps}, \"contact_fraction\": {:.4}}}",
        times[2],
        in_contact as f64 / steps as f64
    );
}
