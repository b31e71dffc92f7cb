//! The jump from rest (paper, section IV, Fig. 3).
//!
//! Phases: **prepare** (joint position control to the start posture, base at z0 with the foot
//! under the hip, until settled) → **thrust** (the policy a(t) = g(t)ᵀθ, eq. 1, plays the two
//! desired motor velocities for t ∈ [0, t_N], motor velocity mode: feed-forward, the loop over
//! the SEA is open) → **flight** on lift-off (joint position control to the landing posture) →
//! **stopping** on touchdown (the same posture with the body's weight fed forward, absorbing the
//! landing) → **done** when settled or after a time limit. Without a lift-off by t_N the
//! controller goes to the flight posture anyway.
//!
//! Along the way it records what the costs need ([`JumpRecord`]): z0 and x0, the lift-off
//! height z_lo, the apex z_ap, the touchdown position x_td and foot position x_foot,td, and the
//! lowest base height during thrust (the countermovement). Jump height Δz = z_ap − z_lo (eq. 6),
//! touchdown offset Δx = x0 − x_td (eq. 7).

use crate::basis::GaussianBasis;
use crate::contact::{ContactConfig, ContactDetector};
use crate::kinematics::LegGeometry;
use crate::policy::{Policy, PolicyDim};
use crate::safety::{Faults, Safety, SafetyLimits};
use crate::sea::{JointMode, SeaGains, SeaState};
use crate::types::{Command, Joints, Sensors};
use nalgebra::Vector2;

/// The controller's phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JumpPhase {
    /// Moving to and settling in the start posture.
    Prepare,
    /// Playing the policy.
    Thrust,
    /// In the air, leg in the landing posture.
    Flight,
    /// Landed, absorbing the impact.
    Stopping,
    /// Finished (settled, or timed out); holds the landing posture.
    Done,
}

/// Settings of the jump controller, with the paper's defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JumpConfig {
    /// Leg geometry.
    pub geometry: LegGeometry,
    /// Hip SEA gains (position mode in prepare, flight and stopping).
    pub hip: SeaGains,
    /// Knee SEA gains.
    pub knee: SeaGains,
    /// Hip gains in flight (softer: see [`SeaGains::flight`]).
    pub flight_hip: SeaGains,
    /// Knee gains in flight.
    pub flight_knee: SeaGains,
    /// Time over which the flight posture target moves from the lift-off posture to the
    /// landing posture, s. Default 0.1 s.
    pub posture_ramp_s: f64,
    /// Contact detection.
    pub contact: ContactConfig,
    /// Safety limits.
    pub limits: SafetyLimits,
    /// Policy duration t_N, s. Paper: 0.3 s.
    pub thrust_duration_s: f64,
    /// Start height z0 of the base (hip) above ground, m. Paper: 0.4 m.
    pub start_height_m: f64,
    /// Leg angle of the start posture, rad (0: foot under the hip).
    pub start_leg_angle_rad: f64,
    /// Weight the leg carries while standing, N (fed forward in prepare and stopping):
    /// m·g − F_compensation. Default 6.5 kg · 9.81 m/s².
    pub weight_n: f64,
    /// Stiffness of the virtual leg spring that absorbs the landing (stopping phase), N/m.
    /// Default 1500 N/m.
    pub landing_stiffness_n_per_m: f64,
    /// Vertical damping of the landing, N·s/m. Default 200 N·s/m (about critical for 6.5 kg).
    pub landing_damping_ns_per_m: f64,
    /// Horizontal damping of the landing, N·s/m. Default 100 N·s/m.
    pub landing_damping_x_ns_per_m: f64,
    /// Leg length of the flight/landing posture, m. Default 0.42 m.
    pub landing_leg_length_m: f64,
    /// Leg angle of the landing posture, rad. Default 0.
    pub landing_leg_angle_rad: f64,
    /// Base speed below which the robot counts as still, m/s. Default 0.02 m/s.
    pub settle_speed_mps: f64,
    /// Joint speed below which the leg counts as still, rad/s. Default 0.2 rad/s.
    pub settle_joint_speed_radps: f64,
    /// How long it must stay still to be settled, s. Default 0.1 s.
    pub settle_time_s: f64,
    /// Longest prepare phase; the thrust starts then even if not settled (recorded), s.
    /// Default 2 s.
    pub prepare_timeout_s: f64,
    /// Longest flight before the jump is given up as done without touchdown, s. Default 2 s.
    pub flight_timeout_s: f64,
    /// Longest stopping phase, s. Default 1.5 s.
    pub stopping_timeout_s: f64,
}

