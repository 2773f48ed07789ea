//! The plant loop engine in process, on a virtual clock, with the scenario's controller
//! answering through a scripted transport: deterministic, no real time.
//! - Bit identity: its log equals `sim`'s, row for row.
//! - An hour of 1 kHz ticks, time-compressed, through the log ring and the real log writer:
//!   memory stays bounded, the loop thread never calls the heap, nothing logged is lost.
use armloop_log::{LogSink, Row};
use armloop_procs::plant::{loop_config, write_log};
use armloop_rt::alloc_count::{this_thread, Counting};
use armloop_rt::plant_loop::{PlantEnd, TickLog};
use armloop_rt::ring::LogRing;
use armloop_rt::testing::{Reply, ScriptedLink, VirtualClock};
use armloop_scenario::build::{dispatch, ArmModel, Arms, Visit};
use armloop_scenario::Scenario;
use armloop_shared::msg::{PlantState, TorqueCommand};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

#[global_allocator]
static GLOBAL: Counting = Counting;

const TOKEN: u64 = 7;

fn default_scenario(duration: f64, extra: &str) -> Scenario {
    let text = std::fs::read_to_string("scenarios/default.toml").unwrap();
    let mut sc = Scenario::parse(&format!("{text}\n{extra}")).unwrap();
    sc.duration = duration;
    sc
}

/// The scenario's controller behind a scripted link: it answers each state 20 µs later.
fn link<A: ArmModel<N, D>, const N: usize, const D: usize>(
    sc: &Scenario,
    arms: &Arms<A, N, D>,
    clock: &VirtualClock,
) -> ScriptedLink {
    let mut ctl = armloop_sim::tracking::<f64, A, N, D>(sc, arms).unwrap();
    let arm_id = armloop_scenario::build::arm_id::<A, N, D>(&arms.plant);
    ScriptedLink::new(clock, move |st: &PlantState| {
        let m = st.measurement::<N, D>().unwrap();
        ctl.set_clock(st.ref_tick);
        let (cmd, out) = ctl.step(&m, st.flags & PlantState::SAFE_STOP != 0);
        Reply::After(
            20_000,
            TorqueCommand::new(st.seq, arm_id, TOKEN, &out.tau, 0, cmd.flags.bits(), 0),
        )
    })
}

struct InProcess;

impl Visit for InProcess {
    type Out = Vec<Row>;
    fn visit<A: ArmModel<N, D>, const N: usize, const D: usize>(
        self,
        sc: &Scenario,
        arms: Arms<A, N, D>,
    ) -> Vec<Row> {
        let engine = loop_config(sc, &arms, TOKEN).unwrap();
        let mut clock = VirtualClock::new(0);
        let mut link = link(sc, &arms, &clock);
        let mut arm = armloop_sim::plant(sc, &arms);
        let mut s = engine.state();
        let mut ring = LogRing::<TickLog<N, D>, 4096>::new();
        let (mut tx, mut rx) = ring.split();
        let end = engine.run(&mut s, &mut link, &mut clock, &mut arm, &mut tx, &|| false);
        assert_eq!(end, PlantEnd::Done);
        assert_eq!(s.stats.counts.misses, 0);
        let mut rows = Vec::new();
        while let Some(r) = rx.pop() {
            rows.push(armloop_procs::plant::row_of(&r));
        }
        rows
    }
}

#[test]
fn the_engine_in_process_matches_sim_to_the_bit() {
    for (sc, what) in [
        (default_scenario(2.0, ""), "default"),
        (
            default_scenario(2.0, "[noise]\nseed = 3\nx = 1e-4\nqdd = 1e-3\n"),
            "noisy",
        ),
    ] {
        let engine_rows = dispatch(&sc, InProcess).unwrap();
        let sim = armloop_sim::simulate(&sc).unwrap();
        assert_eq!(engine_rows.len(), sim.rows.len(), "{what}");
        let first = engine_rows.iter().zip(&sim.rows).position(|(a, b)| a != b);
        assert_eq!(
            first, None,
            "{what}: the engine and sim part at row {first:?}"
        );
    }
}

struct Hour<'a>(&'a Path);

impl Visit for Hour<'_> {
    type Out = (u64, u64, u64, u64, u64);
    fn visit<A: ArmModel<N, D>, const N: usize, const D: usize>(
        self,
        sc: &Scenario,
        arms: Arms<A, N, D>,
    ) -> Self::Out {
        let engine = loop_config(sc, &arms, TOKEN).unwrap();
        let mut clock = VirtualClock::new(0);
        let mut link = link(sc, &arms, &clock);
        let mut arm = armloop_sim::plant(sc, &arms);
        let mut s = engine.state();
        let (n, d) = sc.dims();
        let mut sink = LogSink::create(self.0, &sc.name, n, d, sc.log_every).unwrap();
        let mut ticks_csv = csv::Writer::from_path(self.0.join("ticks.csv")).unwrap();
        let mut ring = LogRing::<TickLog<N, D>, 4096>::new();
        let (mut tx, mut rx) = ring.split();
        let done = AtomicBool::new(false);
        let every = sc.log_every;
        let (allocs, end, rows) = std::thread::scope(|scope| {
            let writer = scope.spawn(|| {
                write_log(&mut rx, &mut sink, &mut ticks_csv, every, &done).unwrap();
                sink.rows()
            });
            let before = this_thread();
            let end = engine.run(&mut s, &mut link, &mut clock, &mut arm, &mut tx, &|| false);
            let allocs = this_thread() - before;
            done.store(true, Ordering::Release);
            (allocs, end, writer.join().unwrap())
        });
        assert_eq!(end, PlantEnd::Done);
        sink.dropped(tx.dropped());
        sink.finish(armloop_plant::Status::Ok, None).unwrap();
        (
            s.stats.counts.ticks,
            tx.pushed(),
            tx.dropped(),
            rows,
            // Heap calls on the loop thread over the whole hour; the scripted controller's
            // step runs on it too, and allocates nothing either.
            allocs,
        )
    }
}

