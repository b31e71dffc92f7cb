//! The RT loop allocates nothing after start and takes no minor page fault in steady state:
//! this test binary installs the counting allocator, runs the loop in process (freerun) through
//! rollouts of all three tasks, a stop, a disable, a reset and an enable, and (realtime, the leg
//! left where it is) through the hold, the operator's stand, jog and calibrate, a jump through
//! the start-pose gate and a hop it rejects, and reads the counters. Guards against a `Vec`, a
//! `format!` or a lazily grown buffer slipping into the loop.

use rt_daemon::alloc_count::{CountingAlloc, watched_allocations};
use rt_daemon::backend::SimBackend;
use rt_daemon::daemon::executor::{Executor, RobotParams};
use rt_daemon::daemon::handoff::CommandFlags;
use rt_daemon::daemon::rt::{Clock, LoopLimits, Shared, rt_loop};
use rt_daemon::sim::model::Model;
use rt_daemon::sim::{SimOptions, Simulator};
use shm_schema::{Mode, Outcome, RolloutRequest, Task};
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

#[global_allocator]
static ALLOCATOR: CountingAlloc = CountingAlloc;

/// The RT loop on `backend` in a thread of its own, until `shared.shutdown`.
fn spawn_rt(
    shared: &Arc<Shared>,
    backend: SimBackend,
    clock: Clock,
    warmup_cycles: u64,
) -> std::thread::JoinHandle<()> {
    let rt_shared = Arc::clone(shared);
    std::thread::Builder::new()
        .stack_size(1 << 20)
        .spawn(move || {
            let mut exec = Executor::new(backend, RobotParams::default(), 30_000);
            rt_loop(
                &mut exec,
                &rt_shared,
                clock,
                LoopLimits {
                    max_cycles: None,
                    warmup_cycles,
                },
            );
        })
        .expect("a thread")
}

/// Posts a rollout of `task` (its initial policy) and waits for its trace's header.
fn rollout(shared: &Shared, task: Task) -> shm_schema::TraceHeader {
    let params = match task {
        Task::Hop => controller_core::hop::INITIAL_HOP_THETA.to_vec(),
        _ => controller_core::jump::INITIAL_JUMP_THETA.to_vec(),
    };
    let req = RolloutRequest::new(task, 7, &params)
        .validate()
        .expect("valid");
    assert!(shared.mailbox.post(&req));
    shared.wake_rt();
    let start = Instant::now();
    loop {
        if let Some(mut g) = shared.trace.begin_read() {
            let (h, _) = g.data();
            return *h;
        }
        assert!(start.elapsed() < Duration::from_secs(60), "no trace");
        std::thread::sleep(Duration::from_millis(1));
    }
}

#[test]
fn the_loop_allocates_nothing_and_takes_no_page_faults() {
    // first, the counter can see an allocation at all
    let seen = watched_allocations();
    rt_daemon::alloc_count::watch_this_thread(true);
    let v: Vec<u64> = std::hint::black_box(Vec::with_capacity(16));
    rt_daemon::alloc_count::watch_this_thread(false);
    drop(v);
    assert_eq!(
        watched_allocations() - seen,
        1,
        "the counting allocator does not count"
    );

    let shared = Arc::new(Shared::new(shm_schema::MAX_TRACE_SAMPLES));
    let model = Model::default_model();
    let options = SimOptions::for_model(&model);
    let backend = SimBackend::new(Simulator::new(model, options, Default::default()));
    let before = watched_allocations();
    let rt = spawn_rt(&shared, backend, Clock::Freerun, 2000);
    let _ = shared.rt_thread.set(rt.thread().clone());

    let run = |task: Task| {
        let h = rollout(&shared, task);
        (
            Outcome::from_code(h.outcome).expect("an outcome"),
            h.sample_count,
        )
    };
    for task in [
        Task::VerticalJump,
        Task::Hop,
        Task::LongJump,
        Task::VerticalJump,
    ] {
        let (outcome, n) = run(task);
        assert_eq!(outcome, Outcome::Completed, "{task:?}");
        assert!(n > 500);
    }
    // commands are handled in the loop too: poll for the mode each leads to, with a deadline
    let wait_for_mode = |want: Mode| {
        let start = Instant::now();
        while shared.mode() != want {
            assert!(
                start.elapsed() < Duration::from_secs(10),
                "mode {:?}, not {want:?}, after 10 s",
                shared.mode()
            );
            std::thread::sleep(Duration::from_millis(1));
        }
    };
    shared.commands.raise(CommandFlags::STOP);
    shared.wake_rt();
    wait_for_mode(Mode::Stopped);
    // a held leg has nothing to reset: disable it first
    shared.commands.raise(CommandFlags::DISABLE);
    shared.wake_rt();
    let start = Instant::now();
    while shared.reason() != shm_schema::ModeReason::Disabled {
        assert!(start.elapsed() < Duration::from_secs(10), "no disable");
        std::thread::sleep(Duration::from_millis(1));
    }
    // reset, then enable (an enable in the same batch as a reset is not taken)
    shared.commands.raise(CommandFlags::RESET);
    shared.wake_rt();
    let start = Instant::now();
    while shared.reason() != shm_schema::ModeReason::AwaitingEnable {
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "no reset after 10 s"
        );
        std::thread::sleep(Duration::from_millis(1));
    }
    shared.commands.raise(CommandFlags::ENABLE);
    shared.wake_rt();
    wait_for_mode(Mode::Idle);
    let (outcome, _) = run(Task::Hop);
    assert_eq!(outcome, Outcome::Completed);

    shared.shutdown.store(true, Ordering::Release);
    shared.wake_rt();
    rt.join().expect("the RT thread");
    assert_eq!(watched_allocations() - before, 0, "the RT loop allocated");
    assert_eq!(
        shared.steady_minor_faults.load(Ordering::Relaxed),
        0,
        "minor page faults in steady state"
    );
}

