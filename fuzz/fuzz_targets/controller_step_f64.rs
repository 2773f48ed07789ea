#![no_main]
//! libFuzzer target: any bytes through `armloop_fuzz::controller_step`.
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    armloop_fuzz::controller_step::<f64>(data);
});
