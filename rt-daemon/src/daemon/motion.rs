//! The leg between rollouts and at a rollout's start, on every backend:
//! - **holding**: while the drives follow and no rollout runs, the pose the leg had when the
//!   daemon took it over (idle, after a stop, the operator's hold) is held by the joint position
//!   loop of [`controller_core::motion`], or the operator's stand, lower or jog moves it slowly;
//! - **the start-pose gate**: before a rollout's controller starts, the leg is brought to the
//!   task's start posture at the motion rate and the controller starts only when the posture
//!   error is within the tolerance and the leg is still; a leg that does not get there within
//!   the time limit is rejected with its error, and a hop whose hanging start is not where the
//!   base is measured is rejected at once (the robot cannot lift itself).
//!
//! The simulator places the leg at the start pose ([`crate::backend::Backend::prepare`]), so the
//! gate passes on the rollout's first tick and takes none of its own: the learning results do
//! not change. On the robot the gate is what makes the thrust start where the policy was learnt.

use controller_core::motion::{Joint, MotionLimits, PoseCheck, PoseMotion};
use controller_core::safety::{Faults, Safety, SafetyLimits};
use controller_core::{Command, Joints, Sensors};
use shm_schema::{MotionKind, RejectReason, Rejection};

/// Largest |ż| of a base that counts as still, m/s (the jump's settle speed).
pub const BASE_STILL_MPS: f64 = 0.02;

/// How the daemon moves the leg outside a rollout (`[motion]` in the configuration).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionConfig {
    /// Rate, torque bound and gains of every slow motion (the gate's included).
    pub limits: MotionLimits,
    /// When the leg counts as at a posture (the gate's tolerance and stillness).
    pub check: PoseCheck,
    /// Longest time the gate moves toward a start posture before it rejects the rollout, s.
    pub start_timeout_s: f64,
    /// Largest |z − z_start| of the base at a start, m.
    pub height_tolerance_m: f64,
    /// The standing pose of `ctl stand` (hip, knee), rad.
    pub stand_rad: Joints,
    /// The rest pose of `ctl lower` (hip, knee), rad.
    pub rest_rad: Joints,
    /// Fastest jog, rad/s at the joint.
    pub jog_max_radps: f64,
    /// Longest jog, s.
    pub jog_max_s: f64,
}

impl Default for MotionConfig {
    fn default() -> Self {
        Self {
            limits: MotionLimits::default(),
            check: PoseCheck::default(),
            start_timeout_s: 10.0,
            height_tolerance_m: 0.02,
            // the jump's start posture on the default geometry (base at 0.4 m, foot under the
            // hip) and a folded leg with the base at 0.25 m, foot under the hip (which the
            // simulated leg can hold within the torque bound; a robot's rest pose is where its
            // base sits on the stand: measure it)
            stand_rad: controller_core::kinematics::LegGeometry::default()
                .inverse(0.4, 0.0)
                .unwrap_or(Joints::new(0.7, -1.4)),
            rest_rad: Joints::new(1.09, -2.19),
            jog_max_radps: 0.5,
            jog_max_s: 5.0,
        }
    }
}

/// What the operator asked the leg to do outside a rollout.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Goal {
    /// Hold where it is.
    Hold,
    /// Go to the standing pose.
    Stand,
    /// Go to the rest pose.
    Lower,
    /// Move one joint at a velocity for a time.
    Jog {
        /// Which.
        joint: Joint,
        /// rad/s (bounded by [`MotionConfig::jog_max_radps`]).
        velocity_radps: f64,
        /// s (bounded by [`MotionConfig::jog_max_s`]).
        duration_s: f64,
    },
}

/// The held or moving leg between rollouts.
#[derive(Debug, Clone, Copy)]
pub struct Holder {
    config: MotionConfig,
    safety: Safety,
    motion: Option<(PoseMotion, MotionKind)>,
    goal: Option<Goal>,
    /// The leg is at the motion's target (within the pose check) as of the last tick.
    there: bool,
}