impl Default for JumpConfig {
    fn default() -> Self {
        Self {
            geometry: LegGeometry::default(),
            hip: SeaGains::default(),
            knee: SeaGains::default(),
            flight_hip: SeaGains::flight(),
            flight_knee: SeaGains::flight(),
            posture_ramp_s: 0.1,
            contact: ContactConfig::default(),
            limits: SafetyLimits::default(),
            thrust_duration_s: 0.3,
            start_height_m: 0.4,
            start_leg_angle_rad: 0.0,
            weight_n: 6.5 * 9.81,
            landing_stiffness_n_per_m: 1500.0,
            landing_damping_ns_per_m: 200.0,
            landing_damping_x_ns_per_m: 100.0,
            landing_leg_length_m: 0.42,
            landing_leg_angle_rad: 0.0,
            settle_speed_mps: 0.02,
            settle_joint_speed_radps: 0.2,
            settle_time_s: 0.1,
            prepare_timeout_s: 2.0,
            flight_timeout_s: 2.0,
            stopping_timeout_s: 1.5,
        }
    }
}

/// Why a jump controller cannot be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum JumpError {
    /// The policy does not have exactly two dimensions (hip and knee motor velocity).
    PolicyShape,
    /// The start or landing posture is out of the leg's reach.
    Posture,
    /// A duration or the weight is not positive and finite.
    Config,
}

/// What the costs need, filled in as the jump happens.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct JumpRecord {
    /// Base x at the start of the thrust, m.
    pub x0_m: f64,
    /// Base z at the start of the thrust, m.
    pub z0_m: f64,
    /// The prepare phase timed out before the robot settled.
    pub prepare_timed_out: bool,
    /// Lowest base z during the thrust, m.
    pub min_z_thrust_m: f64,
    /// Foot x at the start of the thrust, m.
    pub x_foot_thrust_start_m: f64,
    /// Foot (contact point) height when the thrust began, m: the ground as the robot's
    /// sensors see it (a wire-sensor zero offset or a mat shifts it), which the thrust's
    /// off-the-ground test is relative to.
    pub z_foot_thrust_start_m: f64,
    /// Lift-off was detected during the thrust (else the flight phase began at t_N).
    pub lift_off: bool,
    /// Lift-off was detected at all: during the thrust, or after t_N when the springs were
    /// still unwinding.
    pub left_ground: bool,
    /// Time of lift-off since the thrust began (t_N if it never left the ground), s.
    pub t_lift_off_s: f64,
    /// Base z at lift-off (at t_N if it never left the ground), m.
    pub z_lo_m: f64,
    /// Highest base z in flight, m.
    pub z_ap_m: f64,
    /// A touchdown was detected.
    pub touchdown: bool,
    /// Base x at touchdown, m.
    pub x_td_m: f64,
    /// Foot x at touchdown, m.
    pub x_foot_td_m: f64,
}

impl JumpRecord {
    /// Jump height Δz = z_ap − z_lo, m (eq. 6).
    pub fn jump_height_m(&self) -> f64 {
        self.z_ap_m - self.z_lo_m
    }

    /// Touchdown offset Δx = x0 − x_td, m (eq. 7).
    pub fn touchdown_offset_m(&self) -> f64 {
        self.x0_m - self.x_td_m
    }

    /// How far the base went down during the thrust before rising, m (≥ 0).
    pub fn countermovement_depth_m(&self) -> f64 {
        (self.z0_m - self.min_z_thrust_m).max(0.0)
    }
}

/// The jump-from-rest controller.
#[derive(Debug, Clone, PartialEq)]
pub struct JumpController {
    config: JumpConfig,
    policy: Policy,
    start_posture: Joints,
    landing_posture: Joints,
    phase: JumpPhase,
    phase_time_s: f64,
    still_time_s: f64,
    /// Consecutive thrust ticks with the foot above the lift-off height.
    airborne_ticks: u8,
    contact: ContactDetector,
    safety: Safety,
    record: JumpRecord,
    /// Where the flight posture ramp starts (the joints at lift-off).
    ramp_from: Joints,
}

/// Policy dimensions of the jump: hip and knee desired motor velocity, M = 5 each over
/// [0, t_N] (paper, IV-A-2).
pub const JUMP_BASIS_PER_JOINT: usize = 5;

