//! armloop-controller on an emulated Cortex-M4F (QEMU mps2-an386, semihosting).
//!
//! 1. Replays the golden vectors recorded on the host (`armloop golden`) through each law of
//!    the paper's 2-link arm (and the paper law with the online estimator), and through the Panda's 6-D pose controller (its chain from the
//!    generated `const`s of `armloop model --rust`), and compares every torque with the
//!    host's f32 output; and the safety layer's and the model-based observer's vectors.
//! 2. Runs a short closed loop on the target: the arm model stepped in f32 by RK4.
//! 3. Counts instructions per controller step (and per safety-layer and observer sample) with
//!    SysTick under `-icount shift=0`.
//! 4. Measures the worst stack use of a step by painting the stack.
//!
//! Exits non-zero (semihosting EXIT_FAILURE) on any mismatch.
#![no_std]
#![no_main]

use armloop_controller::estimate::{AdaptiveRelaxation, Estimator, ScalarRls, ScalarRlsConfig};
use armloop_controller::observe::{
    JointReading, Observer, ObserverConfig, ObserverKind, ObserverState,
};
use armloop_controller::safety::{
    JointLimits, Safety, SafetyConfig, SafetyObserver, SafetyState,
};
use armloop_controller::{
    ComputedTorque, Controller, ControllerConfig, ControllerState, Gains, GuardedInverse,
    JacobianModel, Law, PaperLaw, Posture, Reference, Trajectory,
};
use armloop_shared::{
    rk4_step, Chain, Dynamics, JointState, Kinematics, Measurement, SVector, SerialArm, TwoLink,
};
use cortex_m::peripheral::{syst::SystClkSource, SYST};
use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, hprintln};

/// Host-recorded inputs and output of one tick, floats as IEEE-754 bits.
struct Tick {
    m: [u32; 13],
    r: [u32; 6],
    tau: [u32; 2],
    flags: u16,
}

/// The controller configuration the vectors were recorded with.
struct Config {
    k: [u32; 1],
    kp: [u32; 2],
    kv: [u32; 2],
    lambda: [u32; 1],
    ratio_min: [u32; 1],
    damping: [u32; 1],
}

/// The online estimator's settings (`[estimator]`), floats as IEEE-754 bits.
struct EstimatorBits {
    forgetting: [u32; 1],
    excitation: [u32; 1],
    k0: [u32; 1],
    p0: [u32; 1],
    min_updates: u32,
    tolerance: [u32; 1],
    target_g: [u32; 1],
    k_max: [u32; 1],
    cap: [u32; 1],
}

/// A URDF arm's tick: t, q, q̇, q̈ (N each), X, Ẋ, Ẍ (D each) in `m` (M = 1 + 3N + 3D);
/// the reference Xd, Ẋd, Ẍd in `r` (R = 3D); τ.
struct ChainTick<const M: usize, const R: usize, const N: usize> {
    m: [u32; M],
    r: [u32; R],
    tau: [u32; N],
    flags: u16,
}

/// A URDF arm's controller configuration (paper law, scalar k), with its null-space posture.
struct ChainConfig<const D: usize, const N: usize> {
    k: [u32; 1],
    kp: [u32; D],
    kv: [u32; D],
    lambda: [u32; 1],
    ratio_min: [u32; 1],
    damping: [u32; 1],
    q0: [u32; N],
    pkp: [u32; N],
    pkv: [u32; N],
}

/// The safety layer's configuration the vectors were recorded with.
struct SafetyConfigBits {
    lower: [u32; 2],
    upper: [u32; 2],
    velocity: [u32; 2],
    torque: [u32; 2],
    torque_rate: [u32; 2],
    damping: [u32; 2],
    dt: [u32; 1],
}

/// One tick of the safety layer: its inputs and the host's output.
struct SafetyTick {
    q: [u32; 2],
    qd: [u32; 2],
    g: [u32; 2],
    cmd: [u32; 2],
    present: bool,
    tau: [u32; 2],
    flags: u16,
}

/// The observer's settings (`[sensors]`), floats as IEEE-754 bits; `kind` 0 difference,
/// 1 Kalman, 2 model-based.
struct ObserverBits {
    kind: u8,
    dt: [u32; 1],
    delay: u8,
    q_noise: [u32; 1],
    qd_noise: [u32; 1],
    jerk: [u32; 1],
    cutoff_hz: [u32; 1],
}

/// One tick of the observer: the encoders' reading, the last three commanded torques (newest
/// first) and the host's estimate (q̂, q̂̇, q̂̈).
struct ObserverTick {
    q: [u32; 2],
    commanded: [u32; 6],
    estimate: [u32; 6],
}

