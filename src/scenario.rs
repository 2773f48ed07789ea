//! Scenario files (TOML): parsing, validation and construction of the plant and controller.
//!
//! Every error names the field it is about, as a dotted path (`controller.kp`), in one line.
use armloop_controller::{
    ComputedTorque, Controller, Gains, GuardedInverse, JacobianModel, Law, PaperLaw, Trajectory,
};
use armloop_plant::{Noise, PlantConfig};
use armloop_shared::{Elbow, JointFriction, Real, SVector, SerialArm, TwoLink};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A scenario: the arm, what the controller believes, the law, the reference and the rates.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// A name for reports.
    #[serde(default = "default_name")]
    pub name: String,
    /// Simulated duration, s.
    pub duration: f64,
    /// Control rate and integration substeps.
    #[serde(default)]
    pub rates: Rates,
    /// The plant's true arm.
    #[serde(default)]
    pub arm: ArmSpec,
    /// What the controller believes the Jacobian is.
    #[serde(default)]
    pub jacobian_error: JacobianErrorSpec,
    /// The controller's dynamics model M̂, ĥ where it differs from the plant (absent: exact).
    #[serde(default)]
    pub dynamics_error: Option<ArmOverride>,
    /// The law and its gains.
    pub controller: ControllerSpec,
    /// The reference.
    pub trajectory: TrajectorySpec,
    /// Where the arm starts.
    #[serde(default)]
    pub start: StartSpec,
    /// Minimum distance of the reference from the workspace edge, m.
    #[serde(default = "default_margin")]
    pub workspace_margin: f64,
    /// Sensor noise.
    #[serde(default)]
    pub noise: NoiseSpec,
    /// Deadline policy of the two-process loop.
    #[serde(default)]
    pub realtime: RealtimeSpec,
}

/// Deadline policy of the two-process loop (`armloop run`).
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct RealtimeSpec {
    /// Deadline for the command after the state is published, as a fraction of the period.
    pub deadline: f64,
    /// Consecutive misses that put the plant in its safe stop (libfranka: 20).
    pub max_consecutive_misses: u64,
    /// On-time commands in a row that re-arm the loop after a safe stop.
    pub rearm_ticks: u64,
    /// Joint damping of the safe stop, N·m·s/rad (plus gravity compensation).
    pub safe_stop_damping: [f64; 2],
}

impl Default for RealtimeSpec {
    fn default() -> Self {
        Self {
            deadline: 0.5,
            max_consecutive_misses: 20,
            rearm_ticks: 100,
            safe_stop_damping: [200.0, 50.0],
        }
    }
}

fn default_name() -> String {
    "scenario".into()
}
fn default_margin() -> f64 {
    0.1
}

/// Control rate and integration substeps.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Rates {
    /// Control rate, Hz.
    #[serde(default = "default_hz")]
    pub control_hz: f64,
    /// RK4 steps per control period.
    #[serde(default = "default_substeps")]
    pub substeps: u32,
}
fn default_hz() -> f64 {
    1000.0
}
fn default_substeps() -> u32 {
    10
}
impl Default for Rates {
    fn default() -> Self {
        Self {
            control_hz: default_hz(),
            substeps: default_substeps(),
        }
    }
}

/// A 2-link arm; every field defaults to the paper's value.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ArmSpec {
    /// kg.
    pub m1: f64,
    /// kg.
    pub m2: f64,
    /// m.
    pub l1: f64,
    /// m.
    pub l2: f64,
    /// m/s².
    pub g: f64,
    /// Viscous friction per joint, N·m·s/rad.
    pub viscous: [f64; 2],
    /// Coulomb friction per joint, N·m.
    pub coulomb: [f64; 2],
    /// Speed scale of the smooth Coulomb term, rad/s.
    pub coulomb_velocity: f64,
}
impl Default for ArmSpec {
    fn default() -> Self {
        Self {
            m1: 2.0,
            m2: 1.0,
            l1: 1.0,
            l2: 5.0,
            g: 9.81,
            viscous: [0.0; 2],
            coulomb: [0.0; 2],
            coulomb_velocity: 0.01,
        }
    }
}

/// Link lengths and masses that differ from the plant's (absent fields: the plant's).
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ArmOverride {
    /// kg.
    pub m1: Option<f64>,
    /// kg.
    pub m2: Option<f64>,
    /// m.
    pub l1: Option<f64>,
    /// m.
    pub l2: Option<f64>,
}