/// The hand-made initial policy (paper, IV-A-2: "biased towards a trajectory with lift-off at
/// the end of the policy execution"): a small countermovement first (at the first basis centre
/// the weights are +1 rad/s for the hip motor and −1 rad/s for the knee, which flexes at
/// ≈ 0.94 rad/s through the normalised basis), then the knee motor extends with a velocity that
/// stays small for the first half of the thrust and ramps up steeply, while the hip motor turns
/// back at about half the knee's rate so that the foot stays under the hip (the crouch is
/// φ_hip = α, φ_knee = −2α). On the default model: a 42 mm jump with a 4 mm countermovement,
/// lift-off 18 ms after t_N, touchdown 26 mm from where it started (on the hardware twin 78 mm;
/// without the countermovement 10 and 39 mm: mind the rig's horizontal travel on the robot).
/// The paper's initial jump on the robot: 47 mm. Weights at the basis centres 0, 75, 150, 225
/// and 300 ms: [`INITIAL_JUMP_THETA`].
///
/// Why the countermovement (added 2026-12-15; before, the first weights were 0 and the jump
/// 31 mm with none): PI² is local (the paper, section I), and from a start without one, 2 of 5
/// sessions stayed at shallow optima (countermovement 6 and 10 mm, 84 and 87 mm high). Across
/// sessions the learned jump is the higher the deeper its countermovement (6 → 22 mm: 84 → 92
/// mm), and CMA-ES with ten times the budget found 17 and 36 mm (101 and 114 mm, 2 sessions).
/// Started from 0.5, 1 or 1.5 rad/s, every session learned one of 12–30 mm (learner/README.md,
/// "The initial jump").
pub fn initial_jump_policy(thrust_duration_s: f64) -> Policy {
    let basis = GaussianBasis::new(0.0, thrust_duration_s, JUMP_BASIS_PER_JOINT)
        .unwrap_or(GaussianBasis::constant());
    let mut p = Policy::new(&[
        PolicyDim::uniform(basis, 0.0),
        PolicyDim::uniform(basis, 0.0),
    ])
    .expect("two dimensions fit MAX_DIMS");
    let theta = INITIAL_JUMP_THETA;
    if p.set_parameters(&theta).is_err() {
        // a constant basis (bad duration) has fewer parameters: keep zeros
    }
    p
}

/// The initial policy's parameters: hip motor velocities then knee motor velocities, rad/s.
pub const INITIAL_JUMP_THETA: [f64; 2 * JUMP_BASIS_PER_JOINT] =
    [1.0, -0.3, -0.8, -2.8, -6.0, -1.0, 0.55, 1.65, 5.5, 12.0];

impl JumpController {
    /// A controller that will play `policy` (two dimensions: hip, knee) over the thrust.
    pub fn new(config: JumpConfig, policy: Policy) -> Result<Self, JumpError> {
        if policy.dims().len() != 2 {
            return Err(JumpError::PolicyShape);
        }
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if !(positive(config.thrust_duration_s)
            && positive(config.weight_n)
            && positive(config.hip.spring_nm_per_rad)
            && positive(config.knee.spring_nm_per_rad)
            && positive(config.settle_time_s)
            && positive(config.prepare_timeout_s)
            && positive(config.flight_timeout_s)
            && positive(config.stopping_timeout_s))
        {
            return Err(JumpError::Config);
        }
        let g = config.geometry;
        let start_posture = g
            .inverse(config.start_height_m, config.start_leg_angle_rad)
            .map_err(|_| JumpError::Posture)?;
        let landing_posture = g
            .inverse(config.landing_leg_length_m, config.landing_leg_angle_rad)
            .map_err(|_| JumpError::Posture)?;
        Ok(Self {
            contact: ContactDetector::new(config.contact, true),
            safety: Safety::new(config.limits),
            config,
            policy,
            start_posture,
            landing_posture,
            phase: JumpPhase::Prepare,
            phase_time_s: 0.0,
            still_time_s: 0.0,
            airborne_ticks: 0,
            record: JumpRecord::default(),
            ramp_from: start_posture,
        })
    }

    /// The settings.
    pub fn config(&self) -> &JumpConfig {
        &self.config
    }

    /// The current phase.
    pub fn phase(&self) -> JumpPhase {
        self.phase
    }

    /// Time spent in the current phase, s (the policy time t during the thrust).
    pub fn phase_time_s(&self) -> f64 {
        self.phase_time_s
    }

    /// What has been recorded so far.
    pub fn record(&self) -> &JumpRecord {
        &self.record
    }

