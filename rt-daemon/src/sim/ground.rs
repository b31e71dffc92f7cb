//! Ground contact (`design/model.md`): Hunt–Crossley normal force
//! F_n = max(0, k·δ^1.5·(1 + b·δ̇)) on the penetration δ of the foot's contact point, and a
//! stick–slip tangential force: an anchor spring-damper limited to μ·F_n. When the limit is
//! exceeded the anchor is dragged along (the foot slips), which is what limits the paper's long
//! jumps.

use super::model::Ground;

/// The ground's state: how far the stuck contact point has been dragged from where it stuck.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct GroundContact {
    /// Tangential stretch of the stick spring, m: the integral of the contact point's material
    /// velocity since touchdown (or since the last slip reset it). Integrating the material
    /// velocity, not differencing the foot centre's position, lets the foot roll freely and
    /// keeps the stick spring conservative.
    stretch_m: f64,
    /// Last normal force, N.
    pub normal_n: f64,
    /// Last tangential force, N.
    pub tangential_n: f64,
    /// The last substep slipped.
    pub slipping: bool,
}

impl GroundContact {
    /// Forces (tangential, normal) on the contact point at height `z` (ground at 0) whose
    /// material point moves with (`vx`, `vz`), over a substep of `dt`.
    pub fn forces(&mut self, g: &Ground, z: f64, vx: f64, vz: f64, dt: f64) -> (f64, f64) {
        let depth = -z;
        if depth <= 0.0 {
            *self = Self::default();
            return (0.0, 0.0);
        }
        let depth_rate = -vz;
        let normal =
            (g.stiffness * depth * depth.sqrt() * (1.0 + g.damping_s_per_m * depth_rate)).max(0.0);
        self.stretch_m += vx * dt;
        let mut tangential =
            -g.tangential_stiffness_n_per_m * self.stretch_m - g.tangential_damping_ns_per_m * vx;
        let limit = g.friction * normal;
        self.slipping = tangential.abs() > limit;
        if self.slipping {
            tangential = limit.copysign(tangential);
            // the anchor slides along: the spring alone now carries the friction limit
            if g.tangential_stiffness_n_per_m > 0.0 {
                self.stretch_m = -tangential / g.tangential_stiffness_n_per_m;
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
        let dt = 1e-3;
        let mut c = GroundContact::default();
        // touchdown, 1 mm deep, at rest
        let (ft, fn_) = c.forces(&g, -1e-3, 0.0, 0.0, dt);
        assert_eq!(ft, 0.0);
        assert!(fn_ > 0.0);
        // dragged 0.5 mm (0.5 m/s for 1 ms): the stick spring holds, below the limit
        let (ft, fn_) = c.forces(&g, -1e-3, 0.5, 0.0, dt);
        assert!(!c.slipping);
        let expected = -g.tangential_stiffness_n_per_m * 5e-4 - g.tangential_damping_ns_per_m * 0.5;
        assert!((ft - expected).abs() < 1e-9, "{ft} vs {expected}");
        assert!(ft.abs() < g.friction * fn_);
        // dragged 5 cm more: far beyond μ·F_n, so it slips and the force is capped
        let (ft, fn_) = c.forces(&g, -1e-3, 50.0, 0.0, dt);
        assert!(c.slipping);
        assert!((ft.abs() - g.friction * fn_).abs() < 1e-9 && ft < 0.0);
        // at rest again the anchor has slid along: the spring holds at the limit, it does not
        // spring back with the whole 5 cm
        let (ft, fn_) = c.forces(&g, -1e-3, 0.0, 0.0, dt);
        assert!(!c.slipping, "at rest right after a slip it sticks again");
        assert!((ft.abs() - g.friction * fn_).abs() < 1e-6, "{ft}");
        // moving back a little relaxes it below the limit
        let (ft, fn_) = c.forces(&g, -1e-3, -0.5, 0.0, dt);
        assert!(!c.slipping && ft.abs() < g.friction * fn_);
        // lift-off forgets the stretch
        assert_eq!(c.forces(&g, 1e-3, 0.0, 0.0, dt), (0.0, 0.0));
        let (ft, _) = c.forces(&g, -1e-3, 0.0, 0.0, dt);
        assert_eq!(ft, 0.0);
    }
}
