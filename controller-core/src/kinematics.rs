//! Planar leg kinematics (paper, Fig. 2; conventions in `design/model.md`).
//!
//! The base position is the hip joint. φ_hip is the thigh's angle from straight down, positive
//! towards +x; φ_knee is the shank's angle relative to the thigh, same sense. The knee bends
//! forwards (towards +x) for φ_knee < 0, which is the only branch the inverse kinematics returns.
//!
//! *Leg length* is the distance from the hip to the foot centre plus the foot radius: with the
//! leg vertical and the foot on the ground it equals the hip height `z_hip − z_foot` of eq. 11.
//! *Leg angle* γ is the angle of the hip→foot line from straight down, positive towards +x.

use crate::types::Joints;
use nalgebra::{Matrix2, Vector2};

/// Segment lengths of the leg.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegGeometry {
    /// Thigh length, hip to knee, m.
    pub l1_m: f64,
    /// Shank length, knee to foot centre, m.
    pub l2_m: f64,
    /// Foot radius, m (the contact point is this far below the foot centre).
    pub r_foot_m: f64,
}

impl Default for LegGeometry {
    /// The default model ("scarleth-estimate"): 0.25 m segments, 0.02 m foot.
    fn default() -> Self {
        Self {
            l1_m: 0.25,
            l2_m: 0.25,
            r_foot_m: 0.02,
        }
    }
}

/// Why an inverse-kinematics request cannot be met.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IkError {
    /// The leg length is outside [|l1 − l2|, l1 + l2] + r_foot, or not finite.
    Unreachable,
}

impl LegGeometry {
    /// Knee position relative to the hip, m.
    pub fn knee(&self, q: Joints) -> Vector2<f64> {
        Vector2::new(self.l1_m * libm::sin(q.hip), -self.l1_m * libm::cos(q.hip))
    }

    /// Foot centre relative to the hip, m.
    pub fn foot_centre(&self, q: Joints) -> Vector2<f64> {
        let a = q.hip + q.knee;
        self.knee(q) + Vector2::new(self.l2_m * libm::sin(a), -self.l2_m * libm::cos(a))
    }

    /// Foot contact point (the lowest point of the foot) relative to the hip, m.
    pub fn foot_contact(&self, q: Joints) -> Vector2<f64> {
        self.foot_centre(q) - Vector2::new(0.0, self.r_foot_m)
    }

    /// Foot Jacobian ∂(foot centre)/∂(φ_hip, φ_knee): columns hip, knee; rows x, z.
    pub fn foot_jacobian(&self, q: Joints) -> Matrix2<f64> {
        let (s1, c1) = (libm::sin(q.hip), libm::cos(q.hip));
        let a = q.hip + q.knee;
        let (s12, c12) = (libm::sin(a), libm::cos(a));
        Matrix2::new(
            self.l1_m * c1 + self.l2_m * c12,
            self.l2_m * c12,
            self.l1_m * s1 + self.l2_m * s12,
            self.l2_m * s12,
        )
    }

    /// Foot centre velocity relative to the hip, m/s.
    pub fn foot_velocity(&self, q: Joints, dq: Joints) -> Vector2<f64> {
        self.foot_jacobian(q) * Vector2::new(dq.hip, dq.knee)
    }

    /// Leg length (hip to foot centre, plus the foot radius), m.
    pub fn leg_length(&self, q: Joints) -> f64 {
        self.foot_centre(q).norm() + self.r_foot_m
    }

    /// Leg angle γ of the hip→foot line from straight down, positive towards +x, rad.
    pub fn leg_angle(&self, q: Joints) -> f64 {
        let f = self.foot_centre(q);
        libm::atan2(f.x, -f.y)
    }

    /// Shortest and longest reachable leg lengths, m.
    pub fn length_range(&self) -> (f64, f64) {
        let d = self.l1_m - self.l2_m;
        (
            libm::fabs(d) + self.r_foot_m,
            self.l1_m + self.l2_m + self.r_foot_m,
        )
    }

    /// Joint angles for a leg length and leg angle, knee forward (φ_knee ≤ 0).
    pub fn inverse(&self, leg_length_m: f64, leg_angle_rad: f64) -> Result<Joints, IkError> {
        if !leg_length_m.is_finite() || !leg_angle_rad.is_finite() {
            return Err(IkError::Unreachable);
        }
        let (lo, hi) = self.length_range();
        if leg_length_m < lo || leg_length_m > hi {
            return Err(IkError::Unreachable);
        }
        let d = leg_length_m - self.r_foot_m;
        let (l1, l2) = (self.l1_m, self.l2_m);
        let cos_knee = ((d * d - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)).clamp(-1.0, 1.0);
        let knee = -libm::acos(cos_knee);
        let offset = libm::atan2(l2 * libm::sin(knee), l1 + l2 * libm::cos(knee));
        Ok(Joints::new(leg_angle_rad - offset, knee))
    }

    /// Joint torques that make the ground push on the foot with `force` (x, z), N, and so the
    /// leg push on the hip with the same force: τ = −Jᵀ·F (static Jacobian-transpose mapping,
    /// paper section V-1, link masses neglected).
    pub fn torques_for_foot_force(&self, q: Joints, force_n: Vector2<f64>) -> Joints {
        let t = -(self.foot_jacobian(q).transpose() * force_n);
        Joints::new(t.x, t.y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const G: LegGeometry = LegGeometry {
        l1_m: 0.25,
        l2_m: 0.25,
        r_foot_m: 0.02,
    };

    #[test]
    fn crouch_puts_the_foot_under_the_hip() {
        let a = 0.7;
        let q = Joints::new(a, -2.0 * a);
        let f = G.foot_centre(q);
        assert!(f.x.abs() < 1e-12);
        assert!((f.y + 0.5 * libm::cos(a)).abs() < 1e-12);
        assert!(G.leg_angle(q).abs() < 1e-12);
    }

    #[test]
    fn inverse_inverts_forward() {
        for &(l, g) in &[(0.3, 0.0), (0.45, 0.2), (0.2, -0.3), (0.519, 0.1)] {
            let q = G.inverse(l, g).expect("reachable");
            assert!(q.knee <= 0.0);
            assert!((G.leg_length(q) - l).abs() < 1e-9, "length {l}");
            assert!((G.leg_angle(q) - g).abs() < 1e-9, "angle {g}");
        }
        assert_eq!(G.inverse(0.6, 0.0), Err(IkError::Unreachable));
        assert_eq!(G.inverse(f64::NAN, 0.0), Err(IkError::Unreachable));
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let q = Joints::new(0.4, -1.1);
        let j = G.foot_jacobian(q);
        let h = 1e-7;
        let dh = (G.foot_centre(Joints::new(q.hip + h, q.knee)) - G.foot_centre(q)) / h;
        let dk = (G.foot_centre(Joints::new(q.hip, q.knee + h)) - G.foot_centre(q)) / h;
        assert!((j.column(0) - dh).norm() < 1e-6);
        assert!((j.column(1) - dk).norm() < 1e-6);
    }

    #[test]
    fn vertical_force_under_the_hip_loads_only_the_knee() {
        let q = G.inverse(0.35, 0.0).expect("reachable");
        let t = G.torques_for_foot_force(q, Vector2::new(0.0, 100.0));
        assert!(t.hip.abs() < 1e-9);
        // the ground pushes the foot up: the knee must resist flexion (torque towards extension)
        assert!(t.knee > 0.0);
    }
}