    /// The latched faults.
    pub fn faults(&self) -> Faults {
        self.safety.faults()
    }

    /// The debounced contact state.
    pub fn in_contact(&self) -> bool {
        self.contact.in_contact()
    }

    /// The joint angles of the start posture.
    pub fn start_posture(&self) -> Joints {
        self.start_posture
    }

    /// The policy being played.
    pub fn policy(&self) -> &Policy {
        &self.policy
    }

    /// Replaces the policy; only before the thrust has begun (the prepare phase does not use
    /// it, so a prepared controller can be reused for another policy).
    pub fn set_policy(&mut self, policy: Policy) -> Result<(), JumpError> {
        if self.phase != JumpPhase::Prepare || policy.dims().len() != 2 {
            return Err(JumpError::PolicyShape);
        }
        self.policy = policy;
        Ok(())
    }

    /// One control tick of `dt_s` seconds.
    pub fn step(&mut self, s: &Sensors, dt_s: f64) -> Command {
        let mut safety = self.safety;
        let cmd = safety.guard(s, |s| self.control(s, dt_s));
        self.safety = safety;
        cmd
    }

    fn control(&mut self, s: &Sensors, dt_s: f64) -> Command {
        let dt_s = if dt_s.is_finite() && dt_s > 0.0 {
            dt_s
        } else {
            0.0
        };
        let foot_height = s.z_m + self.config.geometry.foot_contact(s.joint_rad).y;
        self.contact.update(s.deflection_rad().knee, foot_height);
        self.phase_time_s += dt_s;
        let c = self.config;
        match self.phase {
            JumpPhase::Prepare => {
                if self.is_still(s, dt_s) || self.phase_time_s >= c.prepare_timeout_s {
                    self.record.prepare_timed_out = self.still_time_s < c.settle_time_s;
                    self.begin_thrust(s);
                    return self.thrust_command(s);
                }
                self.hold(s, self.start_posture, true)
            }
            JumpPhase::Thrust => {
                self.record.min_z_thrust_m = self.record.min_z_thrust_m.min(s.z_m);
                // the foot off the ground for the debounce time ends the thrust whatever the
                // knee's deflection says and whichever way the base moves: a jump from rest
                // keeps its foot down until it jumps (otherwise PI² learns to step the foot
                // forward during the countermovement, a hop inside the "thrust")
                let off_ground = foot_height - self.record.z_foot_thrust_start_m
                    >= c.contact.min_lift_off_height_m;
                self.airborne_ticks = if off_ground {
                    self.airborne_ticks.saturating_add(1)
                } else {
                    0
                };
                let lifted = (!self.contact.in_contact() && s.dz_mps > 0.0 && off_ground)
                    || self.airborne_ticks >= c.contact.debounce_ticks.max(1);
                if lifted || self.phase_time_s > c.thrust_duration_s {
                    self.record.lift_off = lifted;
                    self.record.left_ground = lifted;
                    self.record.t_lift_off_s = self.phase_time_s.min(c.thrust_duration_s);
                    self.record.z_lo_m = s.z_m;
                    self.record.z_ap_m = s.z_m;
                    self.ramp_from = s.joint_rad;
                    self.enter(JumpPhase::Flight);
                    return self.fly(s);
                }
                self.thrust_command(s)
            }
            JumpPhase::Flight => {
                if !self.record.left_ground
                    && !self.contact.in_contact()
                    && foot_height >= c.contact.min_lift_off_height_m
                {
                    // t_N passed on the ground; the jump's real lift-off is now
                    self.record.left_ground = true;
                    self.record.t_lift_off_s = c.thrust_duration_s + self.phase_time_s;
                    self.record.z_lo_m = s.z_m;
                    self.record.z_ap_m = s.z_m;
                }
                self.record.z_ap_m = self.record.z_ap_m.max(s.z_m);
                let landed =
                    self.record.left_ground && self.contact.in_contact() && s.dz_mps <= 0.0;
                if landed {
                    self.record.touchdown = true;
                    self.record.x_td_m = s.x_m;
                    self.record.x_foot_td_m = s.x_m + c.geometry.foot_centre(s.joint_rad).x;
                    self.enter(JumpPhase::Stopping);
                    return self.absorb(s);
                }
                if self.phase_time_s >= c.flight_timeout_s {
                    self.enter(JumpPhase::Done);
                }
                self.fly(s)
            }
            JumpPhase::Stopping => {
                if self.is_still(s, dt_s) || self.phase_time_s >= c.stopping_timeout_s {
                    self.enter(JumpPhase::Done);
                }
                self.absorb(s)
            }
            JumpPhase::Done => {
                if self.contact.in_contact() {
                    self.absorb(s)
                } else {
                    self.fly(s)
                }
            }
        }
    }

