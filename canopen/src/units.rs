//! Every conversion between the controller's SI units and the numbers on the bus, in one
//! place, so that the master and the emulator cannot disagree on them.
//!
//! The controller works as `design/model.md` does: angles in rad, the motor angle and motor
//! velocity *on the joint side of the gear*, base positions in m. On the bus:
//!
//! - position actual 0x6064: motor encoder counts on the motor shaft, so
//!   `counts = φ_mot · gear_ratio · motor_counts_per_rev / 2π`;
//! - additional position actual 0x60E4:01: the joint-side encoder of the SEA, after the gear,
//!   so `counts = φ_joint · joint_counts_per_rev / 2π`;
//! - target velocity 0x60FF and velocity actual 0x606C: the motor shaft's velocity in the
//!   drive's velocity unit, [`VelocityUnit::CountsPerSecond`] (the CiA 402 default
//!   "increments per second" with a unit factor group, and one conversion fewer to get
//!   wrong) or [`VelocityUnit::Rpm`] (the usual unit of drives that scale velocities
//!   themselves); `units = ω_mot · gear_ratio / 2π · (motor_counts_per_rev or 60)`;
//! - CiA 406 position values: counts of the wire sensor, `counts = x · base_counts_per_m`.
//!
//! Directions (which way is positive) are set in the drive (polarity 0x607E), zero points
//! are calibration: neither is a unit conversion. Values towards the bus are rounded to the
//! nearest count and refused if they do not fit an `i32`; values from the bus always convert.

use core::f64::consts::TAU;
use core::fmt;

/// The unit of the drives' velocity objects (0x60FF, 0x606C).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum VelocityUnit {
    /// Motor encoder counts per second.
    CountsPerSecond,
    /// Motor shaft revolutions per minute.
    Rpm,
}

/// The conversion parameters as configured (see [`Conversions::new`] for the checks).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConversionParams {
    /// Motor encoder counts per motor shaft revolution (after quadrature), e.g. 4096.
    pub motor_counts_per_rev: f64,
    /// Motor revolutions per joint revolution, e.g. 100.
    pub gear_ratio: f64,
    /// Joint-side (SEA output) encoder counts per joint revolution, e.g. 16384.
    pub joint_counts_per_rev: f64,
    /// The drives' velocity unit.
    pub velocity_unit: VelocityUnit,
    /// Wire-sensor counts per metre of base travel, e.g. 100 000 (10 µm steps).
    pub base_counts_per_m: f64,
}

impl ConversionParams {
    /// Illustrative parameters for tests and the emulator until the robot's are configured:
    /// a 1024-line quadrature motor encoder, the gear ratio 100 of `design/model.md`, a
    /// 14-bit joint encoder, velocities in counts/s, a 10 µm wire sensor.
    pub const EXAMPLE: ConversionParams = ConversionParams {
        motor_counts_per_rev: 4096.0,
        gear_ratio: 100.0,
        joint_counts_per_rev: 16384.0,
        velocity_unit: VelocityUnit::CountsPerSecond,
        base_counts_per_m: 100_000.0,
    };
}

/// Why conversion parameters are refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ConversionsError {
    /// The field that is not finite and positive.
    pub field: &'static str,
}

impl fmt::Display for ConversionsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "`{}` must be finite and positive", self.field)
    }
}

impl core::error::Error for ConversionsError {}

/// Why a value cannot go onto the bus.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum UnitsError {
    /// NaN or infinite.
    NotFinite {
        /// What was converted.
        quantity: &'static str,
    },
    /// The value in bus units does not fit an `i32`.
    OutOfRange {
        /// What was converted.
        quantity: &'static str,
        /// The value in bus units.
        bus_value: f64,
    },
}

impl fmt::Display for UnitsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            UnitsError::NotFinite { quantity } => write!(f, "{quantity} is not finite"),
            UnitsError::OutOfRange {
                quantity,
                bus_value,
            } => write!(f, "{quantity} is {bus_value} on the bus, beyond i32"),
        }
    }
}

impl core::error::Error for UnitsError {}

/// Validated conversions between SI units and bus values.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Conversions {
    params: ConversionParams,
    /// Motor counts per rad of joint-side motor angle.
    motor_counts_per_rad: f64,
    /// Joint counts per rad.
    joint_counts_per_rad: f64,
    /// Drive velocity units per rad/s of joint-side motor velocity.
    velocity_units_per_rad_s: f64,
}

