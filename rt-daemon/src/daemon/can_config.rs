//! The `[can]` section of the daemon's configuration: the drive profile, the bus, the
//! master's timeouts, its own heartbeat and what the drives do without it, the stop ramp and
//! quick stop, the unit conversions per joint (`[can.hip]`, `[can.knee]`) and the sensor map
//! with the base signals' scales (`[can.sensors]`, [`super::sensor_config`]). Validated
//! before the loop starts — conversions positive and finite, signs ±1, the velocity unit the
//! profile's, the sensor map's rules, the cyclic PDO set the map makes within the bus budget
//! at the configured bitrate (`canopen::busload`, worst-case bit stuffing, 70 % of a 1 ms
//! cycle).

use super::config_error::ConfigError;
use super::sensor_config::SensorsConfig;
use canopen::NodeId;
use canopen::busload::{Budget, BusLoad, BusLoadError};
use canopen::cyclic::{HIP, KNEE};
use canopen::master::MasterConfig;
use canopen::pdo::{Direction, PdoConfig, Transmission};
use canopen::profile::DriveProfile;
use canopen::sensor_map::SensorMap;
use canopen::units::{ConversionParams, Conversions, Joint, JointUnits, VelocityUnit};
use serde::Deserialize;

/// The drives' velocity unit, as written in the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum VelocityUnitConfig {
    /// Motor encoder counts per second (the CiA 402 default).
    CountsPerSecond,
    /// Motor revolutions per minute.
    Rpm,
}

impl VelocityUnitConfig {
    fn unit(self) -> VelocityUnit {
        match self {
            VelocityUnitConfig::CountsPerSecond => VelocityUnit::CountsPerSecond,
            VelocityUnitConfig::Rpm => VelocityUnit::Rpm,
        }
    }
}

/// The drive profile, as written in the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
pub enum ProfileConfig {
    /// maxon EPOS2 (the robot's drives).
    #[serde(rename = "epos2")]
    Epos2,
    /// A CiA 402 drive with cyclic synchronous velocity (EPOS4, Elmo, …).
    #[serde(rename = "cia402-csv")]
    Cia402Csv,
}

impl ProfileConfig {
    /// The master's profile.
    pub fn profile(self) -> DriveProfile {
        match self {
            ProfileConfig::Epos2 => DriveProfile::Epos2,
            ProfileConfig::Cia402Csv => DriveProfile::Cia402Csv,
        }
    }
}

/// `[can.hip]` / `[can.knee]`: one joint's units; a field left out is the profile's default
/// (ScarlETH's for `epos2`, the example drive's for `cia402-csv`).
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct JointConfig {
    /// Motor revolutions per joint revolution.
    pub gear_ratio: Option<f64>,
    /// Motor encoder counts per motor revolution (quadrature counts: 4 × lines).
    pub motor_counts_per_rev: Option<f64>,
    /// Joint encoder counts per joint revolution.
    pub joint_counts_per_rev: Option<f64>,
    /// +1 if the motor counts up when the joint turns positively, −1 if down.
    pub motor_sign: Option<i8>,
    /// +1 if the joint encoder counts up when the joint turns positively, −1 if down.
    pub joint_sign: Option<i8>,
}

impl JointConfig {
    fn units(&self, default: JointUnits) -> JointUnits {
        JointUnits {
            gear_ratio: self.gear_ratio.unwrap_or(default.gear_ratio),
            motor_counts_per_rev: self
                .motor_counts_per_rev
                .unwrap_or(default.motor_counts_per_rev),
            joint_counts_per_rev: self
                .joint_counts_per_rev
                .unwrap_or(default.joint_counts_per_rev),
            motor_sign: self.motor_sign.unwrap_or(default.motor_sign),
            joint_sign: self.joint_sign.unwrap_or(default.joint_sign),
        }
    }
}

