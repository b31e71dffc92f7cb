//! A host binary without std and without the std runtime's `main`, linking the controller core:
//! if anything in `controller-core` or `shm-schema` pulled in std, this would not link. It runs
//! one tick of each controller and exits with 0 when the commands are finite.
#![no_std]
#![no_main]

use controller_core::hop::{HopConfig, HopController, initial_hop_policy};
use controller_core::jump::{JumpConfig, JumpController, initial_jump_policy};
use controller_core::{Joints, Sensors};

// The C library provides memcpy/memset and the start files that call `main`; rustc links a
// no_std binary without default libraries, so name it.
#[link(name = "c")]
unsafe extern "C" {}

/// libcore is prebuilt with unwind tables that name this symbol; with panic = "abort" nothing
/// ever calls it.
#[unsafe(no_mangle)]
pub extern "C" fn rust_eh_personality() {}

/// shm-schema's iceoryx2 trait crate declares `extern crate alloc`, so a binary needs an
/// allocator to link; nothing here allocates, and this one would refuse if anything tried.
struct NoAlloc;

// SAFETY: returning null is the documented way to report allocation failure.
unsafe impl core::alloc::GlobalAlloc for NoAlloc {
    unsafe fn alloc(&self, _: core::alloc::Layout) -> *mut u8 {
        core::ptr::null_mut()
    }
    unsafe fn dealloc(&self, _: *mut u8, _: core::alloc::Layout) {}
}

#[global_allocator]
static ALLOCATOR: NoAlloc = NoAlloc;

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    loop {}
}

/// The C runtime's entry point (the host's libc calls it).
#[unsafe(no_mangle)]
pub extern "C" fn main(_argc: i32, _argv: *const *const u8) -> i32 {
    let s = Sensors { z_m: 0.4, joint_rad: Joints::new(0.7, -1.4), motor_rad: Joints::new(0.7, -1.3), ..Default::default() };
    let cfg = JumpConfig::default();
    let Ok(mut jump) = JumpController::new(cfg, initial_jump_policy(cfg.thrust_duration_s)) else { return 2 };
    let Ok(mut hop) = HopController::new(HopConfig::default(), initial_hop_policy()) else { return 3 };
    let a = jump.step(&s, 1e-3);
    let b = hop.step(&s, 1e-3);
    let name = shm_schema::service_name("leg0", shm_schema::Service::Status);
    if a.w_des_radps.is_finite() && b.w_des_radps.is_finite() && name.is_ok() { 0 } else { 1 }
}
