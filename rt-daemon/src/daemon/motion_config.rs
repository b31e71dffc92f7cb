//! `[motion]`: how the daemon moves the leg outside a rollout (the hold, the operator's stand,
//! lower and jog) and to a rollout's start posture (the start-pose gate), see
//! [`super::motion`].

use super::config_error::ConfigError;
use super::executor::RobotParams;
use super::motion::MotionConfig;
use controller_core::Joints;
use controller_core::motion::{MotionLimits, PoseCheck};
use controller_core::safety::SafetyLimits;
use controller_core::sea::SeaGains;
use serde::Deserialize;

/// The `[motion]` table.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotionSection {
    /// Largest joint setpoint speed of every slow motion (the gate's too), rad/s.
    pub rate_radps: f64,
    /// Largest joint setpoint acceleration, rad/s².
    pub accel_radps2: f64,
    /// Largest joint torque a slow motion asks for, Nm.
    pub max_torque_nm: f64,
    /// A joint within this of the start posture counts as there, rad.
    pub tolerance_rad: f64,
    /// A joint slower than this counts as still, rad/s.
    pub still_radps: f64,
    /// Longest time the gate moves toward a start posture before rejecting the rollout, s.
    pub start_timeout_s: f64,
    /// Largest |z − z_start| of the base at a start, m.
    pub height_tolerance_m: f64,
    /// `ctl stand`: the base height of the standing pose (foot under the hip), m.
    pub stand_height_m: f64,
    /// `ctl lower`: the rest pose's joint angles (hip, knee), rad.
    pub rest_rad: [f64; 2],
    /// Fastest jog, rad/s.
    pub jog_max_radps: f64,
    /// Longest jog, s.
    pub jog_max_s: f64,
}

impl Default for MotionSection {
    fn default() -> Self {
        let m = MotionConfig::default();
        Self {
            rate_radps: m.limits.rate_radps,
            accel_radps2: m.limits.accel_radps2,
            max_torque_nm: m.limits.max_torque_nm,
            tolerance_rad: m.check.tolerance_rad,
            still_radps: m.check.still_radps,
            start_timeout_s: m.start_timeout_s,
            height_tolerance_m: m.height_tolerance_m,
            stand_height_m: 0.4,
            rest_rad: [m.rest_rad.hip, m.rest_rad.knee],
            jog_max_radps: m.jog_max_radps,
            jog_max_s: m.jog_max_s,
        }
    }
}

impl MotionSection {
    /// Checks every value against the robot (`robot`'s geometry and drives, the joint ranges
    /// of `limits`); `path` names the source in messages.
    pub fn validate(
        &self,
        robot: &RobotParams,
        limits: &SafetyLimits,
        path: &str,
    ) -> Result<(), ConfigError> {
        let bad = |field, problem: String| {
            Err(ConfigError::Invalid {
                path: path.into(),
                field,
                problem,
            })
        };
        for (field, v) in [
            ("motion.rate_radps", self.rate_radps),
            ("motion.accel_radps2", self.accel_radps2),
            ("motion.max_torque_nm", self.max_torque_nm),
            ("motion.tolerance_rad", self.tolerance_rad),
            ("motion.still_radps", self.still_radps),
            ("motion.start_timeout_s", self.start_timeout_s),
            ("motion.height_tolerance_m", self.height_tolerance_m),
            ("motion.jog_max_radps", self.jog_max_radps),
            ("motion.jog_max_s", self.jog_max_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(field, format!("must be positive and finite, got {v}"));
            }
        }
        if self.rate_radps > robot.drive_max_velocity_radps {
            return bad(
                "motion.rate_radps",
                format!(
                    "{} rad/s is more than the drives' {} rad/s (robot_params.drive_max_velocity_radps)",
                    self.rate_radps, robot.drive_max_velocity_radps
                ),
            );
        }
        if self.jog_max_radps > self.rate_radps {
            return bad(
                "motion.jog_max_radps",
                format!(
                    "{} rad/s is more than motion.rate_radps ({} rad/s), which bounds every slow motion",
                    self.jog_max_radps, self.rate_radps
                ),
            );
        }
        let stand = match robot.geometry.inverse(self.stand_height_m, 0.0) {
            Ok(q) => q,
            Err(_) => {
                return bad(
                    "motion.stand_height_m",
                    format!(
                        "{} m is out of the leg's reach (robot_params' thigh and shank)",
                        self.stand_height_m
                    ),
                );
            }
        };
        let within = |q: Joints| {
            let (h, k) = (limits.hip_range_rad, limits.knee_range_rad);
            q.hip > h.0 && q.hip < h.1 && q.knee > k.0 && q.knee < k.1
        };
        if !within(stand) {
            return bad(
                "motion.stand_height_m",
                format!(
                    "its pose (hip {:.3}, knee {:.3} rad) is outside the joint ranges",
                    stand.hip, stand.knee
                ),
            );
        }
        let rest = Joints::new(self.rest_rad[0], self.rest_rad[1]);
        if !(rest.is_finite() && within(rest)) {
            return bad(
                "motion.rest_rad",
                format!(
                    "[{}, {}] is outside the joint ranges (hip {:?}, knee {:?} rad)",
                    rest.hip, rest.knee, limits.hip_range_rad, limits.knee_range_rad
                ),
            );
        }
        Ok(())
    }