impl Holder {
    /// Nothing held yet, with the robot's safety limits.
    pub fn new(config: MotionConfig, limits: SafetyLimits) -> Self {
        Self {
            config,
            safety: Safety::new(limits),
            motion: None,
            goal: None,
            there: false,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &MotionConfig {
        &self.config
    }

    /// Faults the hold latched (cleared by [`Holder::clear`]).
    pub fn faults(&self) -> Faults {
        self.safety.faults()
    }

    /// The operator's reset: the hold's latched faults go.
    pub fn clear(&mut self) {
        self.safety.clear();
    }

    /// The drives do not follow (yet), or a rollout takes the leg: the held pose is forgotten
    /// and taken again when they follow. The operator's goal stays (a stand sent while the
    /// drives walk to operation enabled goes once they are there).
    pub fn release(&mut self) {
        self.motion = None;
    }

    /// The operator's goal is dropped (a stop, a disable, an e-stop, a rollout).
    pub fn forget_goal(&mut self) {
        self.goal = None;
    }

    /// The operator's goal, taken from the next tick on (from where the leg is then held).
    pub fn set_goal(&mut self, goal: Goal) {
        self.goal = Some(goal);
    }

    /// What is held or moving now, whether it arrived (the setpoint at the target, and the leg
    /// there and still within the pose check; a hold always), and its target.
    pub fn status(&self) -> (MotionKind, bool, Joints) {
        match &self.motion {
            // held once taken at rest and there
            Some((m, MotionKind::Hold)) => (
                MotionKind::Hold,
                m.taken_at_rest() && self.there,
                m.target(),
            ),
            Some((m, kind)) => (*kind, m.arrived() && self.there, m.target()),
            None => (MotionKind::None, false, Joints::new(f64::NAN, f64::NAN)),
        }
    }

    /// One tick: the held pose taken if there is none (with the load the springs carry now),
    /// the operator's goal applied, the setpoint moved, the command guarded by the safety
    /// limits (a latched fault gives the safe command).
    pub fn step(&mut self, s: &Sensors, dt_s: f64) -> Command {
        if !self.safety.check_sensors(s) {
            self.motion = None;
            return Command::SAFE;
        }
        // a hold taken from a moving leg (a stop in flight, a landing) brakes it without its
        // load; taken again once it is at rest, with the load its springs then carry
        let at_rest = |s: &Sensors, rest: f64| {
            s.joint_vel_radps.hip.abs() <= rest && s.joint_vel_radps.knee.abs() <= rest
        };
        let retake = matches!(
            &self.motion,
            Some((m, MotionKind::Hold)) if !m.taken_at_rest() && at_rest(s, self.config.limits.rest_radps)
        );
        if self.motion.is_none() || retake {
            self.motion = PoseMotion::hold(s, self.config.limits).map(|m| (m, MotionKind::Hold));
        }
        let Some((motion, kind)) = self.motion.as_mut() else {
            return Command::SAFE;
        };
        if let Some(goal) = self.goal.take() {
            let c = &self.config;
            let l = &self.safety.limits;
            match goal {
                Goal::Hold => {
                    if let Some(m) = PoseMotion::hold(s, c.limits) {
                        *motion = m;
                    }
                    *kind = MotionKind::Hold;
                }
                Goal::Stand => {
                    motion.go_to(c.stand_rad);
                    *kind = MotionKind::Stand;
                }
                Goal::Lower => {
                    motion.go_to(c.rest_rad);
                    *kind = MotionKind::Lower;
                }
                Goal::Jog {
                    joint,
                    velocity_radps,
                    duration_s,
                } => {
                    let v = velocity_radps.clamp(-c.jog_max_radps, c.jog_max_radps);
                    let t = duration_s.clamp(0.0, c.jog_max_s);
                    let range = match joint {
                        Joint::Hip => l.hip_range_rad,
                        Joint::Knee => l.knee_range_rad,
                    };
                    motion.jog(joint, v, t, range);
                    *kind = MotionKind::Jog;
                }
            }
        }
        let cmd = motion.step(s, dt_s);
        self.there = self.config.check.at(s, motion.target());
        self.safety.limit(s, cmd)
    }
}

/// A rollout's start posture, checked (and moved to) before its controller starts.
#[derive(Debug, Clone, Copy)]
pub struct Gate {
    /// The joint angles of the start posture, rad.
    pub posture: Joints,
    /// The base height the task starts at, m.
    pub height_m: f64,
    /// The task starts hanging (the hop): the height cannot be moved to, only found.
    pub hanging: bool,
    motion: Option<PoseMotion>,
    ticks: u64,
}

/// What the gate decided this tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GateStep {
    /// At the posture and still: the controller starts this tick.
    Pass,
    /// Moving toward it: this command.
    Move(Command),
    /// Not there in time (or never reachable): the rollout is rejected; this tick's command.
    Reject(Rejection, Command),
}

impl Gate {
    /// A gate for a start at `posture` with the base at `height_m`.
    pub fn new(posture: Joints, height_m: f64, hanging: bool) -> Self {
        Self {
            posture,
            height_m,
            hanging,
            motion: None,
            ticks: 0,
        }
    }

