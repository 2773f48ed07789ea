//! The controller process: waits for each state, runs the `no_std` controller on it and
//! publishes the torque.
//!
//! Wait strategies:
//! - `event`: block on the plant's iceoryx2 wake-up event (a syscall and a context switch per
//!   sample), then drain the subscriber;
//! - `poll`: busy-poll the subscriber (lowest latency, one core at 100 %);
//! - `hybrid`: sleep (absolute, CLOCK_MONOTONIC) until `guard` before the next expected sample,
//!   widened by the recent peak of the thread's own oversleep, then busy-poll: polling latency
//!   at a fraction of the CPU.
use crate::alloc_count;
use crate::arms::{self, ArmModel, Arms, Visit};
use crate::rt::{self, now_ns, sleep_until, RtOptions};
use crate::scenario::{Precision, Scenario};
use crate::timing::{Latency, Percentiles};
use armloop_shared::msg::{PlantState, TorqueCommand};
use armloop_shared::Real;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::time::Duration;

/// How the controller waits for the next state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum WaitStrategy {
    /// Block on the iceoryx2 event.
    Event,
    /// Busy-poll the subscriber.
    Poll,
    /// Sleep until just before the expected sample, then poll.
    Hybrid,
}

/// Settings of the controller process.
#[derive(Clone, Debug)]
pub struct ControllerOptions {
    /// Service prefix of the run.
    pub service: String,
    /// Wait strategy.
    pub wait: WaitStrategy,
    /// Hybrid: wake this long before the expected sample, µs.
    pub guard_us: u64,
    /// Give up when no state arrives for this long, s.
    pub plant_timeout: f64,
    /// Real-time settings of the loop thread.
    pub rt: RtOptions,
    /// The run's token (from `ARMLOOP_RUN_TOKEN`).
    pub token: u64,
}

/// States the controller dropped.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
pub struct Refused {
    /// Without the run's token.
    pub foreign: u64,
    /// With a sequence number not after the last one taken.
    pub stale: u64,
    /// With a sequence number further ahead than a live plant can be.
    pub jumped: u64,
}

impl Refused {
    /// Whether the controller takes state `s`: it carries the run's `token`, and its
    /// sequence comes after `last` (the last state taken) by at most `max_jump` + 1. The first
    /// state may have any sequence (a restarted controller joins mid-run). A refusal is
    /// counted.
    pub fn accept(&mut self, s: &PlantState, token: u64, last: Option<u64>, max_jump: u64) -> bool {
        if s.token != token {
            self.foreign += 1;
            false
        } else if last.is_some_and(|l| s.seq <= l) {
            self.stale += 1;
            false
        } else if last.is_some_and(|l| s.seq > l.saturating_add(1).saturating_add(max_jump)) {
            self.jumped += 1;
            false
        } else {
            true
        }
    }
}

/// What `controller.json` holds.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ControllerReport {
    /// Why the process stopped.
    pub exit: String,
    /// Wait strategy.
    pub wait: WaitStrategy,
    /// Steps run.
    pub steps: u64,
    /// States skipped because a newer one was already waiting.
    pub skipped_states: u64,
    /// States dropped: foreign, stale or jumped.
    pub refused: Refused,
    /// The controller step, ns.
    pub compute: Percentiles,
    /// Sample published → controller saw it.
    pub pickup: Percentiles,
    /// CPU time of the controller process, s (user, system).
    pub cpu_s: [f64; 2],
    /// Calls into the system heap on the loop thread after the first step.
    pub loop_allocations: u64,
    /// Small allocations served from the start-up pool instead (iceoryx2 0.10's `Rc` per
    /// loan).
    pub pool_allocations: u64,
    /// Times the pool was empty (0: it never fell back to the heap).
    pub pool_exhausted: u64,
    /// Warnings from real-time settings that were not permitted.
    pub warnings: Vec<String>,
}

