//! Rollout traces as CSV, one row per 1 ms tick, for quick looks and plots.

use shm_schema::TraceSample;
use std::io::Write;
use std::path::Path;

/// The columns, in order.
pub const TRACE_HEADER: &str = "t,phase,contact,x,z,x_foot,z_foot,phi_hip,phi_knee,dphi_hip,dphi_knee,\
phi_mot_hip,phi_mot_knee,w_mot_hip,w_mot_knee,tau_spring_hip,tau_spring_knee,w_des_hip,w_des_knee,\
p_mot_hip,p_mot_knee,eta";

/// Writes the samples to `path` atomically (temporary file, then rename).
pub fn write_trace(path: &Path, samples: &[TraceSample]) -> std::io::Result<()> {
    let tmp = path.with_extension("csv.tmp");
    let mut w = std::io::BufWriter::new(std::fs::File::create(&tmp)?);
    writeln!(w, "{TRACE_HEADER}")?;
    for s in samples {
        write!(
            w,
            "{},{},{}",
            (s.t_s * 1e9).round() / 1e9,
            s.phase,
            s.contact
        )?;
        for pair in [
            s.base_m,
            s.foot_m,
            s.joint_rad,
            s.joint_vel_radps,
            s.motor_rad,
            s.motor_vel_radps,
            s.spring_torque_nm,
            s.w_des_radps,
            s.motor_power_w,
        ] {
            write!(w, ",{},{}", pair[0], pair[1])?;
        }
        writeln!(w, ",{}", s.eta)?;
    }
    w.into_inner().map_err(|e| e.into_error())?.sync_all()?;
    std::fs::rename(&tmp, path)
}
