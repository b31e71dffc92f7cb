//! Slow motion outside a rollout: holding the leg's pose, moving it to a pose, jogging one joint,
//! and bringing it to a rollout's start posture.
//!
//! A joint **setpoint** moves toward a **target** at a bounded speed (per joint, rad/s), and the
//! SEA's joint position mode follows it (the cascade of section II: T = K_p·(φ_set − φ) +
//! K_d·(φ̇_set − φ̇) + T_load, then torque mode to a motor velocity), with the torque bounded. `T_load` is
//! the spring torque the joint carried when the motion began, so that taking over a loaded leg
//! (standing, or landed) does not drop it by the static error a PD law alone would need.
//! Holding is a motion whose target is where the leg was: zero velocity alone drifts under the
//! springs and the load, a position loop does not.
//!
//! Not in the paper (which starts its rollouts from a posture it assumes); the gains are the
//! paper's joint position gains ([`SeaGains`]).

use crate::sea::{SeaGains, SeaState};
use crate::types::{Command, Joints, Sensors};

/// A joint.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Joint {
    /// The hip.
    Hip,
    /// The knee.
    Knee,
}

/// The bounds of a slow motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotionLimits {
    /// Largest setpoint speed, rad/s at the joint. Default 1 rad/s.
    pub rate_radps: f64,
    /// Largest setpoint acceleration, rad/s² (the setpoint starts and stops smoothly, so the
    /// leg does not overshoot the rate catching up with it). Default 4 rad/s².
    pub accel_radps2: f64,
    /// Largest lead of the setpoint over the measured joint, rad: a setpoint further ahead
    /// (the leg lifting the body lags) waits for the joint, so the spring is never wound up to
    /// catch up later at more than the rate. Default 0.05 rad.
    pub max_lead_rad: f64,
    /// Integral gain, Nm/(rad·s): what the held load feed-forward does not carry (another pose,
    /// another load: standing up from a squat) is taken up over about K_p/K_i seconds. Bounded
    /// with the torque (no wind-up past it). Default 60 Nm/(rad·s).
    pub ki_nm_per_rad_s: f64,
    /// Largest joint torque the position loop asks for, Nm (a blocked joint sits there rather
    /// than winding its spring up to the over-torque fault). Default 20 Nm (the drive's).
    pub max_torque_nm: f64,
    /// Hip gains.
    pub hip: SeaGains,
    /// Knee gains.
    pub knee: SeaGains,
}

impl Default for MotionLimits {
    fn default() -> Self {
        Self {
            rate_radps: 1.0,
            accel_radps2: 4.0,
            max_lead_rad: 0.05,
            ki_nm_per_rad_s: 60.0,
            max_torque_nm: 20.0,
            hip: SeaGains::slow_motion(),
            knee: SeaGains::slow_motion(),
        }
    }
}

/// A slow motion in progress (or a hold).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseMotion {
    limits: MotionLimits,
    setpoint: Joints,
    target: Joints,
    rate: Joints,
    velocity: Joints,
    integral_nm: Joints,
    load_nm: Joints,
}

impl PoseMotion {
    /// Holds the pose the sensors show, with the load the springs carry now fed forward.
    /// `None` for non-finite sensors or limits (nothing to hold to).
    pub fn hold(s: &Sensors, limits: MotionLimits) -> Option<Self> {
        let ok = s.joint_rad.is_finite()
            && s.motor_rad.is_finite()
            && limits.rate_radps.is_finite()
            && limits.rate_radps > 0.0
            && limits.accel_radps2.is_finite()
            && limits.accel_radps2 > 0.0
            && limits.max_lead_rad.is_finite()
            && limits.max_lead_rad > 0.0
            && limits.ki_nm_per_rad_s.is_finite()
            && limits.ki_nm_per_rad_s >= 0.0
            && limits.max_torque_nm.is_finite()
            && limits.max_torque_nm > 0.0;
        if !ok {
            return None;
        }
        let d = s.deflection_rad();
        let bound = |t: f64| t.clamp(-limits.max_torque_nm, limits.max_torque_nm);
        Some(Self {
            limits,
            setpoint: s.joint_rad,
            target: s.joint_rad,
            rate: Joints::new(limits.rate_radps, limits.rate_radps),
            velocity: Joints::default(),
            integral_nm: Joints::default(),
            load_nm: Joints::new(
                bound(limits.hip.spring_nm_per_rad * d.hip),
                bound(limits.knee.spring_nm_per_rad * d.knee),
            ),
        })
    }