include!("../golden/vectors.rs");

/// The Panda's chain, as `armloop model robots/panda/panda.urdf --rust` writes it.
#[allow(dead_code)]
mod panda_chain {
    include!("../golden/panda_chain.rs");
}

/// The UR5's chain, as `armloop model robots/ur5/ur5_robot.urdf --rust` writes it.
#[allow(dead_code)]
mod ur5_chain {
    include!("../golden/ur5_chain.rs");
}

/// Largest allowed difference between target and host torques, in units in the last place.
/// The same f32 operations run on both (libm is pure Rust, and Rust never contracts a·b + c
/// into a fused multiply-add on its own), so the expectation is 0; the check allows none.
const MAX_ULP: u32 = 0;

fn f(b: u32) -> f32 {
    f32::from_bits(b)
}

fn v2(b: &[u32]) -> SVector<f32, 2> {
    SVector::<f32, 2>::new(f(b[0]), f(b[1]))
}

#[derive(Clone, Copy, PartialEq)]
enum Kind {
    Paper,
    Naive,
    Exact,
    /// The paper law with the online estimator setting λ.
    Adaptive,
}

/// The estimator of the vectors, validated as on the host.
fn estimator(e: &EstimatorBits) -> Estimator<f32> {
    let rls = ScalarRls::try_new(ScalarRlsConfig {
        forgetting: f(e.forgetting[0]),
        excitation: f(e.excitation[0]),
        k0: f(e.k0[0]),
        p0: f(e.p0[0]),
        min_updates: e.min_updates,
        tolerance: f(e.tolerance[0]),
    });
    let relax = AdaptiveRelaxation::try_new(f(e.target_g[0]), f(e.k_max[0]), f(e.cap[0]));
    match (rls, relax) {
        (Ok(rls), Ok(relax)) => match Estimator::try_new(rls, relax) {
            Ok(e) => e,
            Err(_) => {
                hprintln!("estimator configuration refused");
                debug::exit(debug::EXIT_FAILURE);
                loop {}
            }
        },
        _ => {
            hprintln!("estimator configuration refused");
            debug::exit(debug::EXIT_FAILURE);
            loop {}
        }
    }
}

fn controller(c: &Config, kind: Kind) -> Controller<f32, TwoLink<f32>, 2, 2> {
    let arm = TwoLink::<f32>::paper();
    let (jacobian, law) = match kind {
        Kind::Paper | Kind::Adaptive => (
            JacobianModel::Scalar { k: f(c.k[0]) },
            Law::Paper(PaperLaw {
                relaxation: f(c.lambda[0]),
            }),
        ),
        Kind::Naive => (
            JacobianModel::Scalar { k: f(c.k[0]) },
            Law::ComputedTorque(ComputedTorque),
        ),
        Kind::Exact => (JacobianModel::Exact, Law::ComputedTorque(ComputedTorque)),
    };
    let mut cfg = ControllerConfig::new(
        arm,
        jacobian,
        law,
        Gains {
            kp: v2(&c.kp),
            kv: v2(&c.kv),
        },
    );
    cfg.inverse = GuardedInverse {
        ratio_min: f(c.ratio_min[0]),
        damping: f(c.damping[0]),
    };
    if kind == Kind::Adaptive {
        cfg.estimator = Some(estimator(&ADAPTIVE_ESTIMATOR));
    }
    validated(cfg)
}

/// The controller, or a failed run if the configuration does not validate.
fn validated<A, const N: usize, const D: usize>(
    cfg: ControllerConfig<f32, A, N, D>,
) -> Controller<f32, A, N, D>
where
    A: armloop_shared::SerialArm<f32, N, D> + armloop_shared::ToolKinematics<f32, N, D>,
{
    match Controller::try_new(cfg) {
        Ok(c) => c,
        Err(e) => {
            hprintln!("configuration: {}", e);
            debug::exit(debug::EXIT_FAILURE);
            loop {}
        }
    }
}

fn inputs(t: &Tick) -> (Measurement<f32, 2, 2>, Reference<f32, 2>) {
    let m = &t.m;
    (
        Measurement {
            t: f(m[0]),
            q: v2(&m[1..3]),
            qd: v2(&m[3..5]),
            qdd: v2(&m[5..7]),
            tau: SVector::zeros(),
            x: v2(&m[7..9]),
            xd: v2(&m[9..11]),
            xdd: v2(&m[11..13]),
        },
        Reference {
            x: v2(&t.r[0..2]),
            xd: v2(&t.r[2..4]),
            xdd: v2(&t.r[4..6]),
        },
    )
}

