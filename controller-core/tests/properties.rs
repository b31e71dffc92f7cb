//! Property tests of the controllers' contract with the daemon: for any finite sensor input
//! they return finite commands within the limits; a non-finite input gives the safe command
//! and a latched fault.
//!
//! Two kinds of input: plausible random walks (deflections below the over-torque limit, so no
//! fault masks the controller's own output) that start from a settled stance and therefore
//! drive the jump controller through thrust, flight and stopping and the hopping controller
//! through its stances and flights; and arbitrary finite values, extremes included, where a
//! fault (and the safe command) is an acceptable answer but a non-finite or unlimited command
//! is not.

use controller_core::hop::{HopConfig, HopController, HopPhase, initial_hop_policy};
use controller_core::jump::{JumpConfig, JumpController, JumpPhase, initial_jump_policy};
use controller_core::safety::{Faults, SafetyLimits};
use controller_core::{Command, Joints, Sensors};
use proptest::prelude::*;

/// One step of a random walk: changes to add to the previous tick's sensors.
#[derive(Debug, Clone)]
struct Step {
    dz: f64,
    dx: f64,
    vel: [f64; 4],
    joint: [f64; 2],
    deflection: [f64; 2],
    drop: bool,
}

fn step() -> impl Strategy<Value = Step> {
    (
        -3.0..3.0f64,
        -1.0..1.0f64,
        proptest::array::uniform4(-20.0..20.0f64),
        proptest::array::uniform2(-0.05..0.05f64),
        proptest::array::uniform2(-0.35..0.35f64),
        proptest::bool::weighted(0.05),
    )
        .prop_map(|(dz, dx, vel, joint, deflection, drop)| Step {
            dz,
            dx,
            vel,
            joint,
            deflection,
            drop,
        })
}

/// The walk: a plausible leg state moving by random steps (positions integrate the random
/// velocities), joint angles kept inside their range, spring deflections below 0.7 rad.
fn walk(start: Sensors, steps: &[Step], dt: f64) -> Vec<Sensors> {
    let mut s = start;
    steps
        .iter()
        .map(|st| {
            s.dz_mps = st.dz;
            s.dx_mps = st.dx;
            s.z_m = (s.z_m + st.dz * dt).clamp(0.15, 1.0);
            s.x_m = (s.x_m + st.dx * dt).clamp(-1.0, 1.0);
            s.joint_vel_radps = Joints::new(st.vel[0], st.vel[1]);
            s.motor_vel_radps = Joints::new(st.vel[2], st.vel[3]);
            s.joint_rad = Joints::new(
                (s.joint_rad.hip + st.joint[0]).clamp(-1.5, 1.5),
                (s.joint_rad.knee + st.joint[1]).clamp(-2.6, -0.1),
            );
            let d = if st.drop { [0.0, 0.0] } else { st.deflection };
            s.motor_rad = Joints::new(s.joint_rad.hip + d[0], s.joint_rad.knee + d[1]);
            s
        })
        .collect()
}

fn standing() -> Sensors {
    let q = Joints::new(0.707, -1.414);
    Sensors {
        z_m: 0.4,
        joint_rad: q,
        motor_rad: Joints::new(q.hip, q.knee + 0.15),
        ..Default::default()
    }
}

fn check(
    cmd: Command,
    s: &Sensors,
    faults: Faults,
    limits: &SafetyLimits,
) -> Result<(), TestCaseError> {
    let w = cmd.w_des_radps;
    prop_assert!(w.is_finite(), "non-finite command {cmd:?} for {s:?}");
    prop_assert!(
        w.hip.abs() <= limits.w_max_radps && w.knee.abs() <= limits.w_max_radps,
        "{cmd:?}"
    );
    if faults.any() {
        prop_assert_eq!(cmd, Command::SAFE);
    }
    // a motor or joint at the end of its range is never driven further
    for (v, motor, joint, (lo, hi)) in [
        (
            w.hip,
            s.motor_rad.hip,
            s.joint_rad.hip,
            limits.hip_range_rad,
        ),
        (
            w.knee,
            s.motor_rad.knee,
            s.joint_rad.knee,
            limits.knee_range_rad,
        ),
    ] {
        if motor >= hi || joint >= hi {
            prop_assert!(v <= 0.0, "driven past the upper end: {cmd:?} for {s:?}");
        }
        if motor <= lo || joint <= lo {
            prop_assert!(v >= 0.0, "driven past the lower end: {cmd:?} for {s:?}");
        }
    }
    Ok(())
}

fn any_finite() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => -5.0..5.0f64,
        1 => proptest::num::f64::NORMAL | proptest::num::f64::SUBNORMAL | proptest::num::f64::ZERO,
    ]
}