/// `[can]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CanConfig {
    /// What the hip and knee drives are: `epos2` (the robot's maxon EPOS2 70/10) or
    /// `cia402-csv`.
    pub profile: ProfileConfig,
    /// The SocketCAN interface (`--can-iface` overrides it).
    pub iface: String,
    /// Bitrate of the bus, bit/s (set on the interface by `ip link`; here for the budget).
    pub bitrate_bit_s: u32,
    /// Heartbeat producer time configured on every node, ms.
    pub heartbeat_ms: u16,
    /// How long the master listens before its NMT reset, ms: drives heard producing
    /// heartbeats kept power since a master configured them, so their encoder counters (and a
    /// stored calibration) are still good. More than `heartbeat_ms`; default 2 × 100 + 50.
    pub listen_ms: u32,
    /// A heartbeat missing this long is a fault, ms (the consumer time).
    pub heartbeat_timeout_ms: u32,
    /// A cyclic TPDO may be missing this many consecutive cycles.
    pub tpdo_timeout_cycles: u32,
    /// The drives send their statusword every this many SYNCs.
    pub status_every: u8,
    /// Longest boot to operation enabled, ms.
    pub boot_timeout_ms: u32,
    /// Longest wait for a node's answer to a configuration SDO, ms.
    pub sdo_timeout_ms: u32,
    /// An unanswered configuration SDO is sent again this many times before it is a fault
    /// (a frame lost on the bus).
    pub sdo_retries: u8,
    /// The master's own node id (1–127, not a node of the bus): its heartbeat is 0x700 + id.
    pub master_node: u8,
    /// The master's heartbeat period, ms (positive: the drives stop by it when the daemon is
    /// gone).
    pub master_heartbeat_ms: u16,
    /// The drives' consumer time for the master's heartbeat, ms (0x1016:01), at least two
    /// master periods: a drive that hears none for this long quick-stops (0x6007 = 3).
    pub drive_consumer_ms: u16,
    /// Disable (the operator's, a reset's, a start's): the target velocities ramp to zero over
    /// this long, then the drives are disabled, ms (shorter than `boot_timeout_ms`, which
    /// bounds the walk after a request). A stop does not disable: it holds the leg.
    pub stop_ramp_ms: u32,
    /// The drives' quick stop deceleration, motor rpm/s (0x6085, `epos2` only): e-stop and a
    /// lost master brake on it.
    pub quick_stop_rpm_per_s: u32,
    /// The drives' velocity unit (`epos2`: rpm, the only unit it has; the default of
    /// `cia402-csv`: counts per second).
    pub velocity_unit: Option<VelocityUnitConfig>,
    /// After a clean shutdown in idle, walk the drives to operation enabled at start (false,
    /// the default: every start comes up with the drives not enabled until `ctl enable`;
    /// true is warned in the log).
    pub enable_at_start: bool,
    /// Where each signal comes from, and the base signals' scales.
    pub sensors: SensorsConfig,
    /// Before the sensor map: the wire sensor's counts per metre. Refused with a pointer to
    /// `[can.sensors.base_x]` / `[can.sensors.base_z]`.
    pub base_counts_per_m: Option<f64>,
    /// The hip's units.
    pub hip: JointConfig,
    /// The knee's units.
    pub knee: JointConfig,
    /// Before per-joint units: one gear ratio for both joints. Refused with a pointer to
    /// `[can.hip]` / `[can.knee]` (the robot's gears differ).
    pub gear_ratio: Option<f64>,
    /// Before per-joint units (refused like `gear_ratio`).
    pub motor_counts_per_rev: Option<f64>,
    /// Before per-joint units (refused like `gear_ratio`).
    pub joint_counts_per_rev: Option<f64>,
}

