//! A transport of your own: the loop engine's plant loop and controller loop in two threads,
//! joined by `std::sync::mpsc` channels instead of iceoryx2 or a socket.
//!
//! A transport implements the two traits of `armloop_rt::link`: `PlantLink` (the plant's
//! side: publish a state, receive commands) and `ControllerLink` (the controller's side:
//! receive states, publish commands, and block until a state may be waiting). It does not
//! judge what it carries: the loops check the run's token, the arm, the sequence and the
//! sender. The channels here are bounded (`sync_channel`), so that a send never blocks and never
//! allocates: a full channel drops the message, as a lossy transport would, and the loops count
//! what did not arrive.
//!
//! The plant loop (the paper's 2-link arm, simulated, behind the safety layer) runs on the main
//! thread at 1 kHz on the real clock for 1 s; the controller loop (the paper's law) answers
//! each state from a second thread. The arm starts 2.8 cm off a hold point. The example prints
//! the loops' counts and the final error, and exits with 1 unless both loops ended normally,
//! at most 10 % of the ticks missed their deadline and the final error is below 1 mm.
//!
//! ```text
//! cargo run --example custom_transport
//! ```
use armloop_controller::safety::{JointLimits, Safety, SafetyConfig};
use armloop_controller::{
    Controller, ControllerConfig, ControllerState, Gains, JacobianModel, Law, PaperLaw, Resume,
    ResumeState, Trajectory,
};
use armloop_plant::{Divergence, Noise, Plant, PlantConfig};
use armloop_rt::controller_loop::{ArmMismatch, ControllerEnd, ControllerLoopConfig, Wait};
use armloop_rt::link::{ControllerLink, Incoming, LinkError, LinkOp, Monotonic, PlantLink};
use armloop_rt::plant_loop::{Arm, PlantEnd, PlantLoop, PlantLoopConfig, TickLog};
use armloop_rt::ring::LogRing;
use armloop_rt::wait::GuardConfig;
use armloop_shared::msg::{PlantState, TorqueCommand};
use armloop_shared::{Dynamics, Elbow, Measurement, SVector, TwoLink};
use std::process::ExitCode;
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, SyncSender, TryRecvError, TrySendError};
use std::time::Duration;

type V2 = SVector<f64, 2>;

/// 1 kHz.
const PERIOD_NS: u64 = 1_000_000;
/// 1 s.
const TICKS: u64 = 1000;
/// The run's token: both loops drop any message without it.
const TOKEN: u64 = 0x5eed;
/// The arm's identity, carried in each state and required in each command.
const ARM_ID: u64 = 2;
/// Messages a channel holds; more are dropped.
const DEPTH: usize = 16;

/// The plant's end of the transport.
struct ChannelPlant {
    states: SyncSender<PlantState>,
    commands: Receiver<TorqueCommand>,
}

impl PlantLink for ChannelPlant {
    fn publish(&mut self, state: &PlantState) -> Result<(), LinkError> {
        match self.states.try_send(*state) {
            Ok(()) | Err(TrySendError::Full(_)) => Ok(()),
            Err(TrySendError::Disconnected(_)) => Err(LinkError::Closed {
                op: LinkOp::Publish,
            }),
        }
    }

    fn receive(&mut self) -> Result<Option<Incoming>, LinkError> {
        match self.commands.try_recv() {
            // One controller at the other end of the channel: its sender id is always 1.
            Ok(command) => Ok(Some(Incoming { command, sender: 1 })),
            Err(TryRecvError::Empty) => Ok(None),
            Err(TryRecvError::Disconnected) => Err(LinkError::Closed {
                op: LinkOp::Receive,
            }),
        }
    }
}

/// The controller's end of the transport. A state that arrives while the loop blocks waits
/// here for the next `receive`.
struct ChannelController {
    states: Receiver<PlantState>,
    commands: SyncSender<TorqueCommand>,
    waiting: Option<PlantState>,
}

