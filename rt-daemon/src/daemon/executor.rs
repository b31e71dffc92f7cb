//! One rollout, tick by tick, on any backend: the part of the RT loop that knows about tasks.
//! Per tick: read the sensors, step the task's controller from controller-core, write the
//! command, record a [`TraceSample`] into a preallocated buffer, advance. Nothing here
//! allocates: the controllers are plain values, the buffer is the caller's.
//!
//! The offline tools ([`crate::rollout`]) drive the same executor to completion, so the daemon
//! and the tests run one implementation.

use super::calibration::{Calibration, CalibrationSection, Offsets, Refusal};
use super::motion::{Gate, GateStep, Goal, Holder, MotionConfig};
use crate::backend::{Backend, StartPose};
use controller_core::hop::{HopConfig, HopController, HopPhase, HopStep, MAX_STEPS, hop_policy};
use controller_core::jump::{
    JumpConfig, JumpController, JumpPhase, JumpRecord, initial_jump_policy,
};
use controller_core::kinematics::LegGeometry;
use controller_core::motion::PoseCheck;
use controller_core::safety::{Faults, Safety, SafetyLimits};
use controller_core::{Command, Joints, Sensors};
use shm_schema::{
    CalibrationState, MotionKind, Outcome, Rejection, Task, TraceSample, ValidRequest,
};

/// The control tick, s.
pub const DT_S: f64 = 1e-3;

/// What the controllers know of the robot (nominal values: on the hardware twin they differ
/// from the truth on purpose).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotParams {
    /// Segment lengths and foot radius.
    pub geometry: LegGeometry,
    /// Moving mass, kg.
    pub mass_kg: f64,
    /// Gravity, m/s².
    pub gravity_mps2: f64,
    /// Hip and knee spring stiffness, Nm/rad.
    pub spring_nm_per_rad: Joints,
    /// The drives' largest motor velocity, rad/s: the controllers clamp every command to it
    /// (their safety limit), so no command asks a drive for more than it can do.
    pub drive_max_velocity_radps: f64,
    /// The hip's range (min, max), rad: a motor or joint at its end may only move back; on a
    /// calibrated robot a joint past it by more than `range_margin_rad` latches a fault.
    pub hip_range_rad: (f64, f64),
    /// The knee's range (min, max), rad.
    pub knee_range_rad: (f64, f64),
    /// How far past its range a calibrated joint may read before the fault (its end stop's
    /// give, the encoder's noise), rad.
    pub range_margin_rad: f64,
}

impl Default for RobotParams {
    /// The default model's nominal values.
    fn default() -> Self {
        Self {
            geometry: LegGeometry::default(),
            mass_kg: 6.5,
            gravity_mps2: 9.81,
            spring_nm_per_rad: Joints::new(70.0, 70.0),
            // the default model's drives (ETH's StarlETH SEA joint: 10 rad/s)
            drive_max_velocity_radps: 10.0,
            // the default model's joint stops
            hip_range_rad: SafetyLimits::default().hip_range_rad,
            knee_range_rad: SafetyLimits::default().knee_range_rad,
            range_margin_rad: 0.05,
        }
    }
}

/// Phase codes in the trace (the values are [`shm_schema::phase`]).
pub mod phase {
    use super::*;
    pub use shm_schema::phase::*;

    /// Code of a jump phase.
    pub fn jump(p: JumpPhase) -> u32 {
        match p {
            JumpPhase::Prepare => PREPARE,
            JumpPhase::Thrust => THRUST,
            JumpPhase::Flight => FLIGHT,
            JumpPhase::Stopping => STOPPING,
            JumpPhase::Done => DONE,
        }
    }

    /// Code of a hopping phase.
    pub fn hop(p: HopPhase) -> u32 {
        match p {
            HopPhase::Flight => HOP_FLIGHT,
            HopPhase::Stance => STANCE,
        }
    }
}

