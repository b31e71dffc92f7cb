//! The `[can]` section of the daemon's configuration: the bus, the master's timeouts, its own
//! heartbeat and what the drives do without it, the stop ramp, and the unit conversions of the drives and the base encoder. Validated before the loop starts —
//! conversions positive and finite, the cyclic PDO set within the bus budget at the
//! configured bitrate (`canopen::busload`, worst-case bit stuffing, 70 % of a 1 ms cycle).

use super::config::ConfigError;
use canopen::NodeId;
use canopen::busload::Budget;
use canopen::cyclic::{BASE_ENCODER, HIP, KNEE};
use canopen::cyclic::{ENCODER_PDO, drive_pdos};
use canopen::master::MasterConfig;
use canopen::units::{ConversionParams, Conversions, VelocityUnit};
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

/// `[can]`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CanConfig {
    /// The SocketCAN interface (`--can-iface` overrides it).
    pub iface: String,
    /// Bitrate of the bus, bit/s (set on the interface by `ip link`; here for the budget).
    pub bitrate_bit_s: u32,
    /// Heartbeat producer time configured on every node, ms.
    pub heartbeat_ms: u16,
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
    /// Stop: the target velocities ramp to zero over this long, then the drives are disabled,
    /// ms (shorter than `boot_timeout_ms`, which bounds the walk after a request).
    pub stop_ramp_ms: u32,
    /// Motor encoder counts per motor revolution.
    pub motor_counts_per_rev: f64,
    /// Gear ratio (motor revolutions per joint revolution).
    pub gear_ratio: f64,
    /// Joint encoder counts per joint revolution.
    pub joint_counts_per_rev: f64,
    /// The drives' velocity unit.
    pub velocity_unit: VelocityUnitConfig,
    /// Wire-sensor counts per metre.
    pub base_counts_per_m: f64,
}

impl Default for CanConfig {
    fn default() -> Self {
        let p = ConversionParams::EXAMPLE;
        let m = MasterConfig::default();
        Self {
            iface: "can0".into(),
            bitrate_bit_s: 1_000_000,
            heartbeat_ms: m.heartbeat_ms,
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
            motor_counts_per_rev: p.motor_counts_per_rev,
            gear_ratio: p.gear_ratio,
            joint_counts_per_rev: p.joint_counts_per_rev,
            velocity_unit: VelocityUnitConfig::CountsPerSecond,
            base_counts_per_m: p.base_counts_per_m,
        }
    }
}

impl CanConfig {
    /// The unit conversions.
    pub fn conversions(&self) -> Result<Conversions, String> {
        Conversions::new(ConversionParams {
            motor_counts_per_rev: self.motor_counts_per_rev,
            gear_ratio: self.gear_ratio,
            joint_counts_per_rev: self.joint_counts_per_rev,
            velocity_unit: match self.velocity_unit {
                VelocityUnitConfig::CountsPerSecond => VelocityUnit::CountsPerSecond,
                VelocityUnitConfig::Rpm => VelocityUnit::Rpm,
            },
            base_counts_per_m: self.base_counts_per_m,
        })
        .map_err(|e| e.to_string())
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
        }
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
        if self.iface.is_empty() || self.iface.len() > 15 {
            return bad(
                "can.iface",
                format!("an interface name of 1–15 characters, got `{}`", self.iface),
            );
        }
        if let Err(e) = self.conversions() {
            return bad("can (conversions)", e);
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
        let ours = [HIP, KNEE, BASE_ENCODER].map(|n| n.get());
        if NodeId::new(self.master_node).is_err() || ours.contains(&self.master_node) {
            return bad(
                "can.master_node",
                format!(
                    "a node id 1–127 other than the drives' and the encoder's ({ours:?}), got {}",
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
        let mut pdos = heapless::Vec::<_, 9>::new();
        for p in drive_pdos(self.status_every)
            .into_iter()
            .chain(drive_pdos(self.status_every))
            .chain([ENCODER_PDO])
        {
            let _ = pdos.push(p);
        }
        let budget = Budget {
            bitrate_bit_s: self.bitrate_bit_s,
            ..Budget::default()
        };
        let hb = [
            self.heartbeat_ms,
            self.heartbeat_ms,
            self.heartbeat_ms,
            self.master_heartbeat_ms,
        ];
        if let Err(e) = budget.check(&pdos, &hb) {
            return bad(
                "can.bitrate_bit_s / can.status_every",
                format!("the cyclic PDOs do not fit a 1 ms cycle: {e:?}"),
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
            gear_ratio: 0.0,
            ..CanConfig::default()
        };
        assert!(zero.validate("test").is_err());
    }

    #[test]
    fn the_masters_heartbeat_settings_are_checked_and_reach_the_master() {
        let d = CanConfig::default();
        let m = d.master();
        assert_eq!(m, MasterConfig::default(), "the defaults are the master's");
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
        assert_eq!(c.velocity_unit, VelocityUnitConfig::Rpm);
        assert!(toml::from_str::<CanConfig>("bogus = 1").is_err());
        // the SDO timeout reaches the master; zero is refused
        let c: CanConfig = toml::from_str("sdo_timeout_ms = 750\n").expect("valid");
        assert_eq!(c.master().sdo_timeout_cycles, 750);
        let zero: CanConfig = toml::from_str("sdo_timeout_ms = 0\n").expect("parses");
        assert!(zero.validate("test").is_err());
    }
}
