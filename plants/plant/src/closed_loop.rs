//! The closed-loop runner: a plant (any [`Arm`]: the built-in simulator, MuJoCo) and its
//! controller stepped in one process.
use crate::Divergence;
use armloop_rt::plant_loop::Arm;
use armloop_shared::{Measurement, Real, ReplayInput, SVector};

/// What the controller side returns for one sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TickOutput<T: Real, const N: usize, const D: usize> {
    /// The torque to apply, N·m.
    pub tau: SVector<T, N>,
    /// The controller's flags.
    pub flags: u16,
    /// The reference position Xd at this sample, for the log, m.
    pub reference: SVector<T, D>,
    /// What a replay needs: what the controller was given beside the measurement, and what it
    /// answered.
    pub replay: ReplayInput<T, N>,
}

/// One logged sample: the measurement and the answer to it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TickRecord<T: Real, const N: usize, const D: usize> {
    /// Sample index.
    pub k: u64,
    /// The measurement at sample k.
    pub meas: Measurement<T, N, D>,
    /// The controller's answer.
    pub out: TickOutput<T, N, D>,
}

/// How a run ended.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Status {
    /// Every tick ran.
    Ok,
    /// The state blew up; the records stop before it.
    Diverged(Divergence),
}

/// The records of a run and how it ended.
#[derive(Clone, Debug)]
pub struct RunResult<T: Real, const N: usize, const D: usize> {
    /// One record per completed sample.
    pub records: Vec<TickRecord<T, N, D>>,
    /// Ok, or where and why it diverged.
    pub status: Status,
}

/// Runs `ticks` samples of `plant` (counted from 0 at the call): measure, ask `controller`
/// (given the measurement and the plant's gravity torque at it, as the loop engine gives the
/// safety layer), apply and integrate, handing each record to `record` as it is made (so that a run of any
/// length needs constant memory); `record` returns false to stop the run there (an interrupt).
/// Stops with [`Status::Diverged`] instead of producing non-finite records.
pub fn run_each<P, F, R, const N: usize, const D: usize>(
    plant: &mut P,
    ticks: u64,
    mut controller: F,
    mut record: R,
) -> Status
where
    P: Arm<N, D>,
    P::Error: Into<Divergence>,
    F: FnMut(&Measurement<f64, N, D>, &SVector<f64, N>) -> TickOutput<f64, N, D>,
    R: FnMut(&TickRecord<f64, N, D>) -> bool,
{
    for k in 0..ticks {
        let meas = match plant.measure() {
            Ok(m) => m,
            Err(d) => return Status::Diverged(d.into()),
        };
        let g = plant.gravity(&meas.q);
        let out = controller(&meas, &g);
        let go_on = record(&TickRecord { k, meas, out });
        if let Err(d) = plant.advance(&out.tau) {
            return Status::Diverged(d.into());
        }
        if !go_on {
            break;
        }
    }
    Status::Ok
}

/// [`run_each`], keeping every record.
pub fn run<P, F, const N: usize, const D: usize>(
    plant: &mut P,
    ticks: u64,
    controller: F,
) -> RunResult<f64, N, D>
where
    P: Arm<N, D>,
    P::Error: Into<Divergence>,
    F: FnMut(&Measurement<f64, N, D>, &SVector<f64, N>) -> TickOutput<f64, N, D>,
{
    let mut records = Vec::with_capacity(ticks.min(1 << 20) as usize);
    let status = run_each(plant, ticks, controller, |r| {
        records.push(*r);
        true
    });
    RunResult { records, status }
}