#[allow(clippy::large_enum_variant)] // both are a few kB, held inline so that a start allocates nothing
enum Controller {
    Jump(JumpController),
    Hop(HopController, u32),
}

/// A rollout in progress.
struct Job {
    task: Task,
    request_id: u64,
    controller: Controller,
    tick: usize,
    max_ticks: usize,
    /// Jumps on a backend with snapshots: the key of this rollout's prepare phase, while it is
    /// being recorded for the cache.
    recording: Option<[u64; 3]>,
    /// Prepare samples to copy in from the cache at the first tick.
    replay: usize,
    /// The request's sensor-noise seed while it is still to be applied (a jump's, at its
    /// thrust); `None` for seed 0 (the model's own noise stream throughout).
    noise_seed: Option<u32>,
    /// The start-pose gate, until it passes (`None` for a start from the prepare cache, whose
    /// state is past it).
    gate: Option<Gate>,
    /// The safety limits of the gate's motion.
    gate_safety: Safety,
    /// A jump's thrust has begun (its start checked once more then).
    thrust_begun: bool,
}

/// The prepare phase of a jump does not depend on the policy (it only uses the settings), and
/// the simulation is deterministic, so its end is the same for every rollout with the same
/// settings. The executor keeps it: the backend's state and the controller's at the start of
/// the tick that began the thrust, and the samples before it (in `Executor::cache_samples`,
/// its own memory, written as each sample is computed: the trace buffer a rollout writes into
/// is shared memory, and what is replayed must not be what another process left there). A later rollout with the same
/// settings restores them and goes straight on, bit for bit the same trace as if it had
/// prepared again (a test checks this) — and 0.43 s of simulation fewer per rollout.
struct PrepareCache<S> {
    key: [u64; 3],
    snapshot: S,
    controller: JumpController,
    samples: usize,
}

/// Longest prepare phase the cache holds, ticks (the controller's prepare timeout is 2 s).
pub const PREPARE_CACHE_TICKS: usize = 3000;

/// Why a rollout cannot start.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum StartError {
    /// The controller refused the policy or settings.
    #[error("the controller refused the policy or the settings")]
    Controller,
    /// The backend could not get to the start pose.
    #[error("the backend cannot reach the start pose")]
    Backend,
    /// The joints are not calibrated (a robot's angles would be wrong).
    #[error("the joints are not calibrated ({})", .0.text())]
    NotCalibrated(CalibrationState),
}

/// What a tick did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TickOutcome {
    /// The rollout goes on.
    Running,
    /// The rollout ended (the last sample is written).
    Finished {
        /// How.
        outcome: Outcome,
        /// Faults the controller latched.
        faults: Faults,
        /// Samples written.
        samples: usize,
        /// Why the start-pose gate rejected it ([`Outcome::Rejected`]; nothing was played).
        rejection: Option<Rejection>,
    },
}

/// Runs rollouts on a backend.
pub struct Executor<B: Backend> {
    /// The backend.
    pub backend: B,
    robot: RobotParams,
    job: Option<Job>,
    /// Longest rollout, ticks.
    pub max_ticks: usize,
    last_jump: Option<JumpRecord>,
    last_hop_steps: heapless::Vec<HopStep, MAX_STEPS>,
    cache: Option<PrepareCache<B::Snapshot>>,
    /// The state at the start of the current prepare tick (candidate for the cache).
    pending: Option<(B::Snapshot, JumpController)>,
    cache_samples: Box<[TraceSample]>,
    /// The leg between rollouts.
    holder: Holder,
    /// The last sensor reading, calibrated (NaN before the first).
    last: Sensors,
    /// The last sensor reading as the backend gave it.
    last_raw: Sensors,
    /// The joints' offsets and whether they are trusted.
    calibration: Calibration,
    /// How `calibrate` takes them.
    calibrating: CalibrationSection,
    /// The joint and the angle of the last range fault (rad).
    range_fault: Option<(controller_core::motion::Joint, f64)>,
}

