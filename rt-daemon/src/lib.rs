//! The leg's real-time daemon as a library: backends (the in-process simulator, the CANopen
//! drives), scripted simulation scenarios, the 1 kHz loop and its iceoryx2 I/O.
#![warn(missing_docs)]

pub mod alloc_count;
pub mod backend;
pub mod can;
pub mod ctl;
pub mod daemon;
pub mod probe;
pub mod report;
pub mod rollout;
pub mod scenario;
pub mod sim;
pub mod trace_csv;

/// `rt-daemon --version`: this crate's version and the IPC schema it speaks, e.g. `0.1.0 (IPC
/// schema 8)` (clap's `#[command(version = rt_daemon::VERSION_WITH_SCHEMA)]`).
/// `scripts/scarleth-link` on the robot PC reads the schema from it to name the services it
/// bridges, so the ` (IPC schema N)` part is an interface ([`shm_schema::version_with_schema`]).
pub const VERSION_WITH_SCHEMA: &str = shm_schema::version_with_schema!();