impl Default for CanConfig {
    fn default() -> Self {
        let m = MasterConfig::default();
        Self {
            profile: ProfileConfig::Epos2,
            iface: "can0".into(),
            bitrate_bit_s: 1_000_000,
            heartbeat_ms: m.heartbeat_ms,
            listen_ms: 2 * u32::from(m.heartbeat_ms) + 50,
            heartbeat_timeout_ms: m.heartbeat_timeout_cycles,
            tpdo_timeout_cycles: m.tpdo_timeout_cycles,
            status_every: m.status_every,
            boot_timeout_ms: m.boot_timeout_cycles,
            sdo_timeout_ms: m.sdo_timeout_cycles,
            sdo_retries: m.sdo_retries,
            master_node: m.master_node.get(),
            master_heartbeat_ms: m.master_heartbeat_cycles,
            drive_consumer_ms: m.drive_consumer_ms,
            stop_ramp_ms: m.stop_ramp_cycles,
            quick_stop_rpm_per_s: m.quick_stop_rpm_per_s,
            velocity_unit: None,
            enable_at_start: false,
            sensors: SensorsConfig::default(),
            base_counts_per_m: None,
            hip: JointConfig::default(),
            knee: JointConfig::default(),
            gear_ratio: None,
            motor_counts_per_rev: None,
            joint_counts_per_rev: None,
        }
    }
}

/// The conversions a profile's drives have when the file says nothing: ScarlETH's EPOS2s, or
/// the example CiA 402 drive (also the emulator's defaults for each personality).
pub fn default_conversions(profile: DriveProfile) -> ConversionParams {
    match profile {
        DriveProfile::Epos2 => ConversionParams::EPOS2_SCARLETH,
        DriveProfile::Cia402Csv => ConversionParams::EXAMPLE,
    }
}

impl CanConfig {
    /// The drive profile.
    pub fn drive_profile(&self) -> DriveProfile {
        self.profile.profile()
    }

    /// The conversion parameters as configured (the profile's defaults where the file says
    /// nothing), unchecked.
    pub fn conversion_params(&self) -> ConversionParams {
        let d = default_conversions(self.drive_profile());
        ConversionParams {
            joints: [
                self.hip.units(d.joints[Joint::Hip.index()]),
                self.knee.units(d.joints[Joint::Knee.index()]),
            ],
            velocity_unit: self.velocity_unit.map_or(d.velocity_unit, |u| u.unit()),
            // a table without its scale: refused by `validate`
            base: self.sensors.base_units().unwrap_or(d.base),
        }
    }

    /// The sensor map as configured (the profile's default for what the file leaves out).
    pub fn sensor_map(&self) -> Result<SensorMap, String> {
        self.sensors
            .map(self.drive_profile())
            .map_err(|e| format!("`{}`: {}", e.field, e.problem))
    }

    /// The unit conversions.
    pub fn conversions(&self) -> Result<Conversions, String> {
        Conversions::new(self.conversion_params()).map_err(|e| e.to_string())
    }

    /// The master's settings (1 ms cycles). A master node id that [`CanConfig::validate`]
    /// refuses falls back to the default's.
    pub fn master(&self) -> MasterConfig {
        let d = MasterConfig::default();
        MasterConfig {
            master_node: NodeId::new(self.master_node).unwrap_or(d.master_node),
            master_heartbeat_cycles: self.master_heartbeat_ms,
            drive_consumer_ms: self.drive_consumer_ms,
            stop_ramp_cycles: self.stop_ramp_ms,
            heartbeat_ms: self.heartbeat_ms,
            heartbeat_timeout_cycles: self.heartbeat_timeout_ms,
            tpdo_timeout_cycles: self.tpdo_timeout_cycles,
            status_every: self.status_every,
            boot_timeout_cycles: self.boot_timeout_ms,
            sdo_timeout_cycles: self.sdo_timeout_ms,
            sdo_retries: self.sdo_retries,
            profile: self.drive_profile(),
            quick_stop_rpm_per_s: self.quick_stop_rpm_per_s,
            // a map that `validate` refuses: the profile's
            sensors: self.sensor_map().ok(),
            listen_cycles: self.listen_ms,
        }
    }