    /// Ticks the gate has moved the leg (0: it passed on the rollout's first tick).
    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    /// One tick of the gate with this tick's sensors.
    pub fn step(
        &mut self,
        s: &Sensors,
        cfg: &MotionConfig,
        safety: &mut Safety,
        dt_s: f64,
    ) -> GateStep {
        let height_off = (s.z_m - self.height_m).abs() > cfg.height_tolerance_m;
        let base_still = s.dz_mps.abs() <= BASE_STILL_MPS;
        let at_posture = cfg.check.at(s, self.posture);
        if self.hanging && height_off {
            // the robot cannot get its base up there: what the operator must do, at once
            return GateStep::Reject(
                Rejection::base_height(RejectReason::HangingStartMissing, s.z_m, self.height_m),
                self.hold_command(s, cfg, safety, dt_s),
            );
        }
        if at_posture && !height_off {
            return GateStep::Pass;
        }
        if at_posture && base_still && !self.hanging {
            // standing at the posture and still, the base not at the start height: the foot is
            // not on the ground
            return GateStep::Reject(
                Rejection::base_height(RejectReason::BaseNotAtStartHeight, s.z_m, self.height_m),
                self.hold_command(s, cfg, safety, dt_s),
            );
        }
        if self.ticks as f64 * dt_s >= cfg.start_timeout_s {
            let e = PoseCheck::error(s, self.posture);
            return GateStep::Reject(
                Rejection::start_pose(e.hip, e.knee),
                self.hold_command(s, cfg, safety, dt_s),
            );
        }
        if self.motion.is_none() {
            self.motion = PoseMotion::hold(s, cfg.limits).map(|mut m| {
                m.go_to(self.posture);
                m
            });
        }
        self.ticks += 1;
        let cmd = match self.motion.as_mut() {
            Some(m) => safety.guard(s, |s| m.step(s, dt_s)),
            None => {
                // non-finite sensors: the safety layer latches the fault
                safety.check_sensors(s);
                Command::SAFE
            }
        };
        GateStep::Move(cmd)
    }

    fn hold_command(
        &mut self,
        s: &Sensors,
        cfg: &MotionConfig,
        safety: &mut Safety,
        dt_s: f64,
    ) -> Command {
        let mut m = match self.motion {
            Some(m) => m,
            None => match PoseMotion::hold(s, cfg.limits) {
                Some(m) => m,
                None => return Command::SAFE,
            },
        };
        // the setpoint stays where it is
        m.go_to(m.setpoint());
        safety.guard(s, |s| m.step(s, dt_s))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(q: Joints, z: f64) -> Sensors {
        Sensors {
            z_m: z,
            joint_rad: q,
            motor_rad: q,
            ..Default::default()
        }
    }

    #[test]
    fn a_leg_at_its_posture_passes_at_once() {
        let cfg = MotionConfig::default();
        let q = Joints::new(0.6, -1.3);
        let mut g = Gate::new(q, 0.4, false);
        let mut safety = Safety::new(SafetyLimits::default());
        assert_eq!(
            g.step(&at(q, 0.41), &cfg, &mut safety, 1e-3),
            GateStep::Pass
        );
        assert_eq!(g.ticks(), 0);
    }

    #[test]
    fn a_hanging_start_that_is_not_there_is_rejected_at_once() {
        let cfg = MotionConfig::default();
        let q = Joints::new(0.6, -1.3);
        let mut g = Gate::new(q, 0.5, true);
        let mut safety = Safety::new(SafetyLimits::default());
        match g.step(&at(q, 0.4), &cfg, &mut safety, 1e-3) {
            GateStep::Reject(r, _) => {
                assert_eq!(r.reason, RejectReason::HangingStartMissing);
                assert_eq!(Rejection::pair(r.detail), (0.4, 0.5));
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn a_leg_that_does_not_move_is_rejected_with_its_error_at_the_time_limit() {
        let cfg = MotionConfig {
            start_timeout_s: 0.5,
            ..MotionConfig::default()
        };
        let q = Joints::new(0.6, -1.3);
        let mut g = Gate::new(q, 0.4, false);
        let mut safety = Safety::new(SafetyLimits::default());
        let stuck = at(Joints::new(0.2, -1.0), 0.4);
        let mut moves = 0;
        loop {
            match g.step(&stuck, &cfg, &mut safety, 1e-3) {
                GateStep::Move(c) => {
                    assert!(c.w_des_radps.is_finite());
                    moves += 1;
                }
                GateStep::Reject(r, _) => {
                    assert_eq!(r.reason, RejectReason::StartPoseNotReached);
                    let (hip, knee) = Rejection::pair(r.detail);
                    assert!((hip - 0.4).abs() < 1e-3 && (knee + 0.3).abs() < 1e-3);
                    break;
                }
                GateStep::Pass => panic!("passed while stuck"),
            }
        }
        assert_eq!(moves, 500);
    }

    #[test]
    fn a_hold_takes_the_pose_and_the_operators_goals() {
        let mut h = Holder::new(MotionConfig::default(), SafetyLimits::default());
        let s = at(Joints::new(0.2, -1.0), 0.4);
        assert_eq!(h.status().0, MotionKind::None);
        h.step(&s, 1e-3);
        assert_eq!(h.status(), (MotionKind::Hold, true, s.joint_rad));
        h.set_goal(Goal::Jog {
            joint: Joint::Hip,
            velocity_radps: 3.0,
            duration_s: 100.0,
        });
        h.step(&s, 1e-3);
        let (kind, arrived, target) = h.status();
        assert_eq!((kind, arrived), (MotionKind::Jog, false));
        // 0.5 rad/s for 5 s, within the hip's range
        assert!((target.hip - 1.6).abs() < 1e-9, "{target:?}");
        h.release();
        assert_eq!(h.status().0, MotionKind::None);
    }
}
