//! The joints' zero offsets: how they are taken, kept and trusted.
//!
//! **Why.** The robot's encoders are incremental (the EPOS2's motor encoder and its encoder-2
//! counter for the joint, `canopen/README.md`): they read 0 wherever the leg was when the drive
//! was powered on. Every angle the controllers use, the kinematics, the foot height, the
//! contact detection (the knee spring's deflection) and the joint ranges, needs the offset from
//! that zero to the robot's.
//!
//! **How (`ctl calibrate`).** The operator hangs the leg free in a known reference pose
//! (`[calibration] reference_rad`: e.g. straight down, the knee on its extension stop, or a
//! jig) with the drives not enabled, so that no spring carries a load and motor and joint are
//! at the same angle. The daemon then takes, per joint, the offsets that make the motor and the
//! joint encoder read the reference: `offset = reference − reading`. It refuses while the
//! drives hold the leg (a loaded spring would put the deflection into the motor's zero) or the
//! leg moves. Not chosen: the leg standing on the ground (the springs carry the body, and the
//! pose is only known through the same angles); hard-stop homing in the EPOS2's homing mode (it
//! finds the motor's stop through the spring: off by the deflection the homing current winds
//! up, and it writes homing objects and modes the drive profile deliberately never writes).
//!
//! **Kept.** In `<state dir>/<robot>.calibration.toml`, written atomically by the I/O thread,
//! with the date, the robot, the reference and the drives' identity (format and version checked
//! at load like the state file's: a damaged or foreign file starts the daemon in fault, the file
//! kept as `….bad`).
//!
//! **Trusted.** Offsets of incremental encoders are only good while the counters kept counting:
//! a drive powered off and on counts from a new zero. At start a stored calibration is
//! [`CalibrationState::Checking`] until the backend says whether the drives kept power since a
//! master configured them ([`crate::backend::Backend::counters_kept`]; CAN: the drives heard
//! producing heartbeats before the boot's NMT reset, which a power cycle switches off), then
//! `Calibrated` or `Dropped`; a drive that boots again while the daemon runs drops it too.
//! Until it is `Calibrated`, the robot refuses rollouts and motions.

use controller_core::{Joints, Sensors};
use serde::{Deserialize, Serialize};
use shm_schema::CalibrationState;
use std::path::{Path, PathBuf};

/// The `format` field of every calibration file.
pub const FORMAT: &str = "rt-daemon-calibration";
/// The version of the layout below.
pub const VERSION: u32 = 1;

/// Offsets added to the drives' readings, rad (joint side).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Offsets {
    /// Motor angles' offsets (hip, knee).
    pub motor_rad: Joints,
    /// Joint encoders' offsets (hip, knee).
    pub joint_rad: Joints,
}

impl Offsets {
    /// The offsets that make `raw` (an uncalibrated reading of the leg in the reference pose,
    /// unloaded) read `reference` on both motors and both joints.
    pub fn from_reference(raw: &Sensors, reference: Joints) -> Self {
        Self {
            motor_rad: Joints::new(
                reference.hip - raw.motor_rad.hip,
                reference.knee - raw.motor_rad.knee,
            ),
            joint_rad: Joints::new(
                reference.hip - raw.joint_rad.hip,
                reference.knee - raw.joint_rad.knee,
            ),
        }
    }

    /// `s` calibrated (positions only: velocities do not change with a zero).
    pub fn apply(&self, s: &mut Sensors) {
        s.motor_rad.hip += self.motor_rad.hip;
        s.motor_rad.knee += self.motor_rad.knee;
        s.joint_rad.hip += self.joint_rad.hip;
        s.joint_rad.knee += self.joint_rad.knee;
    }

    /// The four numbers in the status's order: hip motor, hip joint, knee motor, knee joint.
    pub fn words(&self) -> [f64; 4] {
        [
            self.motor_rad.hip,
            self.joint_rad.hip,
            self.motor_rad.knee,
            self.joint_rad.knee,
        ]
    }

    /// From [`Offsets::words`].
    pub fn from_words(w: [f64; 4]) -> Self {
        Self {
            motor_rad: Joints::new(w[0], w[2]),
            joint_rad: Joints::new(w[1], w[3]),
        }
    }