/// The controller's Jacobian.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum JacobianErrorSpec {
    /// Ĵ = J.
    #[default]
    None,
    /// Ĵ = (1 − k) J.
    Scalar {
        /// 0 ≤ k < 1.
        k: f64,
    },
    /// Ĵ from an arm with other link lengths (masses do not enter J).
    Parametric {
        /// Believed l1, m (default: the plant's).
        l1: Option<f64>,
        /// Believed l2, m (default: the plant's).
        l2: Option<f64>,
    },
}

/// Which law.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum LawKind {
    /// Eq. 19 with relaxation λ.
    Paper,
    /// Computed torque with Ĵ, no compensation.
    Naive,
    /// Computed torque with the plant's true J, M and h (an oracle).
    Exact,
}

/// The controller's scalar type.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Precision {
    /// f32.
    F32,
    /// f64.
    #[default]
    F64,
}

/// The law and its settings.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ControllerSpec {
    /// Which law.
    pub law: LawKind,
    /// Position gains per axis, 1/s².
    pub kp: [f64; 2],
    /// Velocity gains per axis, 1/s.
    pub kv: [f64; 2],
    /// Bound on the scalar Jacobian error the paper law must tolerate; λ = 1 − k_max.
    #[serde(default = "default_k_max")]
    pub k_max: f64,
    /// The paper's literal law, λ = 1.
    #[serde(default)]
    pub literal: bool,
    /// An explicit λ in (0, 2), instead of one derived from k_max.
    pub relaxation: Option<f64>,
    /// Hadamard ratio |det Ĵ| / ∏‖ĵᵢ‖ below which the damped inverse is used, in (0, 1).
    #[serde(default = "default_ratio_min")]
    pub singular_ratio: f64,
    /// Damping of the damped inverse at a singularity, relative to Ĵ's RMS column norm.
    #[serde(default = "default_damping")]
    pub damping: f64,
    /// Per-joint torque limits, N·m.
    pub torque_limit: Option<[f64; 2]>,
    /// The controller's scalar type.
    #[serde(default)]
    pub precision: Precision,
}
fn default_k_max() -> f64 {
    0.9
}
fn default_ratio_min() -> f64 {
    0.05
}
fn default_damping() -> f64 {
    0.1
}

/// The reference path.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum TrajectorySpec {
    /// Stay at `point`.
    Hold {
        /// m.
        point: [f64; 2],
    },
    /// A circle traversed counter-clockwise.
    Circle {
        /// m.
        center: [f64; 2],
        /// m.
        radius: f64,
        /// s per revolution.
        period: f64,
        /// Angle at t = 0, rad.
        #[serde(default)]
        phase: f64,
    },
    /// Constant speed from `from` to `to`, then hold.
    Line {
        /// m.
        from: [f64; 2],
        /// m.
        to: [f64; 2],
        /// s.
        duration: f64,
    },
    /// Quintic point-to-point, then hold.
    Quintic {
        /// m.
        from: [f64; 2],
        /// m.
        to: [f64; 2],
        /// s.
        duration: f64,
    },
}

/// Where the arm starts: at rest, at the inverse kinematics of Xd(0) + offset.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct StartSpec {
    /// Offset of the start point from Xd(0), m.
    pub offset: [f64; 2],
    /// Elbow solution.
    pub elbow: ElbowSpec,
}
impl Default for StartSpec {
    fn default() -> Self {
        Self {
            offset: [0.0; 2],
            elbow: ElbowSpec::Up,
        }
    }
}

/// Elbow solution of the inverse kinematics.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum ElbowSpec {
    /// q2 > 0.
    Up,
    /// q2 < 0.
    Down,
}

/// Sensor noise standard deviations.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct NoiseSpec {
    /// Seed.
    pub seed: u64,
    /// rad.
    pub q: f64,
    /// rad/s.
    pub qd: f64,
    /// rad/s².
    pub qdd: f64,
    /// m.
    pub x: f64,
    /// m/s.
    pub xd: f64,
    /// m/s².
    pub xdd: f64,
}

/// A scenario that cannot be used, with the field it is about.
#[derive(Clone, Debug, PartialEq)]
pub struct ScenarioError {
    /// Dotted path of the field (empty for a file-level error).
    pub field: String,
    /// What is wrong.
    pub message: String,
}