impl<B: Backend> Executor<B> {
    /// An executor; rollouts are cut at `max_ticks`.
    pub fn new(backend: B, robot: RobotParams, max_ticks: usize) -> Self {
        Self {
            backend,
            robot,
            job: None,
            max_ticks,
            last_jump: None,
            last_hop_steps: heapless::Vec::new(),
            cache: None,
            pending: None,
            cache_samples: vec![TraceSample::default(); PREPARE_CACHE_TICKS].into_boxed_slice(),
            holder: Holder::new(MotionConfig::default(), robot_limits(&robot)),
            last: NOT_READ,
            last_raw: NOT_READ,
            calibration: Calibration::at_start(None, B::SIMULATED),
            calibrating: CalibrationSection::default(),
            range_fault: None,
        }
    }

    /// The joint and angle of the last range fault (for the status and the journal).
    pub fn range_fault(&self) -> Option<(controller_core::motion::Joint, f64)> {
        self.range_fault
    }

    /// The same executor with the joints' offsets `stored` at the last calibration (trusted
    /// once the backend shows its counters kept counting: [`Executor::follow_counters`]).
    pub fn with_calibration(mut self, stored: Option<Offsets>, how: CalibrationSection) -> Self {
        self.calibration = Calibration::at_start(stored, B::SIMULATED);
        self.calibrating = how;
        self
    }

    /// The calibration in use.
    pub fn calibration(&self) -> &Calibration {
        &self.calibration
    }

    /// Once a cycle: the backend's verdict on its position counters (a stored calibration
    /// becomes trusted or is dropped).
    pub fn follow_counters(&mut self) {
        self.calibration.follow_counters(
            self.backend.counters_kept(),
            self.backend.counter_restarts(),
        );
    }

    /// The operator's calibration: the offsets that make the last reading the reference pose
    /// (`[calibration]`), if the leg is unloaded (`drives_hold` false: the drives do not hold
    /// it), still (every joint and motor slower than the section's `still_radps`) and read, and
    /// no rollout runs.
    pub fn calibrate(&mut self, drives_hold: bool) -> Result<Offsets, Refusal> {
        let reference = self.calibrating.reference();
        let still_radps = self.calibrating.still_radps;
        if self.job.is_some() {
            return Err(Refusal::Running);
        }
        if drives_hold {
            return Err(Refusal::DrivesHold);
        }
        let raw = self.last_raw;
        if !(raw.is_finite() && raw.joint_rad.is_finite() && raw.motor_rad.is_finite()) {
            return Err(Refusal::NoReading);
        }
        let fastest = [
            raw.joint_vel_radps.hip,
            raw.joint_vel_radps.knee,
            raw.motor_vel_radps.hip,
            raw.motor_vel_radps.knee,
        ]
        .into_iter()
        .map(f64::abs)
        .fold(0.0, f64::max);
        // (NaN velocities count as moving)
        if fastest.is_nan() || fastest > still_radps {
            return Err(Refusal::Moving);
        }
        let offsets = Offsets::from_reference(&raw, reference);
        self.calibration = Calibration::taken(offsets, self.backend.counter_restarts());
        // the held pose was taken in the old angles
        self.holder.release();
        Ok(offsets)
    }

    /// Ends the running rollout in this tick, before its controller's command: `cmd` goes out
    /// instead, the tick passes, and the rollout is over with `samples` written.
    fn end_early(
        &mut self,
        cmd: Command,
        outcome: Outcome,
        faults: Faults,
        samples: usize,
        rejection: Option<Rejection>,
    ) -> Result<TickOutcome, B::Error> {
        self.job = None;
        self.backend.write(&cmd)?;
        self.backend.advance()?;
        Ok(TickOutcome::Finished {
            outcome,
            faults,
            samples,
            rejection,
        })
    }

    /// This tick's reading, calibrated.
    fn read(&mut self) -> Result<Sensors, B::Error> {
        calibrated_read(
            &mut self.backend,
            &self.calibration,
            &mut self.last_raw,
            &mut self.last,
        )
    }

