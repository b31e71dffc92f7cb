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
    /// another load: standing up from a squat) is taken up over about K_p/K_i seconds. It
    /// integrates only while the torque is below its bound, and is itself bounded by
    /// `max_hold_load_nm`. Default 60 Nm/(rad·s).
    pub ki_nm_per_rad_s: f64,
    /// Largest joint torque the position loop asks for, Nm (a blocked joint sits there rather
    /// than winding its spring up to the over-torque fault). Default 20 Nm (the drive's).
    pub max_torque_nm: f64,
    /// Largest motor velocity a slow motion commands, rad/s (joint side): a hold taken over
    /// from a moving leg brakes it at this, not at the drive's limit. Default 3 rad/s.
    pub max_motor_radps: f64,
    /// A leg whose joints are both slower than this is at rest, rad/s: only then is the load
    /// its springs carry taken as the hold's feed-forward (a moving or landing leg's is not a
    /// static load). Default 0.2 rad/s.
    pub rest_radps: f64,
    /// Largest load taken as the hold's feed-forward, Nm: a spring wound up against a block
    /// is not a load to keep pushing with. Default 16 Nm (the simulated leg standing carries
    /// 10–14 Nm on its knee at base heights of 0.4–0.25 m).
    pub max_hold_load_nm: f64,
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
            max_motor_radps: 3.0,
            rest_radps: 0.2,
            max_hold_load_nm: 16.0,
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
    at_rest: bool,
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
            && limits.max_torque_nm > 0.0
            && limits.max_motor_radps.is_finite()
            && limits.max_motor_radps > 0.0
            && limits.rest_radps.is_finite()
            && limits.max_hold_load_nm.is_finite();
        if !ok {
            return None;
        }
        let d = s.deflection_rad();
        let at_rest = libm::fabs(s.joint_vel_radps.hip) <= limits.rest_radps
            && libm::fabs(s.joint_vel_radps.knee) <= limits.rest_radps;
        // the load of a leg at rest, if it is one a static pose can carry; none otherwise (the
        // integral takes up what is missing)
        let load = |c: f64, d: f64| {
            let t = c * d;
            if at_rest && libm::fabs(t) <= limits.max_hold_load_nm {
                t
            } else {
                0.0
            }
        };
        Some(Self {
            limits,
            setpoint: s.joint_rad,
            target: s.joint_rad,
            rate: Joints::new(limits.rate_radps, limits.rate_radps),
            velocity: Joints::default(),
            integral_nm: Joints::default(),
            load_nm: Joints::new(
                load(limits.hip.spring_nm_per_rad, d.hip),
                load(limits.knee.spring_nm_per_rad, d.knee),
            ),
            at_rest,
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

    /// Whether the leg was at rest when this motion took it (its load fed forward); a hold
    /// taken from a moving leg is taken again once it is at rest.
    pub fn taken_at_rest(&self) -> bool {
        self.at_rest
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
        let advance = |set: &mut f64, vel: &mut f64, target: f64, rate: f64, q: f64, dq: f64| {
            let e = target - *set;
            // the speed that can still stop at the target, bounded by the rate
            let reach = libm::sqrt(2.0 * a * libm::fabs(e)).min(rate);
            let mut want = if e >= 0.0 { reach } else { -reach };
            // too far ahead of the joint, counting what it gains on a slower joint while it
            // brakes: wait for it
            if want != 0.0 && q.is_finite() && dq.is_finite() {
                let dir = if want > 0.0 { 1.0 } else { -1.0 };
                let ahead = (*set - q) * dir;
                let gaining = ((*vel - dq) * dir).max(0.0);
                let while_braking = gaining * libm::fabs(*vel) / (2.0 * a);
                if ahead + while_braking > lead {
                    want = 0.0;
                }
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
            s.joint_vel_radps.hip,
        );
        advance(
            &mut self.setpoint.knee,
            &mut self.velocity.knee,
            self.target.knee,
            self.rate.knee,
            s.joint_rad.knee,
            s.joint_vel_radps.knee,
        );
        let l = self.limits;
        // the damping acts on the tracking error's rate (the setpoint's velocity fed forward),
        // so the leg follows a moving setpoint without the lag of −K_d·φ̇ alone; the integral
        // of the tracking error only while the torque is not at its bound (no wind-up against
        // a block or a hand), itself bounded by the largest hold load
        let one = |g: &SeaGains, st: SeaState, set: f64, v_set: f64, load: f64, i: &mut f64| {
            let pd = g.kp_nm_per_rad * (set - st.joint_rad)
                + g.kd_nms_per_rad * (v_set - st.joint_vel_radps)
                + load;
            if libm::fabs(pd + *i) < l.max_torque_nm && st.joint_rad.is_finite() {
                *i = (*i + l.ki_nm_per_rad_s * (set - st.joint_rad) * dt)
                    .clamp(-l.max_hold_load_nm, l.max_hold_load_nm);
            }
            let t = (pd + *i).clamp(-l.max_torque_nm, l.max_torque_nm);
            g.torque_to_motor_velocity(&st, t)
                .clamp(-l.max_motor_radps, l.max_motor_radps)
        };
        let (hs, ks) = crate::jump::sea_states(s);
        let (sp, v, load) = (self.setpoint, self.velocity, self.load_nm);
        Command::new(
            one(
                &l.hip,
                hs,
                sp.hip,
                v.hip,
                load.hip,
                &mut self.integral_nm.hip,
            ),
            one(
                &l.knee,
                ks,
                sp.knee,
                v.knee,
                load.knee,
                &mut self.integral_nm.knee,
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
        n.joint_vel_radps = Joints::new(
            (m.setpoint().hip - s.joint_rad.hip) / 1e-3,
            (m.setpoint().knee - s.joint_rad.knee) / 1e-3,
        );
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
        // the leg never moved: the setpoint waits at the lead limit (it braked in time)
        let lead = m.setpoint().hip;
        assert!(
            lead > 0.5 * limits.max_lead_rad && lead <= limits.max_lead_rad + 1e-3,
            "{:?}",
            m.setpoint()
        );
        assert!(!m.arrived());
        // the torque asked for stays within its bound, the motor within its slow-motion speed
        let g = limits.hip;
        let bound = g.deflection_gain_per_s
            * (s.joint_rad.hip + limits.max_torque_nm / g.spring_nm_per_rad - s.motor_rad.hip);
        let w = cmd.w_des_radps.hip;
        assert!(
            w > 0.0 && w <= bound.min(limits.max_motor_radps) + 1e-9,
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
