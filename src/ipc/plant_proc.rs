//! The plant process: a periodic loop on CLOCK_MONOTONIC that publishes the state, waits for
//! the answering command until the deadline and integrates one period.
//!
//! What is applied is the safety layer's decision (`armloop_controller::safety`, the same code
//! as in `sim`): a missed deadline holds the last torque and counts the miss; a command that
//! arrives later is counted and discarded; a command that is not finite or over the torque
//! limits is rejected. After `max_consecutive_misses` samples without an acceptable command
//! the layer enters its safe stop (joint damping plus gravity compensation), and the plant
//! keeps running and logging; the state it publishes carries `SAFE_STOP`, so the controller
//! pauses its reference. It re-arms after `rearm_ticks` accepted commands in a row, ramping
//! at the torque-rate limit.
use crate::alloc_count;
use crate::arms::{self, ArmModel, Arms, Visit};
use crate::report::{LogSink, Row, SafetyReport};
use crate::rt::{self, now_ns, sleep_until, RtOptions};
use crate::scenario::Scenario;
use crate::timing::{Counts, Latency, Percentiles, SuccessRate};
use armloop_controller::ResumeState;
use armloop_plant::{Status, TickOutput, TickRecord};
use armloop_shared::msg::PlantState;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::mpsc::{sync_channel, TrySendError};

/// Settings of the plant process.
#[derive(Clone, Debug)]
pub struct PlantOptions {
    /// Service prefix of the run.
    pub service: String,
    /// Real-time settings of the loop thread.
    pub rt: RtOptions,
    /// How long to wait for a controller to connect, s.
    pub connect_timeout: f64,
    /// The run's token (from `ARMLOOP_RUN_TOKEN`).
    pub token: u64,
}

/// Timing of one tick, for `ticks.csv`.
#[derive(Clone, Copy, Debug, Serialize)]
struct TickTiming {
    tick: u64,
    lateness_ns: u64,
    round_trip_ns: u64,
    compute_ns: u64,
    step_ns: u64,
    miss: bool,
    safe_stop: bool,
}

/// What `timing.json` holds.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PlantReport {
    /// Scenario name.
    pub name: String,
    /// "ok", or why the run ended early.
    pub status: String,
    /// Control period, µs.
    pub period_us: f64,
    /// Deadline after the nominal start of each slot, µs.
    pub deadline_us: f64,
    /// Deadline accounting.
    pub counts: Counts,
    /// Misses / ticks.
    pub miss_rate: f64,
    /// Lowest success rate over 100 ticks.
    pub min_success_rate: f64,
    /// Wake-up lateness of the loop.
    pub lateness: Percentiles,
    /// Publish to command received.
    pub round_trip: Percentiles,
    /// The controller's compute time, as it reported it.
    pub compute: Percentiles,
    /// One plant step (integration of one period plus the sensor reading).
    pub plant_step: Percentiles,
    /// Ticks at which a miss occurred (first 1 000).
    pub miss_ticks: Vec<u64>,
    /// CPU time of the plant process, s (user, system).
    pub cpu_s: [f64; 2],
    /// Calls into the system heap on the loop thread after start-up (tick 0).
    pub loop_allocations: u64,
    /// Small allocations served from the start-up pool instead (iceoryx2 0.10's `Rc` per
    /// loan).
    pub pool_allocations: u64,
    /// Times the pool was empty (0: it never fell back to the heap).
    pub pool_exhausted: u64,
    /// Warnings from real-time settings that were not permitted.
    pub warnings: Vec<String>,
    /// Wake-up lateness histogram buckets (µs upper bound, count).
    pub lateness_buckets: Vec<(f64, u64)>,
    /// Round-trip histogram buckets (µs upper bound, count).
    pub round_trip_buckets: Vec<(f64, u64)>,
}

struct LogItem<const N: usize, const D: usize> {
    record: TickRecord<f64, N, D>,
    timing: TickTiming,
}

/// Runs the plant process; writes log.csv, summary.json, error.svg, ticks.csv and timing.json
/// into `out`.
pub fn run(sc: &Scenario, opts: &PlantOptions, out: &Path) -> Result<PlantReport, String> {
    struct Run<'a>(&'a PlantOptions, &'a Path);
    impl Visit for Run<'_> {
        type Out = Result<PlantReport, String>;
        fn visit<A: ArmModel<N, D>, const N: usize, const D: usize>(
            self,
            sc: &Scenario,
            arms: Arms<A, N, D>,
        ) -> Self::Out {
            run_typed(sc, &arms, self.0, self.1)
        }
    }
    arms::dispatch(sc, Run(opts, out)).map_err(|e| e.to_string())?
}