    /// All four finite.
    pub fn is_finite(&self) -> bool {
        self.motor_rad.is_finite() && self.joint_rad.is_finite()
    }
}

/// Why `calibrate` was refused (the status's `calibration_refusal`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum Refusal {
    /// The drives hold the leg: a loaded spring would go into the motors' zero.
    DrivesHold = 1,
    /// The leg moves.
    Moving = 2,
    /// No sensor reading yet (the bus is booting).
    NoReading = 3,
    /// A rollout runs.
    Running = 4,
    /// A fault is latched.
    Faulted = 5,
}

impl Refusal {
    /// The refusal of a status code (`None` for 0 or an unknown one).
    pub fn from_code(code: u32) -> Option<Refusal> {
        Some(match code {
            1 => Refusal::DrivesHold,
            2 => Refusal::Moving,
            3 => Refusal::NoReading,
            4 => Refusal::Running,
            5 => Refusal::Faulted,
            _ => return None,
        })
    }

    /// What the operator does about it.
    pub fn text(self) -> &'static str {
        match self {
            Refusal::DrivesHold => {
                "the drives hold the leg: `ctl disable` first, so that no spring carries a load"
            }
            Refusal::Moving => "the leg moves: let it come to rest in the reference pose",
            Refusal::NoReading => "no sensor reading yet: wait for the bus to come up",
            Refusal::Running => "a rollout runs: stop first",
            Refusal::Faulted => "a fault is latched: reset first",
        }
    }
}

/// The `[calibration]` table.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CalibrationSection {
    /// The reference pose (hip, knee) the leg hangs in when calibrated, rad.
    pub reference_rad: [f64; 2],
    /// Fastest a joint or motor may move during `calibrate`, rad/s.
    pub still_radps: f64,
}

impl Default for CalibrationSection {
    fn default() -> Self {
        Self {
            // hanging straight down, the knee on its extension stop (the default range's end)
            reference_rad: [0.0, -0.05],
            still_radps: 0.05,
        }
    }
}

impl CalibrationSection {
    /// The reference pose.
    pub fn reference(&self) -> Joints {
        Joints::new(self.reference_rad[0], self.reference_rad[1])
    }
}

/// The file's contents.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationRecord {
    /// Always [`FORMAT`].
    pub format: String,
    /// [`VERSION`].
    pub version: u32,
    /// The robot.
    pub robot: String,
    /// How it was taken (`reference-pose`).
    pub method: String,
    /// The reference pose (hip, knee), rad.
    pub reference_rad: [f64; 2],
    /// The offsets: hip motor, hip joint, knee motor, knee joint, rad.
    pub offsets_rad: [f64; 4],
    /// The drives' identity when it was taken (vendor, product, revision, firmware of the hip's
    /// then the knee's drive; zeros where not read).
    pub drives: [u32; 8],
    /// When, ms since the Unix epoch.
    pub taken_unix_ms: u64,
    /// When, for people (UTC, RFC 3339; not read back).
    pub taken_utc: String,
}

impl CalibrationRecord {
    /// A record of `offsets` taken now.
    pub fn new(robot: &str, reference: Joints, offsets: &Offsets, drives: [u32; 8]) -> Self {
        let now = std::time::SystemTime::now();
        let ms = now
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_millis() as u64);
        Self {
            format: FORMAT.into(),
            version: VERSION,
            robot: robot.into(),
            method: "reference-pose".into(),
            reference_rad: [reference.hip, reference.knee],
            offsets_rad: offsets.words(),
            drives,
            taken_unix_ms: ms,
            taken_utc: utc_text(ms),
        }
    }

    /// The offsets.
    pub fn offsets(&self) -> Offsets {
        Offsets::from_words(self.offsets_rad)
    }
}

/// `ms` since the Unix epoch as `YYYY-MM-DDTHH:MM:SSZ`.
pub fn utc_text(ms: u64) -> String {
    let secs = ms / 1000;
    let (days, rem) = (secs / 86_400, secs % 86_400);
    // days since 1970-01-01 to a civil date (Howard Hinnant's algorithm)
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem % 3600 / 60,
        rem % 60
    )
}

