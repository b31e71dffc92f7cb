//! The series-elastic actuator's joint modes (paper, section II), all ending in a desired motor
//! velocity ω_des, the drive's lowest input.
//!
//! The joint torque is the spring's: T = c·(φ_mot − φ_joint). The cascade is
//! joint position → torque → motor velocity:
//! - **motor velocity**: ω_des given (the jump policies use it: feed-forward, SEA loop open);
//! - **torque**: desired deflection δ = T_des/c, ω_des = φ̇_joint + k_δ·(φ_joint + δ − φ_mot);
//! - **joint position**: T_des = K_p·(φ_des − φ) − K_d·φ̇ + T_ff, then torque mode.

/// A joint's mode for one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum JointMode {
    /// Desired motor velocity, rad/s (joint side).
    MotorVelocity(f64),
    /// Desired joint (spring) torque, Nm.
    Torque(f64),
    /// Desired joint torque, Nm, with its rate of change, Nm/s, fed forward as a deflection
    /// rate (Ṫ/c): without it the torque lags its target by about 1/k_δ, and a lagging virtual
    /// spring does net positive work on the body every stance.
    TorqueWithRate {
        /// Desired torque, Nm.
        torque_nm: f64,
        /// Its rate of change, Nm/s.
        rate_nm_per_s: f64,
    },
    /// Desired joint angle, rad, with a feed-forward torque, Nm.
    Position {
        /// Desired joint angle, rad.
        target_rad: f64,
        /// Feed-forward torque added to the PD law (gravity compensation), Nm.
        feedforward_nm: f64,
    },
}

/// What one SEA controller needs to know about its joint this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SeaState {
    /// Joint angle, rad.
    pub joint_rad: f64,
    /// Joint velocity, rad/s.
    pub joint_vel_radps: f64,
    /// Motor angle (joint side), rad.
    pub motor_rad: f64,
}

/// Gains of the SEA cascade of one joint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SeaGains {
    /// Spring stiffness c, Nm/rad (70 on the default model).
    pub spring_nm_per_rad: f64,
    /// Deflection-loop gain k_δ, 1/s: how fast a deflection error is closed by motor velocity.
    /// Default 100 1/s (a 10 ms time constant, inside the drive's ≈ 28 Hz velocity loop; at
    /// 40 1/s the torque lagged so much that the hopping stance gained energy every step).
    pub deflection_gain_per_s: f64,
    /// Joint position stiffness K_p, Nm/rad. Default 60 Nm/rad.
    pub kp_nm_per_rad: f64,
    /// Joint position damping K_d, Nm·s/rad. Default 2 Nm·s/rad.
    pub kd_nms_per_rad: f64,
}

impl Default for SeaGains {
    fn default() -> Self {
        Self {
            spring_nm_per_rad: 70.0,
            deflection_gain_per_s: 100.0,
            kp_nm_per_rad: 60.0,
            kd_nms_per_rad: 2.0,
        }
    }
}

impl SeaGains {
    /// Softer position gains for a leg in the air: K_p = 15 Nm/rad, K_d = 0.5 Nm·s/rad. The
    /// unloaded leg needs little torque, and a stiff swing would deflect the knee spring as
    /// much as a touchdown does.
    pub fn flight() -> Self {
        Self {
            kp_nm_per_rad: 15.0,
            kd_nms_per_rad: 0.5,
            ..Self::default()
        }
    }

    /// Gains of the slow motions outside a rollout ([`crate::motion`]): K_p = 100 Nm/rad, K_d =
    /// 10 Nm·s/rad. Not the paper's: chosen on the simulated robot, where the default gains let
    /// the leg run up to 1.8× the setpoint's rate while lowering under its weight (these: 1.24×,
    /// `rt-daemon/tests/start_pose_and_hold.rs` prints it).
    pub fn slow_motion() -> Self {
        Self {
            kp_nm_per_rad: 100.0,
            kd_nms_per_rad: 10.0,
            ..Self::default()
        }
    }

    /// Desired joint torque of the position mode, Nm.
    pub fn position_torque(&self, s: &SeaState, target_rad: f64, feedforward_nm: f64) -> f64 {
        self.kp_nm_per_rad * (target_rad - s.joint_rad) - self.kd_nms_per_rad * s.joint_vel_radps
            + feedforward_nm
    }

    /// Motor velocity that tracks a desired joint torque (torque mode), rad/s.
    pub fn torque_to_motor_velocity(&self, s: &SeaState, torque_nm: f64) -> f64 {
        let deflection = torque_nm / self.spring_nm_per_rad;
        s.joint_vel_radps + self.deflection_gain_per_s * (s.joint_rad + deflection - s.motor_rad)
    }

    /// The mode's desired motor velocity, rad/s (not yet limited: see [`crate::safety`]).
    pub fn motor_velocity(&self, s: &SeaState, mode: JointMode) -> f64 {
        match mode {
            JointMode::MotorVelocity(w) => w,
            JointMode::Torque(t) => self.torque_to_motor_velocity(s, t),
            JointMode::TorqueWithRate {
                torque_nm,
                rate_nm_per_s,
            } => {
                self.torque_to_motor_velocity(s, torque_nm) + rate_nm_per_s / self.spring_nm_per_rad
            }
            JointMode::Position {
                target_rad,
                feedforward_nm,
            } => {
                let t = self.position_torque(s, target_rad, feedforward_nm);
                self.torque_to_motor_velocity(s, t)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn torque_mode_holds_when_deflection_matches() {
        let g = SeaGains::default();
        let s = SeaState {
            joint_rad: 0.3,
            joint_vel_radps: 0.0,
            motor_rad: 0.3 + 10.0 / 70.0,
        };
        assert!(g.motor_velocity(&s, JointMode::Torque(10.0)).abs() < 1e-12);
        // more torque wanted: wind the motor further
        assert!(g.motor_velocity(&s, JointMode::Torque(15.0)) > 0.0);
    }

    #[test]
    fn position_mode_pulls_towards_target() {
        let g = SeaGains::default();
        let s = SeaState {
            joint_rad: 0.0,
            joint_vel_radps: 0.0,
            motor_rad: 0.0,
        };
        let w = g.motor_velocity(
            &s,
            JointMode::Position {
                target_rad: 0.5,
                feedforward_nm: 0.0,
            },
        );
        assert!(w > 0.0);
    }
}
