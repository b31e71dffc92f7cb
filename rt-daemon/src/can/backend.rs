//! [`CanBackend`]: the RT loop's [`Backend`] on a CANopen bus. Per 1 ms tick: `read` takes
//! every frame that arrived since the last SYNC (non-blocking) into the master and turns the
//! latest positions into sensors; `write` sets the drives' target velocities; `advance` runs
//! the master's cycle (RPDOs, SYNC, boot traffic), which the drives answer before the next
//! tick. A fault of the bus or a node is reported once, by the `read` of the tick it was found
//! in, which sends the master's safe state (zero velocity, quick stop, SYNC) before it returns;
//! the safe state stays until [`Backend::reset`]. [`Backend::request_drives`] passes enable,
//! disable and e-stop to the master, which carries them out in the next cycle; `prepare` refuses
//! a rollout unless every drive is in operation enabled with Enable requested. Received frames the adapter cannot use (error
//! frames short of bus-off, remote or 29-bit frames of other devices) are counted, not faults.

use super::sensors::SensorEstimator;
use crate::backend::{Backend, DriveRequest, StartPose};
use canopen::bus::{BusError, BusErrorKind, CanBus};
use canopen::master::{self, Master, MasterConfig, MasterFault, MasterState};
use canopen::units::{Conversions, Joint};
use controller_core::{Command, Sensors};

/// Why the CAN backend failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum CanBackendError {
    /// The master is in its safe state.
    #[error("CAN: {0}")]
    Fault(MasterFault),
    /// A rollout was asked for before every drive is in operation enabled.
    #[error("CAN: the drives are not in operation enabled yet (booting)")]
    NotOperational,
    /// A rollout was asked for while the drives are held short of operation enabled by a
    /// disable or e-stop request.
    #[error("CAN: the drives are held disabled ({0:?} requested)")]
    Held(DriveRequest),
}

/// Counts of the adapter's own (frames it could not send or lost).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct AdapterCounters {
    /// Frames not sent because the transmit queue was full.
    pub send_dropped: u64,
    /// Receive overruns reported by the bus.
    pub overruns: u64,
    /// Received frames refused by the adapter (error frames short of bus-off, remote or
    /// 29-bit frames of other devices).
    pub refused_frames: u64,
}

/// The drives and the encoder on `B`.
pub struct CanBackend<B: CanBus> {
    bus: B,
    master: Master,
    conv: Conversions,
    estimator: SensorEstimator,
    last: Sensors,
    reported: bool,
    counters: AdapterCounters,
}

impl<B: CanBus> CanBackend<B> {
    /// A backend on `bus` with these unit conversions and master settings; the master boots
    /// the bus in its first cycles.
    pub fn new(bus: B, conv: Conversions, config: MasterConfig) -> Self {
        Self {
            bus,
            master: Master::new(config),
            conv,
            estimator: SensorEstimator::new(conv, crate::daemon::executor::DT_S),
            last: Sensors::default(),
            reported: false,
            counters: AdapterCounters::default(),
        }
    }

    /// The master (state, fault, counters).
    pub fn master(&self) -> &Master {
        &self.master
    }

    /// The adapter's counters.
    pub fn counters(&self) -> AdapterCounters {
        self.counters
    }

    fn bus_error(&mut self, e: &B::Error) {
        let c = &mut self.counters;
        match e.kind() {
            BusErrorKind::WouldBlock => c.send_dropped = c.send_dropped.saturating_add(1),
            BusErrorKind::Overrun => c.overruns = c.overruns.saturating_add(1),
            BusErrorKind::Frame => c.refused_frames = c.refused_frames.saturating_add(1),
            _ => self.master.bus_failed(),
        }
    }
}

impl<B: CanBus> Backend for CanBackend<B> {
    type Error = CanBackendError;
    const SIMULATED: bool = false;
    type Snapshot = ();

    fn snapshot(&self) -> Option<()> {
        None
    }

    fn restore(&mut self, _: &()) {}

    fn prepare(
        &mut self,
        _pose: &StartPose,
        _compensation_force_n: f64,
    ) -> Result<(), Self::Error> {
        // the controller's prepare phase moves the leg; the payload springs are mechanical
        match self.master.state() {
            MasterState::Operational => Ok(()),
            MasterState::Fault(f) => Err(CanBackendError::Fault(f)),
            MasterState::Booting if self.master.drive_request() == master::DriveRequest::Enable => {
                Err(CanBackendError::NotOperational)
            }
            MasterState::Booting | MasterState::Standby => Err(CanBackendError::Held(from_master(
                self.master.drive_request(),
            ))),
        }
    }