    /// The cyclic PDOs of the bus: both drives' (with their signal PDOs of the sensor map)
    /// and the sensor node's.
    fn cyclic_pdos(&self) -> heapless::Vec<PdoConfig, 12> {
        let profile = self.drive_profile();
        let map = self.master().sensor_map();
        let mut pdos = heapless::Vec::new();
        for node in map.nodes() {
            let signals = map.signal_pdos(node);
            if node == HIP || node == KNEE {
                for p in profile.drive_pdos(self.status_every, &signals) {
                    // capacity: 5 + 5 + 2
                    let _ = pdos.push(p);
                }
            } else {
                for (number, mapping) in signals {
                    let _ = pdos.push(PdoConfig {
                        direction: Direction::Transmit,
                        number,
                        mapping,
                        transmission: Transmission::EverySync(1),
                    });
                }
            }
        }
        pdos
    }

    fn budget(&self) -> (Budget, heapless::Vec<u16, 4>) {
        let budget = Budget {
            bitrate_bit_s: self.bitrate_bit_s,
            ..Budget::default()
        };
        // every node's heartbeat and the master's
        let mut hb = heapless::Vec::new();
        for _ in self.master().sensor_map().nodes() {
            let _ = hb.push(self.heartbeat_ms);
        }
        let _ = hb.push(self.master_heartbeat_ms);
        (budget, hb)
    }

    /// The cyclic load the configuration puts on the bus (SYNC, the synchronous PDOs, the
    /// heartbeats), nominal and with worst-case bit stuffing.
    pub fn bus_load(&self) -> Result<BusLoad, BusLoadError> {
        let (budget, hb) = self.budget();
        let streams = budget.streams(&self.cyclic_pdos(), &hb)?;
        canopen::busload::load(&streams, budget.bitrate_bit_s)
    }

