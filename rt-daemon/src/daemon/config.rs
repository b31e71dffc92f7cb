//! The daemon's configuration file (TOML, strict: unknown fields are refused, every value is
//! checked before the loop starts). Every field has a default, so an empty file is valid.
//!
//! ```toml
//! robot = "leg0"             # service names start with it
//! [rt]
//! priority = 80              # SCHED_FIFO priority of the RT thread (1–90)
//! io_priority = 50           # SCHED_FIFO priority of the I/O thread on the realtime clock (0: normal)
//! cpu = 1                    # pin the RT thread to this CPU (below 1024; omit: no pinning)
//! lock_memory = true         # mlockall before the loop
//! [rollout]
//! max_duration_s = 15.0      # a rollout is cut (Aborted) after this long (at most 15 s)
//! max_request_age_ms = 2000  # a request sent longer ago (sender's clock) is rejected; 0: any age
//! [status]
//! period_ms = 100            # status publishing period
//! [state]
//! dir = "/var/lib/rt-daemon" # latched faults and e-stop survive restarts (systemd: StateDirectory=)
//! [robot_params]             # what the controllers know of the robot (nominal values)
//! thigh_m = 0.25
//! shank_m = 0.25
//! foot_radius_m = 0.02
//! mass_kg = 6.5
//! gravity_mps2 = 9.81
//! hip_spring_nm_per_rad = 70.0
//! knee_spring_nm_per_rad = 70.0
//! drive_max_velocity_radps = 10.0  # the controllers never command more
//! ```

use super::executor::RobotParams;
use super::rtsys;
use controller_core::Joints;
use controller_core::kinematics::LegGeometry;
use serde::Deserialize;
use std::path::Path;

pub use super::config_error::ConfigError;

/// The highest SCHED_FIFO priority the config accepts. The systemd unit
/// (`deploy/rt-daemon@.service`) grants exactly this much (`LimitRTPRIO=`, a test checks they
/// agree). It stays below 99 so that an operator can still place kernel threads the loop
/// depends on (the CAN interface's threaded IRQ, for one) above the RT loop; the design's
/// value is 80.
pub const MAX_RT_PRIORITY: i32 = 90;

/// The RT thread's settings.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RtConfig {
    /// SCHED_FIFO priority, 1 to [`MAX_RT_PRIORITY`].
    pub priority: i32,
    /// SCHED_FIFO priority of the I/O thread on the realtime clock (below the RT thread's), so
    /// that a command reaches the RT thread within two cycles on a busy PC; 0: normal
    /// scheduling. The I/O thread sleeps between events (it never polls faster than every
    /// 0.5 ms), so it cannot starve the machine.
    pub io_priority: i32,
    /// CPU to pin the RT thread to (below the `cpu_set_t` capacity, 1024).
    pub cpu: Option<usize>,
    /// mlockall before the loop.
    pub lock_memory: bool,
}

impl Default for RtConfig {
    fn default() -> Self {
        Self {
            priority: 80,
            io_priority: 50,
            cpu: None,
            lock_memory: true,
        }
    }
}

/// Rollout limits.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RolloutConfig {
    /// Longest rollout, s.
    pub max_duration_s: f64,
    /// A request that arrives longer than this after it was sent (its `sent_unix_ns` against
    /// this host's clock, either way) is rejected, not run: one a link held while it was down
    /// runs no later than this. 0: any age. Across hosts the clocks must be synchronised
    /// (chrony, PTP) to well within it.
    pub max_request_age_ms: u64,
}

impl Default for RolloutConfig {
    fn default() -> Self {
        Self {
            max_duration_s: 15.0,
            max_request_age_ms: 2000,
        }
    }
}

/// Status publishing.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StatusConfig {
    /// Period, ms.
    pub period_ms: u64,
}

impl Default for StatusConfig {
    fn default() -> Self {
        Self { period_ms: 100 }
    }
}

/// Where the latched state is kept.
#[derive(Debug, Clone, PartialEq, Eq, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StateConfig {
    /// The state directory (`<dir>/<robot>.state.toml`); without one (and without systemd's
    /// `$STATE_DIRECTORY`) latched faults do not survive a restart, which only the simulator
    /// accepts.
    pub dir: Option<std::path::PathBuf>,
}