/// Why a calibration file cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum CalibrationFileError {
    /// It cannot be read (other than not existing).
    #[error("{path}: cannot read the calibration file: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// It does not parse.
    #[error("{path}: damaged calibration file: {source}")]
    Damaged {
        /// The file.
        path: PathBuf,
        /// The parser's message.
        source: toml::de::Error,
    },
    /// It parses, but is not this daemon's (or holds numbers no robot has).
    #[error("{path}: not this daemon's calibration file: {problem}")]
    Foreign {
        /// The file.
        path: PathBuf,
        /// What does not match.
        problem: String,
    },
    /// It cannot be written.
    #[error("{path}: cannot write the calibration file: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
}

/// The calibration file of `robot` in `dir`.
pub fn path_in(dir: &Path, robot: &str) -> PathBuf {
    dir.join(format!("{robot}.calibration.toml"))
}

/// Reads the calibration file: `Ok(None)` when there is none.
pub fn load(path: &Path, robot: &str) -> Result<Option<CalibrationRecord>, CalibrationFileError> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(source) => {
            return Err(CalibrationFileError::Read {
                path: path.into(),
                source,
            });
        }
    };
    let r: CalibrationRecord =
        toml::from_str(&text).map_err(|source| CalibrationFileError::Damaged {
            path: path.into(),
            source,
        })?;
    let foreign = |problem: String| {
        Err(CalibrationFileError::Foreign {
            path: path.into(),
            problem,
        })
    };
    if r.format != FORMAT {
        return foreign(format!("format `{}`, expected `{FORMAT}`", r.format));
    }
    if r.version != VERSION {
        return foreign(format!(
            "version {}, this daemon reads {VERSION}",
            r.version
        ));
    }
    if r.robot != robot {
        return foreign(format!("robot `{}`, this daemon serves `{robot}`", r.robot));
    }
    if r.method != "reference-pose" {
        return foreign(format!("method `{}` (reference-pose)", r.method));
    }
    if !r.offsets().is_finite() || !r.reference_rad.iter().all(|v| v.is_finite()) {
        return foreign("offsets or reference not finite".into());
    }
    Ok(Some(r))
}

/// Writes `record` to `path` atomically.
pub fn write(path: &Path, record: &CalibrationRecord) -> Result<(), CalibrationFileError> {
    let err = |source| CalibrationFileError::Write {
        path: path.into(),
        source,
    };
    let text = toml::to_string(record).map_err(|e| err(std::io::Error::other(e)))?;
    super::atomic_file::write_text_atomic(
        path,
        "# rt-daemon's joint calibration (rt-daemon ctl calibrate); written by the daemon, do not edit\n",
        &text,
    )
    .map_err(err)
}

/// What the executor knows of its calibration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Calibration {
    /// The state.
    pub state: CalibrationState,
    /// The offsets in use (applied in `Checking` too, where the robot refuses to move).
    pub offsets: Option<Offsets>,
    /// The backend's count of counter restarts when the offsets were taken or trusted: a
    /// later restart drops them.
    pub restarts_at: u32,
}

impl Calibration {
    /// A start with `stored` offsets (or none) on a backend that is a simulation or not.
    pub fn at_start(stored: Option<Offsets>, simulated: bool) -> Self {
        match (stored, simulated) {
            (Some(o), _) => Self {
                state: CalibrationState::Checking,
                offsets: Some(o),
                restarts_at: 0,
            },
            (None, true) => Self {
                state: CalibrationState::NotNeeded,
                offsets: None,
                restarts_at: 0,
            },
            (None, false) => Self {
                state: CalibrationState::None,
                offsets: None,
                restarts_at: 0,
            },
        }
    }

    /// Offsets taken now, with the backend's count of counter restarts.
    pub fn taken(offsets: Offsets, restarts: u32) -> Self {
        Self {
            state: CalibrationState::Calibrated,
            offsets: Some(offsets),
            restarts_at: restarts,
        }
    }