/// The held leg, the operator's motions and the start-pose gate (realtime: the hold only runs
/// on the realtime clock), with the leg left where it is.
#[test]
fn the_hold_the_motions_and_the_gate_allocate_nothing() {
    let shared = Arc::new(Shared::new(shm_schema::MAX_TRACE_SAMPLES));
    let model = Model::default_model();
    let options = SimOptions::for_model(&model);
    let mut sim = Simulator::new(model, options, Default::default());
    let standing = sim.standing_state(0.35, 0.0).expect("reachable");
    sim.reset(standing);
    let mut backend = SimBackend::new(sim);
    backend.start = rt_daemon::backend::SimStart::AsLeft;
    let before = watched_allocations();
    let rt = spawn_rt(&shared, backend, Clock::Realtime, 500);
    let raise = |flag: u32| {
        shared.raise_command(flag, 0);
        shared.wake_rt();
    };
    let wait = |what: &str, done: &dyn Fn() -> bool| {
        let start = Instant::now();
        while !done() {
            assert!(start.elapsed() < Duration::from_secs(20), "no {what}");
            std::thread::sleep(Duration::from_millis(2));
        }
    };
    let held =
        || shared.mode() == Mode::Stopped && shared.reason() == shm_schema::ModeReason::Holding;
    raise(CommandFlags::STAND);
    wait("stand", &held);
    shared.raise_jog(shm_schema::JogJoint::Knee, -0.3, 0.5, 0);
    shared.wake_rt();
    std::thread::sleep(Duration::from_millis(50));
    wait("jog", &held);
    raise(CommandFlags::ENABLE);
    wait("enable", &|| shared.mode() == Mode::Idle);
    let run = |task: Task| {
        let h = rollout(&shared, task);
        (Outcome::from_code(h.outcome).expect("an outcome"), h.reason)
    };
    // the jump from where the stand and jog left the leg: through the gate
    let (outcome, _) = run(Task::VerticalJump);
    assert_eq!(outcome, Outcome::Completed);
    // the hop's hanging start is not there: rejected at the gate
    let (outcome, reason) = run(Task::Hop);
    assert_eq!(
        (outcome, reason),
        (
            Outcome::Rejected,
            shm_schema::RejectReason::HangingStartMissing as u32
        )
    );
    raise(CommandFlags::STOP);
    wait("stop", &|| shared.mode() == Mode::Stopped);
    raise(CommandFlags::DISABLE);
    wait("disable", &|| {
        shared.reason() == shm_schema::ModeReason::Disabled
    });
    // (refused while the leg still moves after the disable: asked again until taken)
    let start = Instant::now();
    while shared.calibration_seq.load(Ordering::Acquire) == 0 {
        raise(CommandFlags::CALIBRATE);
        std::thread::sleep(Duration::from_millis(200));
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "no calibrate: {:?}",
            shared.calibration()
        );
    }
    shared.shutdown.store(true, Ordering::Release);
    shared.wake_rt();
    rt.join().expect("the RT thread");
    assert_eq!(watched_allocations() - before, 0, "the RT loop allocated");
}