impl ControllerLink for ChannelController {
    fn receive(&mut self) -> Result<Option<PlantState>, LinkError> {
        if let Some(state) = self.waiting.take() {
            return Ok(Some(state));
        }
        match self.states.try_recv() {
            Ok(state) => Ok(Some(state)),
            Err(TryRecvError::Empty) => Ok(None),
            Err(TryRecvError::Disconnected) => Err(LinkError::Closed {
                op: LinkOp::Receive,
            }),
        }
    }

    fn publish(&mut self, command: &TorqueCommand) -> Result<(), LinkError> {
        match self.commands.try_send(*command) {
            Ok(()) | Err(TrySendError::Full(_)) => Ok(()),
            Err(TrySendError::Disconnected(_)) => Err(LinkError::Closed {
                op: LinkOp::Publish,
            }),
        }
    }

    /// The `event` wait: blocks in the channel until a state arrives or the timeout passes.
    fn block(&mut self, timeout_ns: u64) -> Result<(), LinkError> {
        if self.waiting.is_none() {
            match self.states.recv_timeout(Duration::from_nanos(timeout_ns)) {
                Ok(state) => self.waiting = Some(state),
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => {
                    return Err(LinkError::Closed { op: LinkOp::Block })
                }
            }
        }
        Ok(())
    }
}

/// The simulated arm as the plant loop sees it (a real arm's driver would go here).
struct SimArm(Plant<f64, TwoLink<f64>, 2, 2>);

impl Arm<2, 2> for SimArm {
    type Error = Divergence;
    fn measure(&mut self) -> Result<Measurement<f64, 2, 2>, Divergence> {
        self.0.measure()
    }
    fn gravity(&self, q: &V2) -> V2 {
        self.0.arm().gravity(q)
    }
    fn advance(&mut self, tau: &V2) -> Result<(), Divergence> {
        self.0.advance(tau)
    }
}

/// The controller's thread: the paper's law on each state its loop takes, until the plant's
/// END.
fn control(
    mut link: ChannelController,
    trajectory: Trajectory<f64, 2>,
) -> Result<ControllerEnd, Box<dyn std::error::Error + Send + Sync>> {
    let law = Law::Paper(PaperLaw::from_k_max(0.9)?);
    let controller: Controller<f64, TwoLink<f64>, 2, 2> =
        Controller::try_new(ControllerConfig::new(
            TwoLink::paper(),
            JacobianModel::Scalar { k: 0.6 },
            law,
            Gains::uniform(100.0, 20.0),
        ))?;
    let mut state = ControllerState::new();
    // The reference clock: the plant keeps it (it pauses during a safe stop) and sends it
    // with each state.
    let resume = Resume::try_new(1e-3, 0.5)?;
    let mut clock = ResumeState::<f64, 2>::default();
    let config = ControllerLoopConfig {
        period_ns: PERIOD_NS,
        token: TOKEN,
        arm_id: ARM_ID,
        wait: Wait::Event,
        guard: GuardConfig::for_period(PERIOD_NS),
        plant_timeout_ns: 1_000_000_000,
        first_state_timeout_ns: 5_000_000_000,
    };
    let mut s = config.state();
    let step = |st: &PlantState| -> Result<TorqueCommand, ArmMismatch> {
        let m = st.measurement::<2, 2>().ok_or(ArmMismatch {
            plant: (u32::from(st.joints), u32::from(st.task), st.arm_id),
            controller: (2, 2, ARM_ID),
        })?;
        clock.clock = st.ref_tick;
        let safe_stop = st.flags & PlantState::SAFE_STOP != 0;
        let (reference, paused) =
            resume.reference(&mut clock, &trajectory, &m.x, &m.xd, &m.xdd, safe_stop);
        let mut command = controller.step(&mut state, &m, &reference);
        command.flags.insert(paused);
        let error = command.error.map_or(0, |e| e.code());
        // The loop fills in the sequence, the token, the arm and the compute time.
        Ok(TorqueCommand::new(
            st.seq,
            ARM_ID,
            TOKEN,
            &command.tau,
            0,
            command.flags.bits(),
            error,
        ))
    };
    Ok(config.run(&mut s, &mut link, &mut Monotonic, step, &|| false))
}

fn main() -> ExitCode {
    match run() {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::FAILURE,
        Err(e) => {
            eprintln!("custom_transport: {e}");
            ExitCode::FAILURE
        }
    }
}

