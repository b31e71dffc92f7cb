//! Contact detection from the knee spring deflection (paper, section II): the foot is on the
//! ground while |φ_mot,knee − φ_knee| is above a threshold. Hysteresis keeps a deflection near
//! the threshold from chattering, and a short debounce ignores single-tick spikes, such as the
//! shank's swing in flight.

/// Contact detector settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactConfig {
    /// Deflection above which the foot is taken to be on the ground, rad. Default 0.04 rad
    /// (2.8 Nm on a 70 Nm/rad spring; standing loads the knee with ≈ 0.15 rad).
    pub on_rad: f64,
    /// Deflection below which the foot is taken to be in the air, rad. Default 0.02 rad.
    pub off_rad: f64,
    /// Consecutive ticks a change must persist before it is reported. Default 2.
    pub debounce_ticks: u8,
    /// A touchdown is only accepted while the foot, by the wire sensors and the leg's
    /// kinematics, is at most this high above the ground, m. Default 0.03 m. This plausibility
    /// gate keeps the swing of the shank in flight (which deflects the knee spring too) from
    /// reading as a touchdown; the deflection stays the contact signal, as on the robot.
    pub max_touchdown_height_m: f64,
    /// A jump's lift-off is only taken when the foot, by the same measure, is at least this
    /// high, m. Default 0.005 m. Without it a thrust that unloads the knee while the hip still
    /// pushes reads as a lift-off with the foot on the ground, and the jump height of eq. 6
    /// (measured from the lift-off height) is overstated: PI² finds and exploits that.
    pub min_lift_off_height_m: f64,
}

impl Default for ContactConfig {
    fn default() -> Self {
        Self {
            on_rad: 0.04,
            off_rad: 0.02,
            debounce_ticks: 2,
            max_touchdown_height_m: 0.03,
            min_lift_off_height_m: 0.005,
        }
    }
}

/// A change of the contact state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ContactEvent {
    /// The foot has just landed.
    Touchdown,
    /// The foot has just left the ground.
    LiftOff,
}

/// Debounced hysteresis detector.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactDetector {
    config: ContactConfig,
    in_contact: bool,
    pending: u8,
}

impl ContactDetector {
    /// A detector in the given initial state.
    pub fn new(config: ContactConfig, in_contact: bool) -> Self {
        Self {
            config,
            in_contact,
            pending: 0,
        }
    }

    /// The debounced contact state.
    pub fn in_contact(&self) -> bool {
        self.in_contact
    }

    /// Force the state (after a reset of the robot), clearing any pending change.
    pub fn reset(&mut self, in_contact: bool) {
        self.in_contact = in_contact;
        self.pending = 0;
    }

    /// Feed one tick's knee deflection φ_mot − φ_joint, rad, and the foot's height above the
    /// ground, m; returns the event, if any. Non-finite input changes nothing.
    pub fn update(&mut self, knee_deflection_rad: f64, foot_height_m: f64) -> Option<ContactEvent> {
        let d = libm::fabs(knee_deflection_rad);
        if !d.is_finite() || !foot_height_m.is_finite() {
            return None;
        }
        let wants_change = if self.in_contact {
            d < self.config.off_rad
        } else {
            d > self.config.on_rad && foot_height_m <= self.config.max_touchdown_height_m
        };
        if !wants_change {
            self.pending = 0;
            return None;
        }
        self.pending = self.pending.saturating_add(1);
        if self.pending < self.config.debounce_ticks.max(1) {
            return None;
        }
        self.pending = 0;
        self.in_contact = !self.in_contact;
        Some(if self.in_contact {
            ContactEvent::Touchdown
        } else {
            ContactEvent::LiftOff
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn debounced_hysteresis() {
        let mut c = ContactDetector::new(ContactConfig::default(), false);
        assert_eq!(c.update(0.1, 0.0), None); // one tick is a spike
        assert_eq!(c.update(0.0, 0.0), None);
        assert_eq!(c.update(0.1, 0.0), None);
        assert_eq!(c.update(0.1, 0.0), Some(ContactEvent::Touchdown));
        assert_eq!(c.update(0.03, 0.0), None); // inside the hysteresis band
        assert_eq!(c.update(0.03, 0.0), None);
        assert_eq!(c.update(-0.01, 0.0), None);
        assert_eq!(c.update(0.01, 0.0), Some(ContactEvent::LiftOff));
        assert_eq!(c.update(f64::NAN, 0.0), None);
        assert!(!c.in_contact());
        // a deflected knee high in the air is the swing, not a touchdown
        assert_eq!(c.update(0.2, 0.2), None);
        assert_eq!(c.update(0.2, 0.2), None);
        assert!(!c.in_contact());
    }
}