/// Runs the controller process until the plant ends the run or disappears; writes
/// `controller.json` into `out`.
pub fn run(
    sc: &Scenario,
    opts: &ControllerOptions,
    out: &Path,
) -> Result<ControllerReport, String> {
    struct Run<'a>(&'a ControllerOptions, &'a Path);
    impl Visit for Run<'_> {
        type Out = Result<ControllerReport, String>;
        fn visit<A: ArmModel<N, D>, const N: usize, const D: usize>(
            self,
            sc: &Scenario,
            arms: Arms<A, N, D>,
        ) -> Self::Out {
            match sc.controller.precision {
                Precision::F64 => run_with::<f64, A, N, D>(sc, &arms, self.0, self.1),
                Precision::F32 => run_with::<f32, A, N, D>(sc, &arms, self.0, self.1),
            }
        }
    }
    arms::dispatch(sc, Run(opts, out)).map_err(|e| e.to_string())?
}

fn run_with<T: Real, A: ArmModel<N, D>, const N: usize, const D: usize>(
    sc: &Scenario,
    arms: &Arms<A, N, D>,
    opts: &ControllerOptions,
    out: &Path,
) -> Result<ControllerReport, String> {
    rt::stop_flag();
    let (_node, services, warnings) = super::start("controller", &opts.service, &opts.rt)?;
    let ports = services.controller_ports_within(Duration::from_secs(5))?;
    let mut ctl =
        crate::sim::scenario_controller::<T, A, N, D>(sc, arms).map_err(|e| e.to_string())?;
    let arm_id = arms::arm_id::<A, N, D>(&arms.plant);
    let period = (sc.dt() * 1e9).round() as u64;
    let timeout = (opts.plant_timeout * 1e9) as u64;
    let guard = opts.guard_us * 1000;

    let mut oversleep_peak = 0.0f64;
    let mut compute = Latency::default();
    let mut pickup = Latency::default();
    let mut steps = 0u64;
    let mut skipped = 0u64;
    let mut last_seq: Option<u64> = None;
    // A live plant publishes one state a period: more than a plant timeout's worth ahead of
    // the last one is not a state of this run.
    let max_jump = (timeout / period.max(1)).max(1000);
    let mut refused = Refused::default();
    let mut last_publish = 0u64;
    let mut last_seen = now_ns();
    let mut allocs_before = None;
    let mut pool_before = 0;
    rt::stop_flag();
    alloc_count::use_pool(true);
    let mut exit = "plant ended the run".to_string();
    loop {
        if rt::stop_requested() {
            exit = "interrupted by a signal".into();
            break;
        }
        // Wait for the next state.
        if opts.wait == WaitStrategy::Hybrid && last_seq.is_some() {
            // Wake `guard` before the expected sample, widened by how late this thread's own
            // wake-ups have recently been (a peak that decays by 10 % a period, capped at a
            // quarter period), so that a burst of late wake-ups does not make the controller
            // miss the samples it slept for, without polling for long after the burst.
            let widen = (oversleep_peak as u64).min(period / 4);
            let target = (last_publish + period).saturating_sub(guard + widen);
            if target > now_ns() {
                sleep_until(target);
                let late = now_ns().saturating_sub(target) as f64;
                oversleep_peak = (oversleep_peak * 0.9).max(late);
            }
        }
        let state: PlantState = loop {
            // Only the run's states, in order: a state without the token, or whose sequence
            // goes back or jumps further than a live plant can, is dropped and counted. (The
            // first state may have any sequence: a restarted controller joins mid-run.)
            let (newest, n) =
                ports.newest_state(|s| refused.accept(s, opts.token, last_seq, max_jump))?;
            skipped += n;
            if let Some(s) = newest {
                break s;
            }
            let now = now_ns();
            // Before the first state, allow the plant its start-up (it waits for us to connect).
            let limit = if last_seq.is_some() {
                timeout
            } else {
                timeout.max(10_000_000_000)
            };
            if now - last_seen > limit {
                let allocs = allocs_before.map_or(0, |b| alloc_count::this_thread() - b);
                let loans = alloc_count::pool_allocations() - pool_before;
                alloc_count::use_pool(false);
                let last = last_seq.map_or("none".to_string(), |s| s.to_string());
                return finish(
                    out,
                    format!(
                        "plant gone: no state for {:.1} s after seq {last}",
                        opts.plant_timeout
                    ),
                    opts.wait,
                    steps,
                    skipped,
                    refused,
                    &compute,
                    &pickup,
                    allocs,
                    loans,
                    warnings,
                );
            }
            match opts.wait {
                WaitStrategy::Event => {
                    let _ = ports
                        .wake
                        .timed_wait(|_| {}, Duration::from_millis(50))
                        .map_err(|e| format!("wait: {e}"))?;
                }
                WaitStrategy::Poll | WaitStrategy::Hybrid => std::hint::spin_loop(),
            }
        };
        let seen = now_ns();
        last_seen = seen;
        if state.flags & PlantState::END != 0 {
            break;
        }
        pickup.record(seen.saturating_sub(state.publish_ns));
        last_seq = Some(state.seq);
        last_publish = state.publish_ns;

        let m = match state.measurement::<N, D>() {
            Some(m) if state.arm_id == arm_id => m,
            _ => {
                alloc_count::use_pool(false);
                return Err(format!(
                    "the plant runs another arm (N = {}, D = {}, arm id {:016x}) than this \
                     controller (N = {N}, D = {D}, arm id {arm_id:016x}): refusing to control it",
                    state.joints, state.task, state.arm_id
                ));
            }
        };
        let t0 = now_ns();
        // The plant keeps the reference clock (it knows the outages): sample where it says.
        ctl.set_clock(state.ref_tick);
        let (cmd, out_tick) = ctl.step(&m, state.flags & PlantState::SAFE_STOP != 0);
        let dt = now_ns() - t0;
        ports.publish(TorqueCommand::new(
            state.seq,
            arm_id,
            opts.token,
            &out_tick.tau,
            dt,
            cmd.flags.bits(),
            cmd.error.map_or(0, |e| e.code()),
        ))?;
        compute.record(dt);
        steps += 1;
        if allocs_before.is_none() {
            allocs_before = Some(alloc_count::this_thread());
            pool_before = alloc_count::pool_allocations();
        }
    }
    let allocs = allocs_before.map_or(0, |b| alloc_count::this_thread() - b);
    let loans = alloc_count::pool_allocations() - pool_before;
    alloc_count::use_pool(false);
    finish(
        out, exit, opts.wait, steps, skipped, refused, &compute, &pickup, allocs, loans, warnings,
    )
}

#[allow(clippy::too_many_arguments)]
fn finish(
    out: &Path,
    exit: String,
    wait: WaitStrategy,
    steps: u64,
    skipped_states: u64,
    refused: Refused,
    compute: &Latency,
    pickup: &Latency,
    loop_allocations: u64,
    pool_allocations: u64,
    warnings: Vec<String>,
) -> Result<ControllerReport, String> {
    let (u, s) = rt::cpu_time_ns();
    let report = ControllerReport {
        exit,
        wait,
        steps,
        skipped_states,
        refused,
        compute: compute.percentiles(),
        pickup: pickup.percentiles(),
        cpu_s: [u as f64 / 1e9, s as f64 / 1e9],
        loop_allocations,
        pool_allocations,
        pool_exhausted: alloc_count::pool_exhausted(),
        warnings,
    };
    std::fs::create_dir_all(out).map_err(|e| e.to_string())?;
    let json = serde_json::to_string_pretty(&report).map_err(|e| e.to_string())?;
    std::fs::write(out.join("controller.json"), json).map_err(|e| e.to_string())?;
    Ok(report)
}
