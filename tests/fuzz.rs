//! The bounded fuzz run of CI: the targets of `armloop::fuzz` on seeded random inputs, under a
//! counting allocator. 10⁶ controller inputs per precision by default; set
//! `ARMLOOP_FUZZ_INPUTS` to run more (README: "Fuzzing").
use armloop::alloc_count::{this_thread as allocations, Counting};
use armloop::fuzz::{self, Inputs};
use armloop_controller::Flags;
use std::cell::Cell;

#[global_allocator]
static GLOBAL: Counting = Counting;

fn inputs(default: u64) -> u64 {
    std::env::var("ARMLOOP_FUZZ_INPUTS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// Runs the controller target in `T` and checks that it never allocated and that the inputs
/// reached every outcome (not only the fallback).
fn controller<T: armloop_shared::Real>(seed: u64) {
    let n = inputs(1_000_000);
    fuzz::warm_up();
    let (fallback, clean, singular) = (Cell::new(0u64), Cell::new(0u64), Cell::new(0u64));
    let allocated = Cell::new(0u64);
    fuzz::drive(
        |d| {
            let before = allocations();
            let f = fuzz::controller_step::<T>(d);
            allocated.set(allocated.get() + allocations() - before);
            if f.contains(Flags::FALLBACK) {
                fallback.set(fallback.get() + 1);
            } else {
                clean.set(clean.get() + 1);
            }
            singular.set(singular.get() + u64::from(f.contains(Flags::SINGULAR)));
        },
        n,
        seed,
        256,
    );
    let allocated = allocated.get();
    println!(
        "{n} inputs: {} fallback, {} linearised ({} singular), {allocated} allocations",
        fallback.get(),
        clean.get(),
        singular.get()
    );
    assert_eq!(allocated, 0, "the controller step allocated");
    assert!(
        clean.get() > n / 5 && fallback.get() > n / 5 && singular.get() > 0,
        "inputs did not cover every path"
    );
}

#[test]
fn controller_step_f64() {
    controller::<f64>(1);
}

#[test]
fn controller_step_f32() {
    controller::<f32>(2);
}

#[test]
fn scenario_files() {
    let n = inputs(1_000_000) / 50;
    let base = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/default.toml"),
    )
    .unwrap();
    let mut rng = Inputs::new(3);
    let mut valid = 0;
    for _ in 0..n {
        let text = fuzz::mutate_scenario(&base, &mut rng);
        valid += u64::from(fuzz::scenario_text(text.as_bytes()));
    }
    // Raw bytes too.
    fuzz::drive(
        |d| {
            fuzz::scenario_text(d);
        },
        n / 4,
        4,
        200,
    );
    println!(
        "{n} mutated scenario files ({valid} still valid) and {} raw inputs",
        n / 4
    );
    assert!(valid > 0 && valid < n);
}

#[test]
fn wire_messages() {
    let n = inputs(1_000_000) / 10;
    let mut shaped = 0;
    let mut rng = Inputs::new(5);
    let mut buf = vec![0u8; 384 + 104];
    for i in 0..n {
        rng.fill(&mut buf);
        if i % 2 == 0 {
            // Half the states claim the 2-link shape, so that they reach the controller.
            buf[380..382].copy_from_slice(&2u16.to_le_bytes());
            buf[382..384].copy_from_slice(&2u16.to_le_bytes());
            buf[384 + 100..384 + 102].copy_from_slice(&2u16.to_le_bytes());
        }
        let len = if i % 7 == 0 {
            i as usize % buf.len()
        } else {
            buf.len()
        };
        shaped += u64::from(fuzz::message(&buf[..len]));
    }
    println!("{n} messages, {shaped} with the 2-link shape through controller and safety");
    assert!(shaped > n / 4);
}
