//! The locomotion time η of the stance phase (paper, eq. 12):
//!
//! η = ż / √(ż² + 2g(z − z_td) + (2/m)·E_spring),
//!
//! the signed square root of the share of kinetic energy in the stance's total energy. E_spring
//! is the energy stored in the virtual spring since touchdown, −∫F_z dz (positive while the
//! spring is compressed; the paper writes the integral with the opposite sign convention for
//! dz). η is −1 at touchdown, 0 at the bottom and about +1 at lift-off.
//!
//! With the payload-compensation force F_c of the hopping experiments the base's weight is
//! m·g − F_c, so `gravity_mps2` here is the effective g − F_c/m (see [`LocomotionTime::new`]).
//! The square root is guarded (its argument can dip below ż² when the controller injects
//! energy) and η is clamped to [−1, 1].

/// Tracks η over one stance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocomotionTime {
    mass_kg: f64,
    gravity_mps2: f64,
    z_td_m: f64,
    z_prev_m: f64,
    force_prev_n: f64,
    spring_energy_j: f64,
    eta: f64,
}

impl LocomotionTime {
    /// η for a body of `mass_kg` under the effective gravity `gravity_mps2`.
    pub fn new(mass_kg: f64, gravity_mps2: f64) -> Self {
        Self {
            mass_kg,
            gravity_mps2,
            z_td_m: 0.0,
            z_prev_m: 0.0,
            force_prev_n: 0.0,
            spring_energy_j: 0.0,
            eta: -1.0,
        }
    }

    /// Starts a stance at touchdown height `z_m`.
    pub fn touchdown(&mut self, z_m: f64) {
        self.z_td_m = z_m;
        self.z_prev_m = z_m;
        self.force_prev_n = 0.0;
        self.spring_energy_j = 0.0;
        self.eta = -1.0;
    }

    /// Energy stored in the virtual spring since touchdown, J.
    pub fn spring_energy_j(&self) -> f64 {
        self.spring_energy_j
    }

    /// The current η.
    pub fn eta(&self) -> f64 {
        self.eta
    }

    /// Advances with this tick's base height and vertical velocity, and the vertical virtual
    /// force applied over the last tick (trapezoidal integration of −∫F dz); returns η.
    pub fn update(&mut self, z_m: f64, dz_mps: f64, force_z_n: f64) -> f64 {
        if !(z_m.is_finite() && dz_mps.is_finite() && force_z_n.is_finite()) {
            return self.eta;
        }
        let energy =
            self.spring_energy_j - 0.5 * (force_z_n + self.force_prev_n) * (z_m - self.z_prev_m);
        let eta = Self::eta_of(
            dz_mps,
            self.gravity_mps2 * (z_m - self.z_td_m) + energy / self.mass_kg,
        );
        if !(energy.is_finite() && eta.is_finite()) {
            // absurd (finite but huge) input: keep the last finite state
            return self.eta;
        }
        self.spring_energy_j = energy;
        self.z_prev_m = z_m;
        self.force_prev_n = force_z_n;
        self.eta = eta;
        self.eta
    }

    /// η = ż / √(ż² + 2·e) for the specific potential energy e (J/kg), guarded and clamped.
    pub fn eta_of(dz_mps: f64, potential_per_kg: f64) -> f64 {
        let den2 = dz_mps * dz_mps + 2.0 * potential_per_kg;
        if den2 <= dz_mps * dz_mps || den2 <= 1e-12 {
            // no (or negative) potential share: all of the energy is kinetic
            return if dz_mps > 0.0 {
                1.0
            } else if dz_mps < 0.0 {
                -1.0
            } else {
                0.0
            };
        }
        let eta = dz_mps / libm::sqrt(den2);
        if eta.is_finite() {
            eta.clamp(-1.0, 1.0)
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An ideal spring-mass stance: η is −1 at touchdown, 0 at the bottom, +1 at lift-off, and
    /// increasing in between.
    #[test]
    fn spring_mass_stance_runs_from_minus_one_to_one() {
        let (m, g, c, l0) = (6.5, 9.81, 2000.0, 0.40);
        let mut eta = LocomotionTime::new(m, g);
        let (mut z, mut dz, dt) = (0.35, -1.3, 1e-4);
        eta.touchdown(z);
        let mut prev = -1.0;
        let mut min_abs = 1.0f64;
        let mut first = true;
        while z <= 0.35 || dz < 0.0 {
            let f = c * (l0 - z);
            dz += (f / m - g) * dt;
            z += dz * dt;
            let e = eta.update(z, dz, f);
            if first {
                assert!(e < -0.99);
                first = false;
            }
            assert!(e >= prev - 1e-9, "η decreased: {prev} → {e}");
            prev = e;
            min_abs = min_abs.min(e.abs());
        }
        assert!(prev > 0.99);
        assert!(min_abs < 0.01);
    }

    #[test]
    fn guarded_root() {
        assert_eq!(LocomotionTime::eta_of(1.0, -1.0), 1.0);
        assert_eq!(LocomotionTime::eta_of(0.0, 0.0), 0.0);
        assert!(LocomotionTime::eta_of(f64::MAX, 1.0).is_finite());
    }
}