    fn enter(&mut self, phase: JumpPhase) {
        self.phase = phase;
        self.phase_time_s = 0.0;
        self.still_time_s = 0.0;
    }

    fn begin_thrust(&mut self, s: &Sensors) {
        self.record.x0_m = s.x_m;
        self.record.z0_m = s.z_m;
        self.record.min_z_thrust_m = s.z_m;
        self.airborne_ticks = 0;
        self.record.x_foot_thrust_start_m = s.x_m + self.config.geometry.foot_centre(s.joint_rad).x;
        self.record.z_foot_thrust_start_m =
            s.z_m + self.config.geometry.foot_contact(s.joint_rad).y;
        self.enter(JumpPhase::Thrust);
    }

    fn thrust_command(&self, _s: &Sensors) -> Command {
        let t = self.phase_time_s;
        Command::new(self.policy.value(0, t), self.policy.value(1, t))
    }

    /// Still for long enough: base and joints below their settle speeds.
    fn is_still(&mut self, s: &Sensors, dt_s: f64) -> bool {
        let c = &self.config;
        let still = libm::fabs(s.dx_mps) < c.settle_speed_mps
            && libm::fabs(s.dz_mps) < c.settle_speed_mps
            && libm::fabs(s.joint_vel_radps.hip) < c.settle_joint_speed_radps
            && libm::fabs(s.joint_vel_radps.knee) < c.settle_joint_speed_radps;
        self.still_time_s = if still { self.still_time_s + dt_s } else { 0.0 };
        self.still_time_s >= c.settle_time_s
    }

    /// Soft joint position control along the ramp from the lift-off posture to the landing
    /// posture.
    fn fly(&self, s: &Sensors) -> Command {
        let c = &self.config;
        let k = if c.posture_ramp_s > 0.0 {
            (self.phase_time_s / c.posture_ramp_s).min(1.0)
        } else {
            1.0
        };
        let (a, b) = (self.ramp_from, self.landing_posture);
        let target = Joints::new(a.hip + k * (b.hip - a.hip), a.knee + k * (b.knee - a.knee));
        position_command(s, target, Joints::default(), &c.flight_hip, &c.flight_knee)
    }

    /// Absorbs the landing with a damped virtual leg spring between foot and hip (torque mode,
    /// the same Jacobian-transpose mapping as the hopping stance): F_z = weight +
    /// k·(l_land − l) − d·ż, F_x = −d_x·ẋ within the friction cone.
    fn absorb(&self, s: &Sensors) -> Command {
        let c = &self.config;
        let g = &c.geometry;
        let length = -g.foot_contact(s.joint_rad).y;
        let fz = (c.weight_n + c.landing_stiffness_n_per_m * (c.landing_leg_length_m - length)
            - c.landing_damping_ns_per_m * s.dz_mps)
            .max(0.0);
        let fx = (-c.landing_damping_x_ns_per_m * s.dx_mps).clamp(-0.5 * fz, 0.5 * fz);
        let torque = g.torques_for_foot_force(s.joint_rad, Vector2::new(fx, fz));
        let (hs, ks) = sea_states(s);
        Command::new(
            c.hip.motor_velocity(&hs, JointMode::Torque(torque.hip)),
            c.knee.motor_velocity(&ks, JointMode::Torque(torque.knee)),
        )
    }

    /// Joint position control to `posture`; on the ground the weight is fed forward.
    fn hold(&self, s: &Sensors, posture: Joints, on_ground: bool) -> Command {
        let ff = if on_ground {
            self.config
                .geometry
                .torques_for_foot_force(s.joint_rad, Vector2::new(0.0, self.config.weight_n))
        } else {
            Joints::default()
        };
        position_command(s, posture, ff, &self.config.hip, &self.config.knee)
    }
}

/// Joint position mode on both joints (with a feed-forward torque), as motor velocities.
pub fn position_command(
    s: &Sensors,
    target: Joints,
    ff: Joints,
    hip: &SeaGains,
    knee: &SeaGains,
) -> Command {
    let (hs, ks) = sea_states(s);
    Command::new(
        hip.motor_velocity(
            &hs,
            JointMode::Position {
                target_rad: target.hip,
                feedforward_nm: ff.hip,
            },
        ),
        knee.motor_velocity(
            &ks,
            JointMode::Position {
                target_rad: target.knee,
                feedforward_nm: ff.knee,
            },
        ),
    )
}