/// The robot as the controllers know it.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotParamsConfig {
    /// Thigh length, m.
    pub thigh_m: f64,
    /// Shank length, m.
    pub shank_m: f64,
    /// Foot radius, m.
    pub foot_radius_m: f64,
    /// Moving mass, kg.
    pub mass_kg: f64,
    /// Gravity, m/s².
    pub gravity_mps2: f64,
    /// Hip spring, Nm/rad.
    pub hip_spring_nm_per_rad: f64,
    /// Knee spring, Nm/rad.
    pub knee_spring_nm_per_rad: f64,
    /// The drives' largest motor velocity, rad/s (the controllers clamp every command to it).
    pub drive_max_velocity_radps: f64,
    /// The hip's range [min, max], rad (the calibrated joint; past it by more than
    /// `range_margin_rad` is a fault).
    pub hip_range_rad: [f64; 2],
    /// The knee's range [min, max], rad.
    pub knee_range_rad: [f64; 2],
    /// How far past its range a joint may read before the fault, rad.
    pub range_margin_rad: f64,
}

impl Default for RobotParamsConfig {
    fn default() -> Self {
        let r = RobotParams::default();
        Self {
            thigh_m: r.geometry.l1_m,
            shank_m: r.geometry.l2_m,
            foot_radius_m: r.geometry.r_foot_m,
            mass_kg: r.mass_kg,
            gravity_mps2: r.gravity_mps2,
            hip_spring_nm_per_rad: r.spring_nm_per_rad.hip,
            knee_spring_nm_per_rad: r.spring_nm_per_rad.knee,
            drive_max_velocity_radps: r.drive_max_velocity_radps,
            hip_range_rad: [r.hip_range_rad.0, r.hip_range_rad.1],
            knee_range_rad: [r.knee_range_rad.0, r.knee_range_rad.1],
            range_margin_rad: r.range_margin_rad,
        }
    }
}

/// The daemon's configuration.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DaemonConfig {
    /// Robot name (the first part of every service name).
    pub robot: String,
    /// RT thread.
    pub rt: RtConfig,
    /// Rollouts.
    pub rollout: RolloutConfig,
    /// Status.
    pub status: StatusConfig,
    /// Robot parameters for the controllers.
    pub robot_params: RobotParamsConfig,
    /// The CAN bus (`--backend can` only).
    pub can: super::can_config::CanConfig,
    /// The latched state's file.
    pub state: StateConfig,
    /// Slow motion outside a rollout and the start-pose gate.
    pub motion: super::motion_config::MotionSection,
    /// How `ctl calibrate` takes the joints' zeros.
    pub calibration: super::calibration::CalibrationSection,
}

impl Default for DaemonConfig {
    fn default() -> Self {
        Self {
            robot: "leg0".into(),
            rt: RtConfig::default(),
            rollout: RolloutConfig::default(),
            status: StatusConfig::default(),
            robot_params: RobotParamsConfig::default(),
            can: super::can_config::CanConfig::default(),
            state: StateConfig::default(),
            motion: super::motion_config::MotionSection::default(),
            calibration: super::calibration::CalibrationSection::default(),
        }
    }
}