    /// Moves both joints to `target` from where the setpoint is, at the limits' rate.
    pub fn go_to(&mut self, target: Joints) {
        if target.is_finite() {
            self.target = target;
            self.rate = Joints::new(self.limits.rate_radps, self.limits.rate_radps);
        }
    }

    /// Holds where the setpoint is now (a motion stopped on the way: it slows down at the
    /// acceleration limit from the speed it has, so it ends a little further on).
    pub fn stop_here(&mut self) {
        let a = self.limits.accel_radps2;
        let ahead = |set: f64, v: f64| set + v * libm::fabs(v) / (2.0 * a);
        self.target = Joints::new(
            ahead(self.setpoint.hip, self.velocity.hip),
            ahead(self.setpoint.knee, self.velocity.knee),
        );
    }

    /// Moves `joint` at `velocity_radps` (bounded by the limits' rate) for `duration_s`, the other
    /// held; the target is clamped into `range` (min, max), rad.
    pub fn jog(&mut self, joint: Joint, velocity_radps: f64, duration_s: f64, range: (f64, f64)) {
        if !(velocity_radps.is_finite() && duration_s.is_finite() && duration_s >= 0.0) {
            return;
        }
        let v = velocity_radps.clamp(-self.limits.rate_radps, self.limits.rate_radps);
        let (lo, hi) = range;
        let to = |from: f64| (from + v * duration_s).clamp(lo.min(from), hi.max(from));
        self.target = self.setpoint;
        self.rate = Joints::new(0.0, 0.0);
        match joint {
            Joint::Hip => {
                self.target.hip = to(self.setpoint.hip);
                self.rate.hip = libm::fabs(v);
            }
            Joint::Knee => {
                self.target.knee = to(self.setpoint.knee);
                self.rate.knee = libm::fabs(v);
            }
        }
    }

    /// The setpoint now, rad.
    pub fn setpoint(&self) -> Joints {
        self.setpoint
    }

    /// Where the motion goes, rad.
    pub fn target(&self) -> Joints {
        self.target
    }

    /// The setpoint has reached the target (the leg follows within the loop's error).
    pub fn arrived(&self) -> bool {
        self.setpoint == self.target
    }