    /// Follows the backend: a stored calibration is trusted if the counters kept counting since
    /// it could have been taken (`kept`; `None`: not known yet) and dropped if not; one in use
    /// is dropped when the count of counter restarts moves on.
    pub fn follow_counters(&mut self, kept: Option<bool>, restarts: u32) {
        let drop = match (self.state, kept) {
            (CalibrationState::Checking, Some(true)) => {
                self.state = CalibrationState::Calibrated;
                self.restarts_at = restarts;
                false
            }
            (CalibrationState::Checking, Some(false)) => true,
            (CalibrationState::Calibrated, _) => restarts != self.restarts_at,
            _ => false,
        };
        if drop {
            self.state = CalibrationState::Dropped;
            self.offsets = None;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offsets_make_the_reference_read_as_the_reference() {
        let raw = Sensors {
            joint_rad: Joints::new(0.31, -1.7),
            motor_rad: Joints::new(-2.0, 0.4),
            ..Default::default()
        };
        let reference = Joints::new(0.0, -0.05);
        let o = Offsets::from_reference(&raw, reference);
        let mut s = raw;
        o.apply(&mut s);
        for (got, want) in [
            (s.joint_rad.hip, reference.hip),
            (s.joint_rad.knee, reference.knee),
            (s.motor_rad.hip, reference.hip),
            (s.motor_rad.knee, reference.knee),
        ] {
            assert!((got - want).abs() < 1e-12, "{got} vs {want}");
        }
        assert_eq!(Offsets::from_words(o.words()), o);
    }

    #[test]
    fn a_written_file_reads_back_and_bad_ones_are_refused() {
        let dir = tempfile::tempdir().expect("a directory");
        let path = path_in(dir.path(), "leg0");
        assert!(matches!(load(&path, "leg0"), Ok(None)));
        let o = Offsets {
            motor_rad: Joints::new(0.1, 0.2),
            joint_rad: Joints::new(-0.3, 0.4),
        };
        let r = CalibrationRecord::new("leg0", Joints::new(0.0, -0.05), &o, [7; 8]);
        write(&path, &r).expect("written");
        let back = load(&path, "leg0").expect("readable").expect("there");
        assert_eq!(back, r);
        assert_eq!(back.offsets(), o);
        assert!(matches!(
            load(&path, "leg1"),
            Err(CalibrationFileError::Foreign { .. })
        ));
        std::fs::write(&path, "offsets_rad = [").expect("written");
        assert!(matches!(
            load(&path, "leg0"),
            Err(CalibrationFileError::Damaged { .. })
        ));
        let text = toml::to_string(&CalibrationRecord {
            version: 2,
            ..r.clone()
        })
        .expect("serialises");
        std::fs::write(&path, text).expect("written");
        assert!(matches!(
            load(&path, "leg0"),
            Err(CalibrationFileError::Foreign { .. })
        ));
    }

    #[test]
    fn a_stored_calibration_is_trusted_only_if_the_counters_kept_counting() {
        let o = Some(Offsets::default());
        let mut c = Calibration::at_start(o, false);
        assert_eq!(c.state, CalibrationState::Checking);
        c.follow_counters(None, 0);
        assert_eq!(c.state, CalibrationState::Checking);
        c.follow_counters(Some(true), 0);
        assert_eq!(c.state, CalibrationState::Calibrated);
        c.follow_counters(Some(true), 0);
        assert_eq!(c.state, CalibrationState::Calibrated);
        // a drive booted again
        c.follow_counters(Some(false), 1);
        assert_eq!((c.state, c.offsets), (CalibrationState::Dropped, None));
        let mut fresh = Calibration::at_start(o, false);
        fresh.follow_counters(Some(false), 0);
        assert_eq!(fresh.state, CalibrationState::Dropped);
        // taken on drives just powered on (their verdict: not kept since a configuration):
        // good until one of them restarts
        let mut now = Calibration::taken(Offsets::default(), 0);
        now.follow_counters(Some(false), 0);
        assert_eq!(now.state, CalibrationState::Calibrated);
        now.follow_counters(Some(false), 1);
        assert_eq!(now.state, CalibrationState::Dropped);
        assert_eq!(
            Calibration::at_start(None, true).state,
            CalibrationState::NotNeeded
        );
        assert_eq!(
            Calibration::at_start(None, false).state,
            CalibrationState::None
        );
    }

    #[test]
    fn dates_are_utc() {
        assert_eq!(utc_text(0), "1970-01-01T00:00:00Z");
        assert_eq!(utc_text(1_797_942_962_543), "2026-12-22T12:36:02Z");
        assert_eq!(utc_text(951_782_400_000), "2000-02-29T00:00:00Z");
    }
}