impl Conversions {
    /// Checks the parameters: every number finite and positive.
    pub fn new(params: ConversionParams) -> Result<Conversions, ConversionsError> {
        let fields = [
            ("motor_counts_per_rev", params.motor_counts_per_rev),
            ("gear_ratio", params.gear_ratio),
            ("joint_counts_per_rev", params.joint_counts_per_rev),
            ("base_counts_per_m", params.base_counts_per_m),
        ];
        for (field, value) in fields {
            if !(value.is_finite() && value > 0.0) {
                return Err(ConversionsError { field });
            }
        }
        let motor_revs_per_rad = params.gear_ratio / TAU;
        let per_motor_rev = match params.velocity_unit {
            VelocityUnit::CountsPerSecond => params.motor_counts_per_rev,
            VelocityUnit::Rpm => 60.0,
        };
        Ok(Conversions {
            params,
            motor_counts_per_rad: motor_revs_per_rad * params.motor_counts_per_rev,
            joint_counts_per_rad: params.joint_counts_per_rev / TAU,
            velocity_units_per_rad_s: motor_revs_per_rad * per_motor_rev,
        })
    }

    /// The parameters.
    pub const fn params(&self) -> &ConversionParams {
        &self.params
    }

    /// Motor angle (joint side, rad) of a position actual value 0x6064.
    pub fn motor_counts_to_rad(&self, counts: i32) -> f64 {
        f64::from(counts) / self.motor_counts_per_rad
    }

    /// Position actual value of a motor angle (joint side, rad).
    pub fn motor_rad_to_counts(&self, rad: f64) -> Result<i32, UnitsError> {
        to_bus("motor angle", rad, self.motor_counts_per_rad)
    }

    /// Joint angle (rad) of an additional position actual value 0x60E4:01.
    pub fn joint_counts_to_rad(&self, counts: i32) -> f64 {
        f64::from(counts) / self.joint_counts_per_rad
    }

    /// Additional position actual value of a joint angle (rad).
    pub fn joint_rad_to_counts(&self, rad: f64) -> Result<i32, UnitsError> {
        to_bus("joint angle", rad, self.joint_counts_per_rad)
    }

    /// Motor velocity (joint side, rad/s) of a drive velocity (0x60FF, 0x606C).
    pub fn velocity_from_drive(&self, units: i32) -> f64 {
        f64::from(units) / self.velocity_units_per_rad_s
    }

    /// Drive velocity (0x60FF target velocity) of a motor velocity (joint side, rad/s).
    pub fn velocity_to_drive(&self, rad_s: f64) -> Result<i32, UnitsError> {
        to_bus("motor velocity", rad_s, self.velocity_units_per_rad_s)
    }

    /// Base position (m) of a CiA 406 position value.
    pub fn base_counts_to_m(&self, counts: i32) -> f64 {
        f64::from(counts) / self.params.base_counts_per_m
    }

    /// CiA 406 position value of a base position (m).
    pub fn base_m_to_counts(&self, m: f64) -> Result<i32, UnitsError> {
        to_bus("base position", m, self.params.base_counts_per_m)
    }

    /// The resolution of the drive's velocity unit in rad/s (joint side).
    pub fn velocity_resolution_rad_s(&self) -> f64 {
        1.0 / self.velocity_units_per_rad_s
    }
}

/// `value · scale` rounded to the nearest integer, if it fits an `i32`.
fn to_bus(quantity: &'static str, value: f64, scale: f64) -> Result<i32, UnitsError> {
    if !value.is_finite() {
        return Err(UnitsError::NotFinite { quantity });
    }
    let bus_value = libm::round(value * scale);
    if !(f64::from(i32::MIN)..=f64::from(i32::MAX)).contains(&bus_value) {
        return Err(UnitsError::OutOfRange {
            quantity,
            bus_value,
        });
    }
    // Cannot truncate: checked to be an integer within the i32 range.
    Ok(bus_value as i32)
}

#[cfg(test)]
mod tests {
    use super::*;
    use core::f64::consts::PI;
    use proptest::prelude::*;

    fn example() -> Conversions {
        Conversions::new(ConversionParams::EXAMPLE).expect("the example is valid")
    }