    /// The same executor with `motion` for the hold, the operator's motions and the start-pose
    /// gate.
    pub fn with_motion(mut self, motion: MotionConfig) -> Self {
        self.holder = Holder::new(motion, robot_limits(&self.robot));
        self
    }

    /// The last sensor reading (NaN before the first).
    pub fn last_sensors(&self) -> &Sensors {
        &self.last
    }

    /// What the leg does outside a rollout: the motion, whether it arrived, its target (the
    /// gate's while a rollout's start posture is being reached).
    pub fn motion_status(&self) -> (MotionKind, bool, Joints) {
        match self.job.as_ref().and_then(|j| j.gate.as_ref()) {
            Some(g) => (MotionKind::StartPose, false, g.posture),
            None if self.job.is_some() => {
                (MotionKind::None, false, Joints::new(f64::NAN, f64::NAN))
            }
            None => self.holder.status(),
        }
    }

    /// The operator's motion, from the next held tick on.
    pub fn set_goal(&mut self, goal: Goal) {
        self.holder.set_goal(goal);
    }

    /// The operator's motion not yet taken is dropped.
    pub fn forget_goal(&mut self) {
        self.holder.forget_goal();
    }

    /// The operator's reset: the hold's latched faults go.
    pub fn clear_hold_faults(&mut self) {
        self.holder.clear();
    }

    /// One tick with no rollout. With `following` (the drives are enabled and follow), the
    /// held pose (taken at the first such tick, with its load) or the operator's motion, under
    /// the safety limits; otherwise the safe command, and the held pose is forgotten. Returns
    /// the faults the hold latched.
    pub fn hold_tick(&mut self, following: bool) -> Result<Faults, B::Error> {
        let s = self.read()?;
        if let Some(f) = past_range(&self.robot, self.calibration.state, &s) {
            self.range_fault = Some(f);
            self.holder.release();
            self.backend.write(&Command::SAFE)?;
            self.backend.advance()?;
            return Ok(Faults(range_fault_bit(f.0)));
        }
        let cmd = if following {
            self.holder.step(&s, DT_S)
        } else {
            self.holder.release();
            Command::SAFE
        };
        self.backend.write(&cmd)?;
        self.backend.advance()?;
        Ok(self.holder.faults())
    }

    /// Whether the next jump with these settings will start from the cached prepare phase.
    pub fn has_prepared(&self, settings: &shm_schema::TaskSettings) -> bool {
        self.cache
            .as_ref()
            .is_some_and(|c| c.key == prepare_key(settings))
    }

    /// What the jump controller recorded in the last finished jump rollout.
    pub fn last_jump_record(&self) -> Option<&JumpRecord> {
        self.last_jump.as_ref()
    }

    /// The hopping controller's step records of the last finished hopping rollout.
    pub fn last_hop_steps(&self) -> &[HopStep] {
        &self.last_hop_steps
    }

    /// The robot parameters the controllers use.
    pub fn robot(&self) -> &RobotParams {
        &self.robot
    }

    /// A rollout is in progress.
    pub fn is_running(&self) -> bool {
        self.job.is_some()
    }

    /// The running request, if any.
    pub fn current_request(&self) -> Option<u64> {
        self.job.as_ref().map(|j| j.request_id)
    }