    /// Checks every value and the bus budget; `path` names the source in messages.
    pub fn validate(&self, path: &str) -> Result<(), ConfigError> {
        let bad = |field, problem: String| {
            Err(ConfigError::Invalid {
                path: path.into(),
                field,
                problem,
            })
        };
        if self.base_counts_per_m.is_some() {
            return bad(
                "can.base_counts_per_m",
                "the base signals are in the sensor map now: set counts_per_m (and offset_m, \
                 sign) in [can.sensors.base_x] and [can.sensors.base_z], with their node and \
                 object"
                    .into(),
            );
        }
        if let Err(e) = self.sensors.map(self.drive_profile()) {
            return bad(e.field, e.problem);
        }
        if let Err(e) = self.sensors.base_units() {
            return bad(e.field, e.problem);
        }
        for (field, set) in [
            ("can.gear_ratio", self.gear_ratio.is_some()),
            (
                "can.motor_counts_per_rev",
                self.motor_counts_per_rev.is_some(),
            ),
            (
                "can.joint_counts_per_rev",
                self.joint_counts_per_rev.is_some(),
            ),
        ] {
            if set {
                return bad(
                    field,
                    "units are per joint now: set them in [can.hip] and [can.knee] (the robot's \
                     gears differ: 100 and 112.5)"
                        .into(),
                );
            }
        }
        if self.iface.is_empty() || self.iface.len() > 15 {
            return bad(
                "can.iface",
                format!("an interface name of 1–15 characters, got `{}`", self.iface),
            );
        }
        let profile = self.drive_profile();
        if let (Some(fixed), Some(asked)) = (profile.velocity_unit(), self.velocity_unit)
            && fixed != asked.unit()
        {
            return bad(
                "can.velocity_unit",
                format!(
                    "the {profile} profile has its velocities in {fixed:?} only (0x608C), got \
                     {asked:?}"
                ),
            );
        }
        if let Err(e) = self.conversions() {
            return bad("can (conversions)", e);
        }
        if profile == DriveProfile::Epos2 && self.quick_stop_rpm_per_s == 0 {
            return bad(
                "can.quick_stop_rpm_per_s",
                "must be positive: an e-stop with no deceleration never stops".into(),
            );
        }
        if self.heartbeat_ms == 0
            || u64::from(self.heartbeat_timeout_ms) <= u64::from(self.heartbeat_ms)
        {
            return bad(
                "can.heartbeat_timeout_ms",
                format!(
                    "must exceed a non-zero heartbeat_ms ({} ms), got {} ms",
                    self.heartbeat_ms, self.heartbeat_timeout_ms
                ),
            );
        }
        if self.listen_ms <= u32::from(self.heartbeat_ms) || self.listen_ms > 10_000 {
            return bad(
                "can.listen_ms",
                format!(
                    "must exceed heartbeat_ms ({} ms), so that a drive that kept power is heard, and be at most 10 000 ms; got {} ms",
                    self.heartbeat_ms, self.listen_ms
                ),
            );
        }
        if self.status_every == 0
            || self.tpdo_timeout_cycles == 0
            || self.boot_timeout_ms == 0
            || self.sdo_timeout_ms == 0
        {
            return bad(
                "can",
                "status_every, tpdo_timeout_cycles, boot_timeout_ms and sdo_timeout_ms must be positive"
                    .into(),
            );
        }
        let ours: Vec<u8> = self
            .master()
            .sensor_map()
            .nodes()
            .iter()
            .map(|n| n.get())
            .collect();
        if NodeId::new(self.master_node).is_err() || ours.contains(&self.master_node) {
            return bad(
                "can.master_node",
                format!(
                    "a node id 1–127 other than the bus's nodes ({ours:?}: the drives and the \
                     sensor node), got {}",
                    self.master_node
                ),
            );
        }
        if self.master_heartbeat_ms == 0
            || u32::from(self.drive_consumer_ms) < 2 * u32::from(self.master_heartbeat_ms)
        {
            return bad(
                "can.drive_consumer_ms",
                format!(
                    "must be at least two non-zero master_heartbeat_ms ({} ms), got {} ms: a \
                     drive must not stop on one late heartbeat, and must stop without any",
                    self.master_heartbeat_ms, self.drive_consumer_ms
                ),
            );
        }
        if self.stop_ramp_ms >= self.boot_timeout_ms {
            return bad(
                "can.stop_ramp_ms",
                format!(
                    "must be shorter than boot_timeout_ms ({} ms, which bounds a stop), got {} ms",
                    self.boot_timeout_ms, self.stop_ramp_ms
                ),
            );
        }
        let (budget, hb) = self.budget();
        if let Err(e) = budget.check(&self.cyclic_pdos(), &hb) {
            let problem = match e {
                BusLoadError::Overloaded { load, limit } => format!(
                    "the cyclic PDOs do not fit a 1 ms cycle: they need {:.1} % of it with \
                     worst-case bit stuffing ({:.1} % nominal), over the {:.0} % budget — a \
                     higher bitrate, a rarer statusword, or fewer signal PDOs in \
                     [can.sensors]",
                    load.worst_case * 100.0,
                    load.nominal * 100.0,
                    limit * 100.0
                ),
                other => format!("the cyclic PDOs do not fit a 1 ms cycle: {other:?}"),
            };
            return bad(
                "can.bitrate_bit_s / can.status_every / can.sensors",
                problem,
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_fit_the_budget_and_a_slow_bus_does_not() {
        assert!(CanConfig::default().validate("test").is_ok());
        let slow = CanConfig {
            bitrate_bit_s: 500_000,
            ..CanConfig::default()
        };
        let e = slow
            .validate("test")
            .expect_err("500 kbit/s cannot carry 1 kHz");
        assert!(e.to_string().contains("do not fit"), "{e}");
        let every = CanConfig {
            status_every: 1,
            ..CanConfig::default()
        };
        assert!(
            every.validate("test").is_err(),
            "statusword every cycle: 80 %"
        );
        let zero = CanConfig {
            knee: JointConfig {
                gear_ratio: Some(0.0),
                ..JointConfig::default()
            },
            ..CanConfig::default()
        };
        let e = zero.validate("test").expect_err("a zero gear");
        assert!(e.to_string().contains("knee.gear_ratio"), "{e}");
    }

    #[test]
    fn the_masters_heartbeat_settings_are_checked_and_reach_the_master() {
        let d = CanConfig::default();
        let m = d.master();
        assert_eq!(
            m,
            MasterConfig {
                sensors: Some(SensorMap::for_profile(DriveProfile::Epos2)),
                // the daemon listens for the drives' heartbeats before its boot (the master's
                // own default is not to: its cycle-exact tests boot at once)
                listen_cycles: 250,
                ..MasterConfig::default()
            },
            "the defaults are the master's"
        );
        for (bad, field) in [
            (
                CanConfig {
                    master_node: 2,
                    ..d.clone()
                },
                "master_node",
            ),
            (
                CanConfig {
                    master_node: 128,
                    ..d.clone()
                },
                "master_node",
            ),
            (
                CanConfig {
                    listen_ms: 100,
                    ..d.clone()
                },
                "listen_ms",
            ),
            (
                CanConfig {
                    master_heartbeat_ms: 0,
                    ..d.clone()
                },
                "drive_consumer_ms",
            ),
            (
                CanConfig {
                    drive_consumer_ms: 2 * d.master_heartbeat_ms - 1,
                    ..d.clone()
                },
                "drive_consumer_ms",
            ),
            (
                CanConfig {
                    stop_ramp_ms: d.boot_timeout_ms,
                    ..d.clone()
                },
                "stop_ramp_ms",
            ),
        ] {
            let e = bad.validate("test").expect_err(field);
            assert!(e.to_string().contains(field), "{e}");
        }
        let c: CanConfig = toml::from_str(
            "master_node = 100\nmaster_heartbeat_ms = 20\ndrive_consumer_ms = 45\nstop_ramp_ms = 300\n",
        )
        .expect("valid");
        c.validate("test").expect("valid");
        let m = c.master();
        assert_eq!(
            (
                m.master_node.get(),
                m.master_heartbeat_cycles,
                m.drive_consumer_ms,
                m.stop_ramp_cycles
            ),
            (100, 20, 45, 300)
        );
        // a master heartbeat every cycle is 6.5 % of the bus: over the budget
        let busy = CanConfig {
            master_heartbeat_ms: 1,
            drive_consumer_ms: 5,
            ..d
        };
        let e = busy.validate("test").expect_err("over 70 %");
        assert!(e.to_string().contains("do not fit"), "{e}");
    }

    #[test]
    fn a_can_section_parses() {
        let c: CanConfig =
            toml::from_str("iface = \"can1\"\nvelocity_unit = \"rpm\"\n").expect("valid");
        assert_eq!(c.iface, "can1");
        assert_eq!(c.velocity_unit, Some(VelocityUnitConfig::Rpm));
        assert!(toml::from_str::<CanConfig>("bogus = 1").is_err());
        // the SDO timeout reaches the master; zero is refused
        let c: CanConfig = toml::from_str("sdo_timeout_ms = 750\n").expect("valid");
        assert_eq!(c.master().sdo_timeout_cycles, 750);
        let zero: CanConfig = toml::from_str("sdo_timeout_ms = 0\n").expect("parses");
        assert!(zero.validate("test").is_err());
    }
}

#[cfg(test)]
mod profile_tests {
    use super::*;
    use core::f64::consts::TAU;

    /// The robot's defaults: EPOS2, rpm, hip 100 and knee 112.5, 2000 counts.
    #[test]
    fn the_default_is_the_robots_epos2() {
        let c = CanConfig::default();
        c.validate("test").expect("valid");
        assert_eq!(c.master().profile, DriveProfile::Epos2);
        let conv = c.conversions().expect("valid");
        assert_eq!(conv.velocity_to_drive(Joint::Hip, 1.0), Ok(955));
        assert_eq!(conv.velocity_to_drive(Joint::Knee, 1.0), Ok(1074));
        assert_eq!(conv.motor_rad_to_counts(Joint::Knee, TAU), Ok(225_000));
    }

    #[test]
    fn per_joint_tables_and_the_profiles_units() {
        let c: CanConfig = toml::from_str(
            "profile = \"cia402-csv\"\n[hip]\ngear_ratio = 50.0\nmotor_sign = -1\n[knee]\njoint_counts_per_rev = 4096.0\n",
        )
        .expect("valid");
        c.validate("test").expect("valid");
        let p = c.conversion_params();
        assert_eq!(p.joints[0].gear_ratio, 50.0);
        assert_eq!(p.joints[0].motor_sign, -1);
        assert_eq!(p.joints[0].motor_counts_per_rev, 4096.0, "the example's");
        assert_eq!(p.joints[1].joint_counts_per_rev, 4096.0);
        assert_eq!(p.velocity_unit, VelocityUnit::CountsPerSecond);
        // the EPOS2 has rpm only
        let c: CanConfig =
            toml::from_str("velocity_unit = \"counts-per-second\"\n").expect("parses");
        let e = c.validate("test").expect_err("epos2 in counts/s");
        assert!(e.to_string().contains("velocity_unit"), "{e}");
        // a sign that is not ±1
        let c: CanConfig = toml::from_str("[knee]\nmotor_sign = 0\n").expect("parses");
        let e = c.validate("test").expect_err("sign 0");
        assert!(e.to_string().contains("knee.motor_sign"), "{e}");
        // the old single gear ratio is refused with where it went
        let c: CanConfig = toml::from_str("gear_ratio = 100.0\n").expect("parses");
        let e = c.validate("test").expect_err("one ratio");
        assert!(e.to_string().contains("[can.hip]"), "{e}");
        assert!(toml::from_str::<CanConfig>("profile = \"epos4\"\n").is_err());
        // the wire sensor's scale moved into the sensor map
        let c: CanConfig = toml::from_str("base_counts_per_m = 1e5\n").expect("parses");
        let e = c.validate("test").expect_err("the old key");
        assert!(e.to_string().contains("[can.sensors.base_x]"), "{e}");
    }

    /// The bus budget follows the sensor map: the base on the drives' analog inputs (two
    /// 2-byte TPDO3s instead of node 3's 8-byte TPDO and heartbeat) fits; the same with the
    /// base encoder kept for x does not.
    #[test]
    fn the_sensor_map_decides_the_bus_load() {
        let analog = "[sensors.base_z]\nnode = 1\nobject = \"0x207C:01\"\ncounts_per_m = 5000.0\n\
                      [sensors.base_x]\nnode = 2\nobject = \"0x207C:02\"\ncounts_per_m = 2000.0\n";
        let c: CanConfig = toml::from_str(analog).expect("parses");
        c.validate("test").expect("fits");
        assert_eq!(c.master().sensor_map().sensor_node(), None);
        let load = c.bus_load().expect("a load");
        let default = CanConfig::default().bus_load().expect("a load");
        assert!(load.worst_case < 0.70, "{load:?}");
        assert!(
            (load.worst_case - default.worst_case).abs() > 1e-3,
            "{load:?} vs {default:?}"
        );
        let both = "[sensors.base_z]\nnode = 1\nobject = \"0x207C:01\"\ncounts_per_m = 5000.0\n";
        let c: CanConfig = toml::from_str(both).expect("parses");
        let load = c.bus_load().expect("a load");
        assert!(load.worst_case > 0.70, "{load:?}");
        let e = c.validate("test").expect_err("over the budget");
        assert!(e.to_string().contains("do not fit"), "{e}");
        // the master's node id must not be the sensor node's
        let c: CanConfig = toml::from_str(
            "master_node = 5\n[sensors.base_x]\nnode = 5\nobject = \"0x6020:01\"\ncounts_per_m = 1e5\n\
             [sensors.base_z]\nnode = 5\nobject = \"0x6020:02\"\ncounts_per_m = 1e5\n",
        )
        .expect("parses");
        let e = c.validate("test").expect_err("the master on node 5");
        assert!(e.to_string().contains("master_node"), "{e}");
    }
}
