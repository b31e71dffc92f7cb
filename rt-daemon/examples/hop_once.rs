//! Runs ten hops of the hand-made hopping policy (or of the 7 parameters given on the command
//! line: l_td, five c_z weights, l0_z) on the default model with the compensation force on,
//! and prints each step's stance time, positive motor work, foot clearance and drift.

use controller_core::hop::{HopConfig, hop_policy, initial_hop_policy};
use rt_daemon::backend::SimBackend;
use rt_daemon::rollout::hop_rollout;
use rt_daemon::sim::model::Model;
use rt_daemon::sim::{SimOptions, Simulator};

fn main() -> anyhow::Result<()> {
    let model = Model::default_model();
    let options = SimOptions::for_model(&model);
    let mut backend = SimBackend::new(Simulator::new(model, options, Default::default()));
    let args: Vec<f64> = std::env::args()
        .skip(1)
        .map(|a| a.parse())
        .collect::<Result<_, _>>()?;
    let policy = if args.is_empty() {
        initial_hop_policy()
    } else {
        hop_policy(&args).map_err(|e| anyhow::anyhow!("{e:?}"))?
    };
    let mut samples = Vec::new();
    let out = hop_rollout(
        &mut backend,
        HopConfig::default(),
        policy,
        10,
        0.1,
        20_000,
        &mut samples,
    )?;
    if std::env::var_os("VERBOSE").is_some() {
        for s in samples.iter().step_by(10) {
            println!(
                "t={:.3} ph={} c={} z={:.4} x={:.4} zf={:.4} T=({:.1},{:.1}) eta={:.3} Fn={:.0}",
                s.t_s,
                s.phase,
                s.contact as u8,
                s.base_m.1,
                s.base_m.0,
                s.foot_m.1,
                s.spring_torque_nm.hip,
                s.spring_torque_nm.knee,
                s.eta,
                s.normal_force_n
            );
        }
    }
    for (i, st) in out.steps.iter().enumerate() {
        println!(
            "step {i}: stance {:.3} s, work {:.2} J, clearance {:.3} m, x_td {:.3} m, eta_lo {:.2}",
            st.stance_time_s,
            st.motor_work_j,
            st.foot_clearance_m,
            st.touchdown_x_m,
            st.eta_lift_off
        );
    }
    println!("faults {:?}, ticks {}", out.faults, out.ticks);
    Ok(())
}