fn ulp_diff(a: f32, b: f32) -> u32 {
    let key = |x: f32| {
        let i = x.to_bits() as i32;
        if i < 0 {
            i32::MIN - i
        } else {
            i
        }
    };
    key(a).wrapping_sub(key(b)).unsigned_abs()
}

fn vn<const L: usize>(b: &[u32]) -> SVector<f32, L> {
    SVector::<f32, L>::from_fn(|i, _| f(b[i]))
}

/// A URDF arm's chain: built in f64 from the generated consts and cast to f32, as the host
/// does, so the two agree to the bit.
// Out of line: inlined into `main`, the image's literal pools fall out of the
// pc-relative range of the M4's loads ("out of range pc-relative fixup value").
#[inline(never)]
fn chain<const N: usize>(
    joints: &[armloop_shared::JointSpec<f64>; N],
    tip: &armloop_shared::FrameSpec<f64>,
    gravity: [f64; 3],
) -> Chain<f32, N> {
    match Chain::<f64, N>::new(joints, tip, gravity) {
        Ok(ch) => ch.cast::<f32>(),
        Err(_) => {
            hprintln!("a generated chain does not validate");
            debug::exit(debug::EXIT_FAILURE);
            loop {}
        }
    }
}

/// The paper law with a scalar Ĵ error and a posture on a URDF arm.
// Out of line: inlined into `main`, the image's literal pools fall out of the
// pc-relative range of the M4's loads ("out of range pc-relative fixup value").
#[inline(never)]
fn chain_controller<const N: usize, const D: usize>(
    arm: Chain<f32, N>,
    c: &ChainConfig<D, N>,
) -> Controller<f32, Chain<f32, N>, N, D> {
    let mut cfg = ControllerConfig::new(
        arm,
        JacobianModel::Scalar { k: f(c.k[0]) },
        Law::Paper(PaperLaw {
            relaxation: f(c.lambda[0]),
        }),
        Gains {
            kp: vn(&c.kp),
            kv: vn(&c.kv),
        },
    );
    cfg.inverse = GuardedInverse {
        ratio_min: f(c.ratio_min[0]),
        damping: f(c.damping[0]),
    };
    cfg.posture = Some(Posture {
        q0: vn(&c.q0),
        kp: vn(&c.pkp),
        kv: vn(&c.pkv),
    });
    validated(cfg)
}

// Out of line: inlined into `main`, the image's literal pools fall out of the
// pc-relative range of the M4's loads ("out of range pc-relative fixup value").
#[inline(never)]
fn chain_inputs<const M: usize, const R: usize, const N: usize, const D: usize>(
    t: &ChainTick<M, R, N>,
) -> (Measurement<f32, N, D>, Reference<f32, D>) {
    let m = &t.m;
    let (q, x) = (1, 1 + 3 * N);
    (
        Measurement {
            t: f(m[0]),
            q: vn(&m[q..q + N]),
            qd: vn(&m[q + N..q + 2 * N]),
            qdd: vn(&m[q + 2 * N..q + 3 * N]),
            tau: SVector::zeros(),
            x: vn(&m[x..x + D]),
            xd: vn(&m[x + D..x + 2 * D]),
            xdd: vn(&m[x + 2 * D..x + 3 * D]),
        },
        Reference {
            x: vn(&t.r[0..D]),
            xd: vn(&t.r[D..2 * D]),
            xdd: vn(&t.r[2 * D..3 * D]),
        },
    )
}

/// Replays one controller's vectors; returns the worst ULP difference. `tick` gives a
/// recorded tick's measurement, reference, torque bits and flags.
// Out of line: inlined into `main`, the image's literal pools fall out of the
// pc-relative range of the M4's loads ("out of range pc-relative fixup value").
#[inline(never)]
fn replay<A, T, const N: usize, const D: usize>(
    name: &str,
    ctl: &Controller<f32, A, N, D>,
    ticks: &[T],
    tick: impl Fn(&T) -> (Measurement<f32, N, D>, Reference<f32, D>, [u32; N], u16),
) -> u32
where
    A: SerialArm<f32, N, D> + armloop_shared::ToolKinematics<f32, N, D>,
{
    let mut state = ControllerState::new();
    let mut worst = 0;
    for (i, t) in ticks.iter().enumerate() {
        let (m, r, tau, flags) = tick(t);
        let cmd = ctl.step(&mut state, &m, &r);
        for j in 0..N {
            let d = ulp_diff(cmd.tau[j], f(tau[j]));
            if d > worst {
                worst = d;
            }
            if d > MAX_ULP {
                hprintln!(
                    "MISMATCH {} tick {} joint {}: target {} host {} ({} ulp)",
                    name,
                    i,
                    j,
                    cmd.tau[j],
                    f(tau[j]),
                    d
                );
            }
        }
        if cmd.flags.bits() != flags {
            hprintln!(
                "MISMATCH {} tick {}: flags {} vs host {}",
                name,
                i,
                cmd.flags.bits(),
                flags
            );
            worst = u32::MAX;
        }
    }
    hprintln!(
        "golden {}: {} ticks, worst difference {} ulp",
        name,
        ticks.len(),
        worst
    );
    worst
}