/// The two joints' SEA states from the sensors.
pub fn sea_states(s: &Sensors) -> (SeaState, SeaState) {
    (
        SeaState {
            joint_rad: s.joint_rad.hip,
            joint_vel_radps: s.joint_vel_radps.hip,
            motor_rad: s.motor_rad.hip,
        },
        SeaState {
            joint_rad: s.joint_rad.knee,
            joint_vel_radps: s.joint_vel_radps.knee,
            motor_rad: s.motor_rad.knee,
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn standing(c: &JumpController) -> Sensors {
        let q = c.start_posture();
        Sensors {
            z_m: 0.4,
            joint_rad: q,
            motor_rad: Joints::new(q.hip, q.knee + 0.15),
            ..Default::default()
        }
    }

    #[test]
    fn settles_then_plays_the_policy_then_flies() {
        let cfg = JumpConfig::default();
        let mut c =
            JumpController::new(cfg, initial_jump_policy(cfg.thrust_duration_s)).expect("valid");
        let s = standing(&c);
        for _ in 0..100 {
            c.step(&s, 1e-3);
        }
        assert_eq!(c.phase(), JumpPhase::Thrust);
        let cmd = c.step(&s, 1e-3);
        // the thrust begins with the initial policy's countermovement: the knee motor flexes
        // and the hip motor turns forward (INITIAL_JUMP_THETA's first basis centre)
        assert!(cmd.w_des_radps.knee < 0.0, "the knee motor flexes first");
        assert!(
            cmd.w_des_radps.hip > 0.0,
            "the hip motor turns forward first"
        );
        // the knee spring unloads while moving up: lift-off
        let mut air = s;
        air.motor_rad = air.joint_rad;
        air.dz_mps = 1.0;
        air.z_m += 0.05; // the foot off the ground
        c.step(&air, 1e-3);
        c.step(&air, 1e-3);
        assert_eq!(c.phase(), JumpPhase::Flight);
        assert!(c.record().lift_off);
        assert!(c.faults() == Faults::NONE);
    }

    /// The foot lifted during the countermovement (base moving down, the knee spring still
    /// loaded, so the deflection says "contact"): the thrust ends there, no step inside it.
    #[test]
    fn a_foot_off_the_ground_ends_the_thrust_even_with_the_knee_loaded() {
        let cfg = JumpConfig::default();
        let mut c =
            JumpController::new(cfg, initial_jump_policy(cfg.thrust_duration_s)).expect("valid");
        let s = standing(&c);
        for _ in 0..101 {
            c.step(&s, 1e-3);
        }
        assert_eq!(c.phase(), JumpPhase::Thrust);
        let mut skip = s;
        skip.dz_mps = -0.3;
        skip.z_m += 0.015; // the foot 1.5 cm up, the knee deflection unchanged
        c.step(&skip, 1e-3);
        assert_eq!(
            c.phase(),
            JumpPhase::Thrust,
            "debounced: one tick is not enough"
        );
        c.step(&s, 1e-3);
        c.step(&skip, 1e-3);
        assert_eq!(
            c.phase(),
            JumpPhase::Thrust,
            "the count restarts on the ground"
        );
        c.step(&skip, 1e-3);
        assert_eq!(c.phase(), JumpPhase::Flight);
        assert!(c.record().lift_off);
    }

    /// The ground 1 cm higher than the kinematics say (a wire-sensor zero offset, a mat): the
    /// foot stands at 1 cm "height", and the thrust goes on — off the ground is relative to
    /// where the foot stood when the thrust began.
    #[test]
    fn an_offset_ground_does_not_end_the_thrust() {
        let cfg = JumpConfig::default();
        let mut c =
            JumpController::new(cfg, initial_jump_policy(cfg.thrust_duration_s)).expect("valid");
        let mut s = standing(&c);
        s.z_m += 0.01;
        for _ in 0..150 {
            c.step(&s, 1e-3);
        }
        assert_eq!(c.phase(), JumpPhase::Thrust);
    }

    #[test]
    fn rejects_a_policy_of_the_wrong_shape() {
        let p = Policy::new(&[PolicyDim::scalar(1.0)]).expect("fits");
        assert_eq!(
            JumpController::new(JumpConfig::default(), p),
            Err(JumpError::PolicyShape)
        );
    }
}
