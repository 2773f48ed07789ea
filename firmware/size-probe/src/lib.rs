//! Exports the controller step so that its code size can be read per target.
#![no_std]
#![allow(improper_ctypes_definitions)]

use armloop_controller::{Command, Controller, ControllerState, Reference};
use armloop_shared::{Measurement, TwoLink};

/// One f32 controller step (every law: the law is chosen at run time).
#[no_mangle]
pub extern "C" fn armloop_step_f32(
    ctl: &Controller<f32, TwoLink<f32>, 2, 2>,
    state: &mut ControllerState<f32, 2>,
    m: &Measurement<f32, 2, 2>,
    r: &Reference<f32, 2>,
) -> Command<f32, 2> {
    ctl.step(state, m, r)
}

/// One f64 controller step.
#[no_mangle]
pub extern "C" fn armloop_step_f64(
    ctl: &Controller<f64, TwoLink<f64>, 2, 2>,
    state: &mut ControllerState<f64, 2>,
    m: &Measurement<f64, 2, 2>,
    r: &Reference<f64, 2>,
) -> Command<f64, 2> {
    ctl.step(state, m, r)
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    loop {}
}