fn two_link_tick(t: &Tick) -> (Measurement<f32, 2, 2>, Reference<f32, 2>, [u32; 2], u16) {
    let (m, r) = inputs(t);
    (m, r, t.tau, t.flags)
}

fn chain_tick<const M: usize, const R: usize, const N: usize, const D: usize>(
    t: &ChainTick<M, R, N>,
) -> (Measurement<f32, N, D>, Reference<f32, D>, [u32; N], u16) {
    let (m, r) = chain_inputs(t);
    (m, r, t.tau, t.flags)
}

/// SysTick ticks elapsed between two readings of the 24-bit down-counter.
fn elapsed(start: u32, end: u32) -> u32 {
    start.wrapping_sub(end) & 0x00ff_ffff
}

/// Instructions per SysTick tick, calibrated on a block of a known number of instructions.
fn calibrate() -> u32 {
    let start = SYST::get_current();
    for _ in 0..1000 {
        // SAFETY: 1000 `nop`s: no memory, register or flag effects.
        unsafe {
            core::arch::asm!(
                ".rept 1000",
                "nop",
                ".endr",
                options(nomem, nostack, preserves_flags)
            )
        };
    }
    let ticks = elapsed(start, SYST::get_current()).max(1);
    // 10^6 nops plus ~3 instructions of loop overhead per 1000.
    1_003_000 / ticks
}

/// Instructions per controller step, averaged over 50 golden ticks repeated 20 times, less
/// the loop's own cost.
// Out of line: inlined into `main`, the image's literal pools fall out of the
// pc-relative range of the M4's loads ("out of range pc-relative fixup value").
#[inline(never)]
fn instructions_per_step<A, const N: usize, const D: usize>(
    ctl: &Controller<f32, A, N, D>,
    prepared: &[(Measurement<f32, N, D>, Reference<f32, D>); 50],
    per_tick: u32,
) -> u32
where
    A: SerialArm<f32, N, D> + armloop_shared::ToolKinematics<f32, N, D>,
{
    let mut state = ControllerState::new();
    let reps = 20u32;
    let start = SYST::get_current();
    for _ in 0..reps {
        for (m, r) in prepared.iter() {
            core::hint::black_box(ctl.step(
                &mut state,
                core::hint::black_box(m),
                core::hint::black_box(r),
            ));
        }
    }
    let with_step = elapsed(start, SYST::get_current());
    let start = SYST::get_current();
    for _ in 0..reps {
        for (m, r) in prepared.iter() {
            core::hint::black_box((core::hint::black_box(m), core::hint::black_box(r)));
        }
    }
    let empty = elapsed(start, SYST::get_current());
    (with_step.saturating_sub(empty)) * per_tick / (reps * prepared.len() as u32)
}

/// Instructions per call of `f` on the 50 golden inputs (20 repetitions), less the loop's cost.
#[inline(never)]
fn instructions_per_call<M>(prepared: &[M; 50], per_tick: u32, mut f: impl FnMut(&M)) -> u32 {
    let reps = 20u32;
    let start = SYST::get_current();
    for _ in 0..reps {
        for m in prepared.iter() {
            f(core::hint::black_box(m));
        }
    }
    let with_call = elapsed(start, SYST::get_current());
    let start = SYST::get_current();
    for _ in 0..reps {
        for m in prepared.iter() {
            core::hint::black_box(m);
        }
    }
    let empty = elapsed(start, SYST::get_current());
    (with_call.saturating_sub(empty)) * per_tick / (reps * prepared.len() as u32)
}