impl DaemonConfig {
    /// Reads and validates a config file.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: p.clone(),
            source,
        })?;
        Self::from_toml_str(&text, &p)
    }

    /// Parses and validates config TOML; `path` only names the source in messages.
    pub fn from_toml_str(text: &str, path: &str) -> Result<Self, ConfigError> {
        let c: DaemonConfig = toml::from_str(text).map_err(|e| ConfigError::Parse {
            path: path.into(),
            message: e.to_string(),
        })?;
        c.validate(path)?;
        Ok(c)
    }

    /// Checks every value; `path` names the source in messages.
    pub fn validate(&self, path: &str) -> Result<(), ConfigError> {
        let bad = |field, problem: String| {
            Err(ConfigError::Invalid {
                path: path.into(),
                field,
                problem,
            })
        };
        if shm_schema::service_name(&self.robot, shm_schema::Service::Status).is_err() {
            return bad(
                "robot",
                format!("`{}`: {}", self.robot, shm_schema::NameError::RobotName),
            );
        }
        if !(1..=MAX_RT_PRIORITY).contains(&self.rt.priority) {
            return bad(
                "rt.priority",
                format!("must be 1–{MAX_RT_PRIORITY}, got {}", self.rt.priority),
            );
        }
        if !(0..self.rt.priority).contains(&self.rt.io_priority) {
            return bad(
                "rt.io_priority",
                format!(
                    "must be 0 (normal scheduling) or below rt.priority ({}), got {}",
                    self.rt.priority, self.rt.io_priority
                ),
            );
        }
        if let Some(cpu) = self.rt.cpu
            && cpu >= rtsys::CPU_SET_CAPACITY
        {
            return bad(
                "rt.cpu",
                format!(
                    "must be below {} (the size of a CPU set), got {cpu}",
                    rtsys::CPU_SET_CAPACITY
                ),
            );
        }
        let d = self.rollout.max_duration_s;
        if !(d.is_finite() && d > 0.0 && d <= shm_schema::MAX_TRACE_SAMPLES as f64 * 1e-3) {
            return bad(
                "rollout.max_duration_s",
                format!(
                    "must be in (0, {}] s, got {d}",
                    shm_schema::MAX_TRACE_SAMPLES as f64 * 1e-3
                ),
            );
        }
        if self.status.period_ms == 0 || self.status.period_ms > 10_000 {
            return bad(
                "status.period_ms",
                format!("must be 1–10000, got {}", self.status.period_ms),
            );
        }
        let r = &self.robot_params;
        for (field, v) in [
            ("robot_params.thigh_m", r.thigh_m),
            ("robot_params.shank_m", r.shank_m),
            ("robot_params.mass_kg", r.mass_kg),
            ("robot_params.gravity_mps2", r.gravity_mps2),
            (
                "robot_params.hip_spring_nm_per_rad",
                r.hip_spring_nm_per_rad,
            ),
            (
                "robot_params.knee_spring_nm_per_rad",
                r.knee_spring_nm_per_rad,
            ),
            (
                "robot_params.drive_max_velocity_radps",
                r.drive_max_velocity_radps,
            ),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(field, format!("must be positive and finite, got {v}"));
            }
        }
        for (field, [lo, hi]) in [
            ("robot_params.hip_range_rad", r.hip_range_rad),
            ("robot_params.knee_range_rad", r.knee_range_rad),
        ] {
            if !(lo.is_finite()
                && hi.is_finite()
                && lo < hi
                && hi - lo <= 2.0 * std::f64::consts::PI)
            {
                return bad(
                    field,
                    format!(
                        "must be [min, max] with min < max, finite, at most a turn; got [{lo}, {hi}]"
                    ),
                );
            }
        }
        if !(r.range_margin_rad.is_finite() && (0.0..=0.5).contains(&r.range_margin_rad)) {
            return bad(
                "robot_params.range_margin_rad",
                format!("must be 0–0.5 rad, got {}", r.range_margin_rad),
            );
        }
        if !(r.foot_radius_m.is_finite() && r.foot_radius_m >= 0.0) {
            return bad(
                "robot_params.foot_radius_m",
                format!("must be a non-negative number, got {}", r.foot_radius_m),
            );
        }
        self.motion
            .validate(&self.robot_params(), &self.safety_limits(), path)?;
        let c = &self.calibration;
        let limits = self.safety_limits();
        let (h, k) = (limits.hip_range_rad, limits.knee_range_rad);
        let [rh, rk] = c.reference_rad;
        if !(rh.is_finite() && rk.is_finite() && rh >= h.0 && rh <= h.1 && rk >= k.0 && rk <= k.1) {
            return bad(
                "calibration.reference_rad",
                format!("[{rh}, {rk}] is outside the joint ranges (hip {h:?}, knee {k:?} rad)"),
            );
        }
        if !(c.still_radps.is_finite() && c.still_radps > 0.0) {
            return bad(
                "calibration.still_radps",
                format!("must be positive and finite, got {}", c.still_radps),
            );
        }
        self.can.validate(path)
    }

    /// The controllers' safety limits on this robot (the drives' velocity limit; the joint
    /// ranges are controller-core's).
    pub fn safety_limits(&self) -> controller_core::safety::SafetyLimits {
        super::executor::robot_limits(&self.robot_params())
    }

    /// The daemon's slow-motion settings on this robot.
    pub fn motion_config(&self) -> super::motion::MotionConfig {
        self.motion.motion_config(&self.robot_params())
    }

    /// The controllers' view of the robot.
    pub fn robot_params(&self) -> RobotParams {
        let r = &self.robot_params;
        RobotParams {
            geometry: LegGeometry {
                l1_m: r.thigh_m,
                l2_m: r.shank_m,
                r_foot_m: r.foot_radius_m,
            },
            mass_kg: r.mass_kg,
            gravity_mps2: r.gravity_mps2,
            spring_nm_per_rad: Joints::new(r.hip_spring_nm_per_rad, r.knee_spring_nm_per_rad),
            drive_max_velocity_radps: r.drive_max_velocity_radps,
            hip_range_rad: (r.hip_range_rad[0], r.hip_range_rad[1]),
            knee_range_rad: (r.knee_range_rad[0], r.knee_range_rad[1]),
            range_margin_rad: r.range_margin_rad,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shipped example config (deploy/leg0.toml) is valid and says what the defaults are.
    #[test]
    fn the_deploy_example_is_valid_and_matches_the_defaults() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/leg0.toml");
        let c = DaemonConfig::load(Path::new(path)).expect("a valid example");
        let d = DaemonConfig::default();
        // the file spells out what the defaults leave to the profile
        assert_eq!(c.can.master(), d.can.master());
        assert_eq!(c.can.conversion_params(), d.can.conversion_params());
        assert_eq!(
            (&c.can.iface, c.can.bitrate_bit_s),
            (&d.can.iface, d.can.bitrate_bit_s)
        );
        assert_eq!(c.robot_params, d.robot_params);
        assert_eq!(c.rollout, d.rollout);
        assert_eq!(c.status, d.status);
        assert_eq!(c.motion, d.motion);
        assert_eq!(c.calibration, d.calibration);
    }

    fn refusal(text: &str) -> (String, String) {
        let c: DaemonConfig = toml::from_str(text).expect("parses");
        match c.validate("daemon.toml") {
            Err(e @ ConfigError::Invalid { field, .. }) => (field.to_string(), e.to_string()),
            other => panic!("{text:?}: {other:?}"),
        }
    }

    /// `[rt] cpu` went unchecked to `CPU_SET`, which panics for a CPU ≥ CPU_SETSIZE; the config
    /// refuses it with the file and the field, and accepts the last CPU a set can name.
    #[test]
    fn a_cpu_beyond_the_cpu_set_is_refused() {
        let max = rtsys::CPU_SET_CAPACITY;
        for cpu in [max, max + 1, 1 << 40] {
            let (field, m) = refusal(&format!("[rt]\ncpu = {cpu}\n"));
            assert_eq!(field, "rt.cpu");
            assert!(
                m.contains("daemon.toml") && m.contains(&cpu.to_string()) && m.contains("below"),
                "{m}"
            );
        }
        let c: DaemonConfig =
            toml::from_str(&format!("[rt]\ncpu = {}\n", max - 1)).expect("parses");
        c.validate("daemon.toml").expect("the last CPU of a set");
    }

    /// The priority range ends at [`MAX_RT_PRIORITY`]: above it is refused, at it accepted.
    #[test]
    fn priorities_above_the_maximum_are_refused() {
        for p in [0, MAX_RT_PRIORITY + 1, 99] {
            let (field, m) = refusal(&format!("[rt]\npriority = {p}\n"));
            assert_eq!(field, "rt.priority");
            assert!(m.contains(&format!("1–{MAX_RT_PRIORITY}")), "{m}");
        }
        let c: DaemonConfig =
            toml::from_str(&format!("[rt]\npriority = {MAX_RT_PRIORITY}\n")).expect("parses");
        c.validate("daemon.toml").expect("the maximum priority");
    }

    #[test]
    fn the_io_threads_priority_is_below_the_rt_threads() {
        for (rt, io) in [(80, 80), (80, 90), (10, -1)] {
            let (field, m) = refusal(&format!("[rt]\npriority = {rt}\nio_priority = {io}\n"));
            assert_eq!(field, "rt.io_priority", "{m}");
        }
        for io in [0, 79] {
            let c: DaemonConfig =
                toml::from_str(&format!("[rt]\npriority = 80\nio_priority = {io}\n"))
                    .expect("parses");
            c.validate("daemon.toml").expect("below the RT thread's");
        }
    }

    /// The unit file grants the RT thread exactly the highest priority the config accepts: a
    /// lower `LimitRTPRIO=` makes a valid config fail at `pthread_setschedparam` on the robot
    /// (it was 90 while the config accepted 99), a higher one grants more than is ever used.
    #[test]
    fn the_units_rtprio_limit_is_the_configs_maximum() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../deploy/rt-daemon@.service");
        let unit = std::fs::read_to_string(path).expect("the unit file");
        let limits: Vec<&str> = unit
            .lines()
            .filter_map(|l| l.trim().strip_prefix("LimitRTPRIO="))
            .collect();
        assert_eq!(limits.len(), 1, "{path}: one LimitRTPRIO= line: {limits:?}");
        let limit: i32 = limits[0].trim().parse().expect("LimitRTPRIO is a number");
        assert_eq!(limit, MAX_RT_PRIORITY, "{path}");
    }
}
