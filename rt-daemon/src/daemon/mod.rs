//! The daemon proper: the 1 kHz RT thread, the iceoryx2 I/O thread, and what they share.
//!
//! ```text
//! learner ──(iceoryx2: requests, commands)──▶ I/O thread ──(mailbox)──▶ RT thread ──▶ backend
//!         ◀──(iceoryx2: traces, status)───────┘          ◀──(trace slot, stats)──┘
//! ```
//! The RT thread never calls iceoryx2, never logs and never allocates after start; the I/O
//! thread owns the ports, validates everything it receives and publishes what the RT thread
//! hands over.

pub mod config;
pub mod executor;
pub mod handoff;
// pub mod io;
pub mod rt;
pub mod rtsys;
pub mod sd_notify;
pub mod stats;