    fn read(&mut self) -> Result<Sensors, Self::Error> {
        loop {
            match self.bus.try_recv() {
                Ok(Some(frame)) => self.master.receive(&frame),
                Ok(None) => break,
                Err(e) => {
                    self.bus_error(&e);
                    if !matches!(e.kind(), BusErrorKind::Overrun | BusErrorKind::Frame) {
                        break;
                    }
                }
            }
        }
        if let Some(f) = self.master.fault() {
            if !self.reported {
                self.reported = true;
                // the safe state goes out now: the RT loop skips this tick's write and advance
                // after an error
                let _ = self.advance();
                return Err(CanBackendError::Fault(f));
            }
            return Ok(self.last);
        }
        if let Some(s) = self.estimator.update(&self.master.readings()) {
            self.last = s;
        }
        Ok(self.last)
    }

    fn write(&mut self, cmd: &Command) -> Result<(), Self::Error> {
        // a command the bus cannot carry (NaN, beyond i32) stops that joint: the controllers
        // never command more than the drives' limit, so this is a fault of theirs
        let v = |j: Joint, w: f64| self.conv.velocity_to_drive(j, w).unwrap_or(0);
        let target = [
            v(Joint::Hip, cmd.w_des_radps.hip),
            v(Joint::Knee, cmd.w_des_radps.knee),
        ];
        self.master.set_target_velocity(target);
        Ok(())
    }

    fn advance(&mut self) -> Result<(), Self::Error> {
        let mut failed: Option<B::Error> = None;
        let bus = &mut self.bus;
        let mut dropped = 0;
        self.master.cycle(&mut |frame| {
            if failed.is_some() {
                return;
            }
            if let Err(e) = bus.try_send(&frame) {
                if e.kind() == BusErrorKind::WouldBlock {
                    dropped += 1;
                } else {
                    failed = Some(e);
                }
            }
        });
        self.counters.send_dropped = self.counters.send_dropped.saturating_add(dropped);
        if let Some(e) = failed {
            self.bus_error(&e);
        }
        Ok(())
    }

    fn reset(&mut self) {
        self.master.reset_fault();
        self.estimator.reset();
        // nothing from before the reboot is shown as the robot's
        self.last = Sensors::default();
        self.reported = false;
    }

    fn fault_code(&self) -> u32 {
        self.master.fault().map_or(0, |f| f.code())
    }

    fn fault_detail(&self) -> [u32; 3] {
        self.master.fault().map_or([0; 3], |f| f.detail())
    }

    fn fault_history(&self) -> [u32; 6] {
        self.master
            .error_history()
            .map_or([0; 6], master::ErrorHistory::words)
    }

    fn identity(&self) -> [u32; 8] {
        let mut words = [0; 8];
        let wanted = [
            canopen::profile::VENDOR_ID,
            canopen::profile::PRODUCT_CODE,
            canopen::profile::REVISION,
            canopen::profile::EPOS2_SOFTWARE_VERSION,
        ];
        for (i, n) in self.master.nodes().iter().take(2).enumerate() {
            for (k, object) in wanted.iter().enumerate() {
                if let Some((_, v)) = n.identity.iter().find(|(o, _)| o == object)
                    && let Some(w) = words.get_mut(4 * i + k)
                {
                    *w = *v;
                }
            }
        }
        words
    }

    fn request_drives(&mut self, request: DriveRequest) {
        self.master.request_drives(match request {
            DriveRequest::Enable => master::DriveRequest::Enable,
            DriveRequest::Disable => master::DriveRequest::Disable,
            DriveRequest::QuickStop => master::DriveRequest::QuickStop,
        });
    }

    fn drives_enabled(&self) -> bool {
        self.master.state() == MasterState::Operational
    }

    fn counters_kept(&self) -> Option<bool> {
        self.master.counters_kept()
    }

    fn counter_restarts(&self) -> u32 {
        self.master.reboots()
    }

    fn frames_lost(&self) -> u32 {
        let lost = self
            .counters
            .send_dropped
            .saturating_add(self.counters.overruns);
        u32::try_from(lost).unwrap_or(u32::MAX)
    }

    fn untrusted_input(&self) -> u32 {
        let c = self.master.counters();
        let refused = u32::try_from(self.counters.refused_frames).unwrap_or(u32::MAX);
        c.bad_frames
            .saturating_add(refused)
            .saturating_add(c.unconfigured)
            .saturating_add(c.unexpected_sdo)
            .saturating_add(c.impossible_jumps)
    }
}