/// Runs both loops; true when the run went as it should.
fn run() -> Result<bool, Box<dyn std::error::Error + Send + Sync>> {
    let arm = TwoLink::<f64>::paper();
    let point = V2::new(0.5, 5.0);
    let trajectory = Trajectory::Hold { point };
    let q0 = arm
        .inverse_kinematics(&(point + V2::new(0.02, -0.02)), Elbow::Up)
        .ok_or("the start is out of reach")?;
    // The default scenario's limits for the paper's arm.
    let limits = JointLimits {
        lower: V2::repeat(-std::f64::consts::TAU),
        upper: V2::repeat(std::f64::consts::TAU),
        velocity: V2::repeat(10.0),
        torque: V2::repeat(1000.0),
        torque_rate: V2::repeat(100_000.0),
    };
    let safety = Safety::try_new(SafetyConfig::new(limits, 1e-3, V2::new(200.0, 50.0)))?;
    let engine = PlantLoop::try_new(PlantLoopConfig {
        period_ns: PERIOD_NS,
        deadline_ns: PERIOD_NS / 2,
        ticks: TICKS,
        token: TOKEN,
        arm_id: ARM_ID,
        safety,
        resume: Resume::try_new(1e-3, 0.5)?,
        trajectory,
        guard: GuardConfig::for_period(PERIOD_NS),
    })?;

    let (state_tx, state_rx) = mpsc::sync_channel(DEPTH);
    let (command_tx, command_rx) = mpsc::sync_channel(DEPTH);
    let mut plant_link = ChannelPlant {
        states: state_tx,
        commands: command_rx,
    };
    let controller_link = ChannelController {
        states: state_rx,
        commands: command_tx,
        waiting: None,
    };
    let mut sim = SimArm(Plant::new(
        arm,
        PlantConfig::default(),
        q0,
        Noise::default(),
    ));
    let mut s = engine.state();
    let mut ring = LogRing::<TickLog<2, 2>, 1024>::new();
    let (mut log, mut records) = ring.split();

    let (plant_end, controller_end) = std::thread::scope(|scope| {
        let controller = scope.spawn(move || control(controller_link, trajectory));
        let end = engine.run(
            &mut s,
            &mut plant_link,
            &mut Monotonic,
            &mut sim,
            &mut log,
            &|| false,
        );
        // END, three times: the controller's loop ends on it. The plant's end of the channels
        // stays open until the controller has gone.
        let last = sim.measure().unwrap_or(Measurement::zeros());
        engine.finish(&s, &mut plant_link, &mut Monotonic, &last);
        (end, controller.join())
    });
    let controller_end =
        controller_end.map_err(|_| "the controller thread panicked".to_string())??;

    // The log, as a writer thread would drain it: the last tick's position error.
    let (mut logged, mut error) = (0u64, f64::NAN);
    while let Some(r) = records.pop() {
        logged += 1;
        error = (r.reference - r.meas.x).norm();
    }
    let c = s.stats.counts;
    let round_trip = s.stats.round_trip.percentiles();
    println!(
        "custom_transport: {} ticks ({logged} logged), {} on time, {} missed, {} late, {} safe stop(s)",
        c.ticks, c.on_time, c.misses, c.late_arrivals, c.safe_stops
    );
    println!(
        "custom_transport: round trip p50 {:.1} µs, p99 {:.1} µs; final error {error:.2e} m",
        round_trip.p50, round_trip.p99
    );
    let ended =
        matches!(plant_end, PlantEnd::Done) && matches!(controller_end, ControllerEnd::PlantEnded);
    if !ended {
        eprintln!("custom_transport: the plant loop ended {plant_end:?}, the controller loop {controller_end:?}");
    }
    let on_time = c.misses * 10 <= c.ticks;
    if !on_time {
        eprintln!(
            "custom_transport: {} of {} ticks missed their deadline",
            c.misses, c.ticks
        );
    }
    let tracked = error < 1e-3;
    if !tracked {
        eprintln!("custom_transport: final error {error:.2e} m, not below 1 mm");
    }
    Ok(ended && on_time && tracked && c.ticks == TICKS)
}