/// Where a chain controller's step goes: the model's terms (one call that gives X, J, J̇q̇,
/// M and h), and within them CRBA, RNEA's h and the kinematics called on their own.
#[inline(never)]
fn step_breakdown<const N: usize, const D: usize>(
    name: &str,
    arm: &Chain<f32, N>,
    prepared: &[(Measurement<f32, N, D>, Reference<f32, D>); 50],
    per_tick: u32,
) {
    let terms = instructions_per_call(prepared, per_tick, |(m, _)| {
        core::hint::black_box(SerialArm::<f32, N, D>::terms(arm, &m.q, &m.qd));
    });
    let crba = instructions_per_call(prepared, per_tick, |(m, _)| {
        core::hint::black_box(arm.mass_matrix(&m.q));
    });
    let rnea = instructions_per_call(prepared, per_tick, |(m, _)| {
        core::hint::black_box(arm.bias(&m.q, &m.qd));
    });
    let kin = instructions_per_call(prepared, per_tick, |(m, _)| {
        core::hint::black_box(Kinematics::<f32, N, D>::kinematics(arm, &m.q, &m.qd));
    });
    hprintln!(
        "instructions in {}: terms {} (alone: CRBA with its placements {}, RNEA h {}, FK + J + J̇q̇ {})",
        name,
        terms,
        crba,
        rnea,
        kin
    );
}

/// Instructions and stack of one controller's step, printed.
// Out of line: inlined into `main`, the image's literal pools fall out of the
// pc-relative range of the M4's loads ("out of range pc-relative fixup value").
#[inline(never)]
fn measure_step<A, const N: usize, const D: usize>(
    name: &str,
    ctl: &Controller<f32, A, N, D>,
    prepared: &[(Measurement<f32, N, D>, Reference<f32, D>); 50],
    per_tick: u32,
) where
    A: SerialArm<f32, N, D> + armloop_shared::ToolKinematics<f32, N, D>,
{
    let n = instructions_per_step(ctl, prepared, per_tick);
    let (m, r) = &prepared[10];
    let stack = stack_use(|| {
        let mut st = ControllerState::new();
        core::hint::black_box(ctl.step(
            &mut st,
            core::hint::black_box(m),
            core::hint::black_box(r),
        ));
    });
    hprintln!(
        "instructions per step {}: {} (stack {} bytes)",
        name,
        n,
        stack
    );
}

/// The safety layer of the vectors, in f32 as the host ran it.
#[inline(never)]
fn safety_layer() -> Safety<f32, 2> {
    let c = &SAFETY_CONFIG;
    let limits = JointLimits {
        lower: v2(&c.lower),
        upper: v2(&c.upper),
        velocity: v2(&c.velocity),
        torque: v2(&c.torque),
        torque_rate: v2(&c.torque_rate),
    };
    let dt = f64::from(f(c.dt[0]));
    match Safety::try_new(SafetyConfig::new(limits, dt, v2(&c.damping))) {
        Ok(s) => s,
        Err(e) => {
            hprintln!("safety configuration: {}", e);
            debug::exit(debug::EXIT_FAILURE);
            loop {}
        }
    }
}

/// Replays the safety layer's vector: the same torque bits and flags as the host, or a
/// mismatch report. Returns the worst difference in ulp (u32::MAX for a flag mismatch).
#[inline(never)]
fn replay_safety(safety: &Safety<f32, 2>) -> u32 {
    let mut st = SafetyState::new();
    let mut worst = 0;
    for (i, t) in SAFETY.iter().enumerate() {
        let cmd = v2(&t.cmd);
        let out = safety.process(
            &mut st,
            &v2(&t.q),
            &v2(&t.qd),
            &v2(&t.g),
            t.present.then_some(&cmd),
        );
        for j in 0..2 {
            let d = ulp_diff(out.tau[j], f(t.tau[j]));
            worst = worst.max(d);
            if d > MAX_ULP {
                hprintln!("MISMATCH safety tick {} joint {}: {} ulp", i, j, d);
            }
        }
        if out.flags.bits() != t.flags {
            hprintln!(
                "MISMATCH safety tick {}: flags {} vs host {}",
                i,
                out.flags.bits(),
                t.flags
            );
            worst = u32::MAX;
        }
    }
    let c = st.counts;
    hprintln!(
        "golden safety layer: {} ticks, worst difference {} ulp (rejected {}, held {}, safe stops {}, re-arms {})",
        SAFETY.len(),
        worst,
        c.rejected,
        c.held,
        c.safe_stops,
        c.rearms
    );
    worst
}