    /// Builds the task's controller and gets the backend to the start pose (no allocation:
    /// the controllers are plain values).
    pub fn start(&mut self, req: &ValidRequest) -> Result<(), StartError> {
        if !self.calibration.state.usable() {
            return Err(StartError::NotCalibrated(self.calibration.state));
        }
        let r = self.robot;
        let s = req.settings;
        let (controller, pose, gate) = match req.task {
            Task::VerticalJump | Task::LongJump => {
                let cfg = JumpConfig {
                    geometry: r.geometry,
                    thrust_duration_s: s.thrust_duration_s,
                    start_height_m: s.start_height_m,
                    weight_n: r.mass_kg * r.gravity_mps2 - s.compensation_force_n,
                    limits: robot_limits(&r),
                    ..JumpConfig::default()
                };
                let mut policy = initial_jump_policy(cfg.thrust_duration_s);
                policy
                    .set_parameters(req.params())
                    .map_err(|_| StartError::Controller)?;
                let key = prepare_key(&s);
                if let Some(cache) = self.cache.as_ref().filter(|c| c.key == key) {
                    let mut c = cache.controller.clone();
                    c.set_policy(policy).map_err(|_| StartError::Controller)?;
                    self.backend.restore(&cache.snapshot);
                    self.job = Some(Job {
                        task: req.task,
                        request_id: req.request_id,
                        controller: Controller::Jump(c),
                        tick: 0,
                        max_ticks: self.max_ticks,
                        recording: None,
                        replay: cache.samples,
                        noise_seed: (req.noise_seed != 0).then_some(req.noise_seed),
                        gate: None,
                        gate_safety: Safety::new(robot_limits(&r)),
                        thrust_begun: false,
                    });
                    self.holder.release();
                    self.holder.forget_goal();
                    return Ok(());
                }
                let c = JumpController::new(cfg, policy).map_err(|_| StartError::Controller)?;
                let pose = StartPose::Standing {
                    height_m: cfg.start_height_m,
                    leg_angle_rad: cfg.start_leg_angle_rad,
                };
                let gate = Gate::new(c.start_posture(), cfg.start_height_m, false);
                (Controller::Jump(c), pose, gate)
            }
            Task::Hop => {
                let cfg = HopConfig {
                    geometry: r.geometry,
                    mass_kg: r.mass_kg,
                    gravity_mps2: r.gravity_mps2,
                    compensation_force_n: s.compensation_force_n,
                    gravity_compensation_n: r.mass_kg * r.gravity_mps2 - s.compensation_force_n,
                    limits: robot_limits(&r),
                    ..HopConfig::default()
                };
                let policy = hop_policy(req.params()).map_err(|_| StartError::Controller)?;
                let c = HopController::new(cfg, policy).map_err(|_| StartError::Controller)?;
                let leg_length_m = c.touchdown_leg_length_m();
                let pose = StartPose::Hanging {
                    leg_length_m,
                    drop_m: s.drop_height_m,
                };
                let posture = r
                    .geometry
                    .inverse(leg_length_m, 0.0)
                    .map_err(|_| StartError::Controller)?;
                let gate = Gate::new(posture, leg_length_m + s.drop_height_m, true);
                (Controller::Hop(c, s.hops), pose, gate)
            }
        };
        self.backend
            .prepare(&pose, s.compensation_force_n)
            .map_err(|_| StartError::Backend)?;
        let mut noise_seed = (req.noise_seed != 0).then_some(req.noise_seed);
        if matches!(req.task, Task::Hop)
            && let Some(seed) = noise_seed.take()
        {
            self.backend.reseed_noise(seed);
        }
        let recording = match req.task {
            Task::VerticalJump | Task::LongJump if self.backend.snapshot().is_some() => {
                Some(prepare_key(&s))
            }
            _ => None,
        };
        if recording.is_some() {
            // the recording overwrites `cache_samples` from its first tick on, so the cache of
            // other settings it would replace at the thrust is gone now (a rollout stopped
            // before its thrust leaves no cache rather than a mixed one)
            self.cache = None;
        }
        self.pending = None;
        self.job = Some(Job {
            task: req.task,
            request_id: req.request_id,
            controller,
            tick: 0,
            max_ticks: self.max_ticks,
            recording,
            replay: 0,
            noise_seed,
            gate: Some(gate),
            gate_safety: Safety::new(robot_limits(&r)),
            thrust_begun: false,
        });
        self.holder.release();
        self.holder.forget_goal();
        Ok(())
    }

