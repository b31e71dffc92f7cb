//! The shared-memory messages from raw bytes: `Command`, `Status`, `TraceHeader` and
//! `RolloutRequest` are `#[repr(C)]` plain numbers, so any bit pattern another process leaves in
//! the shared memory is a value and `validate` decides. Checked: no panic, and what validates
//! agrees with the fields it was decided from (a valid message round-trips them).
#![no_main]

use libfuzzer_sys::fuzz_target;
use shm_schema::{
    Command, CommandKind, JogJoint, MAX_PARAMS, MAX_TRACE_SAMPLES, Mode, ModeReason, Outcome, RejectReason,
    RolloutRequest, SCHEMA_VERSION, SettingsRange, Status, Task, TraceHeader,
};

/// A `T` from the first `size_of::<T>()` bytes (missing bytes are zero), as the shared memory
/// would hand it over.
fn from_bytes<T: Copy>(data: &[u8]) -> T {
    let mut buf = vec![0u8; core::mem::size_of::<T>()];
    let n = buf.len().min(data.len());
    buf[..n].copy_from_slice(&data[..n]);
    // SAFETY: only called with the shm-schema messages, `#[repr(C)]` structs of integers and
    // floats without padding (their sizes are asserted in shm-schema), for which every bit
    // pattern is a value; `read_unaligned` copies out of a buffer of exactly that size.
    unsafe { core::ptr::read_unaligned(buf.as_ptr().cast::<T>()) }
}

fn command(data: &[u8]) {
    let c: Command = from_bytes(data);
    let jog_ok = |c: &Command| {
        JogJoint::from_code(c.joint).is_some()
            && c.velocity_radps.is_finite()
            && c.duration_s.is_finite()
            && c.duration_s >= 0.0
    };
    match c.validate() {
        Ok(kind) => {
            assert_eq!(c.schema_version, SCHEMA_VERSION);
            assert_eq!(kind as u32, c.kind);
            assert_eq!(CommandKind::from_code(c.kind), Some(kind));
            if kind == CommandKind::Jog {
                // a jog carries a joint and finite numbers (the daemon bounds them)
                assert!(jog_ok(&c), "{c:?}");
                let joint = c.jog_joint().expect("a valid jog names its joint");
                let back = Command::jog(joint, c.velocity_radps, c.duration_s, c.sent_ns);
                assert_eq!(
                    (back.joint, back.velocity_radps.to_bits(), back.duration_s.to_bits()),
                    (c.joint, c.velocity_radps.to_bits(), c.duration_s.to_bits()),
                    "a valid jog round-trips its arguments"
                );
            } else {
                // the other kinds ignore the jog's fields
                let back = Command::new(kind, c.sent_ns);
                assert_eq!(
                    (back.schema_version, back.kind, back.sent_ns),
                    (c.schema_version, c.kind, c.sent_ns),
                    "a valid command round-trips its fields"
                );
                assert_eq!(c.jog_joint(), None);
            }
        }
        Err(e) => {
            assert!(
                c.schema_version != SCHEMA_VERSION
                    || CommandKind::from_code(c.kind).is_none()
                    || (c.kind == CommandKind::Jog as u32 && !jog_ok(&c)),
                "{c:?}: {e}"
            );
            assert!(!e.to_string().is_empty());
        }
    }
}

fn status(data: &[u8]) {
    let s: Status = from_bytes(data);
    match s.validate() {
        Ok(mode) => {
            assert_eq!(s.schema_version, SCHEMA_VERSION);
            assert_eq!(mode as u32, s.mode);
            assert_eq!(Mode::from_code(s.mode), Some(mode));
            let reason = s.mode_reason();
            assert_eq!(reason as u32, s.reason, "a valid status names its reason");
            assert!(!mode.name().is_empty() && !reason.text().is_empty());
        }
        Err(e) => {
            assert!(
                s.schema_version != SCHEMA_VERSION
                    || Mode::from_code(s.mode).is_none()
                    || ModeReason::from_code(s.reason).is_none()
            );
            assert!(!e.to_string().is_empty());
            // what a client shows of an invalid status still works
            let _ = s.mode_reason().text();
        }
    }
}

