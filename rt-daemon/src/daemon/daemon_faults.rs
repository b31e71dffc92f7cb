//! The daemon's own fault bits (above controller-core's `Faults`): what the RT thread latches
//! for the backend, an e-stop, a start, the state file and the joint ranges, and their names.

/// The backend failed (the simulation diverged, the bus failed).
pub const BACKEND: u32 = 1 << 16;
/// An emergency stop was commanded.
pub const ESTOP: u32 = 1 << 17;
/// A rollout could not start (unreachable pose, refused policy).
pub const START: u32 = 1 << 18;
/// The state file could not be written: a latch would not survive a restart.
pub const STATE_FILE: u32 = 1 << 19;
/// The calibrated hip joint went past its range (the angle in the status).
pub const RANGE_HIP: u32 = 1 << 20;
/// The calibrated knee joint went past its range.
pub const RANGE_KNEE: u32 = 1 << 21;

/// The names of the daemon's bits set in `faults`, then controller-core's.
pub fn names(faults: u32) -> impl Iterator<Item = &'static str> {
    const NAMES: [(u32, &str); 11] = [
        (BACKEND, "backend"),
        (ESTOP, "e-stop"),
        (START, "rollout could not start"),
        (STATE_FILE, "state file unwritable"),
        (RANGE_HIP, "hip out of range"),
        (RANGE_KNEE, "knee out of range"),
        (1 << 0, "non-finite sensor"),
        (1 << 1, "over-torque hip"),
        (1 << 2, "over-torque knee"),
        (1 << 3, "non-finite command"),
        (0, ""),
    ];
    let known = NAMES.iter().fold(0, |acc, (bit, _)| acc | bit);
    NAMES
        .into_iter()
        .filter(move |(bit, _)| *bit != 0 && faults & bit != 0)
        .map(|(_, name)| name)
        .chain((faults & !known != 0).then_some("other"))
}
