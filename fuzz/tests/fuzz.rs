//! The bounded fuzz run of CI: the targets of `armloop_fuzz` on seeded random inputs, under a
//! counting allocator. 10⁶ controller inputs per precision by default; set
//! `ARMLOOP_FUZZ_INPUTS` to run more (README: "Fuzzing").
use armloop_controller::Flags;
use armloop_fuzz::{self as fuzz, Inputs};
use armloop_rt::alloc_count::{this_thread as allocations, Counting};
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
/// reached every outcome: the fallback and the linearised step, a singular Ĵ, and in the
/// safety layer the rate limit, a rejection, a hold, the safe stop and the re-arm.
fn controller<T: armloop_shared::Real>(seed: u64) {
    let n = inputs(1_000_000);
    fuzz::warm_up();
    let seen: [Cell<u64>; 8] = Default::default();
    let kinds = [
        Flags::FALLBACK,
        Flags::SINGULAR,
        Flags::RATE_LIMITED,
        Flags::REJECTED,
        Flags::HELD,
        Flags::SAFE_STOP,
        Flags::REARMED,
    ];
    let allocated = Cell::new(0u64);
    fuzz::drive(
        |d| {
            let before = allocations();
            let f = fuzz::controller_step::<T>(d);
            allocated.set(allocated.get() + allocations() - before);
            for (c, k) in seen.iter().zip(kinds) {
                c.set(c.get() + u64::from(f.contains(k)));
            }
            seen[7].set(seen[7].get() + u64::from(!f.contains(Flags::FALLBACK)));
        },
        n,
        seed,
        512,
    );
    let allocated = allocated.get();
    let v: Vec<u64> = seen.iter().map(Cell::get).collect();
    println!(
        "{}: {n} inputs of {} samples: {} with a fallback, {} without, {} singular; safety layer: \
         {} rate-limited, {} rejected, {} held, {} safe stop, {} re-armed; {allocated} allocations",
        std::any::type_name::<T>(),
        fuzz::STEPS,
        v[0],
        v[7],
        v[1],
        v[2],
        v[3],
        v[4],
        v[5],
        v[6]
    );
    assert_eq!(allocated, 0, "the controller step allocated");
    assert!(
        v[7] > n / 5 && v[0] > n / 5,
        "inputs did not cover both paths: {v:?}"
    );
    assert!(
        v[1..7].iter().all(|c| *c > 0),
        "a path was never reached: {v:?}"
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
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/default.toml"),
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
fn log_files() {
    // The replay's input: mutations of a real log, and raw bytes.
    let n = inputs(1_000_000) / 100;
    let mut sc = armloop_scenario::Scenario::load(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/default.toml"),
    )
    .unwrap();
    sc.duration = 0.02;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("log.csv");
    armloop_log::write_csv(&path, &armloop_sim::simulate(&sc).unwrap()).unwrap();
    let base = std::fs::read_to_string(&path).unwrap();
    assert_eq!(fuzz::log_text(base.as_bytes()), (20, 0));
    let mut rng = Inputs::new(7);
    let (mut read, mut refused) = (0, 0);
    for _ in 0..n {
        let (a, b) = fuzz::log_text(fuzz::mutate_log(&base, &mut rng).as_bytes());
        read += a;
        refused += b;
    }
    fuzz::drive(
        |d| {
            fuzz::log_text(d);
        },
        n / 4,
        8,
        300,
    );
    println!(
        "{n} mutated log files: {read} rows read, {refused} refused; {} raw inputs",
        n / 4
    );
    assert!(read > 0 && refused > 0);
}

#[test]
fn wire_messages() {
    let n = inputs(1_000_000) / 10;
    let mut shaped = 0;
    let mut rng = Inputs::new(5);
    use armloop_shared::msg::{PlantState, TorqueCommand};
    use std::mem::offset_of;
    let (state, command) = (PlantState::WIRE_BYTES, TorqueCommand::WIRE_BYTES);
    let mut buf = vec![0u8; state + command];
    // The shape fields, where the wire layout (the #[repr(C)] struct's) has them.
    let two = 2u16.to_le_bytes();
    let at = [
        offset_of!(PlantState, joints),
        offset_of!(PlantState, task),
        state + offset_of!(TorqueCommand, joints),
    ];
    for i in 0..n {
        rng.fill(&mut buf);
        if i % 2 == 0 {
            // Half the states claim the 2-link shape, so that they reach the controller.
            for a in at {
                buf[a..a + 2].copy_from_slice(&two);
            }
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

/// Generated source must hold exactly the expected items: the `use` and the eight consts.
fn check_generated(src: &str) {
    let file = syn::parse_file(src).unwrap_or_else(|e| panic!("{e}\n{src}"));
    let mut names = Vec::new();
    for item in &file.items {
        match item {
            syn::Item::Use(_) => names.push("use".to_string()),
            syn::Item::Const(c) => names.push(c.ident.to_string()),
            _ => panic!("an unexpected item in the generated source:\n{src}"),
        }
    }
    assert_eq!(
        names,
        [
            "use",
            "SOURCE",
            "ROBOT",
            "BASE",
            "TIP_LINK",
            "JOINT_NAMES",
            "JOINTS",
            "TIP",
            "GRAVITY"
        ],
        "{src}"
    );
}

#[test]
fn urdf_files_and_the_code_generator() {
    // Mutations of the shipped 2-link arm and the Panda (hostile names and numbers among
    // them), each read and, where it is an arm, generated and parsed back; and raw bytes.
    let n = inputs(1_000_000) / 200;
    let root = &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let bases = [
        (
            0u8,
            std::fs::read_to_string(root.join("robots/two_link/two_link.urdf")).unwrap(),
        ),
        (
            1u8,
            std::fs::read_to_string(root.join("robots/panda/panda.urdf")).unwrap(),
        ),
    ];
    for (pick, text) in &bases {
        let src = fuzz::urdf_text(&[&[*pick], text.as_bytes()].concat()).expect("a shipped arm");
        check_generated(&src);
    }
    let mut rng = Inputs::new(11);
    let (mut generated, mut refused) = (0u64, 0u64);
    for i in 0..n {
        let (pick, base) = &bases[(i % 2) as usize];
        let text = fuzz::mutate_urdf(base, &mut rng);
        match fuzz::urdf_text(&[&[*pick], text.as_bytes()].concat()) {
            Some(src) => {
                check_generated(&src);
                generated += 1;
            }
            None => refused += 1,
        }
    }
    fuzz::drive(
        |d| {
            if let Some(src) = fuzz::urdf_text(d) {
                check_generated(&src);
            }
        },
        n / 4,
        12,
        300,
    );
    println!(
        "{n} mutated URDF files: {generated} generated and parsed back, {refused} refused; {} raw inputs",
        n / 4
    );
    assert!(generated > 0 && refused > 0);
}