fn vm_hwm_kib() -> u64 {
    let s = std::fs::read_to_string("/proc/self/status").unwrap();
    let l = s.lines().find(|l| l.starts_with("VmHWM:")).unwrap();
    l.split_whitespace().nth(1).unwrap().parse().unwrap()
}

/// Runs `test` of this binary alone in a child process, so that what the child measures of
/// itself (its peak resident memory) is not another test's thread; true in that child.
fn in_child(test: &str) -> bool {
    if std::env::var_os("ARMLOOP_TEST_CHILD").is_some() {
        return true;
    }
    let o = std::process::Command::new(std::env::current_exe().unwrap())
        .args([
            test,
            "--exact",
            "--include-ignored",
            "--nocapture",
            "--test-threads=1",
        ])
        .env("ARMLOOP_TEST_CHILD", "1")
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    print!("{out}");
    assert!(
        o.status.success(),
        "{out}{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(out.contains("1 passed"), "the child ran no test: {out}");
    false
}

#[test]
#[ignore = "an hour of ticks (about 20 s); run by .ci/run with --ignored"]
fn an_hour_of_ticks_runs_in_bounded_memory_and_loses_nothing_it_logged() {
    // Peak memory is measured in a child process of its own: VmHWM is the process's, and the
    // other tests of this binary run in threads beside it.
    if !in_child("an_hour_of_ticks_runs_in_bounded_memory_and_loses_nothing_it_logged") {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let mut sc = default_scenario(3600.0, "");
    sc.log_every = 1000;
    let before = vm_hwm_kib();
    let (ticks, pushed, dropped, rows, allocs) = dispatch(&sc, Hour(dir.path())).unwrap();
    let grew = vm_hwm_kib().saturating_sub(before);
    println!(
        "an hour: {ticks} ticks, {pushed} logged, {dropped} dropped; peak RSS grew {grew} KiB"
    );
    assert_eq!(ticks, 3_600_000);
    // Every tick went into the ring or was counted as dropped, and the writer wrote every one
    // that went in.
    assert_eq!(pushed + dropped, ticks);
    assert_eq!(rows, pushed);
    // The writer keeps up with a loop that runs as fast as it can (none dropped in the runs
    // we made); a loaded machine may drop a few, never more than 1 %.
    assert!(dropped * 100 <= ticks, "{dropped} of {ticks} dropped");
    assert_eq!(allocs, 0, "the loop thread called the heap");
    // log.csv keeps every 1000th row: 3600 rows and the header.
    let log = std::fs::read_to_string(dir.path().join("log.csv")).unwrap();
    assert_eq!(log.lines().count() as u64, 1 + pushed.div_ceil(1000));
    // The old loop kept every tick in RAM (about 200 B a tick: 700 MB an hour); the ring and
    // the streaming writer keep a few MB whatever the duration.
    assert!(
        grew < 64 * 1024,
        "peak RSS grew by {grew} KiB over an hour of ticks"
    );
}

struct Stalled<'a>(&'a Path);

impl Visit for Stalled<'_> {
    type Out = (u64, u64);
    fn visit<A: ArmModel<N, D>, const N: usize, const D: usize>(
        self,
        sc: &Scenario,
        arms: Arms<A, N, D>,
    ) -> Self::Out {
        let engine = loop_config(sc, &arms, TOKEN).unwrap();
        let mut clock = VirtualClock::new(0);
        let mut link = link(sc, &arms, &clock);
        let mut arm = armloop_sim::plant(sc, &arms);
        let mut s = engine.state();
        let (n, d) = sc.dims();
        let mut sink = LogSink::create(self.0, &sc.name, n, d, 1).unwrap();
        let mut ticks_csv = csv::Writer::from_path(self.0.join("ticks.csv")).unwrap();
        // A writer that is stalled for the whole run: a 64-slot ring holds 63 rows.
        let mut ring = LogRing::<TickLog<N, D>, 64>::new();
        let (mut tx, mut rx) = ring.split();
        let end = engine.run(&mut s, &mut link, &mut clock, &mut arm, &mut tx, &|| false);
        assert_eq!(end, PlantEnd::Done);
        let done = AtomicBool::new(true);
        write_log(&mut rx, &mut sink, &mut ticks_csv, 1, &done).unwrap();
        sink.dropped(s.stats.counts.log_drops);
        sink.finish(armloop_plant::Status::Ok, None).unwrap();
        (s.stats.counts.ticks, s.stats.counts.log_drops)
    }
}

#[test]
fn a_stalled_writer_loses_rows_the_loop_counts_and_the_summary_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let sc = default_scenario(1.0, "");
    let (ticks, drops) = dispatch(&sc, Stalled(dir.path())).unwrap();
    assert_eq!((ticks, drops), (1000, 1000 - 63));
    let log = std::fs::read_to_string(dir.path().join("log.csv")).unwrap();
    assert_eq!(log.lines().count(), 1 + 63);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["log_drops"], drops);
}
