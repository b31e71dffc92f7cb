//! The drive's motor-velocity mode (`design/model.md`, "Drive"): the desired velocity is
//! integrated into a reference angle that the drive tracks with integral action, limited in
//! torque, power and speed, like a real servo drive's velocity loop.

use super::model::DriveParams;

/// One drive's state: its reference angle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drive {
    reference_rad: f64,
}

impl Drive {
    /// A drive whose reference starts at the motor's angle.
    pub fn new(motor_rad: f64) -> Self {
        Self {
            reference_rad: motor_rad,
        }
    }

    /// The drive torque for one substep `dt`, Nm.
    pub fn torque(
        &mut self,
        p: &DriveParams,
        w_des: f64,
        motor_rad: f64,
        motor_vel: f64,
        dt: f64,
    ) -> f64 {
        let w_des = w_des.clamp(-p.w_max_radps, p.w_max_radps);
        let window = if p.kp_nm_per_rad > 0.0 {
            p.tau_max_nm / p.kp_nm_per_rad
        } else {
            0.0
        };
        self.reference_rad =
            (self.reference_rad + w_des * dt).clamp(motor_rad - window, motor_rad + window);
        let mut tau = (p.kp_nm_per_rad * (self.reference_rad - motor_rad)
            + p.kv_nms_per_rad * (w_des - motor_vel))
            .clamp(-p.tau_max_nm, p.tau_max_nm);
        if tau * motor_vel > p.p_max_w {
            tau = p.p_max_w / motor_vel;
        }
        tau
    }
}
