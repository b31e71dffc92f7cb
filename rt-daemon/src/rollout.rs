//! One rollout of a controller on the simulator, tick by tick, as the RT loop runs it: read the
//! sensors, step the controller, write the command, advance; record a sample per tick. The
//! daemon's loop (issue 3) wraps this same sequence with real-time pacing and IPC; the
//! closed-loop tests and tools call it directly.

use crate::backend::{Backend, SimBackend, SimError};
use crate::sim::Simulator;
use controller_core::hop::{HopConfig, HopController, HopPhase, HopStep};
use controller_core::jump::{JumpConfig, JumpController, JumpPhase, JumpRecord};
use controller_core::policy::Policy;
use controller_core::safety::Faults;
use controller_core::{Command, Joints};

/// The control tick, s.
pub const DT_S: f64 = 1e-3;

/// What happened in one tick.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Sample {
    /// Time since the rollout started, s.
    pub t_s: f64,
    /// Controller phase (task-specific code: see [`jump_phase_code`], [`hop_phase_code`]).
    pub phase: u8,
    /// The controller's debounced contact state.
    pub contact: bool,
    /// Base position (x, z), m.
    pub base_m: (f64, f64),
    /// Foot contact point (x, z), m.
    pub foot_m: (f64, f64),
    /// Joint angles, rad.
    pub joint_rad: Joints,
    /// Joint velocities, rad/s.
    pub joint_vel_radps: Joints,
    /// Motor angles, rad.
    pub motor_rad: Joints,
    /// Motor velocities, rad/s.
    pub motor_vel_radps: Joints,
    /// Spring torques c·(φ_mot − φ_joint), Nm.
    pub spring_torque_nm: Joints,
    /// The command sent this tick, rad/s.
    pub w_des_radps: Joints,
    /// Motor power ω_mot·T, W (eq. 13 without the max).
    pub motor_power_w: Joints,
    /// Locomotion time η (hopping; −1 outside stance, 0 for jumps).
    pub eta: f64,
    /// The simulator's normal force (ground truth, not a sensor), N.
    pub normal_force_n: f64,
}

/// Phase code of a jump sample.
pub fn jump_phase_code(p: JumpPhase) -> u8 {
    match p {
        JumpPhase::Prepare => 0,
        JumpPhase::Thrust => 1,
        JumpPhase::Flight => 2,
        JumpPhase::Stopping => 3,
        JumpPhase::Done => 4,
    }
}

/// Phase code of a hopping sample.
pub fn hop_phase_code(p: HopPhase) -> u8 {
    match p {
        HopPhase::Flight => 5,
        HopPhase::Stance => 6,
    }
}

/// How a jump rollout ended.
#[derive(Debug, Clone, PartialEq)]
pub struct JumpOutcome {
    /// What the controller recorded.
    pub record: JumpRecord,
    /// The phase it ended in (Done unless the tick limit came first).
    pub final_phase: JumpPhase,
    /// Faults latched by the core's safety layer.
    pub faults: Faults,
    /// Ticks run.
    pub ticks: usize,
}

/// How a hopping rollout ended.
#[derive(Debug, Clone, PartialEq)]
pub struct HopOutcome {
    /// Per-step records.
    pub steps: Vec<HopStep>,
    /// Faults latched by the core's safety layer.
    pub faults: Faults,
    /// Ticks run.
    pub ticks: usize,
}

fn sample(sim: &Simulator, t_s: f64, cmd: Command) -> Sample {
    let s = sim.state();
    let sea = &sim.model().sea;
    let spring = Joints::new(
        sea.hip_stiffness_nm_per_rad * (s.motor.hip - s.joint.hip),
        sea.knee_stiffness_nm_per_rad * (s.motor.knee - s.joint.knee),
    );
    let (fx, _) = sim.foot_centre();
    Sample {
        t_s,
        base_m: (s.x, s.z),
        foot_m: (fx, sim.foot_height_m()),
        joint_rad: s.joint,
        joint_vel_radps: s.joint_vel,
        motor_rad: s.motor,
        motor_vel_radps: s.motor_vel,
        spring_torque_nm: spring,
        w_des_radps: cmd.w_des_radps,
        motor_power_w: Joints::new(s.motor_vel.hip * spring.hip, s.motor_vel.knee * spring.knee),
        normal_force_n: sim.normal_force_n(),
        ..Sample::default()
    }
}

