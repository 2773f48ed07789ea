//! Exports the controller step so that its code size can be read per target.
#![no_std]
#![allow(improper_ctypes_definitions)]

use armloop_controller::{Command, Controller, ControllerState, Reference};
use armloop_shared::{Measurement, TwoLink};
#[cfg(feature = "panda")]
use armloop_shared::{Chain, ChainError};

/// The Panda's chain, as `armloop model robots/panda/panda.urdf --rust` writes it.
#[cfg(feature = "panda")]
#[allow(dead_code)]
mod panda_chain {
    include!("../../golden/panda_chain.rs");
}

/// The Panda's chain from the generated consts, built in f64 and cast to f32 (as the firmware
/// image and the host do).
#[cfg(feature = "panda")]
#[no_mangle]
pub extern "C" fn armloop_panda_chain_f32() -> Result<Chain<f32, 7>, ChainError> {
    Chain::<f64, 7>::new(&panda_chain::JOINTS, &panda_chain::TIP, panda_chain::GRAVITY)
        .map(|c| c.cast::<f32>())
}

/// One f32 step of the Panda's 6-D pose controller.
#[cfg(feature = "panda")]
#[no_mangle]
pub extern "C" fn armloop_step_panda_f32(
    ctl: &Controller<f32, Chain<f32, 7>, 7, 6>,
    state: &mut ControllerState<f32, 7, 6>,
    m: &Measurement<f32, 7, 6>,
    r: &Reference<f32, 6>,
) -> Command<f32, 7> {
    ctl.step(state, m, r)
}

/// One f32 controller step (every law: the law is chosen at run time).
#[no_mangle]
pub extern "C" fn armloop_step_f32(
    ctl: &Controller<f32, TwoLink<f32>, 2, 2>,
    state: &mut ControllerState<f32, 2, 2>,
    m: &Measurement<f32, 2, 2>,
    r: &Reference<f32, 2>,
) -> Command<f32, 2> {
    ctl.step(state, m, r)
}

/// One f64 controller step.
#[no_mangle]
pub extern "C" fn armloop_step_f64(
    ctl: &Controller<f64, TwoLink<f64>, 2, 2>,
    state: &mut ControllerState<f64, 2, 2>,
    m: &Measurement<f64, 2, 2>,
    r: &Reference<f64, 2>,
) -> Command<f64, 2> {
    ctl.step(state, m, r)
}

#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    loop {}
}