    #[test]
    fn known_values() {
        let c = example();
        // One joint-side motor revolution is 100 motor revolutions of 4096 counts.
        assert_eq!(c.motor_rad_to_counts(TAU), Ok(409_600));
        assert_eq!(c.motor_counts_to_rad(409_600), TAU);
        assert_eq!(c.joint_rad_to_counts(-PI), Ok(-8192));
        // 1 rad/s at the joint is 100/2π motor rev/s = 65 190 counts/s (rounded).
        assert_eq!(c.velocity_to_drive(1.0), Ok(65_190));
        assert_eq!(c.base_m_to_counts(0.5), Ok(50_000));
        assert_eq!(c.base_counts_to_m(-123), -0.00123);
        let rpm = Conversions::new(ConversionParams {
            velocity_unit: VelocityUnit::Rpm,
            ..ConversionParams::EXAMPLE
        })
        .expect("valid");
        // 2π/100 rad/s at the joint is 1 motor rev/s = 60 rpm.
        assert_eq!(rpm.velocity_to_drive(TAU / 100.0), Ok(60));
        assert!((rpm.velocity_from_drive(60) - TAU / 100.0).abs() < 1e-15);
    }

    #[test]
    fn bad_parameters_are_refused() {
        for (params, field) in [
            (
                ConversionParams {
                    gear_ratio: 0.0,
                    ..ConversionParams::EXAMPLE
                },
                "gear_ratio",
            ),
            (
                ConversionParams {
                    motor_counts_per_rev: f64::NAN,
                    ..ConversionParams::EXAMPLE
                },
                "motor_counts_per_rev",
            ),
            (
                ConversionParams {
                    joint_counts_per_rev: -1.0,
                    ..ConversionParams::EXAMPLE
                },
                "joint_counts_per_rev",
            ),
            (
                ConversionParams {
                    base_counts_per_m: f64::INFINITY,
                    ..ConversionParams::EXAMPLE
                },
                "base_counts_per_m",
            ),
        ] {
            assert_eq!(Conversions::new(params), Err(ConversionsError { field }));
        }
    }

    #[test]
    fn values_off_the_bus_range_are_refused() {
        let c = example();
        assert_eq!(
            c.velocity_to_drive(f64::NAN),
            Err(UnitsError::NotFinite {
                quantity: "motor velocity"
            })
        );
        assert!(matches!(
            c.motor_rad_to_counts(1e6),
            Err(UnitsError::OutOfRange { .. })
        ));
        assert!(c.base_m_to_counts(f64::NEG_INFINITY).is_err());
    }

    proptest! {
        /// From the bus and back is exact: no count is lost.
        #[test]
        fn counts_round_trip(counts in any::<i32>()) {
            let c = example();
            prop_assert_eq!(c.motor_rad_to_counts(c.motor_counts_to_rad(counts)), Ok(counts));
            prop_assert_eq!(c.joint_rad_to_counts(c.joint_counts_to_rad(counts)), Ok(counts));
            prop_assert_eq!(c.velocity_to_drive(c.velocity_from_drive(counts)), Ok(counts));
            prop_assert_eq!(c.base_m_to_counts(c.base_counts_to_m(counts)), Ok(counts));
        }

        /// To the bus and back is within half a count.
        #[test]
        fn si_round_trip(rad in -100.0f64..100.0, rad_s in -50.0f64..50.0, m in -5.0f64..5.0) {
            let c = example();
            let back = c.motor_counts_to_rad(c.motor_rad_to_counts(rad).expect("in range"));
            prop_assert!((back - rad).abs() <= 0.5 / 65_190.0 + 1e-12);
            let back = c.velocity_from_drive(c.velocity_to_drive(rad_s).expect("in range"));
            prop_assert!((back - rad_s).abs() <= 0.5 * c.velocity_resolution_rad_s() + 1e-12);
            let back = c.base_counts_to_m(c.base_m_to_counts(m).expect("in range"));
            prop_assert!((back - m).abs() <= 0.5e-5 + 1e-12);
        }

        /// Any finite value either converts or is a typed error; nothing panics.
        #[test]
        fn to_bus_never_panics(value in any::<f64>()) {
            let c = example();
            let _ = c.velocity_to_drive(value);
            let _ = c.motor_rad_to_counts(value);
        }
    }
}
