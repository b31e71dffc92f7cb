//! What the controllers read and what they command.
//!
//! Contact is deliberately not a sensor: the robot infers it from the knee spring (see
//! [`crate::contact`]). The command is always a desired motor velocity per joint, the drive's
//! lowest input (paper, section II); every higher joint mode is built on it in [`crate::sea`].

/// A value per joint: hip and knee.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Joints {
    /// Hip joint (thigh relative to the base).
    pub hip: f64,
    /// Knee joint (shank relative to the thigh).
    pub knee: f64,
}

impl Joints {
    /// Both values.
    pub const fn new(hip: f64, knee: f64) -> Self {
        Self { hip, knee }
    }

    /// Both values finite.
    pub fn is_finite(&self) -> bool {
        self.hip.is_finite() && self.knee.is_finite()
    }
}

/// One tick of sensor readings, joint-side SI units.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Sensors {
    /// Base (hip joint) horizontal position, m (wire sensor).
    pub x_m: f64,
    /// Base vertical position above the ground plane, m (wire sensor).
    pub z_m: f64,
    /// Base horizontal velocity, m/s.
    pub dx_mps: f64,
    /// Base vertical velocity, m/s.
    pub dz_mps: f64,
    /// Joint angles φ_hip, φ_knee, rad (joint encoders, output side of the SEA).
    pub joint_rad: Joints,
    /// Joint velocities, rad/s.
    pub joint_vel_radps: Joints,
    /// Motor angles on the joint side of the gear, rad (input side of the SEA).
    pub motor_rad: Joints,
    /// Motor velocities on the joint side of the gear, rad/s.
    pub motor_vel_radps: Joints,
}

impl Sensors {
    /// Every reading finite.
    pub fn is_finite(&self) -> bool {
        self.x_m.is_finite()
            && self.z_m.is_finite()
            && self.dx_mps.is_finite()
            && self.dz_mps.is_finite()
            && self.joint_rad.is_finite()
            && self.joint_vel_radps.is_finite()
            && self.motor_rad.is_finite()
            && self.motor_vel_radps.is_finite()
    }

    /// Spring deflections φ_mot − φ_joint, rad.
    pub fn deflection_rad(&self) -> Joints {
        Joints::new(
            self.motor_rad.hip - self.joint_rad.hip,
            self.motor_rad.knee - self.joint_rad.knee,
        )
    }
}

/// The command to the drives: desired motor velocity per joint, rad/s (joint side).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Command {
    /// Desired motor velocities ω_des.
    pub w_des_radps: Joints,
}

impl Command {
    /// The safe command: both motors stand still (the drives hold their position).
    pub const SAFE: Command = Command {
        w_des_radps: Joints::new(0.0, 0.0),
    };

    /// A command from the two motor velocities.
    pub const fn new(hip: f64, knee: f64) -> Self {
        Self {
            w_des_radps: Joints::new(hip, knee),
        }
    }
}
