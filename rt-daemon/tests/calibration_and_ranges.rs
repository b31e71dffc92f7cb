//! On a backend that is not a simulation (the simulator behind a wrapper that says it is a
//! robot): no rollout without a calibration; a stored one is trusted once the backend's
//! counters kept counting; a calibrated joint past its configured range by more than the margin
//! latches a range fault with the joint and its angle, held or in a rollout; inside the range
//! (and in the margin) nothing trips.

use controller_core::jump::INITIAL_JUMP_THETA;
use controller_core::motion::Joint;
use controller_core::{Command, Sensors};
use rt_daemon::backend::{Backend, SimBackend, SimError, StartPose};
use rt_daemon::daemon::calibration::{CalibrationSection, Offsets};
use rt_daemon::daemon::daemon_faults;
use rt_daemon::daemon::executor::{Executor, RobotParams, StartError, TickOutcome};
use rt_daemon::sim::model::Model;
use rt_daemon::sim::{SimOptions, Simulator};
use shm_schema::{CalibrationState, MAX_TRACE_SAMPLES, Outcome, RolloutRequest, Task, TraceSample};

/// The simulator, calling itself a robot.
struct Robotlike(SimBackend);

impl Backend for Robotlike {
    type Error = SimError;
    const SIMULATED: bool = false;
    type Snapshot = ();
    fn snapshot(&self) -> Option<()> {
        None
    }
    fn restore(&mut self, _: &()) {}
    fn prepare(&mut self, pose: &StartPose, f: f64) -> Result<(), SimError> {
        self.0.prepare(pose, f)
    }
    fn read(&mut self) -> Result<Sensors, SimError> {
        self.0.read()
    }
    fn write(&mut self, cmd: &Command) -> Result<(), SimError> {
        self.0.write(cmd)
    }
    fn advance(&mut self) -> Result<(), SimError> {
        self.0.advance()
    }
}

fn robot(stored: Option<Offsets>) -> Executor<Robotlike> {
    let model = Model::default_model();
    let options = SimOptions::for_model(&model);
    let mut sim = Simulator::new(model, options, Default::default());
    let standing = sim.standing_state(0.4, 0.0).expect("reachable");
    sim.reset(standing);
    Executor::new(
        Robotlike(SimBackend::new(sim)),
        RobotParams::default(),
        MAX_TRACE_SAMPLES,
    )
    .with_calibration(stored, CalibrationSection::default())
}

fn jump() -> shm_schema::ValidRequest {
    RolloutRequest::new(Task::VerticalJump, 1, &INITIAL_JUMP_THETA)
        .validate()
        .expect("valid")
}

#[test]
fn no_rollout_without_a_calibration_and_a_stored_one_is_trusted_once_the_counters_kept_counting() {
    let mut exec = robot(None);
    assert_eq!(exec.calibration().state, CalibrationState::None);
    assert_eq!(
        exec.start(&jump()),
        Err(StartError::NotCalibrated(CalibrationState::None))
    );
    let mut exec = robot(Some(Offsets::default()));
    assert_eq!(exec.calibration().state, CalibrationState::Checking);
    assert!(matches!(
        exec.start(&jump()),
        Err(StartError::NotCalibrated(CalibrationState::Checking))
    ));
    // the wrapper keeps the simulator's verdict: its counters always kept counting
    exec.follow_counters();
    assert_eq!(exec.calibration().state, CalibrationState::Calibrated);
    exec.start(&jump()).expect("starts once calibrated");
    let mut samples = vec![TraceSample::default(); MAX_TRACE_SAMPLES];
    loop {
        if let TickOutcome::Finished { outcome, .. } = exec.tick(&mut samples).expect("ticks") {
            assert_eq!(
                outcome,
                Outcome::Completed,
                "inside its ranges the jump is a jump"
            );
            break;
        }
    }
    assert_eq!(exec.range_fault(), None);
}

#[test]
fn a_calibrated_joint_past_its_range_latches_the_fault_with_its_angle() {
    // the calibration says the hip reads 1.0 rad more than the simulator has it: standing at
    // 0.71 rad it reads 1.71, past the default range's 1.6 + 0.05
    let offsets = Offsets {
        motor_rad: controller_core::Joints::new(1.0, 0.0),
        joint_rad: controller_core::Joints::new(1.0, 0.0),
    };
    let mut exec = robot(Some(offsets));
    exec.follow_counters();
    let faults = exec.hold_tick(true).expect("ticks");
    assert_eq!(faults.0, daemon_faults::RANGE_HIP);
    let (joint, q) = exec.range_fault().expect("the angle");
    assert_eq!(joint, Joint::Hip);
    assert!((q - 1.707).abs() < 0.01, "{q}");
    // in a rollout: it ends, aborted with the fault, at its first tick
    let mut exec = robot(Some(offsets));
    exec.follow_counters();
    exec.start(&jump()).expect("starts");
    let mut samples = vec![TraceSample::default(); MAX_TRACE_SAMPLES];
    match exec.tick(&mut samples).expect("ticks") {
        TickOutcome::Finished {
            outcome: Outcome::Aborted,
            faults,
            samples: 0,
            ..
        } => assert_eq!(faults.0, daemon_faults::RANGE_HIP),
        other => panic!("{other:?}"),
    }
    // within the margin nothing trips: 0.93 rad more reads 1.64 (range 1.6, margin 0.05)
    let mut exec = robot(Some(Offsets {
        motor_rad: controller_core::Joints::new(0.93, 0.0),
        joint_rad: controller_core::Joints::new(0.93, 0.0),
    }));
    exec.follow_counters();
    for _ in 0..100 {
        assert!(!exec.hold_tick(true).expect("ticks").any());
    }
}
