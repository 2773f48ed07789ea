//! The controller process: the scenario's `no_std` controller driven by the loop engine
//! (`armloop_rt::controller_loop`: the wait strategies, the run's states in order, the newest
//! one) over any transport of `armloop-ipc`; this file is the wiring and the report.
use crate::ProcError;
use armloop_rt::alloc_count;
use armloop_rt::controller_loop::{ArmMismatch, ControllerEnd, ControllerLoopConfig};
pub use armloop_rt::controller_loop::{Refused, Wait};
use armloop_rt::link::{ControllerLink, Monotonic};
use armloop_rt::os::{self as rt, RtOptions};
use armloop_rt::timing::Percentiles;
use armloop_rt::wait::GuardConfig;
use armloop_scenario::build::{self, ArmModel, Arms, VisitTyped};
use armloop_scenario::Scenario;
use armloop_shared::msg::{PlantState, TorqueCommand};
use armloop_shared::Real;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::time::Duration;

/// Settings of the controller process.
#[derive(Clone, Debug)]
pub struct ControllerOptions {
    /// Service prefix of the run.
    pub service: String,
    /// Wait strategy.
    pub wait: Wait,
    /// Hybrid: the smallest guard before the expected sample, µs (it adapts above).
    pub guard_us: u64,
    /// Give up when no state arrives for this long, s.
    pub plant_timeout: f64,
    /// Give up when the plant's first state (or, over a socket, its connection) has not come
    /// within this long of the start, s.
    pub start_timeout: f64,
    /// Real-time settings of the loop thread.
    pub rt: RtOptions,
    /// The run's token (from `ARMLOOP_RUN_TOKEN`).
    pub token: u64,
    /// The transport.
    pub transport: armloop_ipc::socket::Transport,
    /// Socket: this process's address.
    pub bind: String,
    /// Socket: the plant's address.
    pub peer: String,
}

/// How a controller process that wrote its report ended, for its exit code. (A refused
/// state or a failed transport is an error of [`run`] instead.)
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ControllerExit {
    /// The plant sent END: it finished its run. Exit code 0.
    PlantEnded,
    /// No state of this run came within the start-up timeout: no plant (or only another
    /// run's). Exit code 1.
    NoPlant,
    /// The plant stopped sending mid-run: the controller looked for the timeout and found no
    /// state (a stall of the controller itself does not count). Exit code 1.
    PlantGone,
    /// A signal stopped the controller before the plant finished. Exit code 1.
    Interrupted,
}

impl ControllerExit {
    /// The process's exit code: 0 when the plant finished the run (or a signal stopped it,
    /// as the plant process reports it: the launcher's 130 tells the run's end), 1 when no
    /// plant came or the plant went away.
    pub fn code(self) -> u8 {
        match self {
            Self::PlantEnded | Self::Interrupted => 0,
            Self::NoPlant | Self::PlantGone => 1,
        }
    }
}

/// What `controller.json` holds.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ControllerReport {
    /// Why the process stopped, in one line.
    pub exit: String,
    /// Why the process stopped, for its exit code.
    pub end: ControllerExit,
    /// Wait strategy.
    pub wait: Wait,
    /// The real-time settings of the loop thread, as the kernel reports them back.
    pub settings: String,
    /// Steps run.
    pub steps: u64,
    /// States skipped because a newer one was already waiting.
    pub skipped_states: u64,
    /// States between two steps that were not stepped on (skipped for a newer one, or never
    /// received), as inclusive ranges of ticks (the first 1 000): a replay leaves them out.
    pub unstepped: Vec<[u64; 2]>,
    /// Ranges beyond those.
    pub unstepped_overflow: u64,
    /// States dropped: foreign, stale or jumped.
    pub refused: Refused,
    /// The controller step, ns.
    pub compute: Percentiles,
    /// Sample published → controller saw it.
    pub pickup: Percentiles,
    /// The hybrid sleep's wake-up lateness.
    pub wake: Percentiles,
    /// Stalls of the controller itself (stopped, preempted, a slow step): gaps between two
    /// looks at the link longer than the loop's look gap, which do not count towards the
    /// plant's timeout.
    #[serde(default)]
    pub stalls: u64,
    /// The longest of those gaps, s (0: none).
    #[serde(default)]
    pub longest_stall_s: f64,
    /// CPU time of the process per second of run.
    pub cpu_share: f64,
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
/// `controller.json` into `out`. How it ended is the report's `end` (its exit code).
pub fn run(
    sc: &Scenario,
    opts: &ControllerOptions,
    out: &Path,
) -> Result<ControllerReport, ProcError> {
    struct Run<'a>(&'a ControllerOptions, &'a Path);
    impl VisitTyped for Run<'_> {
        type Out = Result<ControllerReport, ProcError>;
        fn visit<T: Real, A: ArmModel<N, D>, const N: usize, const D: usize>(
            self,
            sc: &Scenario,
            arms: Arms<A, N, D>,
        ) -> Self::Out {
            run_with::<T, A, N, D>(sc, &arms, self.0, self.1)
        }
    }
    build::dispatch_typed(sc, Run(opts, out))?
}