    /// One tick of `dt_s`: the setpoint moves toward the target at most at the rate (its speed
    /// changing by at most the acceleration per second, and slowing down to stop there), then
    /// the position loop's motor velocities (not yet limited: see [`crate::safety`]).
    pub fn step(&mut self, s: &Sensors, dt_s: f64) -> Command {
        let dt = if dt_s.is_finite() && dt_s > 0.0 {
            dt_s
        } else {
            0.0
        };
        let a = self.limits.accel_radps2;
        let lead = self.limits.max_lead_rad;
        let advance = |set: &mut f64, vel: &mut f64, target: f64, rate: f64, q: f64| {
            let e = target - *set;
            // the speed that can still stop at the target, bounded by the rate
            let reach = libm::sqrt(2.0 * a * libm::fabs(e)).min(rate);
            let mut want = if e >= 0.0 { reach } else { -reach };
            // too far ahead of the joint: wait for it
            if q.is_finite() && (*set - q) * want > lead * libm::fabs(want) {
                want = 0.0;
            }
            *vel += (want - *vel).clamp(-a * dt, a * dt);
            let next = *set + *vel * dt;
            // never past the target: there it stops
            if (target - next) * e <= 0.0 || libm::fabs(target - next) < 1e-12 {
                *set = target;
                *vel = 0.0;
            } else {
                *set = next;
            }
        };
        advance(
            &mut self.setpoint.hip,
            &mut self.velocity.hip,
            self.target.hip,
            self.rate.hip,
            s.joint_rad.hip,
        );
        advance(
            &mut self.setpoint.knee,
            &mut self.velocity.knee,
            self.target.knee,
            self.rate.knee,
            s.joint_rad.knee,
        );
        let l = self.limits;
        // the integral of the tracking error (at most about the lead limit while moving, so it
        // winds up little), bounded by the torque
        let integrate = |i: &mut f64, set: f64, q: f64| {
            if q.is_finite() {
                *i = (*i + l.ki_nm_per_rad_s * (set - q) * dt)
                    .clamp(-l.max_torque_nm, l.max_torque_nm);
            }
        };
        integrate(
            &mut self.integral_nm.hip,
            self.setpoint.hip,
            s.joint_rad.hip,
        );
        integrate(
            &mut self.integral_nm.knee,
            self.setpoint.knee,
            s.joint_rad.knee,
        );
        // the damping acts on the tracking error's rate (the setpoint's velocity fed forward),
        // so the leg follows a moving setpoint without the lag of −K_d·φ̇ alone
        let one = |g: &SeaGains, st: SeaState, set: f64, v_set: f64, ff: f64| {
            let t = (g.kp_nm_per_rad * (set - st.joint_rad)
                + g.kd_nms_per_rad * (v_set - st.joint_vel_radps)
                + ff)
                .clamp(-l.max_torque_nm, l.max_torque_nm);
            g.torque_to_motor_velocity(&st, t)
        };
        let (hs, ks) = crate::jump::sea_states(s);
        Command::new(
            one(
                &l.hip,
                hs,
                self.setpoint.hip,
                self.velocity.hip,
                self.load_nm.hip + self.integral_nm.hip,
            ),
            one(
                &l.knee,
                ks,
                self.setpoint.knee,
                self.velocity.knee,
                self.load_nm.knee + self.integral_nm.knee,
            ),
        )
    }
}

/// How far the leg is from a posture, and whether it is still there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseCheck {
    /// Largest |φ − φ_target| of a joint that counts as at the posture, rad.
    pub tolerance_rad: f64,
    /// Largest |φ̇| of a joint that counts as still, rad/s.
    pub still_radps: f64,
}

impl Default for PoseCheck {
    fn default() -> Self {
        Self {
            tolerance_rad: 0.05,
            still_radps: 0.2,
        }
    }
}

impl PoseCheck {
    /// The joints' error to `target` (target − measured), rad.
    pub fn error(s: &Sensors, target: Joints) -> Joints {
        Joints::new(target.hip - s.joint_rad.hip, target.knee - s.joint_rad.knee)
    }

