//! The error plot's points, kept in bounded memory however long the run.
use crate::Row;
use armloop_controller::Flags;

/// The floor of the error plot's log axes: an error below it (0 on the reference) is drawn
/// at it, m (and rad for the orientation angle).
pub const PLOT_FLOOR: f64 = 1e-9;

/// One point of the error plot.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PlotPoint {
    /// Simulated time, s.
    pub t: f64,
    /// The error along the first min(D, 3) task axes (the rest 0), m.
    pub e: [f64; 3],
    /// |e| of the position part, m.
    pub norm: f64,
    /// The orientation error angle of a pose task (D = 6), rad; None for other tasks.
    pub orientation: Option<f64>,
}

/// The points of the error plot, decimated as they come so that a run of any length keeps at
/// most [`PlotPoints::MAX`] of them: when full, every other point goes and the stride doubles.
/// The safe stops ([`Flags::SAFE_STOP`]) and re-arms ([`Flags::REARMED`]) are taken from every
/// row, not only the kept ones, so that a one-tick stop or re-arm is never decimated away; at
/// most [`PlotPoints::MAX_MARKS`] of each are kept: past that, a new stop extends the last
/// span over the gap, and further re-arms are counted but not drawn.
#[derive(Clone, Debug, Default)]
pub struct PlotPoints {
    points: Vec<PlotPoint>,
    stride: u64,
    seen: u64,
    stops: Vec<(f64, f64)>,
    stops_seen: u64,
    in_stop: bool,
    rearms: Vec<f64>,
    rearms_seen: u64,
}

impl PlotPoints {
    /// The most points kept.
    pub const MAX: usize = 4096;
    /// The most safe-stop spans, and the most re-arms, kept.
    pub const MAX_MARKS: usize = 1024;

    /// Takes a row.
    pub fn push(&mut self, r: &Row) {
        let stride = self.stride.max(1);
        if self.seen % stride == 0 {
            if self.points.len() == Self::MAX {
                let mut i = 0;
                self.points.retain(|_| {
                    i += 1;
                    i % 2 == 1
                });
                self.stride = stride * 2;
            }
            if self.seen % self.stride.max(1) == 0 {
                let mut e = [0.0; 3];
                for (a, b) in e.iter_mut().zip(&r.e) {
                    *a = *b;
                }
                self.points.push(PlotPoint {
                    t: r.t,
                    e,
                    norm: r.position_error(),
                    orientation: (r.e.len() == 6).then(|| r.orientation_error()),
                });
            }
        }
        self.seen += 1;
        self.mark(r);
    }

    /// The safe-stop spans and re-arms, from every row.
    fn mark(&mut self, r: &Row) {
        let flags = Flags(r.flags);
        let stopped = flags.contains(Flags::SAFE_STOP);
        if stopped && !self.in_stop {
            self.stops_seen += 1;
            if self.stops.len() < Self::MAX_MARKS {
                self.stops.push((r.t, r.t));
            }
        }
        // Held, or left at this row: the span reaches it (when the spans are full, the last
        // one stretches over the gap to the new stop).
        if stopped || self.in_stop {
            if let Some(span) = self.stops.last_mut() {
                span.1 = r.t;
            }
        }
        self.in_stop = stopped;
        if flags.contains(Flags::REARMED) {
            self.rearms_seen += 1;
            if self.rearms.len() < Self::MAX_MARKS {
                self.rearms.push(r.t);
            }
        }
    }

    /// The points kept.
    pub fn points(&self) -> &[PlotPoint] {
        &self.points
    }

    /// The safe-stop spans kept, (first stopped row, first row out of it or the last row), s.
    pub fn safe_stops(&self) -> &[(f64, f64)] {
        &self.stops
    }

    /// Entries into the safe stop, all of them (kept or merged).
    pub fn safe_stop_count(&self) -> u64 {
        self.stops_seen
    }

    /// The times of the re-arms kept, s.
    pub fn rearms(&self) -> &[f64] {
        &self.rearms
    }

    /// Re-arms, all of them (kept or not).
    pub fn rearm_count(&self) -> u64 {
        self.rearms_seen
    }
}