    /// Ends the running rollout now (a stop command); returns the samples written.
    pub fn abort(&mut self) -> Option<usize> {
        self.job.take().map(|j| j.tick)
    }

    /// The task of the running rollout.
    pub fn task(&self) -> Option<Task> {
        self.job.as_ref().map(|j| j.task)
    }

    /// One tick with the safe command (zero velocity; the drives' own loop holds the motors,
    /// the joints drift under the springs): the daemon's last ticks, after the quick stop.
    /// The held pose is forgotten.
    pub fn still(&mut self) -> Result<(), B::Error> {
        self.read()?;
        self.holder.release();
        self.backend.write(&Command::SAFE)?;
        self.backend.advance()
    }

    /// One tick of the running rollout, its sample written to `samples[tick]`. Without a
    /// rollout it holds (and reports `Running` with nothing written: check
    /// [`Executor::is_running`]).
    pub fn tick(&mut self, samples: &mut [TraceSample]) -> Result<TickOutcome, B::Error> {
        let Some(job) = self.job.as_mut() else {
            self.still()?;
            return Ok(TickOutcome::Running);
        };
        if job.replay > 0 {
            let n = job.replay.min(samples.len());
            samples[..n].copy_from_slice(&self.cache_samples[..n]);
            job.tick = n;
            job.replay = 0;
        }
        // while a jump prepares, keep the start of each tick: the one that begins the thrust
        // goes to the cache
        if job.recording.is_some()
            && let Controller::Jump(c) = &job.controller
            && c.phase() == JumpPhase::Prepare
            && let Some(snap) = self.backend.snapshot()
        {
            self.pending = Some((snap, c.clone()));
        }
        // (the fields apart from `job`, which is borrowed: what `read` does)
        let s = calibrated_read(
            &mut self.backend,
            &self.calibration,
            &mut self.last_raw,
            &mut self.last,
        )?;
        // a calibrated joint past its range: the rollout ends with the fault, nothing more is
        // commanded
        if let Some(f) = past_range(&self.robot, self.calibration.state, &s) {
            self.range_fault = Some(f);
            let samples = job.tick;
            let faults = Faults(range_fault_bit(f.0));
            return self.end_early(Command::SAFE, Outcome::Aborted, faults, samples, None);
        }
        if let Some(gate) = job.gate.as_mut() {
            match gate.step(&s, self.holder.config(), &mut job.gate_safety, DT_S) {
                GateStep::Pass => job.gate = None,
                GateStep::Move(cmd) => {
                    // the prepare phase will not begin where the settings alone put the leg:
                    // nothing of this rollout goes to the cache
                    job.recording = None;
                    self.pending = None;
                    let faults = job.gate_safety.faults();
                    if faults.any() {
                        return self.end_early(cmd, Outcome::Aborted, faults, 0, None);
                    }
                    self.backend.write(&cmd)?;
                    self.backend.advance()?;
                    return Ok(TickOutcome::Running);
                }
                GateStep::Reject(rejection, cmd) => {
                    return self.end_early(
                        cmd,
                        Outcome::Rejected,
                        Faults::NONE,
                        0,
                        Some(rejection),
                    );
                }
            }
        }
        let (cmd, code, contact, eta, faults, done) = match &mut job.controller {
            Controller::Jump(c) => {
                let cmd = c.step(&s, DT_S);
                (
                    cmd,
                    phase::jump(c.phase()),
                    c.in_contact(),
                    0.0,
                    c.faults(),
                    c.phase() == JumpPhase::Done,
                )
            }
            Controller::Hop(c, hops) => {
                let cmd = c.step(&s, DT_S);
                (
                    cmd,
                    phase::hop(c.phase()),
                    c.in_contact(),
                    c.eta(),
                    c.faults(),
                    c.steps_total() > *hops,
                )
            }
        };
        // the tick a jump's thrust begins: the leg still at the start posture and height (the
        // prepare phase holds it there after the gate), or nothing is played. A prepare that
        // timed out before the leg settled still starts: on the hardware twin's sensor noise
        // (0.02 m/s on the base velocities, the settle threshold) no prepare ever settles, and
        // the gate has seen the leg still at the posture already.
        if let Controller::Jump(c) = &job.controller
            && c.phase() != JumpPhase::Prepare
            && !job.thrust_begun
        {
            job.thrust_begun = true;
            let cfg = self.holder.config();
            let e = PoseCheck::error(&s, c.start_posture());
            let z0 = req_start_height(c);
            let off = e.hip.abs() > cfg.check.tolerance_rad
                || e.knee.abs() > cfg.check.tolerance_rad
                || (s.z_m - z0).abs() > cfg.height_tolerance_m;
            if off {
                let rejection = Some(Rejection::start_pose(e.hip, e.knee));
                return self.end_early(
                    Command::SAFE,
                    Outcome::Rejected,
                    Faults::NONE,
                    0,
                    rejection,
                );
            }
        }
        let i = job.tick;
        // a jump's own sensor noise starts after the tick that began its thrust: its prepare
        // phase (the same for every jump of these settings, and replayed from the cache) keeps
        // the model's noise, and a cached and an uncached rollout of one request stay the same
        if let Controller::Jump(c) = &job.controller
            && c.phase() != JumpPhase::Prepare
            && let Some(seed) = job.noise_seed.take()
        {
            self.backend.reseed_noise(seed);
        }
        if let (Some(key), Controller::Jump(c)) = (job.recording, &job.controller)
            && c.phase() != JumpPhase::Prepare
        {
            // the thrust began this tick: keep what came before it (its samples are already in
            // `cache_samples`, stored as they were computed)
            if let Some((snapshot, controller)) = self.pending.take()
                && i <= self.cache_samples.len()
                && i <= samples.len()
            {
                self.cache = Some(PrepareCache {
                    key,
                    snapshot,
                    controller,
                    samples: i,
                });
            }
            job.recording = None;
        }
        let record = sample(&self.robot, &s, cmd, i as f64 * DT_S, code, contact, eta);
        if let Some(slot) = samples.get_mut(i) {
            *slot = record;
        }
        // a prepare tick being recorded: the cache gets its own copy of the sample now, not
        // one read back later from `samples`, which is shared memory another process can write
        if job.recording.is_some()
            && let Some(slot) = self.cache_samples.get_mut(i)
        {
            *slot = record;
        }
        job.tick += 1;
        let full = job.tick >= samples.len() || job.tick >= job.max_ticks;
        let end = if faults.any() {
            Some(Outcome::Aborted)
        } else if done {
            Some(Outcome::Completed)
        } else if full {
            Some(Outcome::Aborted)
        } else {
            None
        };
        self.backend.write(&cmd)?;
        self.backend.advance()?;
        Ok(match end {
            None => TickOutcome::Running,
            Some(outcome) => {
                let samples = job.tick.min(samples.len());
                match &job.controller {
                    Controller::Jump(c) => {
                        self.last_jump = Some(*c.record());
                        self.last_hop_steps.clear();
                    }
                    Controller::Hop(c, _) => {
                        self.last_jump = None;
                        self.last_hop_steps.clear();
                        for st in c.steps() {
                            let _fits = self.last_hop_steps.push(*st);
                        }
                    }
                }
                self.job = None;
                TickOutcome::Finished {
                    outcome,
                    faults,
                    samples,
                    rejection: None,
                }
            }
        })
    }
}