    /// Both joints within the tolerance of `target` and slower than the still speed (false for
    /// non-finite readings).
    pub fn at(&self, s: &Sensors, target: Joints) -> bool {
        let e = Self::error(s, target);
        libm::fabs(e.hip) <= self.tolerance_rad
            && libm::fabs(e.knee) <= self.tolerance_rad
            && libm::fabs(s.joint_vel_radps.hip) <= self.still_radps
            && libm::fabs(s.joint_vel_radps.knee) <= self.still_radps
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(q: Joints) -> Sensors {
        Sensors {
            z_m: 0.4,
            joint_rad: q,
            motor_rad: Joints::new(q.hip + 0.05, q.knee - 0.1),
            ..Default::default()
        }
    }

    #[test]
    fn a_hold_keeps_the_load_and_commands_nothing_at_its_pose() {
        let s = at(Joints::new(0.7, -1.4));
        let mut m = PoseMotion::hold(&s, MotionLimits::default()).expect("finite");
        let cmd = m.step(&s, 1e-3);
        assert!(cmd.w_des_radps.hip.abs() < 1e-9, "{cmd:?}");
        assert!(cmd.w_des_radps.knee.abs() < 1e-9, "{cmd:?}");
        assert!(m.arrived());
        // pushed off its pose, the loop asks for less torque than the load, pushing back
        let mut moved = s;
        moved.joint_rad.hip += 0.1;
        let g = SeaGains::default();
        let keep_load =
            g.deflection_gain_per_s * (moved.joint_rad.hip + 0.05 - moved.motor_rad.hip);
        assert!(m.step(&moved, 1e-3).w_des_radps.hip < keep_load - 1.0);
    }

    /// A joint that follows the setpoint exactly.
    fn following(m: &PoseMotion, s: &Sensors) -> Sensors {
        let mut n = *s;
        n.joint_rad = m.setpoint();
        n
    }

    #[test]
    fn the_setpoint_moves_at_most_the_rate_per_tick() {
        let mut s = at(Joints::new(0.0, -1.0));
        let mut m = PoseMotion::hold(&s, MotionLimits::default()).expect("finite");
        m.go_to(Joints::new(0.5, -2.0));
        let mut last = m.setpoint();
        let mut ticks = 0;
        while !m.arrived() {
            m.step(&s, 1e-3);
            let now = m.setpoint();
            assert!((now.hip - last.hip).abs() <= 1e-3 + 1e-12);
            assert!((now.knee - last.knee).abs() <= 1e-3 + 1e-12);
            last = now;
            s = following(&m, &s);
            ticks += 1;
            assert!(ticks < 2000, "never arrived");
        }
        // the knee's 1 rad at 1 rad/s, a quarter second more to speed up and slow down at
        // 4 rad/s²
        assert!((1200..=1260).contains(&ticks), "{ticks}");
        assert_eq!(m.setpoint(), Joints::new(0.5, -2.0));
    }

    #[test]
    fn a_jog_moves_one_joint_within_its_range() {
        let mut s = at(Joints::new(0.0, -1.0));
        let mut m = PoseMotion::hold(&s, MotionLimits::default()).expect("finite");
        m.jog(Joint::Knee, 5.0, 2.0, (-2.7, -0.05));
        // the speed bounded to 1 rad/s, the target to the range
        assert_eq!(m.target(), Joints::new(0.0, -0.05));
        for _ in 0..350 {
            m.step(&s, 1e-3);
            s = following(&m, &s);
        }
        // 1 rad/s after 0.25 s of acceleration: 0.125 rad then, 0.1 rad in the next 0.1 s
        assert!(
            (m.setpoint().knee - (-1.0 + 0.225)).abs() < 2e-3,
            "{:?}",
            m.setpoint()
        );
        assert_eq!(m.setpoint().hip, 0.0);
    }

    #[test]
    fn a_blocked_joint_is_waited_for_and_asked_for_no_more_than_the_torque_bound() {
        let s = at(Joints::new(0.0, -1.0));
        let limits = MotionLimits::default();
        let mut m = PoseMotion::hold(&s, limits).expect("finite");
        m.go_to(Joints::new(2.0, -1.0));
        let mut cmd = Command::SAFE;
        for _ in 0..3000 {
            cmd = m.step(&s, 1e-3);
        }
        // the leg never moved: the setpoint waits past the lead limit by what it takes to brake
        // from the speed it had (here as much again)
        let lead = m.setpoint().hip;
        assert!(
            lead > limits.max_lead_rad && lead < 2.0 * limits.max_lead_rad + 1e-3,
            "{:?}",
            m.setpoint()
        );
        assert!(!m.arrived());
        // the integral took the torque up to its bound, and no further
        let g = limits.hip;
        let bound = g.deflection_gain_per_s
            * (s.joint_rad.hip + limits.max_torque_nm / g.spring_nm_per_rad - s.motor_rad.hip);
        assert!(
            (cmd.w_des_radps.hip - bound).abs() < 1e-9,
            "{cmd:?} vs {bound}"
        );
    }

    #[test]
    fn the_pose_check_wants_the_posture_and_stillness() {
        let c = PoseCheck::default();
        let q = Joints::new(0.7, -1.4);
        let mut s = at(q);
        assert!(c.at(&s, q));
        s.joint_rad.knee += 0.06;
        assert!(!c.at(&s, q));
        s.joint_rad.knee -= 0.06;
        s.joint_vel_radps.hip = 0.3;
        assert!(!c.at(&s, q));
        s.joint_vel_radps.hip = f64::NAN;
        assert!(!c.at(&s, q));
        assert!(PoseMotion::hold(&s, MotionLimits::default()).is_some());
        s.joint_rad.hip = f64::NAN;
        assert!(PoseMotion::hold(&s, MotionLimits::default()).is_none());
    }
}
