//! Runs one jump of the hand-made initial policy (or of the 10 parameters given on the command
//! line) on the default model and prints what the controller recorded, and the base height
//! every 20 ms. A quick look while tuning; the closed-loop tests check the same thing.

use controller_core::jump::{JumpConfig, initial_jump_policy};
use rt_daemon::backend::SimBackend;
use rt_daemon::rollout::jump_rollout;
use rt_daemon::sim::model::Model;
use rt_daemon::sim::{SimOptions, Simulator};

fn main() -> anyhow::Result<()> {
    let model = Model::default_model();
    let options = SimOptions::for_model(&model);
    let mut backend = SimBackend::new(Simulator::new(model, options, Default::default()));
    let cfg = JumpConfig::default();
    let mut policy = initial_jump_policy(cfg.thrust_duration_s);
    let args: Vec<f64> = std::env::args()
        .skip(1)
        .map(|a| a.parse())
        .collect::<Result<_, _>>()?;
    if !args.is_empty() {
        policy
            .set_parameters(&args)
            .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    }
    let mut samples = Vec::new();
    let out = jump_rollout(&mut backend, cfg, policy, 5000, &mut samples)?;
    for s in samples.iter().step_by(20) {
        println!(
            "t={:.3} ph={} c={} z={:.4} x={:.4} zf={:.4} T=({:.1},{:.1}) w=({:.2},{:.2}) Fn={:.0}",
            s.t_s,
            s.phase,
            s.contact as u8,
            s.base_m.1,
            s.base_m.0,
            s.foot_m.1,
            s.spring_torque_nm.hip,
            s.spring_torque_nm.knee,
            s.w_des_radps.hip,
            s.w_des_radps.knee,
            s.normal_force_n
        );
    }
    let r = out.record;
    println!("{:?}", out.record);
    println!(
        "height {:.4} m, offset {:.4} m, countermovement {:.4} m, lift-off {} at {:.3} s, faults {:?}, phase {:?}, ticks {}",
        r.jump_height_m(),
        r.touchdown_offset_m(),
        r.countermovement_depth_m(),
        r.lift_off,
        r.t_lift_off_s,
        out.faults,
        out.final_phase,
        out.ticks
    );
    Ok(())
}
