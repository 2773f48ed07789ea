#![no_main]
//! libFuzzer target: any bytes through `armloop_fuzz::scenario_text`.
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    armloop_fuzz::scenario_text(data);
});
