//! The foot slips when the traction it needs exceeds μ·F_n, and sticks otherwise: the paper's
//! longest jumps are limited by exactly this, so a simulator without slip would overstate them.
//! The standing leg turns its hip motor by 0.15 rad (1 rad/s for 0.15 s), winding the hip
//! spring to ≈ 10 Nm; on the default ground (μ = 0.8) the foot
//! stays put, on an icy one (μ = 0.05) it slides.

use controller_core::Command;
use rt_daemon::sim::model::Model;
use rt_daemon::sim::{SimOptions, Simulator};

/// Foot travel while on the ground, and ticks with slip.
fn foot_travel(friction: f64) -> (f64, usize) {
    let mut model = Model::default_model();
    model.ground.friction = friction;
    let options = SimOptions::for_model(&model);
    let probe = Simulator::new(model.clone(), options, Default::default());
    let start = probe.standing_state(0.4, 0.0).expect("reachable");
    let mut sim = Simulator::new(model, options, start);
    for _ in 0..200 {
        sim.tick(); // settle
    }
    let x0 = sim.foot_centre().0;
    let mut travel: f64 = 0.0;
    let mut slips = 0;
    sim.set_command(Command::new(1.0, 0.0));
    for _ in 0..150 {
        sim.tick();
        if sim.normal_force_n() > 0.0 {
            travel = travel.max((sim.foot_centre().0 - x0).abs());
            slips += usize::from(sim.slipping());
        }
    }
    (travel, slips)
}

#[test]
fn foot_sticks_on_grippy_ground_and_slips_on_ice() {
    let (stick, stick_slips) = foot_travel(0.8);
    let (slide, slide_slips) = foot_travel(0.05);
    println!(
        "foot travel in contact: μ = 0.8: {stick:.4} m ({stick_slips} slipping ticks); μ = 0.05: {slide:.4} m ({slide_slips})"
    );
    assert!(stick < 0.005, "slid {stick} m on μ = 0.8");
    assert!(slide > 0.02, "only {slide} m on μ = 0.05");
    assert!(slide_slips > 10);
}