/// The controller loop's configuration for `sc`.
pub fn loop_config<A: ArmModel<N, D>, const N: usize, const D: usize>(
    sc: &Scenario,
    arms: &Arms<A, N, D>,
    opts: &ControllerOptions,
) -> ControllerLoopConfig {
    let period = (sc.dt() * 1e9).round() as u64;
    let g = GuardConfig::for_period(period);
    let min = (opts.guard_us * 1000).min(g.max_ns());
    ControllerLoopConfig {
        period_ns: period,
        token: opts.token,
        arm_id: build::arm_id::<A, N, D>(&arms.plant),
        wait: opts.wait,
        guard: GuardConfig::new(min, g.max_ns(), 5_000, 0.99).unwrap_or(g),
        plant_timeout_ns: (opts.plant_timeout * 1e9) as u64,
        first_state_timeout_ns: (opts.start_timeout * 1e9) as u64,
    }
}

/// Runs the controller loop on `link` (any transport) and writes `controller.json`.
pub fn run_on<T: Real, A: ArmModel<N, D>, L: ControllerLink, const N: usize, const D: usize>(
    sc: &Scenario,
    arms: &Arms<A, N, D>,
    opts: &ControllerOptions,
    link: &mut L,
    out: &Path,
) -> Result<ControllerReport, ProcError> {
    let mut ctl = armloop_sim::tracking::<T, A, N, D>(sc, arms)?;
    let cfg = loop_config(sc, arms, opts);
    let arm_id = cfg.arm_id;
    let mut s = cfg.state();
    let mut warnings = rt::apply_reporting("controller", &opts.rt)?;
    if opts.wait == Wait::Poll {
        if let Some(w) = rt::throttle_warning(&opts.rt) {
            eprintln!("controller: warning: {w}");
            warnings.push(w);
        }
    }
    let applied = rt::applied();
    alloc_count::use_pool(true)?;
    let t0 = rt::now_ns();
    let end = cfg.run(
        &mut s,
        link,
        &mut Monotonic,
        |state: &PlantState| {
            let m = match state.measurement::<N, D>() {
                Some(m) if state.arm_id == arm_id => m,
                _ => {
                    return Err(ArmMismatch {
                        plant: (u32::from(state.joints), u32::from(state.task), state.arm_id),
                        controller: (N as u32, D as u32, arm_id),
                    })
                }
            };
            // The plant keeps the reference clock (it knows the outages): sample where it says.
            ctl.set_clock(state.ref_tick);
            let (cmd, out_tick) = ctl.step(&m, state.flags & PlantState::SAFE_STOP != 0);
            Ok(TorqueCommand::new(
                0,
                0,
                0,
                &out_tick.tau,
                0,
                cmd.flags.bits(),
                cmd.error.map_or(0, |e| e.code()),
            ))
        },
        &rt::stop_requested,
    );
    let wall = rt::now_ns() - t0;
    let _ = alloc_count::use_pool(false);
    let (exit, end) = match end {
        ControllerEnd::PlantEnded => (
            "plant ended the run".to_string(),
            ControllerExit::PlantEnded,
        ),
        ControllerEnd::Interrupted => (
            "interrupted by a signal".to_string(),
            ControllerExit::Interrupted,
        ),
        ControllerEnd::PlantGone(Some(last)) => {
            // Its own stalls did not count towards the timeout; say so if there were any.
            let stalls = if s.stalls == 0 {
                String::new()
            } else {
                format!(
                    " (not counting {} stalls of this controller, the longest {:.1} s)",
                    s.stalls,
                    s.longest_stall_ns as f64 / 1e9
                )
            };
            (
                format!(
                    "plant gone: no state for {:.1} s after seq {last}{stalls}",
                    opts.plant_timeout
                ),
                ControllerExit::PlantGone,
            )
        }
        ControllerEnd::PlantGone(None) => {
            let place = match opts.transport {
                armloop_ipc::socket::Transport::Iceoryx2 => format!("service {}", opts.service),
                _ => opts.peer.clone(),
            };
            let waited = cfg.plant_timeout_ns.max(cfg.first_state_timeout_ns) as f64 / 1e9;
            let r = s.refused;
            let exit = if r.total() == 0 {
                format!("no plant: no state on {place} within {waited:.1} s")
            } else {
                format!(
                    "no plant of this run: no state of it on {place} within {waited:.1} s \
                     ({} refused: {} foreign, {} stale, {} jumped)",
                    r.total(),
                    r.foreign,
                    r.stale,
                    r.jumped
                )
            };
            (exit, ControllerExit::NoPlant)
        }
        ControllerEnd::Refused(e) => return Err(e.into()),
        ControllerEnd::Link(e) => return Err(e.into()),
    };
    let (u, sy) = rt::cpu_time_ns();
    let report = ControllerReport {
        exit,
        end,
        wait: opts.wait,
        settings: applied,
        steps: s.steps,
        skipped_states: s.skipped,
        unstepped: s.unstepped.to_vec(),
        unstepped_overflow: s.unstepped_overflow,
        refused: s.refused,
        compute: s.compute.percentiles(),
        pickup: s.pickup.percentiles(),
        wake: s.wake.percentiles(),
        stalls: s.stalls,
        longest_stall_s: s.longest_stall_ns as f64 / 1e9,
        cpu_share: (u + sy) as f64 / wall.max(1) as f64,
        cpu_s: [u as f64 / 1e9, sy as f64 / 1e9],
        loop_allocations: s.loop_allocations,
        pool_allocations: s.pool_allocations,
        pool_exhausted: alloc_count::pool_exhausted(),
        warnings,
    };
    std::fs::create_dir_all(out).map_err(ProcError::io(out.display()))?;
    let path = out.join("controller.json");
    let json = serde_json::to_string_pretty(&report)
        .map_err(|e| ProcError::io(path.display())(e.into()))?;
    armloop_log::write_report(&path, json).map_err(ProcError::io(path.display()))?;
    Ok(report)
}

fn run_with<T: Real, A: ArmModel<N, D>, const N: usize, const D: usize>(
    sc: &Scenario,
    arms: &Arms<A, N, D>,
    opts: &ControllerOptions,
    out: &Path,
) -> Result<ControllerReport, ProcError> {
    use armloop_ipc::socket::{Socket, SocketController, Transport};
    rt::stop_flag();
    match opts.transport {
        Transport::Iceoryx2 => {
            let session = armloop_ipc::Session::start("controller", &opts.service)?;
            let mut ports = session
                .controller_ports_within(Duration::from_secs(5), opts.wait == Wait::Event)?;
            run_on::<T, A, _, N, D>(sc, arms, opts, &mut ports, out)
        }
        kind => {
            let socket = Socket::open(kind, &opts.bind, &opts.peer)?;
            let mut link =
                SocketController::connect(socket, &opts.peer, opts.token, opts.start_timeout)?;
            run_on::<T, A, _, N, D>(sc, arms, opts, &mut link, out)
        }
    }
}