fn run_typed<A: ArmModel<N, D>, const N: usize, const D: usize>(
    sc: &Scenario,
    arms: &Arms<A, N, D>,
    opts: &PlantOptions,
    out: &Path,
) -> Result<PlantReport, String> {
    rt::stop_flag();
    let (_node, services, warnings) = super::start("plant", &opts.service, &opts.rt)?;
    let ports = services.plant_ports()?;

    let connect_deadline = now_ns() + (opts.connect_timeout * 1e9) as u64;
    while !services.controller_connected() {
        if rt::stop_requested() {
            return Err("interrupted by a signal before a controller connected".into());
        }
        if now_ns() > connect_deadline {
            return Err(format!(
                "no controller connected to `{}` within {} s",
                opts.service, opts.connect_timeout
            ));
        }
        std::thread::sleep(std::time::Duration::from_millis(1));
    }

    let ticks = sc.ticks();
    // The log streams to disk as the run goes, through a bounded queue to a thread that is
    // not the loop's: the loop never blocks on it (a full queue drops and counts), memory is
    // constant for any duration, and the file holds every row up to the last flush (once a
    // second) if the plant is killed.
    let (tx, rx) = sync_channel::<LogItem<N, D>>(4096);
    let (n, d) = sc.dims();
    let mut sink = LogSink::create(out, &sc.name, n, d, sc.log_every)
        .map_err(|e| format!("{}: {e}", out.display()))?;
    let mut ticks_csv = csv::Writer::from_path(out.join("ticks.csv")).map_err(|e| e.to_string())?;
    let every = sc.log_every.max(1);
    let logger = std::thread::spawn(move || -> Result<LogSink, String> {
        let mut error = None;
        for item in rx {
            // ticks.csv keeps the rows log.csv keeps (every `log_every`-th), joined by row.
            let keep = sink.rows() % every == 0;
            let r = sink.push(&Row::of(&item.record)).and_then(|()| {
                if keep {
                    ticks_csv
                        .serialize(item.timing)
                        .map_err(std::io::Error::other)
                } else {
                    Ok(())
                }
            });
            if let Err(e) = r {
                error.get_or_insert(e);
            }
            if sink.rows() % 1000 == 0 {
                let _ = sink.flush();
                let _ = ticks_csv.flush();
            }
        }
        ticks_csv.flush().map_err(|e| e.to_string())?;
        match error {
            Some(e) => Err(format!("writing the log: {e}")),
            None => Ok(sink),
        }
    });

    let mut plant = crate::sim::plant(sc, arms);
    let arm_id = arms::arm_id::<A, N, D>(&arms.plant);
    let traj = arms::trajectory::<f64, D>(sc);
    let rtc = &sc.realtime;
    let period = (sc.dt() * 1e9).round() as u64;
    let deadline = (rtc.deadline * period as f64) as u64;
    let mut guard = crate::sim::guard(sc, arms).map_err(|e| e.to_string())?;
    // The reference clock: kept here, because the plant knows the outages, and published with
    // each state; the same clock in f64 gives the reference this log records.
    let resume = arms::resume(sc).map_err(|e| e.to_string())?;
    let mut clock = ResumeState::<f64, D>::default();

    let mut lateness = Latency::default();
    let mut round_trip = Latency::default();
    let mut compute = Latency::default();
    let mut step = Latency::default();
    let mut success = SuccessRate::default();
    let mut counts = Counts::default();
    let mut miss_ticks = Vec::with_capacity(1000);
    let mut miss_run = 0u64;
    let mut publisher = None;
    let mut status = Status::Ok;

    // Counted from the end of tick 0: the first publish and receive set up iceoryx2's
    // connections (about 140 allocations), which is start-up.
    let mut allocs_before = u64::MAX;
    let mut pool_before = 0;
    let mut interrupted = None;
    rt::stop_flag();
    alloc_count::use_pool(true);
    let mut next = now_ns() + period;
    for k in 0..ticks {
        sleep_until(next);
        let slot = next;
        let woke = now_ns();
        let late = woke.saturating_sub(next);
        lateness.record(late);
        if late >= period {
            let behind = late / period;
            counts.skipped_slots += behind;
            next += behind * period;
        }

        let meas = match plant.measure() {
            Ok(m) => m,
            Err(d) => {
                status = Status::Diverged(d);
                break;
            }
        };
        let state_flags = if guard.safe_stop() {
            PlantState::SAFE_STOP
        } else {
            0
        };
        let published = now_ns();
        let mut state = PlantState::new(k, published, arm_id, opts.token, &meas, state_flags);
        state.ref_tick = clock.clock;
        ports.publish(state)?;
        let (reference, _) = resume.reference(
            &mut clock,
            &traj,
            &meas.x,
            &meas.xd,
            &meas.xdd,
            state_flags != 0,
        );

        // Wait for the answer to k until the deadline, measured from the nominal slot (so a late
        // wake-up eats into it, as it would on a real robot); discard and count older answers.
        let due = slot + deadline;
        let mut answer = None;
        loop {
            while let Some(c) = ports
                .command
                .receive()
                .map_err(|e| format!("receive: {e}"))?
            {
                // Only this run's controller, for this arm: anything else is counted apart and
                // never applied. The plant holds to the publisher (iceoryx2's id) it took the
                // first command from, and takes another only while the safe stop holds the
                // arm (the first one is gone: a restarted controller).
                let id = c.header().publisher_id();
                let known = publisher.is_none_or(|p| p == id);
                let ours = c.token == opts.token && c.arm_id == arm_id && c.seq <= k;
                if !ours || (!known && !guard.safe_stop()) {
                    counts.foreign += 1;
                } else if c.seq == k {
                    publisher = Some(id);
                    answer = Some((*c, now_ns()));
                } else {
                    counts.late_arrivals += 1;
                }
            }
            if answer.is_some() || now_ns() >= due {
                break;
            }
            std::hint::spin_loop();
        }

        let on_time = answer.is_some();
        success.push(on_time);
        let (mut rt_ns, mut cmp_ns) = (0, 0);
        if let Some((c, at)) = answer {
            counts.on_time += 1;
            miss_run = 0;
            rt_ns = at - published;
            cmp_ns = c.compute_ns;
            round_trip.record(rt_ns);
            compute.record(cmp_ns);
        } else {
            counts.misses += 1;
            miss_run += 1;
            counts.longest_miss_run = counts.longest_miss_run.max(miss_run);
            if miss_ticks.len() < miss_ticks.capacity() {
                miss_ticks.push(k);
            }
        }
        // The safety layer decides what is applied: the command if it passes, else the held
        // torque or the safe stop (the same code as `sim`, so a run without misses is
        // bit-identical to it).
        let command = answer.and_then(|(c, _)| c.torque::<N>());
        let (tau, safety_flags) = guard.apply(&meas, command.as_ref());
        let flags = answer.map_or(0, |(c, _)| c.flags) | safety_flags.bits();
        let safe_stop = guard.safe_stop();

        let record = TickRecord {
            k,
            meas,
            out: TickOutput {
                tau,
                flags,
                reference: reference.x,
            },
        };
        let t0 = now_ns();
        let advanced = plant.advance(&tau);
        let step_ns = now_ns() - t0;
        step.record(step_ns);
        let item = LogItem {
            record,
            timing: TickTiming {
                tick: k,
                lateness_ns: late,
                round_trip_ns: rt_ns,
                compute_ns: cmp_ns,
                step_ns,
                miss: !on_time,
                safe_stop,
            },
        };
        match tx.try_send(item) {
            Ok(()) => {}
            Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => {
                counts.log_drops += 1
            }
        }
        counts.ticks += 1;
        if k == 0 {
            allocs_before = alloc_count::this_thread();
            pool_before = alloc_count::pool_allocations();
        }
        if let Err(d) = advanced {
            status = Status::Diverged(d);
            break;
        }
        next += period;
        // SIGINT or SIGTERM: stop at this tick boundary; the log and the reports follow.
        if rt::stop_requested() {
            interrupted = Some(k);
            break;
        }
    }
    let sc_counts = guard.state().counts;
    counts.safe_stops = sc_counts.safe_stops;
    counts.rearms = sc_counts.rearms;
    counts.safe_stop_ticks = sc_counts.safe_stop_ticks;
    let loop_allocations = alloc_count::this_thread().saturating_sub(allocs_before);
    let pool_allocations = alloc_count::pool_allocations() - pool_before;
    alloc_count::use_pool(false);

    // Tell the controller the run is over (a few times: a sample can be missed while it exits).
    let end = PlantState::new(
        counts.ticks,
        now_ns(),
        arm_id,
        opts.token,
        &plant
            .measure()
            .unwrap_or(armloop_shared::Measurement::zeros()),
        PlantState::END,
    );
    for _ in 0..3 {
        let _ = ports.publish(end);
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    drop(tx);
    let mut sink = logger
        .join()
        .map_err(|_| "log thread panicked".to_string())??;
    if let Some(k) = interrupted {
        sink.interrupted(format!("by a signal after tick {k}"));
    }
    let summary = sink
        .finish(status, Some(SafetyReport::of(guard.state())))
        .map_err(|e| format!("writing {}: {e}", out.display()))?;

    let (u, s) = rt::cpu_time_ns();
    // "ok", "diverged at …" or "safe stop at …: cause", as the summary says.
    let status_text = summary.status.clone();
    let report = PlantReport {
        name: sc.name.clone(),
        status: status_text,
        period_us: period as f64 / 1e3,
        deadline_us: deadline as f64 / 1e3,
        counts,
        miss_rate: counts.misses as f64 / counts.ticks.max(1) as f64,
        min_success_rate: success.min,
        lateness: lateness.percentiles(),
        round_trip: round_trip.percentiles(),
        compute: compute.percentiles(),
        plant_step: step.percentiles(),
        miss_ticks,
        cpu_s: [u as f64 / 1e9, s as f64 / 1e9],
        loop_allocations,
        pool_allocations,
        pool_exhausted: alloc_count::pool_exhausted(),
        warnings,
        lateness_buckets: lateness.buckets(),
        round_trip_buckets: round_trip.buckets(),
    };
    let json = serde_json::to_string_pretty(&report).map_err(|e| e.to_string())?;
    std::fs::write(out.join("timing.json"), json).map_err(|e| e.to_string())?;
    Ok(report)
}
