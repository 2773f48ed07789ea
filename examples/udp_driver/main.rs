//! A real robot's driver behind `Arm`, reached over UDP as libfranka reaches its arm; a mock
//! robot process (this example started again with `mock`: `mock.rs`) stands in for the robot.
//!
//! The robot sends its joint state each tick and applies the torque it is sent. The driver gives
//! the loop what a torque-controlled arm gives: q, q̇ from the robot; X, Ẋ from the model (FK, J),
//! q̈ by differencing q̇, Ẍ = J q̈ + J̇ q̇; gravity from the model. It never allocates, blocks at
//! most 0.5 s, and reports a silent robot or a state out of sequence as its `Arm::Error`.
//! Wire (little-endian): a state is `seq: u64, q: [f64; 2], qd: [f64; 2]`, a command
//! `seq: u64, tau: [f64; 2]`. `cargo run --example udp_driver`: exit 0 once the arm, started
//! 5 cm off, is held within 0.1 mm.
use armloop_plant::{run_each, Divergence, Status, TickOutput};
use armloop_rt::plant_loop::Arm;
use armloop_shared::{Dynamics, Kinematics, Measurement, ReplayInput, SVector, TwoLink};
use std::net::UdpSocket;

mod mock;
mod wire;
use wire::{decode, encode};

type V2 = SVector<f64, 2>;
const DT: f64 = 1e-3;

struct UdpArm {
    sock: UdpSocket,
    model: TwoLink<f64>,
    seq: u64,
    last_qd: Option<V2>,
}

impl UdpArm {
    fn fault(&self, reason: &'static str) -> Divergence {
        Divergence {
            t: self.seq as f64 * DT,
            reason,
            value: f64::NAN,
        }
    }
}

impl Arm<2, 2> for UdpArm {
    type Error = Divergence;
    fn measure(&mut self) -> Result<Measurement<f64, 2, 2>, Divergence> {
        let mut b = [0u8; 40];
        let n = self
            .sock
            .recv(&mut b)
            .map_err(|_| self.fault("the robot is silent"))?;
        let (seq, [q1, q2, v1, v2]) = decode::<4>(&b);
        if n != 40 || seq != self.seq {
            return Err(self.fault("a state out of sequence"));
        }
        let (q, qd) = (V2::new(q1, q2), V2::new(v1, v2));
        let qdd = self.last_qd.map_or(V2::zeros(), |p| (qd - p) / DT);
        self.last_qd = Some(qd);
        let k = self.model.kinematics(&q, &qd);
        let (x, xd, xdd) = (k.x, k.jacobian * qd, k.jacobian * qdd + k.jdot_qdot);
        Ok(Measurement {
            t: seq as f64 * DT,
            q,
            qd,
            qdd,
            x,
            xd,
            xdd,
        })
    }
    fn gravity(&self, q: &V2) -> V2 {
        self.model.gravity(q)
    }
    fn advance(&mut self, tau: &V2) -> Result<(), Divergence> {
        let sent = self.sock.send(&encode::<24>(self.seq, tau.as_slice()));
        self.seq += 1;
        sent.map(|_| ())
            .map_err(|_| self.fault("the command could not be sent"))
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    match &args[..] {
        [_] => {}
        [_, m, driver] if m == "mock" => return Ok(mock::run(driver)?),
        _ => return Err("usage: udp_driver [mock ADDR]".into()),
    }
    let sock = UdpSocket::bind("127.0.0.1:0")?;
    sock.set_read_timeout(Some(std::time::Duration::from_millis(500)))?;
    let me = sock.local_addr()?.to_string();
    let mut robot = std::process::Command::new(std::env::current_exe()?)
        .args(["mock", &me])
        .spawn()?;
    sock.connect(sock.peek_from(&mut [0u8; 40])?.1)?;
    let (model, hold) = (TwoLink::paper(), V2::new(0.5, 5.0));
    let mut arm = UdpArm {
        sock,
        model,
        seq: 0,
        last_qd: None,
    };
    let mut error = f64::NAN;
    // A task-space PD through Jᵀ with gravity compensation: the driver is the point here.
    let replay = ReplayInput {
        ref_tick: 0,
        safe_stop: false,
        command: None,
    };
    let status = run_each(
        &mut arm,
        2000,
        |m, g| {
            error = (hold - m.x).norm();
            let tau = g + model.jacobian(&m.q).transpose() * ((hold - m.x) * 2500.0 - m.xd * 600.0);
            TickOutput {
                tau,
                flags: 0,
                reference: hold,
                replay,
            }
        },
        |_| true,
    );
    robot.wait()?;
    println!("udp_driver: {status:?}; task error after 2 s {error:.2e} m (5.0e-2 m at the start)");
    (status == Status::Ok && error < 1e-4)
        .then_some(())
        .ok_or("not held within 0.1 mm".into())
}