fn trace_header(data: &[u8]) {
    let h: TraceHeader = from_bytes(data);
    // the slice length the subscriber saw travels next to the header; take it from the input
    let slice_len = data
        .get(core::mem::size_of::<TraceHeader>()..)
        .and_then(|b| b.get(..2))
        .map_or(MAX_TRACE_SAMPLES, |b| {
            usize::from(u16::from_le_bytes([b[0], b[1]]))
        });
    match h.validate(slice_len) {
        Ok((outcome, reason)) => {
            assert_eq!(h.schema_version, SCHEMA_VERSION);
            assert_eq!(outcome as u32, h.outcome);
            assert_eq!(Outcome::from_code(h.outcome), Some(outcome));
            assert_eq!(reason as u32, h.reason);
            assert!(h.sample_count as usize <= slice_len && slice_len <= MAX_TRACE_SAMPLES);
            assert!(h.dt_s.is_finite() && h.dt_s > 0.0);
        }
        Err(e) => {
            let valid_fields = h.schema_version == SCHEMA_VERSION
                && Outcome::from_code(h.outcome).is_some()
                && RejectReason::from_code(h.reason).is_some()
                && h.sample_count as usize <= slice_len
                && slice_len <= MAX_TRACE_SAMPLES
                && h.dt_s.is_finite()
                && h.dt_s > 0.0;
            assert!(!valid_fields, "refused a valid header: {e}");
        }
    }
}

fn within(v: f64, (lo, hi): (f64, f64)) -> bool {
    v.is_finite() && v >= lo && v <= hi
}

fn request(data: &[u8]) {
    let r: RolloutRequest = from_bytes(data);
    match r.validate() {
        Ok(v) => {
            assert_eq!(r.schema_version, SCHEMA_VERSION);
            assert_eq!(v.task as u32, r.task);
            assert_eq!(Task::from_code(r.task), Some(v.task));
            assert_eq!(v.request_id, r.request_id);
            let n = v.task.parameter_count();
            assert_eq!(r.param_count as usize, n);
            assert_eq!(v.params(), &r.params[..n], "the parameters round-trip");
            assert!(v.params[n..MAX_PARAMS].iter().all(|&p| p == 0.0));
            assert_eq!(v.settings, r.settings);
            for (i, &p) in v.params().iter().enumerate() {
                let ok = match v.task {
                    Task::VerticalJump | Task::LongJump => {
                        p.is_finite() && p.abs() <= SettingsRange::JUMP_VELOCITY_RADPS
                    }
                    Task::Hop if i == 0 || i == n - 1 => within(p, SettingsRange::HOP_LENGTH_M),
                    Task::Hop => within(p, SettingsRange::HOP_STIFFNESS_N_PER_M),
                };
                assert!(ok, "parameter {i} = {p} accepted out of range");
            }
            let s = v.settings;
            match v.task {
                Task::VerticalJump | Task::LongJump => {
                    assert!(within(s.start_height_m, SettingsRange::START_HEIGHT_M));
                    assert!(within(
                        s.thrust_duration_s,
                        SettingsRange::THRUST_DURATION_S
                    ));
                }
                Task::Hop => {
                    assert!(within(s.drop_height_m, SettingsRange::DROP_HEIGHT_M));
                    assert!((SettingsRange::HOPS.0..=SettingsRange::HOPS.1).contains(&s.hops));
                }
            }
            assert!(within(
                s.compensation_force_n,
                SettingsRange::COMPENSATION_FORCE_N
            ));
            // what the daemon does with an accepted request's copy: it validates the same
            let again = RolloutRequest::new(v.task, v.request_id, v.params());
            let again = RolloutRequest {
                settings: r.settings,
                noise_seed: r.noise_seed,
                ..again
            };
            assert_eq!(again.validate(), Ok(v));
        }
        Err(rej) => {
            assert_ne!(rej.reason, RejectReason::None);
            assert_ne!(
                rej.reason,
                RejectReason::NotReady,
                "validation knows no daemon state"
            );
            // the learner prints every rejection
            assert!(!rej.to_string().is_empty());
        }
    }
}

fuzz_target!(|data: &[u8]| {
    // the first byte picks the message, the rest is its memory
    let Some((&which, rest)) = data.split_first() else {
        return;
    };
    match which % 4 {
        0 => command(rest),
        1 => status(rest),
        2 => trace_header(rest),
        _ => request(rest),
    }
});