/// The start height of a jump controller's configuration.
fn req_start_height(c: &JumpController) -> f64 {
    c.config().start_height_m
}

/// A reading before the first: NaN where a position would be.
const NOT_READ: Sensors = Sensors {
    x_m: f64::NAN,
    z_m: f64::NAN,
    dx_mps: 0.0,
    dz_mps: 0.0,
    joint_rad: Joints::new(f64::NAN, f64::NAN),
    joint_vel_radps: Joints::new(0.0, 0.0),
    motor_rad: Joints::new(f64::NAN, f64::NAN),
    motor_vel_radps: Joints::new(0.0, 0.0),
};

/// The controllers' safety limits on this robot (the drives' velocity limit, the joint
/// ranges).
pub fn robot_limits(r: &RobotParams) -> SafetyLimits {
    SafetyLimits {
        w_max_radps: r.drive_max_velocity_radps,
        hip_range_rad: r.hip_range_rad,
        knee_range_rad: r.knee_range_rad,
        ..SafetyLimits::default()
    }
}

/// `backend`'s reading of this tick with `calibration`'s offsets applied; the raw and the
/// calibrated reading kept in `last_raw` and `last`.
fn calibrated_read<B: Backend>(
    backend: &mut B,
    calibration: &Calibration,
    last_raw: &mut Sensors,
    last: &mut Sensors,
) -> Result<Sensors, B::Error> {
    let raw = backend.read()?;
    *last_raw = raw;
    let mut s = raw;
    if let Some(o) = &calibration.offsets {
        o.apply(&mut s);
    }
    *last = s;
    Ok(s)
}

