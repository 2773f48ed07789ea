//! The mock robot: the simulated arm of `armloop-plant` 5 cm off the hold point. On its own
//! 1 kHz clock it sends its state, then applies the command that answers it, until the driver
//! goes quiet.
use super::driver::{decode, encode};
use super::V2;
use armloop_plant::{Noise, Plant, PlantConfig};
use armloop_rt::plant_loop::Arm;
use armloop_shared::{Elbow, TwoLink};
use std::net::UdpSocket;

/// Serves the driver at `driver` until it goes quiet.
pub(crate) fn run(driver: &str) -> std::io::Result<()> {
    let sock = UdpSocket::bind("127.0.0.1:0")?;
    sock.connect(driver)?;
    sock.set_read_timeout(Some(std::time::Duration::from_millis(500)))?;
    let arm = TwoLink::paper();
    let q0 = arm
        .inverse_kinematics(&V2::new(0.55, 4.95), Elbow::Up)
        .expect("in reach");
    let mut plant = Plant::new(arm, PlantConfig::default(), q0, Noise::default());
    let start = std::time::Instant::now();
    for seq in 0u64.. {
        let slot = start + std::time::Duration::from_millis(seq);
        std::thread::sleep(slot.saturating_duration_since(std::time::Instant::now()));
        let s = *plant.state();
        sock.send(&encode::<40>(seq, &[s.q[0], s.q[1], s.qd[0], s.qd[1]]))?;
        let mut c = [0u8; 24];
        if sock.recv(&mut c).is_err() {
            break;
        }
        let (_, [t1, t2]) = decode::<2>(&c);
        Arm::advance(&mut plant, &V2::new(t1, t2))
            .map_err(|d| std::io::Error::other(d.to_string()))?;
    }
    Ok(())
}
