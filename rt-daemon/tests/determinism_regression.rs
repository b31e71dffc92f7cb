//! Same inputs, same trajectory, bit for bit (checked with `to_bits`): the learner compares
//! rollouts that differ only by their exploration noise, so the simulator must add none. Also
//! guards energy conservation with the drives off and no contact at the default substep (the
//! semi-implicit Euler error oscillates but must not drift).

mod common;

use common::scenario;
use controller_core::Joints;
use rt_daemon::scenario::Scenario;
use rt_daemon::sim::model::Model;
use rt_daemon::sim::{SimOptions, Simulator, State};

#[test]
fn same_inputs_give_bit_identical_trajectories() {
    for name in ["drop_hold.toml", "flight_passive.toml"] {
        let s = Scenario::load(&scenario(name)).expect("valid");
        let (a, b) = (s.rows().expect("runs"), s.rows().expect("runs"));
        assert_eq!(a.len(), b.len());
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(x.to_string(), y.to_string());
            assert_eq!(x.state.z.to_bits(), y.state.z.to_bits());
            assert_eq!(x.state.joint.knee.to_bits(), y.state.joint.knee.to_bits());
            assert_eq!(x.e_total.to_bits(), y.e_total.to_bits());
        }
    }
}

#[test]
fn noisy_twin_is_deterministic_per_seed() {
    let model = Model::hardware_twin();
    let options = SimOptions::for_model(&model);
    let mut a = Simulator::new(
        model.clone(),
        options,
        State {
            z: 1.0,
            ..State::default()
        },
    );
    let mut b = a.clone();
    for _ in 0..50 {
        a.tick();
        b.tick();
        let (sa, sb) = (a.sensors(), b.sensors());
        assert_eq!(sa.joint_rad.knee.to_bits(), sb.joint_rad.knee.to_bits());
        assert_eq!(sa.dz_mps.to_bits(), sb.dz_mps.to_bits());
    }
}

#[test]
fn energy_is_conserved_without_drives_and_contact() {
    // no stops either: "with the drives off, no contact, no damping and no stops" (model.md)
    let mut model = Model::default_model();
    model.joint_stops.stiffness_nm_per_rad = 0.0;
    model.joint_stops.damping_nms_per_rad = 0.0;
    let options = SimOptions {
        contact: false,
        drives: false,
        ..SimOptions::for_model(&model)
    };
    let start = State {
        z: 2.0,
        joint: Joints::new(0.3, -0.9),
        motor: Joints::new(0.4, -1.05),
        dx: 0.3,
        joint_vel: Joints::new(2.0, -3.0),
        ..State::default()
    };
    let mut sim = Simulator::new(model, options, start);
    let e0 = sim.energy_j();
    let mut first = 0.0f64;
    let mut last = 0.0f64;
    for k in 0..2000 {
        sim.tick();
        let dev = (sim.energy_j() - e0).abs();
        if k < 1000 {
            first = first.max(dev);
        } else {
            last = last.max(dev);
        }
    }
    assert!(
        first < 2e-3 * e0,
        "energy error {first} J of {e0} J in the first second"
    );
    assert!(
        last < 2.0 * first + 1e-9,
        "energy drifts: {first} J → {last} J"
    );
}