/// Instructions per safety-layer sample, over the vector's armed ticks 150–199 repeated 20
/// times, less the loop's own cost.
#[inline(never)]
fn safety_instructions(safety: &Safety<f32, 2>, per_tick: u32) -> u32 {
    let ticks = &SAFETY[300..350];
    let prepared: [(
        SVector<f32, 2>,
        SVector<f32, 2>,
        SVector<f32, 2>,
        SVector<f32, 2>,
    ); 50] = core::array::from_fn(|i| {
        let t = &ticks[i];
        (v2(&t.q), v2(&t.qd), v2(&t.g), v2(&t.cmd))
    });
    let mut st = SafetyState::new();
    let reps = 20u32;
    let start = SYST::get_current();
    for _ in 0..reps {
        for (q, qd, g, c) in prepared.iter() {
            core::hint::black_box(safety.process(
                &mut st,
                core::hint::black_box(q),
                core::hint::black_box(qd),
                core::hint::black_box(g),
                Some(core::hint::black_box(c)),
            ));
        }
    }
    let with = elapsed(start, SYST::get_current());
    let start = SYST::get_current();
    for _ in 0..reps {
        for p in prepared.iter() {
            core::hint::black_box(core::hint::black_box(p));
        }
    }
    let empty = elapsed(start, SYST::get_current());
    with.saturating_sub(empty) * per_tick / (reps * prepared.len() as u32)
}

/// The observer of the vectors, validated as on the host.
#[inline(never)]
fn observer() -> Observer<f32> {
    let c = &OBSERVER_CONFIG;
    let kind = match c.kind {
        0 => ObserverKind::Difference,
        1 => ObserverKind::Kalman,
        _ => ObserverKind::Model,
    };
    match Observer::try_new(ObserverConfig {
        kind,
        dt: f(c.dt[0]),
        delay: c.delay,
        q_noise: f(c.q_noise[0]),
        qd_noise: f(c.qd_noise[0]),
        jerk: f(c.jerk[0]),
        cutoff_hz: f(c.cutoff_hz[0]),
    }) {
        Ok(o) => o,
        Err(e) => {
            hprintln!("observer configuration: {}", e);
            debug::exit(debug::EXIT_FAILURE);
            loop {}
        }
    }
}

/// One observer sample on the paper's arm: the model's acceleration of the commanded torques.
#[inline(always)]
fn observe(
    o: &Observer<f32>,
    arm: &TwoLink<f32>,
    st: &mut ObserverState<f32, 2>,
    q: &SVector<f32, 2>,
    commanded: &[SVector<f32, 2>; 3],
) -> armloop_controller::JointEstimate<f32, 2> {
    let reading = JointReading { q: *q, qd: None };
    o.process(st, &reading, |q, qd, i| {
        arm.forward_dynamics(q, qd, &commanded[i])
            .unwrap_or_else(SVector::zeros)
    })
}

/// Replays the observer's vector; the worst difference in ulp.
#[inline(never)]
fn replay_observer(o: &Observer<f32>) -> u32 {
    let arm = TwoLink::<f32>::paper();
    let mut st = ObserverState::default();
    let mut worst = 0;
    for (i, t) in OBSERVER.iter().enumerate() {
        let commanded = [
            v2(&t.commanded[0..2]),
            v2(&t.commanded[2..4]),
            v2(&t.commanded[4..6]),
        ];
        let e = observe(o, &arm, &mut st, &v2(&t.q), &commanded);
        let got = [e.q[0], e.q[1], e.qd[0], e.qd[1], e.qdd[0], e.qdd[1]];
        for (j, g) in got.iter().enumerate() {
            let d = ulp_diff(*g, f(t.estimate[j]));
            if d > MAX_ULP {
                hprintln!("MISMATCH observer tick {} component {}: {} ulp", i, j, d);
            }
            worst = worst.max(d);
        }
    }
    hprintln!(
        "observer (model-based, 2-link, 17-bit encoders, 1 sample late): {} ticks, worst {} ulp",
        OBSERVER.len(),
        worst
    );
    worst
}

