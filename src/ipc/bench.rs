//! `armloop bench ipc`: the state/torque round trip over iceoryx2 (each wait strategy), UDP
//! loopback and a Unix datagram socket, in one run with the same pinning; and `armloop bench
//! rate`: the loop's miss rate against the floor from 1 to 20 kHz.
//!
//! The iceoryx2 rows are the real loop (`armloop run`: plant and controller processes). The
//! socket rows send the same 128-byte state and 40-byte command between a periodic sender (the
//! plant's role, same clock and deadline) and an echo process that decodes the state, runs the
//! same controller step and answers; the sender blocks in `recv` with the deadline as timeout.
use super::controller_proc::Wait;
use super::launcher::{self, RunOptions};
use crate::arms::{self, ArmModel, Arms, Visit};
use crate::scenario::Scenario;
use armloop_rt::os::{self as rt, now_ns, sleep_until, RtOptions};
use armloop_rt::timing::{Latency, Percentiles};
use armloop_shared::msg::{PlantState, TorqueCommand};
use serde::{Deserialize, Serialize};
use std::net::UdpSocket;
use std::os::unix::net::UnixDatagram;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Duration;

/// A socket transport.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Socket {
    /// UDP on 127.0.0.1.
    Udp,
    /// A Unix datagram socket.
    Unix,
}

/// One row of the comparison.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct BenchRow {
    /// Transport and wait strategy.
    pub transport: String,
    /// Round trip, publish to answer received.
    pub round_trip: Percentiles,
    /// Answers that missed the deadline.
    pub misses: u64,
    /// CPU time of the answering process per second of run, s/s.
    pub answer_cpu: f64,
}

/// Bytes of a state on a socket.
const STATE_BYTES: usize = PlantState::WIRE_BYTES;
/// Bytes of a command on a socket.
const COMMAND_BYTES: usize = TorqueCommand::WIRE_BYTES;

/// The first state of the scenario's plant (what the socket rows send every tick).
fn first_state(sc: &Scenario) -> Result<PlantState, String> {
    struct First;
    impl Visit for First {
        type Out = Result<PlantState, String>;
        fn visit<A: ArmModel<N, D>, const N: usize, const D: usize>(
            self,
            sc: &Scenario,
            arms: Arms<A, N, D>,
        ) -> Self::Out {
            let mut p = crate::sim::plant(sc, &arms);
            let m = p.measure().map_err(|e| e.to_string())?;
            Ok(PlantState::new(
                0,
                0,
                arms::arm_id::<A, N, D>(&arms.plant),
                0,
                &m,
                0,
            ))
        }
    }
    arms::dispatch(sc, First).map_err(|e| e.to_string())?
}

enum Sock {
    Udp(UdpSocket),
    Unix(UnixDatagram),
}

impl Sock {
    fn send(&self, b: &[u8]) -> std::io::Result<usize> {
        match self {
            Sock::Udp(s) => s.send(b),
            Sock::Unix(s) => s.send(b),
        }
    }
    fn recv(&self, b: &mut [u8]) -> std::io::Result<usize> {
        match self {
            Sock::Udp(s) => s.recv(b),
            Sock::Unix(s) => s.recv(b),
        }
    }
    fn set_timeout(&self, d: Option<Duration>) -> std::io::Result<()> {
        match self {
            Sock::Udp(s) => s.set_read_timeout(d),
            Sock::Unix(s) => s.set_read_timeout(d),
        }
    }
    fn set_nonblocking(&self, on: bool) -> std::io::Result<()> {
        match self {
            Sock::Udp(s) => s.set_nonblocking(on),
            Sock::Unix(s) => s.set_nonblocking(on),
        }
    }
}

fn endpoints(kind: Socket, tag: &str) -> (String, String) {
    match kind {
        Socket::Udp => ("127.0.0.1:0".into(), "127.0.0.1:0".into()),
        Socket::Unix => {
            let d = std::env::temp_dir();
            (
                d.join(format!("armloop-{tag}-a.sock"))
                    .to_string_lossy()
                    .into_owned(),
                d.join(format!("armloop-{tag}-b.sock"))
                    .to_string_lossy()
                    .into_owned(),
            )
        }
    }
}

fn bind(kind: Socket, addr: &str) -> std::io::Result<Sock> {
    Ok(match kind {
        Socket::Udp => Sock::Udp(UdpSocket::bind(addr)?),
        Socket::Unix => {
            let _ = std::fs::remove_file(addr);
            Sock::Unix(UnixDatagram::bind(addr)?)
        }
    })
}