    /// The daemon's motion settings on `robot` (validated first: the stand pose is reachable).
    pub fn motion_config(&self, robot: &RobotParams) -> MotionConfig {
        let gains = |spring_nm_per_rad| SeaGains {
            spring_nm_per_rad,
            ..SeaGains::slow_motion()
        };
        let defaults = MotionConfig::default();
        MotionConfig {
            limits: MotionLimits {
                rate_radps: self.rate_radps,
                accel_radps2: self.accel_radps2,
                max_lead_rad: defaults.limits.max_lead_rad,
                ki_nm_per_rad_s: defaults.limits.ki_nm_per_rad_s,
                max_torque_nm: self.max_torque_nm,
                max_motor_radps: defaults.limits.max_motor_radps,
                rest_radps: defaults.limits.rest_radps,
                max_hold_load_nm: defaults.limits.max_hold_load_nm,
                hip: gains(robot.spring_nm_per_rad.hip),
                knee: gains(robot.spring_nm_per_rad.knee),
            },
            check: PoseCheck {
                tolerance_rad: self.tolerance_rad,
                still_radps: self.still_radps,
            },
            start_timeout_s: self.start_timeout_s,
            height_tolerance_m: self.height_tolerance_m,
            stand_rad: robot
                .geometry
                .inverse(self.stand_height_m, 0.0)
                .unwrap_or(defaults.stand_rad),
            rest_rad: Joints::new(self.rest_rad[0], self.rest_rad[1]),
            jog_max_radps: self.jog_max_radps,
            jog_max_s: self.jog_max_s,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(m: MotionSection) -> Result<(), String> {
        m.validate(&RobotParams::default(), &SafetyLimits::default(), "d.toml")
            .map_err(|e| e.to_string())
    }

    #[test]
    fn the_defaults_are_valid_and_bad_values_are_refused_by_name() {
        check(MotionSection::default()).expect("valid");
        let cases = [
            (
                MotionSection {
                    rate_radps: 20.0,
                    ..Default::default()
                },
                "motion.rate_radps",
            ),
            (
                MotionSection {
                    tolerance_rad: f64::NAN,
                    ..Default::default()
                },
                "motion.tolerance_rad",
            ),
            (
                MotionSection {
                    jog_max_radps: 2.0,
                    ..Default::default()
                },
                "motion.jog_max_radps",
            ),
            (
                MotionSection {
                    stand_height_m: 0.7,
                    ..Default::default()
                },
                "motion.stand_height_m",
            ),
            (
                MotionSection {
                    rest_rad: [1.0, 0.3],
                    ..Default::default()
                },
                "motion.rest_rad",
            ),
        ];
        for (m, field) in cases {
            let e = check(m).expect_err(field);
            assert!(e.contains(field), "{e}");
        }
    }

    #[test]
    fn the_stand_pose_is_the_jumps_start_posture_at_its_height() {
        let robot = RobotParams::default();
        let c = MotionSection::default().motion_config(&robot);
        let q = robot.geometry.inverse(0.4, 0.0).expect("reachable");
        assert_eq!(c.stand_rad, q);
        // what the daemon runs is what the tests run: the defaults, slow-motion gains included
        assert_eq!(c, MotionConfig::default());
        assert_eq!(c.limits.hip, SeaGains::slow_motion());
    }
}
