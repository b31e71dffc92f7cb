//! Rollout samples as CSV, one row per 1 ms tick, for quick looks and plots.

use crate::rollout::Sample;
use std::io::Write;
use std::path::Path;

/// The columns, in order.
pub const TRACE_HEADER: &str = "t,phase,contact,x,z,x_foot,z_foot,phi_hip,phi_knee,dphi_hip,dphi_knee,\
phi_mot_hip,phi_mot_knee,w_mot_hip,w_mot_knee,tau_spring_hip,tau_spring_knee,w_des_hip,w_des_knee,\
p_mot_hip,p_mot_knee,eta,f_normal";

/// Writes the samples to `path` atomically (temporary file, then rename).
pub fn write_trace(path: &Path, samples: &[Sample]) -> std::io::Result<()> {
    let tmp = path.with_extension("csv.tmp");
    let mut w = std::io::BufWriter::new(std::fs::File::create(&tmp)?);
    writeln!(w, "{TRACE_HEADER}")?;
    for s in samples {
        writeln!(
            w,
            "{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
            (s.t_s * 1e9).round() / 1e9,
            s.phase,
            u8::from(s.contact),
            s.base_m.0,
            s.base_m.1,
            s.foot_m.0,
            s.foot_m.1,
            s.joint_rad.hip,
            s.joint_rad.knee,
            s.joint_vel_radps.hip,
            s.joint_vel_radps.knee,
            s.motor_rad.hip,
            s.motor_rad.knee,
            s.motor_vel_radps.hip,
            s.motor_vel_radps.knee,
            s.spring_torque_nm.hip,
            s.spring_torque_nm.knee,
            s.w_des_radps.hip,
            s.w_des_radps.knee,
            s.motor_power_w.hip,
            s.motor_power_w.knee,
            s.eta,
            s.normal_force_n
        )?;
    }
    w.into_inner().map_err(|e| e.into_error())?.sync_all()?;
    std::fs::rename(&tmp, path)
}
