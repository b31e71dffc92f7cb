//! Property tests of the controllers' contract with the daemon: for any finite sensor input
//! they return finite commands within the limits; a non-finite input gives the safe command
//! and a latched fault. Sequences of random ticks drive the controllers through their phases.

use controller_core::hop::{HopConfig, HopController, initial_hop_policy};
use controller_core::jump::{JumpConfig, JumpController, initial_jump_policy};
use controller_core::safety::{Faults, SafetyLimits};
use controller_core::{Command, Joints, Sensors};
use proptest::prelude::*;

fn any_finite() -> impl Strategy<Value = f64> {
    prop_oneof![
        8 => -5.0..5.0f64,
        1 => -1e3..1e3f64,
        1 => proptest::num::f64::NORMAL | proptest::num::f64::SUBNORMAL | proptest::num::f64::ZERO,
    ]
}

fn sensors() -> impl Strategy<Value = Sensors> {
    proptest::collection::vec(any_finite(), 12).prop_map(|v| Sensors {
        x_m: v[0],
        z_m: v[1],
        dx_mps: v[2],
        dz_mps: v[3],
        joint_rad: Joints::new(v[4], v[5]),
        joint_vel_radps: Joints::new(v[6], v[7]),
        // mostly near the joints (a loaded spring), sometimes anywhere
        motor_rad: Joints::new(v[4] + v[8] * 0.1, v[5] + v[9] * 0.1),
        motor_vel_radps: Joints::new(v[10], v[11]),
    })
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
    // a motor at the end of its range is never driven further
    if s.motor_rad.knee >= limits.knee_range_rad.1 {
        prop_assert!(w.knee <= 0.0);
    }
    if s.motor_rad.knee <= limits.knee_range_rad.0 {
        prop_assert!(w.knee >= 0.0);
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn jump_commands_are_finite_and_limited(ticks in proptest::collection::vec(sensors(), 1..400), dt in 1e-4..2e-3f64) {
        let cfg = JumpConfig::default();
        let mut c = JumpController::new(cfg, initial_jump_policy(cfg.thrust_duration_s)).expect("valid");
        for s in &ticks {
            let cmd = c.step(s, dt);
            check(cmd, s, c.faults(), &cfg.limits)?;
        }
    }

    #[test]
    fn hop_commands_are_finite_and_limited(ticks in proptest::collection::vec(sensors(), 1..400), dt in 1e-4..2e-3f64) {
        let cfg = HopConfig::default();
        let mut c = HopController::new(cfg, initial_hop_policy()).expect("valid");
        for s in &ticks {
            let cmd = c.step(s, dt);
            check(cmd, s, c.faults(), &cfg.limits)?;
            prop_assert!(c.eta().is_finite() && c.eta().abs() <= 1.0);
            prop_assert!(c.virtual_force_n().iter().all(|f| f.is_finite()));
        }
    }

    #[test]
    fn a_non_finite_input_gives_the_safe_command_and_a_fault(
        prefix in proptest::collection::vec(sensors(), 0..50),
        bad in sensors(),
        field in 0usize..12,
        value in prop_oneof![Just(f64::NAN), Just(f64::INFINITY), Just(f64::NEG_INFINITY)],
        after in sensors(),
    ) {
        let mut bad = bad;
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
        for s in &prefix {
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