impl std::fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if self.field.is_empty() {
            write!(f, "{}", self.message)
        } else {
            write!(f, "field `{}`: {}", self.field, self.message)
        }
    }
}

impl std::error::Error for ScenarioError {}

fn err(field: &str, message: impl Into<String>) -> ScenarioError {
    ScenarioError {
        field: field.into(),
        message: message.into(),
    }
}

impl Scenario {
    /// Reads and validates a scenario file.
    pub fn load(path: &Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| err("", format!("cannot read {}: {e}", path.display())))?;
        Self::parse(&text)
    }

    /// Parses and validates scenario text.
    pub fn parse(text: &str) -> Result<Self, ScenarioError> {
        let value: toml::Value = toml::from_str(text).map_err(|e| {
            let msg = e.message().to_string();
            let at = e
                .span()
                .map(|s| {
                    let line = text[..s.start.min(text.len())].lines().count().max(1);
                    format!(" (line {line})")
                })
                .unwrap_or_default();
            err("", format!("invalid TOML{at}: {msg}"))
        })?;
        let sc: Scenario = serde_path_to_error::deserialize(value).map_err(|e| {
            let path = e.path().to_string();
            let inner = e.into_inner().to_string();
            err(
                if path == "." { "" } else { &path },
                inner.lines().next().unwrap_or("").trim().to_string(),
            )
        })?;
        sc.validate()?;
        Ok(sc)
    }

    /// Checks every value against its rule; the first failure names its field.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        let pos = |field: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(err(field, format!("must be finite and > 0, got {v}")))
            }
        };
        let nonneg = |field: &str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                Err(err(field, format!("must be finite and >= 0, got {v}")))
            }
        };
        let finite = |field: &str, v: &[f64]| {
            if v.iter().all(|x| x.is_finite()) {
                Ok(())
            } else {
                Err(err(field, "must be finite"))
            }
        };
        pos("duration", self.duration)?;
        pos("rates.control_hz", self.rates.control_hz)?;
        if self.rates.substeps == 0 {
            return Err(err("rates.substeps", "must be >= 1"));
        }
        let a = &self.arm;
        pos("arm.m1", a.m1)?;
        pos("arm.m2", a.m2)?;
        pos("arm.l1", a.l1)?;
        pos("arm.l2", a.l2)?;
        nonneg("arm.g", a.g)?;
        for i in 0..2 {
            nonneg("arm.viscous", a.viscous[i])?;
            nonneg("arm.coulomb", a.coulomb[i])?;
        }
        pos("arm.coulomb_velocity", a.coulomb_velocity)?;
        match self.jacobian_error {
            JacobianErrorSpec::None => {}
            JacobianErrorSpec::Scalar { k } => {
                if !(0.0..1.0).contains(&k) {
                    return Err(err(
                        "jacobian_error.k",
                        format!("must be in [0, 1), got {k}"),
                    ));
                }
            }
            JacobianErrorSpec::Parametric { l1, l2 } => {
                if let Some(v) = l1 {
                    pos("jacobian_error.l1", v)?;
                }
                if let Some(v) = l2 {
                    pos("jacobian_error.l2", v)?;
                }
            }
        }
        if let Some(o) = &self.dynamics_error {
            for (f, v) in [
                ("dynamics_error.m1", o.m1),
                ("dynamics_error.m2", o.m2),
                ("dynamics_error.l1", o.l1),
                ("dynamics_error.l2", o.l2),
            ] {
                if let Some(v) = v {
                    pos(f, v)?;
                }
            }
        }
        let c = &self.controller;
        for i in 0..2 {
            nonneg("controller.kp", c.kp[i])?;
            nonneg("controller.kv", c.kv[i])?;
        }
        if !(0.0..1.0).contains(&c.k_max) {
            return Err(err(
                "controller.k_max",
                format!("must be in [0, 1), got {}", c.k_max),
            ));
        }
        if let Some(l) = c.relaxation {
            if c.literal {
                return Err(err(
                    "controller.relaxation",
                    "give either `literal = true` or `relaxation`, not both",
                ));
            }
            if !(l > 0.0 && l < 2.0) {
                return Err(err(
                    "controller.relaxation",
                    format!("must be in (0, 2), got {l}"),
                ));
            }
        }
        if !(c.singular_ratio > 0.0 && c.singular_ratio < 1.0) {
            return Err(err(
                "controller.singular_ratio",
                format!("must be in (0, 1), got {}", c.singular_ratio),
            ));
        }
        pos("controller.damping", c.damping)?;
        if let Some(t) = c.torque_limit {
            pos("controller.torque_limit", t[0])?;
            pos("controller.torque_limit", t[1])?;
        }
        match self.trajectory {
            TrajectorySpec::Hold { point } => finite("trajectory.point", &point)?,
            TrajectorySpec::Circle {
                center,
                radius,
                period,
                phase,
            } => {
                finite("trajectory.center", &center)?;
                pos("trajectory.radius", radius)?;
                pos("trajectory.period", period)?;
                finite("trajectory.phase", &[phase])?;
            }
            TrajectorySpec::Line { from, to, duration }
            | TrajectorySpec::Quintic { from, to, duration } => {
                finite("trajectory.from", &from)?;
                finite("trajectory.to", &to)?;
                pos("trajectory.duration", duration)?;
            }
        }
        finite("start.offset", &self.start.offset)?;
        nonneg("workspace_margin", self.workspace_margin)?;
        let n = &self.noise;
        for (f, v) in [
            ("noise.q", n.q),
            ("noise.qd", n.qd),
            ("noise.qdd", n.qdd),
            ("noise.x", n.x),
            ("noise.xd", n.xd),
            ("noise.xdd", n.xdd),
        ] {
            nonneg(f, v)?;
        }
        let r = &self.realtime;
        if !(r.deadline > 0.0 && r.deadline <= 1.0) {
            return Err(err(
                "realtime.deadline",
                format!(
                    "must be in (0, 1] (a fraction of the period), got {}",
                    r.deadline
                ),
            ));
        }
        if r.max_consecutive_misses == 0 {
            return Err(err("realtime.max_consecutive_misses", "must be >= 1"));
        }
        if r.rearm_ticks == 0 {
            return Err(err("realtime.rearm_ticks", "must be >= 1"));
        }
        nonneg("realtime.safe_stop_damping", r.safe_stop_damping[0])?;
        nonneg("realtime.safe_stop_damping", r.safe_stop_damping[1])?;
        self.check_reachable()?;
        self.initial_joints().map(|_| ())
    }

    /// Rejects a reference that leaves the workspace or comes within the margin of its edge,
    /// naming the first time and point.
    fn check_reachable(&self) -> Result<(), ScenarioError> {
        let arm = self.plant_arm();
        let traj = self.trajectory::<f64>();
        let dt = self.dt();
        for k in 0..=self.ticks() {
            let t = k as f64 * dt;
            let x = traj.sample(t).x;
            let clearance = arm.workspace_clearance(&x);
            if clearance < self.workspace_margin {
                return Err(err(
                    "trajectory",
                    format!(
                        "reference at t = {t:.3} s, point ({:.3}, {:.3}) m, is {:.3} m from the \
                         workspace edge ({:.1} <= |X| <= {:.1} m), less than workspace_margin = {} m",
                        x[0],
                        x[1],
                        clearance,
                        (arm.l1 - arm.l2).abs(),
                        arm.l1 + arm.l2,
                        self.workspace_margin
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The control period, s.
    pub fn dt(&self) -> f64 {
        1.0 / self.rates.control_hz
    }

    /// Number of control ticks in the run.
    pub fn ticks(&self) -> u64 {
        (self.duration * self.rates.control_hz).round() as u64
    }

    /// The plant's rates and limits.
    pub fn plant_config(&self) -> PlantConfig {
        PlantConfig {
            dt: self.dt(),
            substeps: self.rates.substeps,
            ..PlantConfig::default()
        }
    }

    /// The plant's noise.
    pub fn noise(&self) -> Noise {
        let n = &self.noise;
        Noise {
            seed: n.seed,
            q: n.q,
            qd: n.qd,
            qdd: n.qdd,
            x: n.x,
            xd: n.xd,
            xdd: n.xdd,
        }
    }

    /// The plant's true arm.
    pub fn plant_arm(&self) -> TwoLink<f64> {
        let a = &self.arm;
        let f = |i: usize| JointFriction {
            viscous: a.viscous[i],
            coulomb: a.coulomb[i],
            coulomb_velocity: a.coulomb_velocity,
        };
        TwoLink {
            m1: a.m1,
            m2: a.m2,
            l1: a.l1,
            l2: a.l2,
            g: a.g,
            friction: [f(0), f(1)],
        }
    }

    /// The reference in scalar `T`.
    pub fn trajectory<T: Real>(&self) -> Trajectory<T, 2> {
        let v = |a: [f64; 2]| SVector::<T, 2>::new(T::lit(a[0]), T::lit(a[1]));
        match self.trajectory {
            TrajectorySpec::Hold { point } => Trajectory::Hold { point: v(point) },
            TrajectorySpec::Circle {
                center,
                radius,
                period,
                phase,
            } => Trajectory::Circle {
                center: v(center),
                u: v([1.0, 0.0]),
                v: v([0.0, 1.0]),
                radius: T::lit(radius),
                omega: T::lit(2.0 * std::f64::consts::PI / period),
                phase: T::lit(phase),
            },
            TrajectorySpec::Line { from, to, duration } => Trajectory::Line {
                from: v(from),
                to: v(to),
                duration: T::lit(duration),
            },
            TrajectorySpec::Quintic { from, to, duration } => Trajectory::Quintic {
                from: v(from),
                to: v(to),
                duration: T::lit(duration),
            },
        }
    }

    /// Joint angles at rest at Xd(0) + offset.
    pub fn initial_joints(&self) -> Result<SVector<f64, 2>, ScenarioError> {
        let x0 = self.trajectory::<f64>().sample(0.0).x
            + SVector::<f64, 2>::new(self.start.offset[0], self.start.offset[1]);
        let elbow = match self.start.elbow {
            ElbowSpec::Up => Elbow::Up,
            ElbowSpec::Down => Elbow::Down,
        };
        self.plant_arm()
            .inverse_kinematics(&x0, elbow)
            .ok_or_else(|| {
                err(
                    "start.offset",
                    format!("start point ({:.3}, {:.3}) m is out of reach", x0[0], x0[1]),
                )
            })
    }

    fn with_override(&self, o: Option<&ArmOverride>) -> TwoLink<f64> {
        let mut a = self.plant_arm();
        if let Some(o) = o {
            a.m1 = o.m1.unwrap_or(a.m1);
            a.m2 = o.m2.unwrap_or(a.m2);
            a.l1 = o.l1.unwrap_or(a.l1);
            a.l2 = o.l2.unwrap_or(a.l2);
        }
        a
    }

    /// The controller, in scalar `T`.
    pub fn controller<T: Real>(&self) -> Controller<T, TwoLink<T>, 2> {
        let c = &self.controller;
        let exact = c.law == LawKind::Exact;
        let model = if exact {
            self.plant_arm()
        } else {
            self.with_override(self.dynamics_error.as_ref())
        };
        let jacobian = match (exact, self.jacobian_error) {
            (true, _) | (false, JacobianErrorSpec::None) => JacobianModel::Exact,
            (false, JacobianErrorSpec::Scalar { k }) => JacobianModel::Scalar { k: T::lit(k) },
            (false, JacobianErrorSpec::Parametric { l1, l2 }) => {
                let mut believed = model;
                believed.l1 = l1.unwrap_or(self.arm.l1);
                believed.l2 = l2.unwrap_or(self.arm.l2);
                JacobianModel::Parametric(believed.cast())
            }
        };
        let law = match c.law {
            LawKind::Paper => Law::Paper(PaperLaw {
                relaxation: T::lit(self.relaxation()),
            }),
            LawKind::Naive | LawKind::Exact => Law::ComputedTorque(ComputedTorque),
        };
        let v = |a: [f64; 2]| SVector::<T, 2>::new(T::lit(a[0]), T::lit(a[1]));
        Controller {
            model: model.cast(),
            jacobian,
            law,
            gains: Gains {
                kp: v(c.kp),
                kv: v(c.kv),
            },
            inverse: GuardedInverse {
                ratio_min: T::lit(c.singular_ratio),
                damping: T::lit(c.damping),
            },
            torque_limit: c.torque_limit.map(v),
        }
    }

    /// The paper law's λ: explicit, literal (1) or 1 − k_max.
    pub fn relaxation(&self) -> f64 {
        let c = &self.controller;
        match (c.literal, c.relaxation) {
            (true, _) => 1.0,
            (false, Some(l)) => l,
            (false, None) => 1.0 - c.k_max,
        }
    }
}