fn connect(s: &Sock, peer: &str) -> std::io::Result<()> {
    match s {
        Sock::Udp(u) => u.connect(peer),
        Sock::Unix(u) => u.connect(peer),
    }
}

fn local(s: &Sock, fallback: &str) -> String {
    match s {
        Sock::Udp(u) => u.local_addr().map(|a| a.to_string()).unwrap_or_default(),
        Sock::Unix(_) => fallback.to_string(),
    }
}

/// The echo process of a socket row: answers each state with the controller's torque until a
/// state with the END flag; prints its CPU time (s) on stdout. `poll`: spin on a non-blocking
/// socket instead of blocking in `recv`.
pub fn echo(
    sc: &Scenario,
    kind: Socket,
    bind_addr: &str,
    peer: &str,
    cpu: Option<usize>,
    poll: bool,
) -> Result<(), String> {
    let _ = rt::apply(&RtOptions {
        cpu,
        ..RtOptions::default()
    });
    let s = bind(kind, bind_addr).map_err(|e| format!("bind {bind_addr}: {e}"))?;
    connect(&s, peer).map_err(|e| format!("connect {peer}: {e}"))?;
    println!("{}", local(&s, bind_addr));
    s.set_timeout(Some(Duration::from_secs(5)))
        .map_err(|e| e.to_string())?;
    s.set_nonblocking(poll).map_err(|e| e.to_string())?;
    struct Echo<'a>(&'a Sock, bool);
    impl Visit for Echo<'_> {
        type Out = Result<(), String>;
        fn visit<A: ArmModel<N, D>, const N: usize, const D: usize>(
            self,
            sc: &Scenario,
            arms: Arms<A, N, D>,
        ) -> Self::Out {
            echo_loop::<A, N, D>(sc, &arms, self.0, self.1)
        }
    }
    arms::dispatch(sc, Echo(&s, poll)).map_err(|e| e.to_string())??;
    let (u, sy) = rt::cpu_time_ns();
    println!("{}", (u + sy) as f64 / 1e9);
    Ok(())
}

fn echo_loop<A: ArmModel<N, D>, const N: usize, const D: usize>(
    sc: &Scenario,
    arms: &Arms<A, N, D>,
    s: &Sock,
    poll: bool,
) -> Result<(), String> {
    let mut ctl =
        crate::sim::scenario_controller::<f64, A, N, D>(sc, arms).map_err(|e| e.to_string())?;
    let arm_id = arms::arm_id::<A, N, D>(&arms.plant);
    let mut buf = [0u8; STATE_BYTES];
    let give_up = Duration::from_secs(5).as_nanos() as u64;
    let mut last = now_ns();
    loop {
        let n = match s.recv(&mut buf) {
            Ok(n) => {
                last = now_ns();
                n
            }
            Err(e) if poll && e.kind() == std::io::ErrorKind::WouldBlock => {
                if now_ns() - last > give_up {
                    return Err("recv: no state for 5 s".into());
                }
                std::hint::spin_loop();
                continue;
            }
            Err(e) => return Err(format!("recv: {e}")),
        };
        if n != STATE_BYTES {
            continue;
        }
        let Some(state) = PlantState::from_le_bytes(&buf) else {
            continue;
        };
        if state.flags & PlantState::END != 0 {
            break;
        }
        let Some(m) = state.measurement::<N, D>() else {
            return Err("the state is for another arm".into());
        };
        let t0 = now_ns();
        let (_, out) = ctl.step(&m, state.flags & PlantState::SAFE_STOP != 0);
        let c = TorqueCommand::new(state.seq, arm_id, 0, &out.tau, now_ns() - t0, 0, 0);
        let _ = s.send(&c.to_le_bytes());
    }
    Ok(())
}