/// Instructions per observer sample, over the vector's ticks 100–149 repeated 20 times, less
/// the loop's own cost.
#[inline(never)]
fn observer_instructions(o: &Observer<f32>, per_tick: u32) -> u32 {
    let arm = TwoLink::<f32>::paper();
    let ticks = &OBSERVER[100..150];
    let prepared: [(SVector<f32, 2>, [SVector<f32, 2>; 3]); 50] = core::array::from_fn(|i| {
        let t = &ticks[i];
        (
            v2(&t.q),
            [
                v2(&t.commanded[0..2]),
                v2(&t.commanded[2..4]),
                v2(&t.commanded[4..6]),
            ],
        )
    });
    let mut st = ObserverState::default();
    let reps = 20u32;
    let start = SYST::get_current();
    for _ in 0..reps {
        for (q, c) in prepared.iter() {
            core::hint::black_box(observe(
                o,
                &arm,
                &mut st,
                core::hint::black_box(q),
                core::hint::black_box(c),
            ));
        }
    }
    let with = elapsed(start, SYST::get_current());
    let start = SYST::get_current();
    for _ in 0..reps {
        for p in prepared.iter() {
            core::hint::black_box(core::hint::black_box(p));
        }
    }
    let empty = elapsed(start, SYST::get_current());
    with.saturating_sub(empty) * per_tick / (reps * prepared.len() as u32)
}

const PAINT: u32 = 0xdead_beef;
const PAINT_WORDS: usize = 4096;

/// Paints the 16 KiB below the current stack pointer, runs `f`, and returns how many bytes
/// below the starting stack pointer were overwritten.
#[inline(never)]
fn stack_use(f: impl FnOnce()) -> usize {
    let sp = cortex_m::register::msp::read() as usize;
    let base = (sp - 64) & !3;
    for i in 0..PAINT_WORDS {
        // SAFETY: the 16 KiB below the stack pointer are free stack (RAM is 4 MiB and the stack
        // starts at its top), nothing else lives there, and volatile keeps the writes.
        unsafe { core::ptr::write_volatile((base - 4 * (i + 1)) as *mut u32, PAINT) };
    }
    f();
    let mut deepest = 0;
    for i in 0..PAINT_WORDS {
        // SAFETY: the same words as above, read back after `f` returned.
        let w = unsafe { core::ptr::read_volatile((base - 4 * (i + 1)) as *const u32) };
        if w != PAINT {
            deepest = i + 1;
        }
    }
    sp - (base - 4 * deepest)
}

/// A short closed loop on the target: the f32 arm stepped by RK4 under the paper law.
fn closed_loop(c: &Config, safety: &Safety<f32, 2>) -> (f32, f32, u64) {
    let arm = TwoLink::<f32>::paper();
    let ctl = controller(c, Kind::Paper);
    let mut guard = SafetyState::new();
    let traj = Trajectory::Circle {
        center: SVector::<f32, 2>::new(0.0, 5.0),
        u: SVector::<f32, 2>::new(1.0, 0.0),
        v: SVector::<f32, 2>::new(0.0, 1.0),
        radius: 0.5,
        omega: 1.0,
        phase: 0.0,
    };
    let x0 = traj.sample(0.0).x + SVector::<f32, 2>::new(0.3, -0.3);
    let q0 = arm
        .inverse_kinematics(&x0, armloop_shared::Elbow::Up)
        .unwrap_or_default();
    let mut s = JointState {
        q: q0,
        qd: SVector::zeros(),
    };
    let mut tau = SVector::<f32, 2>::zeros();
    let mut state = ControllerState::new();
    let (dt, sub) = (1e-3f32, 10);
    let mut e0 = 0.0;
    let mut e = 0.0;
    for k in 0..1000 {
        let t = k as f32 * dt;
        let qdd = arm.forward_dynamics(&s.q, &s.qd, &tau).unwrap_or_default();
        let kin = arm.kinematics(&s.q, &s.qd);
        let m = Measurement {
            t,
            q: s.q,
            qd: s.qd,
            qdd,
            tau,
            x: kin.x,
            xd: kin.jacobian * s.qd,
            xdd: kin.jacobian * qdd + kin.jdot_qdot,
        };
        let r = traj.sample(t);
        e = (r.x - m.x).norm();
        if k == 0 {
            e0 = e;
        }
        // The controller's command goes to the arm through the safety layer, as on the host.
        let cmd = ctl.step(&mut state, &m, &r).tau;
        tau = safety
            .process(&mut guard, &s.q, &s.qd, &arm.gravity(&s.q), Some(&cmd))
            .tau;
        for _ in 0..sub {
            s = rk4_step(&arm, &s, &tau, dt / sub as f32).unwrap_or(s);
        }
    }
    (e0, e, guard.counts.safe_stops)
}