/// The backend-agnostic request of the master's.
fn from_master(request: master::DriveRequest) -> DriveRequest {
    match request {
        master::DriveRequest::Enable => DriveRequest::Enable,
        master::DriveRequest::Disable => DriveRequest::Disable,
        master::DriveRequest::QuickStop => DriveRequest::QuickStop,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use canopen::memory_bus::MemoryBus;
    use canopen::profile::DriveProfile;
    use canopen::units::ConversionParams;

    type Bus = MemoryBus<4, 256>;

    fn conv() -> Conversions {
        Conversions::new(ConversionParams::EXAMPLE).expect("valid")
    }

    fn backend(bus: &Bus) -> CanBackend<canopen::memory_bus::Endpoint<'_, 4, 256>> {
        CanBackend::new(
            bus.endpoint(0).expect("endpoint"),
            conv(),
            MasterConfig::for_profile(DriveProfile::Cia402Csv),
        )
    }

    /// The adapter's counts saturate instead of overflowing (set close, then driven past; the
    /// master need not have booted for the adapter to count).
    #[test]
    fn adapter_counters_saturate() {
        let bus = Bus::new();
        let mut b = backend(&bus);
        b.counters.overruns = u64::MAX - 1;
        b.counters.send_dropped = u64::MAX;
        let mut encoder = bus.endpoint(3).expect("endpoint");
        let beat = canopen::frame::Frame::new(0x703, &[0x05]).expect("a heartbeat");
        for _ in 0..3 {
            for _ in 0..300 {
                encoder.try_send(&beat).expect("sent");
            }
            b.read().expect("no fault");
        }
        assert_eq!(b.counters().overruns, u64::MAX);
        assert_eq!(b.frames_lost(), u32::MAX);
        // a bus whose transmit queue is always full and that delivers only error frames
        let mut f = CanBackend::new(
            Flaky { error_frames: 3 },
            conv(),
            MasterConfig::for_profile(DriveProfile::Cia402Csv),
        );
        f.counters.send_dropped = u64::MAX - 1;
        f.counters.refused_frames = u64::MAX - 1;
        f.read().expect("not a fault");
        f.advance().expect("not a fault");
        f.advance().expect("not a fault");
        assert_eq!(f.counters().send_dropped, u64::MAX);
        assert_eq!(f.counters().refused_frames, u64::MAX);
        assert_eq!(f.fault_code(), 0);
        assert_eq!(f.fault_detail(), [0; 3]);
        assert_eq!(f.fault_history(), [0; 6]);
        assert_eq!(f.untrusted_input(), u32::MAX);
    }

    /// The fault's details reach the backend's boundary with its code: an EMCY from the hip
    /// gives its error code, register and manufacturer bytes, which rebuild the same fault.
    #[test]
    fn a_fault_is_reported_with_its_details() {
        let bus = Bus::new();
        let mut b = backend(&bus);
        let mut hip = bus.endpoint(1).expect("endpoint");
        let emcy =
            canopen::frame::Frame::new(0x081, &[0x11, 0x86, 0x21, 1, 2, 3, 4, 5]).expect("an EMCY");
        hip.try_send(&emcy).expect("sent");
        let Err(CanBackendError::Fault(f)) = b.read() else {
            panic!("no fault");
        };
        assert_eq!((b.fault_code(), b.fault_detail()), (f.code(), f.detail()));
        assert_eq!(b.fault_code(), 2 << 8 | 1);
        assert_eq!(b.fault_detail(), [0x21 << 16 | 0x8611, 0x0403_0201, 5]);
        assert_eq!(
            MasterFault::from_parts(b.fault_code(), b.fault_detail()),
            Some(f)
        );
        // the hip never booted: the master reads no history of a drive it has not heard
        // (tests/backend_fault_details.rs reads one from a booted drive)
        assert_eq!(b.fault_history(), [0; 6]);
        b.reset();
        assert_eq!((b.fault_code(), b.fault_detail()), (0, [0; 3]));
        assert_eq!(b.fault_history(), [0; 6]);
    }

    /// A bus error of a given kind.
    #[derive(Debug)]
    struct FlakyError(BusErrorKind);
    impl BusError for FlakyError {
        fn kind(&self) -> BusErrorKind {
            self.0
        }
    }
    /// Every send finds the transmit queue full; the first `error_frames` receives are error
    /// frames, then nothing.
    struct Flaky {
        error_frames: u32,
    }
    impl CanBus for Flaky {
        type Error = FlakyError;
        fn try_send(&mut self, _: &canopen::frame::Frame) -> Result<(), FlakyError> {
            Err(FlakyError(BusErrorKind::WouldBlock))
        }
        fn try_recv(&mut self) -> Result<Option<canopen::frame::Frame>, FlakyError> {
            if self.error_frames == 0 {
                return Ok(None);
            }
            self.error_frames -= 1;
            Err(FlakyError(BusErrorKind::Frame))
        }
    }
}