fn socket_row(
    sc_path: &Path,
    sc: &Scenario,
    kind: Socket,
    poll: bool,
    seconds: f64,
    pin: bool,
) -> Result<BenchRow, String> {
    let tag = format!("{}-{}", std::process::id(), now_ns());
    let (mine, theirs) = endpoints(kind, &tag);
    let s = bind(kind, &mine).map_err(|e| format!("bind: {e}"))?;
    let my_addr = local(&s, &mine);
    let two = pin && rt::cpus() >= 2;
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    let mut args = vec![
        "echo".to_string(),
        sc_path.to_string_lossy().into_owned(),
        "--socket".into(),
        format!("{kind:?}").to_lowercase(),
        "--bind".into(),
        theirs.clone(),
        "--peer".into(),
        my_addr,
    ];
    if poll {
        args.push("--poll".into());
    }
    if two {
        args.extend(["--cpu".to_string(), "1".to_string()]);
        let _ = rt::pin_to_cpu(0);
    }
    let mut child = Command::new(exe)
        .args(&args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .spawn()
        .map_err(|e| e.to_string())?;
    let mut stdout = std::io::BufReader::new(child.stdout.take().ok_or("no stdout")?);
    let mut line = String::new();
    std::io::BufRead::read_line(&mut stdout, &mut line).map_err(|e| e.to_string())?;
    connect(&s, line.trim()).map_err(|e| format!("connect: {e}"))?;
    // The sender busy-polls for the answer until the deadline, as the plant does.
    s.set_nonblocking(true).map_err(|e| e.to_string())?;

    let first = first_state(sc)?;
    let period = (sc.dt() * 1e9).round() as u64;
    let deadline = (sc.realtime.deadline * period as f64) as u64;
    let ticks = (seconds * 1e9 / period as f64) as u64;
    let mut h = Latency::default();
    let mut misses = 0;
    let mut buf = [0u8; COMMAND_BYTES];
    let mut next = now_ns() + 10 * period;
    for k in 0..ticks {
        sleep_until(next);
        let sent = now_ns();
        let _ = s.send(
            &PlantState {
                seq: k,
                publish_ns: sent,
                ..first
            }
            .to_le_bytes(),
        );
        let mut got = false;
        while now_ns() < sent + deadline {
            match s.recv(&mut buf) {
                Ok(COMMAND_BYTES)
                    if u64::from_le_bytes(buf[0..8].try_into().unwrap_or([0; 8])) == k =>
                {
                    h.record(now_ns() - sent);
                    got = true;
                    break;
                }
                Ok(_) => {}
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => std::hint::spin_loop(),
                Err(_) => break,
            }
        }
        misses += u64::from(!got);
        next += period;
        let now = now_ns();
        if now > next {
            next += (now - next).div_ceil(period) * period;
        }
    }
    let _ = s.send(
        &PlantState {
            seq: ticks,
            publish_ns: now_ns(),
            flags: PlantState::END,
            ..first
        }
        .to_le_bytes(),
    );
    line.clear();
    std::io::BufRead::read_line(&mut stdout, &mut line).map_err(|e| e.to_string())?;
    let _ = child.wait();
    if kind == Socket::Unix {
        let _ = std::fs::remove_file(&mine);
        let _ = std::fs::remove_file(&theirs);
    }
    Ok(BenchRow {
        transport: format!("{kind:?} {}", if poll { "poll" } else { "blocking" }).to_lowercase(),
        round_trip: h.percentiles(),
        misses,
        answer_cpu: line.trim().parse::<f64>().unwrap_or(f64::NAN) / seconds,
    })
}

/// Runs every transport for `seconds` at the scenario's rate.
pub fn bench_ipc(
    sc_path: &Path,
    sc: &Scenario,
    seconds: f64,
    out: &Path,
) -> Result<Vec<BenchRow>, String> {
    let mut sc = sc.clone();
    sc.duration = seconds;
    let tmp = out.join("bench-ipc.toml");
    std::fs::create_dir_all(out).map_err(|e| e.to_string())?;
    std::fs::write(&tmp, toml::to_string(&sc).map_err(|e| e.to_string())?)
        .map_err(|e| e.to_string())?;
    let _ = sc_path;
    let mut rows = Vec::new();
    for wait in [Wait::Poll, Wait::Hybrid, Wait::Event] {
        let opts = RunOptions {
            wait,
            fifo_priority: None,
            mlockall: false,
            pin: true,
            strict: false,
            floor: false,
            default_slack: false,
        };
        let r = launcher::run(
            &tmp,
            &sc,
            &opts,
            &out.join(format!("iceoryx2-{wait:?}").to_lowercase()),
        )?;
        let cpu = r.controller.cpu_s[0] + r.controller.cpu_s[1];
        rows.push(BenchRow {
            transport: format!("iceoryx2 {wait:?}").to_lowercase(),
            round_trip: r.plant.round_trip,
            misses: r.plant.counts.misses,
            answer_cpu: cpu / seconds,
        });
    }
    for (kind, poll) in [
        (Socket::Udp, true),
        (Socket::Udp, false),
        (Socket::Unix, false),
    ] {
        rows.push(socket_row(&tmp, &sc, kind, poll, seconds, true)?);
    }
    Ok(rows)
}

/// The comparison as a markdown table with each row's ratio to UDP with the same kind of wait
/// on the answering side (polling rows against `udp poll`, blocking ones against `udp
/// blocking`).
pub fn format_ipc(rows: &[BenchRow]) -> String {
    let find = |name: &str| {
        rows.iter()
            .find(|r| r.transport == name)
            .map(|r| r.round_trip)
    };
    let (udp_poll, udp_block) = (find("udp poll"), find("udp blocking"));
    let mut s = String::from(
        "| transport (answering side's wait) | n | p50 µs | p90 µs | p99 µs | p99.9 µs | max µs | p50 / UDP | p99 / UDP | misses | answer CPU |\n\
         |---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let p = &r.round_trip;
        let blocking = r.transport.ends_with("blocking") || r.transport.ends_with("event");
        let udp = if blocking { udp_block } else { udp_poll };
        let (a, b) = udp.map_or((f64::NAN, f64::NAN), |u| (p.p50 / u.p50, p.p99 / u.p99));
        s.push_str(&format!(
            "| {} | {} | {:.1} | {:.1} | {:.1} | {:.1} | {:.1} | {:.2} | {:.2} | {} | {:.1} % |\n",
            r.transport,
            p.count,
            p.p50,
            p.p90,
            p.p99,
            p.p99_9,
            p.max,
            a,
            b,
            r.misses,
            100.0 * r.answer_cpu
        ));
    }
    s
}

/// One rate of the sweep.
#[derive(Clone, Debug, Serialize)]
pub struct RateRow {
    /// Control rate, Hz.
    pub hz: f64,
    /// Ticks run.
    pub ticks: u64,
    /// Loop miss rate.
    pub miss_rate: f64,
    /// Floor's share of wake-ups later than the deadline.
    pub floor_rate: f64,
    /// miss_rate / floor_rate.
    pub ratio: Option<f64>,
    /// Round-trip p50 and p99, µs.
    pub round_trip_p50_p99: [f64; 2],
}

/// Sweeps the control rate with a polling controller, floor beside each run.
pub fn bench_rate(sc: &Scenario, seconds: f64, out: &Path) -> Result<Vec<RateRow>, String> {
    let mut rows = Vec::new();
    for hz in [1000.0, 2000.0, 5000.0, 10000.0, 20000.0] {
        let mut s = sc.clone();
        s.duration = seconds;
        s.rates.control_hz = hz;
        s.rates.substeps = ((10_000.0 / hz) as u32).max(1);
        let dir = out.join(format!("rate-{hz}"));
        std::fs::create_dir_all(&dir).map_err(|e| e.to_string())?;
        let path = dir.join("scenario.toml");
        std::fs::write(&path, toml::to_string(&s).map_err(|e| e.to_string())?)
            .map_err(|e| e.to_string())?;
        let opts = RunOptions {
            wait: Wait::Poll,
            fifo_priority: None,
            mlockall: false,
            pin: true,
            strict: false,
            floor: true,
            default_slack: false,
        };
        let r = launcher::run(&path, &s, &opts, &dir)?;
        let floor_rate = r.floor.as_ref().map_or(0.0, |f| f.over_threshold);
        rows.push(RateRow {
            hz,
            ticks: r.plant.counts.ticks,
            miss_rate: r.plant.miss_rate,
            floor_rate,
            ratio: r.miss_ratio_to_floor,
            round_trip_p50_p99: [r.plant.round_trip.p50, r.plant.round_trip.p99],
        });
    }
    Ok(rows)
}

/// The sweep as a markdown table.
pub fn format_rate(rows: &[RateRow]) -> String {
    let mut s = String::from(
        "| rate | ticks | loop miss rate | floor (wake-ups past deadline) | ratio | round trip p50 / p99 µs |\n|---|---|---|---|---|---|\n",
    );
    for r in rows {
        s.push_str(&format!(
            "| {:.0} kHz | {} | {:.3} % | {:.3} % | {} | {:.1} / {:.1} |\n",
            r.hz / 1e3,
            r.ticks,
            100.0 * r.miss_rate,
            100.0 * r.floor_rate,
            r.ratio.map_or("n/a".into(), |x| format!("{x:.2}")),
            r.round_trip_p50_p99[0],
            r.round_trip_p50_p99[1]
        ));
    }
    s
}
