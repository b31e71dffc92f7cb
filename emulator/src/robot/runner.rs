//! The `leg-emulator` process: the emulator on a SocketCAN interface until SIGINT/SIGTERM.
//!
//! No real-time code of its own (the vcan tests run it under `chrt -f 85` in their guest): each
//! turn receives everything pending (non-blocking), hands it to the emulator with the time,
//! polls the nodes, logs what happened, and waits up to 1 ms for the next frame (poll(2): a
//! SYNC wakes it at once, where a sleep between non-blocking reads would first wait out its
//! timer), or 100 µs while answers wait for room in a full transmit queue.
//! The robot's time is the master's SYNC, not this loop's, so a late turn only delays
//! answers, it does not change the physics.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use canopen::bus::CanBus;
use canopen::socket::{SocketBus, SocketBusError};

use super::{Emulator, EmulatorConfig, EmulatorError};

/// How long a turn waits for a frame when there is nothing to do (a frame ends the wait at
/// once; the nodes' timers — heartbeats, watchdogs — need a turn at least this often).
const IDLE: Duration = Duration::from_millis(1);
/// How long a turn sleeps while answers wait for room in a full transmit queue.
const RETRY: Duration = Duration::from_micros(100);
/// Bus errors logged one by one before they are only counted.
const LOGGED_BUS_ERRORS: u64 = 20;

/// Why the emulator process stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The emulator could not be set up, or its simulation diverged.
    #[error(transparent)]
    Emulator(#[from] EmulatorError),
    /// The CAN interface could not be opened.
    #[error(transparent)]
    Open(SocketBusError),
    /// The signal handlers could not be installed.
    #[error("cannot install the SIGINT/SIGTERM handlers: {0}")]
    Signals(std::io::Error),
}

/// Counts bus errors, logging the first few.
#[derive(Debug, Default)]
struct BusErrors {
    count: u64,
}

impl BusErrors {
    fn note(&mut self, what: &str, error: &SocketBusError) {
        self.count += 1;
        if self.count <= LOGGED_BUS_ERRORS {
            eprintln!("leg-emulator: {what}: {error}");
        }
        if self.count == LOGGED_BUS_ERRORS {
            eprintln!("leg-emulator: further bus errors are only counted");
        }
    }
}

/// Runs the emulator on `iface` until SIGINT or SIGTERM.
pub fn run_on_socketcan(config: EmulatorConfig, iface: &str) -> Result<(), RunError> {
    let faults: Vec<String> = config.faults.iter().map(|f| f.to_string()).collect();
    let fault_after_ms = config.fault_after_us / 1000;
    let mut emulator = Emulator::new(config)?;
    let mut bus = SocketBus::open(iface).map_err(RunError::Open)?;
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, Arc::clone(&stop)).map_err(RunError::Signals)?;
    }
    let sim = emulator.simulator();
    eprintln!(
        "leg-emulator: on {iface}: drives 1 (hip), 2 (knee), encoder 3; model {}; \
         standing at z = {:.3} m; faults {} ({} ms after operation enabled)",
        sim.model().name,
        sim.state().z,
        if faults.is_empty() {
            "none".to_string()
        } else {
            faults.join(", ")
        },
        fault_after_ms,
    );
    let start = Instant::now();
    let now_us = || u64::try_from(start.elapsed().as_micros()).unwrap_or(u64::MAX);
    let mut errors = BusErrors::default();
    while !stop.load(Ordering::Relaxed) {
        let mut busy = false;
        loop {
            match bus.try_recv() {
                Ok(Some(frame)) => {
                    busy = true;
                    emulator.on_frame(&frame, now_us())?;
                }
                Ok(None) => break,
                Err(error) => {
                    errors.note("receive", &error);
                    break;
                }
            }
        }
        if let Err(error) = emulator.poll(now_us(), &mut bus) {
            errors.note("send", &error);
        }
        for event in emulator.take_events() {
            eprintln!("leg-emulator: {event}");
        }
        if emulator.has_unsent() {
            // the transmit queue was full: try again soon, not after the next frame
            std::thread::sleep(RETRY);
        } else if !busy && let Err(error) = bus.wait_readable(IDLE) {
            errors.note("wait", &error);
            std::thread::sleep(IDLE);
        }
    }
    eprintln!(
        "leg-emulator: stopped after {} SYNCs ({:.3} s simulated), {} bus errors",
        emulator.syncs(),
        emulator.simulator().time_s(),
        errors.count
    );
    Ok(())
}