/// Runs a jump from rest: the simulator is reset to stand at the controller's start height,
/// then the controller runs from its prepare phase until done (or `max_ticks`). One sample per
/// tick goes to `samples` (which is not cleared).
pub fn jump_rollout(
    backend: &mut SimBackend,
    config: JumpConfig,
    policy: Policy,
    max_ticks: usize,
    samples: &mut Vec<Sample>,
) -> Result<JumpOutcome, RolloutError> {
    let mut controller =
        JumpController::new(config, policy).map_err(|_| RolloutError::Controller)?;
    let start = backend
        .sim
        .standing_state(config.start_height_m, config.start_leg_angle_rad)
        .ok_or(RolloutError::Posture)?;
    backend.sim.reset(start);
    let mut ticks = 0;
    while ticks < max_ticks && controller.phase() != JumpPhase::Done {
        let s = backend.read()?;
        let cmd = controller.step(&s, DT_S);
        backend.write(&cmd)?;
        let mut smp = sample(&backend.sim, ticks as f64 * DT_S, cmd);
        smp.phase = jump_phase_code(controller.phase());
        smp.contact = controller.in_contact();
        samples.push(smp);
        backend.advance()?;
        ticks += 1;
    }
    Ok(JumpOutcome {
        record: *controller.record(),
        final_phase: controller.phase(),
        faults: controller.faults(),
        ticks,
    })
}

/// Runs periodic hopping: the simulator is reset with the leg in the touchdown posture, the
/// base `drop_height_m` above touchdown height, at rest; the controller runs until `hops`
/// stances have been followed by their flights, that is until the next touchdown (or
/// `max_ticks`).
pub fn hop_rollout(
    backend: &mut SimBackend,
    config: HopConfig,
    policy: Policy,
    hops: u32,
    drop_height_m: f64,
    max_ticks: usize,
    samples: &mut Vec<Sample>,
) -> Result<HopOutcome, RolloutError> {
    let mut controller =
        HopController::new(config, policy).map_err(|_| RolloutError::Controller)?;
    let l_td = controller.touchdown_leg_length_m();
    let q = config
        .geometry
        .inverse(l_td, 0.0)
        .map_err(|_| RolloutError::Posture)?;
    backend.sim.reset(crate::sim::State {
        z: l_td + drop_height_m,
        joint: q,
        motor: q,
        ..Default::default()
    });
    backend
        .sim
        .set_compensation_force(config.compensation_force_n);
    let mut ticks = 0;
    while ticks < max_ticks {
        // a hop's flight ends with the next touchdown: stop at the touchdown after the last one
        if controller.steps_total() > hops {
            break;
        }
        let s = backend.read()?;
        let cmd = controller.step(&s, DT_S);
        backend.write(&cmd)?;
        let mut smp = sample(&backend.sim, ticks as f64 * DT_S, cmd);
        smp.phase = hop_phase_code(controller.phase());
        smp.contact = controller.in_contact();
        smp.eta = controller.eta();
        samples.push(smp);
        backend.advance()?;
        ticks += 1;
    }
    Ok(HopOutcome {
        steps: controller.steps().to_vec(),
        faults: controller.faults(),
        ticks,
    })
}

/// Why a rollout could not run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum RolloutError {
    /// The controller refused its configuration or policy.
    #[error("the controller refused its configuration or policy")]
    Controller,
    /// The start posture is out of the leg's reach.
    #[error("the start posture is out of reach")]
    Posture,
    /// The simulation failed.
    #[error(transparent)]
    Sim(#[from] SimError),
}