#[entry]
fn main() -> ! {
    let Some(mut p) = cortex_m::Peripherals::take() else {
        debug::exit(debug::EXIT_FAILURE);
        loop {}
    };
    p.SYST.set_clock_source(SystClkSource::Core);
    p.SYST.set_reload(0x00ff_ffff);
    p.SYST.clear_current();
    p.SYST.enable_counter();

    let mut worst = 0;
    for (name, c, kind, ticks) in [
        ("paper", &PAPER_CONFIG, Kind::Paper, &PAPER),
        ("naive", &NAIVE_CONFIG, Kind::Naive, &NAIVE),
        ("exact", &EXACT_CONFIG, Kind::Exact, &EXACT),
        (
            "paper + estimator",
            &ADAPTIVE_CONFIG,
            Kind::Adaptive,
            &ADAPTIVE,
        ),
    ] {
        worst = worst.max(replay(name, &controller(c, kind), ticks, two_link_tick));
    }
    let panda = chain_controller(
        chain(
            &panda_chain::JOINTS,
            &panda_chain::TIP,
            panda_chain::GRAVITY,
        ),
        &PANDA_CONFIG,
    );
    worst = worst.max(replay("panda pose (paper)", &panda, &PANDA, chain_tick));
    let ur5 = chain_controller(
        chain(&ur5_chain::JOINTS, &ur5_chain::TIP, ur5_chain::GRAVITY),
        &UR5_CONFIG,
    );
    worst = worst.max(replay("ur5 position (paper)", &ur5, &UR5, chain_tick));
    let safety = safety_layer();
    worst = worst.max(replay_safety(&safety));
    let obs = observer();
    worst = worst.max(replay_observer(&obs));

    let (e0, e1, stops) = closed_loop(&PAPER_CONFIG, &safety);
    hprintln!(
        "closed loop on target (paper law, k = 0.6, 1 s, through the safety layer): |e| {} m -> {} m, {} safe stops",
        e0,
        e1,
        stops
    );

    let per_tick = calibrate();
    hprintln!("calibration: {} instructions per SysTick tick", per_tick);
    for (name, c, kind, ticks) in [
        ("paper", &PAPER_CONFIG, Kind::Paper, &PAPER),
        ("naive", &NAIVE_CONFIG, Kind::Naive, &NAIVE),
        ("exact", &EXACT_CONFIG, Kind::Exact, &EXACT),
        (
            "paper + estimator",
            &ADAPTIVE_CONFIG,
            Kind::Adaptive,
            &ADAPTIVE,
        ),
    ] {
        let prepared = core::array::from_fn(|i| inputs(&ticks[i]));
        measure_step(name, &controller(c, kind), &prepared, per_tick);
    }
    let prepared = core::array::from_fn(|i| chain_inputs(&PANDA[i]));
    measure_step("panda pose (paper)", &panda, &prepared, per_tick);
    step_breakdown("panda pose (paper)", &panda.config().model, &prepared, per_tick);
    let prepared = core::array::from_fn(|i| chain_inputs(&UR5[i]));
    measure_step("ur5 position (paper)", &ur5, &prepared, per_tick);
    hprintln!(
        "instructions per safety-layer sample (2-link): {}",
        safety_instructions(&safety, per_tick)
    );
    // The same layer judging the joints by its own Kalman filter (`SafetyConfig::observer`,
    // the observer vectors' settings with the kinematic design): counted, not replayed.
    let mut judged = *safety.config();
    judged.observer = Some(SafetyObserver {
        observer: match Observer::try_new(ObserverConfig {
            kind: ObserverKind::Kalman,
            ..*obs.config()
        }) {
            Ok(o) => o,
            Err(e) => {
                hprintln!("observer configuration: {}", e);
                debug::exit(debug::EXIT_FAILURE);
                loop {}
            }
        },
        use_qd: false,
    });
    match Safety::try_new(judged) {
        Ok(judged) => hprintln!(
            "instructions per safety-layer sample with its Kalman observer (2-link, 1 sample late): {}",
            safety_instructions(&judged, per_tick)
        ),
        Err(e) => {
            hprintln!("safety configuration: {}", e);
            debug::exit(debug::EXIT_FAILURE);
        }
    }
    hprintln!(
        "instructions per observer sample (model-based, 2-link, 1 sample late): {}",
        observer_instructions(&obs, per_tick)
    );

    let ok = worst <= MAX_ULP && e1 < 0.01 && e1.is_finite() && stops == 0;
    hprintln!("{}", if ok { "FIRMWARE OK" } else { "FIRMWARE FAILED" });
    debug::exit(if ok {
        debug::EXIT_SUCCESS
    } else {
        debug::EXIT_FAILURE
    });
    loop {}
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo) -> ! {
    hprintln!("panic: {}", info);
    debug::exit(debug::EXIT_FAILURE);
    loop {}
}
