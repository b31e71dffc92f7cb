//! Ground contact (`design/model.md`): Hunt–Crossley normal force
//! F_n = max(0, k·δ^1.5·(1 + b·δ̇)) on the penetration δ of the foot's contact point, and a
//! stick–slip tangential force: an anchor spring-damper limited to μ·F_n. When the limit is
//! exceeded the anchor is dragged along (the foot slips), which is what limits the paper's long
//! jumps.

use super::model::Ground;

/// The ground's state: where the foot is anchored while it sticks.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct GroundContact {
    anchor_x_m: Option<f64>,
    /// Last normal force, N.
    pub normal_n: f64,
    /// Last tangential force, N.
    pub tangential_n: f64,
    /// The last substep slipped.
    pub slipping: bool,
}

impl GroundContact {
    /// Forces (tangential, normal) on the contact point at height `z` (ground at 0) and
    /// horizontal position `x`, moving with material velocity (`vx`, `vz`).
    pub fn forces(&mut self, g: &Ground, x: f64, z: f64, vx: f64, vz: f64) -> (f64, f64) {
        let depth = -z;
        if depth <= 0.0 {
            *self = Self::default();
            return (0.0, 0.0);
        }
        let anchor = *self.anchor_x_m.get_or_insert(x);
        let depth_rate = -vz;
        let normal =
            (g.stiffness * depth * depth.sqrt() * (1.0 + g.damping_s_per_m * depth_rate)).max(0.0);
        let mut tangential =
            -g.tangential_stiffness_n_per_m * (x - anchor) - g.tangential_damping_ns_per_m * vx;
        let limit = g.friction * normal;
        self.slipping = tangential.abs() > limit;
        if self.slipping {
            tangential = limit.copysign(tangential);
            if g.tangential_stiffness_n_per_m > 0.0 {
                self.anchor_x_m = Some(x + tangential / g.tangential_stiffness_n_per_m);
            }
        }
        self.normal_n = normal;
        self.tangential_n = tangential;
        (tangential, normal)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::model::Model;

    #[test]
    fn sticks_below_traction_and_slips_beyond() {
        let g = Model::default_model().ground;
        let mut c = GroundContact::default();
        // touchdown at x = 0, 1 mm deep
        let (ft, fn_) = c.forces(&g, 0.0, -1e-3, 0.0, 0.0);
        assert_eq!(ft, 0.0);
        assert!(fn_ > 0.0);
        // 0.5 mm sideways: the anchor spring holds
        let (ft, fn_) = c.forces(&g, 5e-4, -1e-3, 0.0, 0.0);
        assert!(!c.slipping);
        assert!(
            (ft + g.tangential_stiffness_n_per_m * 5e-4).abs() < 1e-9,
            "{ft}"
        );
        assert!(ft.abs() < g.friction * fn_);
        // 5 cm sideways: far beyond μ·F_n, so it slips and the force is capped
        let (ft, fn_) = c.forces(&g, 0.05, -1e-3, 0.0, 0.0);
        assert!(c.slipping);
        assert!((ft.abs() - g.friction * fn_).abs() < 1e-9 && ft < 0.0);
        // the anchor was dragged: back at 5 cm, it is a small spring again, not a huge one
        let (ft, _) = c.forces(&g, 0.05, -1e-3, 0.0, 0.0);
        assert!(ft.abs() <= g.friction * fn_ + 1e-9);
        // lift-off forgets the anchor
        assert_eq!(c.forces(&g, 0.05, 1e-3, 0.0, 0.0), (0.0, 0.0));
    }
}