/// On a calibrated robot, the joint of `s` past its range by more than the margin, and its
/// angle (a simulation's joints have their own stops; uncalibrated angles mean nothing).
fn past_range(
    r: &RobotParams,
    calibration: CalibrationState,
    s: &Sensors,
) -> Option<(controller_core::motion::Joint, f64)> {
    use controller_core::motion::Joint;
    if calibration != CalibrationState::Calibrated {
        return None;
    }
    let m = r.range_margin_rad;
    [
        (Joint::Hip, s.joint_rad.hip, r.hip_range_rad),
        (Joint::Knee, s.joint_rad.knee, r.knee_range_rad),
    ]
    .into_iter()
    .find(|(_, q, (lo, hi))| !(*q >= lo - m && *q <= hi + m))
    .map(|(j, q, _)| (j, q))
}

/// The daemon's fault bit of a joint out of its range.
pub fn range_fault_bit(joint: controller_core::motion::Joint) -> u32 {
    match joint {
        controller_core::motion::Joint::Hip => super::daemon_faults::RANGE_HIP,
        controller_core::motion::Joint::Knee => super::daemon_faults::RANGE_KNEE,
    }
}

/// What makes two jumps' prepare phases identical: their settings.
fn prepare_key(s: &shm_schema::TaskSettings) -> [u64; 3] {
    [
        s.start_height_m.to_bits(),
        s.thrust_duration_s.to_bits(),
        s.compensation_force_n.to_bits(),
    ]
}

/// A trace sample from what the controller saw and did.
pub fn sample(
    r: &RobotParams,
    s: &Sensors,
    cmd: Command,
    t_s: f64,
    phase: u32,
    contact: bool,
    eta: f64,
) -> TraceSample {
    let foot = r.geometry.foot_contact(s.joint_rad);
    let d = s.deflection_rad();
    let torque = [
        r.spring_nm_per_rad.hip * d.hip,
        r.spring_nm_per_rad.knee * d.knee,
    ];
    TraceSample {
        t_s,
        phase,
        contact: u32::from(contact),
        base_m: [s.x_m, s.z_m],
        foot_m: [s.x_m + foot.x, s.z_m + foot.y],
        joint_rad: [s.joint_rad.hip, s.joint_rad.knee],
        joint_vel_radps: [s.joint_vel_radps.hip, s.joint_vel_radps.knee],
        motor_rad: [s.motor_rad.hip, s.motor_rad.knee],
        motor_vel_radps: [s.motor_vel_radps.hip, s.motor_vel_radps.knee],
        spring_torque_nm: torque,
        w_des_radps: [cmd.w_des_radps.hip, cmd.w_des_radps.knee],
        motor_power_w: [
            s.motor_vel_radps.hip * torque[0],
            s.motor_vel_radps.knee * torque[1],
        ],
        eta,
    }
}