fn arbitrary_sensors() -> impl Strategy<Value = Sensors> {
    proptest::collection::vec(any_finite(), 12).prop_map(|v| Sensors {
        x_m: v[0],
        z_m: v[1],
        dx_mps: v[2],
        dz_mps: v[3],
        joint_rad: Joints::new(v[4], v[5]),
        joint_vel_radps: Joints::new(v[6], v[7]),
        motor_rad: Joints::new(v[8], v[9]),
        motor_vel_radps: Joints::new(v[10], v[11]),
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// From a settled stance into the thrust, then a random walk through the other phases.
    #[test]
    fn jump_commands_are_finite_and_limited(steps in proptest::collection::vec(step(), 200..3000)) {
        let cfg = JumpConfig::default();
        let mut c = JumpController::new(cfg, initial_jump_policy(cfg.thrust_duration_s)).expect("valid");
        let still = standing();
        for _ in 0..150 {
            check(c.step(&still, 1e-3), &still, c.faults(), &cfg.limits)?;
        }
        prop_assert_eq!(c.phase(), JumpPhase::Thrust);
        for s in walk(still, &steps, 1e-3) {
            let cmd = c.step(&s, 1e-3);
            check(cmd, &s, c.faults(), &cfg.limits)?;
            prop_assert_eq!(c.faults(), Faults::NONE, "a plausible input latched a fault");
        }
    }

    /// Falling into a stance, then a random walk that keeps making and breaking contact.
    #[test]
    fn hop_commands_are_finite_and_limited(steps in proptest::collection::vec(step(), 200..3000)) {
        let cfg = HopConfig::default();
        let mut c = HopController::new(cfg, initial_hop_policy()).expect("valid");
        let mut landing = standing();
        landing.dz_mps = -1.0;
        landing.z_m = 0.35;
        for _ in 0..3 {
            check(c.step(&landing, 1e-3), &landing, c.faults(), &cfg.limits)?;
        }
        prop_assert_eq!(c.phase(), HopPhase::Stance);
        for s in walk(landing, &steps, 1e-3) {
            let cmd = c.step(&s, 1e-3);
            check(cmd, &s, c.faults(), &cfg.limits)?;
            prop_assert_eq!(c.faults(), Faults::NONE, "a plausible input latched a fault");
            prop_assert!(c.eta().is_finite() && c.eta().abs() <= 1.0);
            prop_assert!(c.virtual_force_n().iter().all(|f| f.is_finite()));
        }
    }

    /// Anything finite, extremes included: a fault is allowed, a bad command is not.
    #[test]
    fn arbitrary_finite_input_gives_finite_limited_commands(
        ticks in proptest::collection::vec(arbitrary_sensors(), 1..300),
        dt in 1e-4..2e-3f64,
    ) {
        let jc = JumpConfig::default();
        let hc = HopConfig::default();
        let mut jump = JumpController::new(jc, initial_jump_policy(jc.thrust_duration_s)).expect("valid");
        let mut hop = HopController::new(hc, initial_hop_policy()).expect("valid");
        for s in &ticks {
            check(jump.step(s, dt), s, jump.faults(), &jc.limits)?;
            check(hop.step(s, dt), s, hop.faults(), &hc.limits)?;
            prop_assert!(hop.eta().is_finite());
        }
    }

    #[test]
    fn a_non_finite_input_gives_the_safe_command_and_a_fault(
        prefix in proptest::collection::vec(step(), 0..200),
        field in 0usize..12,
        value in prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(f64::NEG_INFINITY)],
    ) {
        let walked = walk(standing(), &prefix, 1e-3);
        let mut bad = walked.last().copied().unwrap_or_else(standing);
        let after = bad;
        let slot = match field {
            0 => &mut bad.x_m, 1 => &mut bad.z_m, 2 => &mut bad.dx_mps, 3 => &mut bad.dz_mps,
            4 => &mut bad.joint_rad.hip, 5 => &mut bad.joint_rad.knee,
            6 => &mut bad.joint_vel_radps.hip, 7 => &mut bad.joint_vel_radps.knee,
            8 => &mut bad.motor_rad.hip, 9 => &mut bad.motor_rad.knee,
            10 => &mut bad.motor_vel_radps.hip, _ => &mut bad.motor_vel_radps.knee,
        };
        *slot = value;
        let cfg = JumpConfig::default();
        let mut jump = JumpController::new(cfg, initial_jump_policy(cfg.thrust_duration_s)).expect("valid");
        let mut hop = HopController::new(HopConfig::default(), initial_hop_policy()).expect("valid");
        for s in &walked {
            jump.step(s, 1e-3);
            hop.step(s, 1e-3);
        }
        prop_assert_eq!(jump.step(&bad, 1e-3), Command::SAFE);
        prop_assert_eq!(hop.step(&bad, 1e-3), Command::SAFE);
        prop_assert!(jump.faults().contains(Faults::NON_FINITE_SENSOR));
        prop_assert!(hop.faults().contains(Faults::NON_FINITE_SENSOR));
        // latched: good input afterwards still gets the safe command
        prop_assert_eq!(jump.step(&after, 1e-3), Command::SAFE);
        prop_assert_eq!(hop.step(&after, 1e-3), Command::SAFE);
    }
}

/// The random walks do reach every phase (otherwise the properties above would test less than
/// they claim).
#[test]
fn the_walks_visit_every_phase() {
    use proptest::strategy::ValueTree;
    use proptest::test_runner::TestRunner;
    let mut runner = TestRunner::deterministic();
    let (mut jump_phases, mut hop_phases) = (
        std::collections::HashSet::new(),
        std::collections::HashSet::new(),
    );
    for _ in 0..20 {
        let steps = proptest::collection::vec(step(), 4000)
            .new_tree(&mut runner)
            .expect("a tree")
            .current();
        let cfg = JumpConfig::default();
        let mut c =
            JumpController::new(cfg, initial_jump_policy(cfg.thrust_duration_s)).expect("valid");
        for _ in 0..150 {
            c.step(&standing(), 1e-3);
        }
        for s in walk(standing(), &steps, 1e-3) {
            c.step(&s, 1e-3);
            jump_phases.insert(format!("{:?}", c.phase()));
        }
        let mut h = HopController::new(HopConfig::default(), initial_hop_policy()).expect("valid");
        for s in walk(standing(), &steps, 1e-3) {
            h.step(&s, 1e-3);
            hop_phases.insert(format!("{:?}", h.phase()));
        }
    }
    for p in ["Thrust", "Flight", "Stopping", "Done"] {
        assert!(
            jump_phases.contains(p),
            "jump walks never reached {p}: {jump_phases:?}"
        );
    }
    for p in ["Flight", "Stance"] {
        assert!(
            hop_phases.contains(p),
            "hop walks never reached {p}: {hop_phases:?}"
        );
    }
}
