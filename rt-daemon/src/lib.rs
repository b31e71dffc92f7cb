//! The leg's real-time daemon as a library: backends (the in-process simulator, later the CAN
//! drives), scripted simulation scenarios, and — with the IPC issue — the 1 kHz loop.
#![warn(missing_docs)]

pub mod alloc_count;
pub mod backend;
pub mod daemon;
pub mod rollout;
pub mod scenario;
pub mod sim;
pub mod trace_csv;
