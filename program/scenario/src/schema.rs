//! Scenario files (TOML): parsing, validation and construction of the plant and controller.
//!
//! Every error names the field it is about, as a dotted path (`controller.kp`), in one line.
use armloop_controller::{ComputedTorque, Gains, GuardedInverse, Law, PaperLaw};
use armloop_plant::{Noise, PlantConfig};
use armloop_shared::{JointFriction, Real, SVector, TwoLink};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// A list of numbers, or one number for every entry (`kp = 100` or `kp = [100, 100]`).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(untagged)]
pub enum Many {
    /// The same value everywhere.
    One(f64),
    /// One value per entry.
    List(Vec<f64>),
}

impl Many {
    /// The values for `len` entries; an error naming `field` when a list has another length.
    pub fn values(&self, field: &str, len: usize) -> Result<Vec<f64>, ScenarioError> {
        match self {
            Many::One(v) => Ok(vec![*v; len]),
            Many::List(v) if v.len() == len => Ok(v.clone()),
            Many::List(v) => Err(err(field, format!("needs {len} values, got {}", v.len()))),
        }
    }

    /// The values, whatever their number.
    pub fn raw(&self) -> Vec<f64> {
        match self {
            Many::One(v) => vec![*v],
            Many::List(v) => v.clone(),
        }
    }
}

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
    /// Write every n-th tick to `log.csv` (1..=1 000 000); the summary and the plot still see
    /// every tick. A 24 h run at 1 kHz logs 26 GB at 1, 26 MB at 1 000.
    #[serde(default = "default_log_every")]
    pub log_every: u64,
    /// Sensor noise.
    #[serde(default)]
    pub noise: NoiseSpec,
    /// Deadline policy of the two-process loop.
    #[serde(default)]
    pub realtime: RealtimeSpec,
    /// The safety layer between the controller and the arm.
    #[serde(default)]
    pub safety: SafetySpec,
    /// Faults injected into `sim` (the two-process run has real ones).
    #[serde(default)]
    pub faults: FaultSpec,
    /// What counts as tracking: a run whose position error exceeds the bound is not "ok".
    #[serde(default)]
    pub tracking: TrackingSpec,
    /// Online estimation of the Jacobian error (absent: none).
    #[serde(default)]
    pub estimator: Option<EstimatorSpec>,
    /// The plant: armloop's own simulator (default) or MuJoCo.
    #[serde(default)]
    pub plant: crate::plant::PlantSpec,
    /// The arm's joint sensors and the controller's observer (absent: the controller reads
    /// the plant's measurement whole).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensors: Option<crate::sensors::SensorsSpec>,
    /// The URDF arm, read when the scenario is loaded (`arm.kind = "urdf"`).
    #[serde(skip)]
    pub urdf: Option<armloop_urdf::UrdfArm>,
    /// The MuJoCo plant's model, read when the scenario is loaded (`plant.kind = "mujoco"`).
    #[serde(skip)]
    pub plant_model: Option<armloop_mujoco_model::ModelSource>,
    /// The directory relative paths in the file are resolved against.
    #[serde(skip)]
    pub dir: PathBuf,
}

/// The tracking bound (`[tracking]`): "ok" means the arm followed the reference.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct TrackingSpec {
    /// The largest position error the run may show, m (default: twice the initial error plus
    /// a tenth of the arm's reach).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_error: Option<f64>,
}

/// Physical bounds of a scenario's values: no arm, gain or gravity comes near them, and every
/// value within them is finite and nonzero in f32 too.
pub mod bounds {
    /// Largest mass, kg (the 2-link arm's masses, a payload).
    pub const MASS: f64 = 1e4;
    /// Largest length, m (the 2-link arm's links).
    pub const LENGTH: f64 = 100.0;
    /// Smallest length, m.
    pub const MIN_LENGTH: f64 = 1e-3;
    /// Largest gravity, m/s² (ten times the Earth's).
    pub const GRAVITY: f64 = 100.0;
    /// Smallest relaxation λ of the paper law (λ = 1 − k_max, so k_max ≤ 1 − this).
    pub const MIN_RELAXATION: f64 = 1e-3;
    /// Smallest torque limit, N·m.
    pub const MIN_TORQUE: f64 = 1e-3;
    /// Largest position gain, 1/s².
    pub const KP: f64 = 1e7;
    /// Largest velocity gain, 1/s.
    pub const KV: f64 = 1e5;
    /// Largest friction coefficient (N·m·s/rad, N·m).
    pub const FRICTION: f64 = 1e6;
    /// Largest tool offset along each axis, m.
    pub const TOOL: f64 = 10.0;
}

/// Deadline policy of the two-process loop (`armloop run`).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct RealtimeSpec {
    /// Deadline for the command after the state is published, as a fraction of the period.
    pub deadline: f64,
    /// Consecutive misses that put the plant in its safe stop (libfranka: 20).
    pub max_consecutive_misses: u64,
    /// On-time commands in a row that re-arm the loop after a safe stop.
    pub rearm_ticks: u64,
    /// Joint damping of the safe stop, N·m·s/rad (plus gravity compensation): one per joint,
    /// or one for all. Default: 200, 50 for the paper's arm, 10 for a URDF arm.
    pub safe_stop_damping: Option<Many>,
}

impl Default for RealtimeSpec {
    fn default() -> Self {
        Self {
            deadline: 0.5,
            max_consecutive_misses: 20,
            rearm_ticks: 100,
            safe_stop_damping: None,
        }
    }
}

/// The safety layer (`armloop_controller::safety`), on the plant's side of `sim` and `run`.
/// Every limit is one value per joint or one for all; absent, it comes from the URDF's
/// `<limit>` (for the paper's arm: ±2π rad, 10 rad/s, 1 000 N·m).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct SafetySpec {
    /// Lowest joint positions, rad or m.
    pub lower: Option<Many>,
    /// Highest joint positions, rad or m.
    pub upper: Option<Many>,
    /// Joint speed limits, rad/s or m/s.
    pub velocity: Option<Many>,
    /// Torque limits, N·m: commands beyond them are rejected, torques are clipped to them.
    /// The controller clips to them too unless `controller.torque_limit` says otherwise.
    pub torque: Option<Many>,
    /// Torque-rate limits, N·m/s. Default: the torque limit per 10 ms.
    pub torque_rate: Option<Many>,
    /// Cut-off of a first-order low-pass on the torque, Hz (absent: none).
    pub lowpass_hz: Option<f64>,
    /// The divergence reflex on or off.
    pub reflex: bool,
    /// Growth ratio per sample that trips the reflex.
    pub reflex_ratio: f64,
    /// Samples in a row at that ratio that trip it.
    pub reflex_ticks: u32,
    /// Seconds over which the controller blends out the error at a re-arm.
    pub rearm_ramp: f64,
}

impl Default for SafetySpec {
    fn default() -> Self {
        Self {
            lower: None,
            upper: None,
            velocity: None,
            torque: None,
            torque_rate: None,
            lowpass_hz: None,
            reflex: true,
            reflex_ratio: 0.9,
            reflex_ticks: 5,
            rearm_ramp: 0.5,
        }
    }
}

/// What the controller learns online (`[estimator]`): recursive least squares on the scalar
/// Jacobian error, and the relaxation that follows it (`armloop_controller::estimate`).
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct EstimatorSpec {
    /// `scalar`, `tool` (an unknown tool offset, and the scalar estimate of what is left) or
    /// `broyden` (a rank-one update of the whole Ĵ, and the scalar estimate of what is left).
    pub kind: EstimatorKind,
    /// Forgetting factor μ in (0, 1].
    pub forgetting: f64,
    /// Excitation threshold on |Ĵ q̇|², (m/s)².
    pub excitation: f64,
    /// Initial guess of k, in [0, 1).
    pub k0: f64,
    /// Initial gain P₀ > 0.
    pub p0: f64,
    /// Updates before the estimate may count as converged.
    pub min_updates: u32,
    /// Relative standard error of the estimate below which it is converged, in (0, 1).
    pub tolerance: f64,
    /// Target loop gain g* in (0, 1] (1: deadbeat).
    pub target_g: f64,
    /// The band's cap c in [0.5, 1): g ≤ 2c whatever the estimate.
    pub cap: f64,
    /// `kind = "tool"`: the tool estimator's settings (`[estimator.tool]`; absent: defaults).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tool: Option<ToolEstimateSpec>,
    /// `kind = "broyden"`: the Broyden estimator's settings (`[estimator.broyden]`; absent:
    /// defaults).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub broyden: Option<BroydenSpec>,
}

/// The Broyden estimator's settings (`[estimator.broyden]`); its forgetting factor is the
/// estimator's.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct BroydenSpec {
    /// Excitation threshold on |Ĵ q̇|², (m/s)².
    pub excitation: f64,
    /// Initial gain P₀ > 0, (m/s)⁻².
    pub p0: f64,
    /// The largest entry of the task-space correction C (Ĵ_B = (I + C) Ĵ).
    pub max_correction: f64,
    /// Updates before it may count as converged.
    pub min_updates: u32,
    /// Standard error of the correction (a fraction of Ĵ) below which it is converged, in
    /// (0, 1).
    pub tolerance: f64,
}

impl Default for BroydenSpec {
    fn default() -> Self {
        let c = armloop_controller::estimate::BroydenConfig::<f64>::new();
        Self {
            excitation: c.excitation,
            p0: c.p0,
            max_correction: c.max_correction,
            min_updates: c.min_updates,
            tolerance: c.tolerance,
        }
    }
}

/// The tool estimator's settings (`[estimator.tool]`); its forgetting factor is the
/// estimator's.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ToolEstimateSpec {
    /// Excitation threshold on |Φ|², 1/s².
    pub excitation: f64,
    /// Initial gain P₀ > 0.
    pub p0: f64,
    /// The largest tool offset believed, m.
    pub max_offset: f64,
    /// Standard error of each informed axis below which it is converged, m.
    pub tolerance: f64,
    /// Updates before it may count as converged.
    pub min_updates: u32,
}

impl Default for ToolEstimateSpec {
    fn default() -> Self {
        let c = armloop_controller::estimate::ToolRlsConfig::<f64>::new();
        Self {
            excitation: c.excitation,
            p0: c.p0,
            max_offset: c.max_offset,
            tolerance: c.tolerance,
            min_updates: c.min_updates,
        }
    }
}

impl Default for EstimatorSpec {
    fn default() -> Self {
        let c = armloop_controller::estimate::ScalarRlsConfig::<f64>::new();
        Self {
            kind: EstimatorKind::Scalar,
            forgetting: c.forgetting,
            excitation: c.excitation,
            k0: c.k0,
            p0: c.p0,
            min_updates: c.min_updates,
            tolerance: c.tolerance,
            target_g: 1.0,
            cap: 0.9,
            tool: None,
            broyden: None,
        }
    }
}

/// Which estimator.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum EstimatorKind {
    /// Recursive least squares on the scalar error k.
    #[default]
    Scalar,
    /// Recursive least squares on an unknown tool offset (needs `jacobian_error.kind =
    /// "parametric"`), and on the scalar error left.
    Tool,
    /// A Broyden rank-one update of the whole Ĵ, and the scalar error left.
    Broyden,
}

/// Faults that `sim` injects between the controller and the plant, each a window
/// `[start, duration]` in s.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct FaultSpec {
    /// The link is down: the controller receives no state and the plant no command.
    pub outage: Option<[f64; 2]>,
    /// Every command arrives as NaN.
    pub nan_commands: Option<[f64; 2]>,
    /// Every command arrives as 10 × the torque limit.
    pub huge_commands: Option<[f64; 2]>,
}

impl FaultSpec {
    /// Whether `window` covers time `t`.
    pub fn active(window: &Option<[f64; 2]>, t: f64) -> bool {
        window.is_some_and(|[s, d]| t >= s && t < s + d)
    }
}

/// The longest run, s (24 h).
pub const MAX_DURATION: f64 = 86_400.0;
/// The highest control rate, Hz.
pub const MAX_CONTROL_HZ: f64 = 20_000.0;
/// The most RK4 substeps per period.
pub const MAX_SUBSTEPS: u32 = 1_000;

fn default_name() -> String {
    "scenario".into()
}
fn default_log_every() -> u64 {
    1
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
    2
}
impl Default for Rates {
    fn default() -> Self {
        Self {
            control_hz: default_hz(),
            substeps: default_substeps(),
        }
    }
}

/// Which arm.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ArmKind {
    /// The paper's planar 2-link arm in closed form (the fields m1 … coulomb_velocity).
    #[default]
    TwoLink,
    /// A serial arm from a URDF (the fields path … gravity).
    Urdf,
}

/// The task space of a URDF arm.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum TaskKind {
    /// (x, y) of the tip in the base (D = 2).
    Planar,
    /// The tip's position (D = 3).
    #[default]
    Position,
    /// The tip's position and orientation (D = 6).
    Pose,
}

impl TaskKind {
    /// D.
    pub fn dim(self) -> usize {
        match self {
            TaskKind::Planar => 2,
            TaskKind::Position => 3,
            TaskKind::Pose => 6,
        }
    }
}

/// A rigid transform: translation and URDF roll-pitch-yaw.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ToolSpec {
    /// m.
    pub xyz: [f64; 3],
    /// rad.
    pub rpy: [f64; 3],
}

impl ToolSpec {
    /// As a frame.
    pub fn frame(&self) -> armloop_shared::FrameSpec<f64> {
        armloop_shared::FrameSpec::from_placement(&armloop_urdf::pose_placement(self.xyz, self.rpy))
    }
}

/// The plant's arm: the paper's 2-link arm (every field defaults to the paper's value), or a
/// URDF arm.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ArmSpec {
    /// `two_link` (default) or `urdf`.
    pub kind: ArmKind,
    /// URDF: the file, relative to the scenario file.
    pub path: Option<PathBuf>,
    /// URDF: the base link.
    pub base: Option<String>,
    /// URDF: the tip link.
    pub tip: Option<String>,
    /// URDF: the tool on the tip (the task frame's placement in the tip link).
    pub tool: Option<ToolSpec>,
    /// URDF: the task space (default `position`).
    pub task: Option<TaskKind>,
    /// URDF: joints held at a position (the others off the arm's path are held at 0).
    pub lock: std::collections::BTreeMap<String, f64>,
    /// URDF: gravity in the base frame, m/s² (default −9.81 along z).
    pub gravity: Option<[f64; 3]>,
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
            kind: ArmKind::TwoLink,
            path: None,
            base: None,
            tip: None,
            tool: None,
            task: None,
            lock: Default::default(),
            gravity: None,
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

/// What the controller's dynamics model gets wrong (absent fields: nothing).
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ArmOverride {
    /// URDF arm: a payload of this mass at the task frame that the plant carries and the
    /// controller does not know about, kg.
    pub payload: Option<f64>,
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
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum JacobianErrorSpec {
    /// Ĵ = J.
    #[default]
    None,
    /// Ĵ = (1 − k) J.
    Scalar {
        /// 0 ≤ k < 1.
        k: f64,
        /// k changes once during the run (a tool picked up): from `at` on, Ĵ = (1 − k') J.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        change: Option<KChange>,
    },
    /// Ĵ from an arm with other link lengths (masses do not enter J).
    Parametric {
        /// 2-link: believed l1, m (default: the plant's).
        l1: Option<f64>,
        /// 2-link: believed l2, m (default: the plant's).
        l2: Option<f64>,
        /// URDF: the tool the controller believes in (default: none, so a tool on the plant's
        /// arm is unknown to it).
        tool: Option<ToolSpec>,
        /// URDF: joint zero offsets the controller's model has, per joint, rad.
        joint_offset: Option<Vec<f64>>,
    },
}

/// A change of the scalar Jacobian error during a run (`[jacobian_error.change]`): a tool
/// picked up changes how far the controller's Ĵ is from the arm's J. In the scalar model the
/// plant is the reference, so from `at` on the controller steps with Ĵ = (1 − k') J (its state,
/// and its estimate, carried over).
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct KChange {
    /// When, s (measurement time).
    pub at: f64,
    /// The error from then on, in [0, 1).
    pub k: f64,
    /// The paper law's λ from then on (default: unchanged). With λ = 1 − k before and after
    /// it is the oracle that knows the tool.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub relaxation: Option<f64>,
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

/// The null-space posture of a redundant arm.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PostureSpec {
    /// q₀, per joint, rad (default: the start configuration).
    pub q0: Option<Vec<f64>>,
    /// Kp₀, 1/s².
    pub kp: Many,
    /// Kv₀, 1/s.
    pub kv: Many,
}

/// The law and its settings.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ControllerSpec {
    /// Which law.
    pub law: LawKind,
    /// Position gains per task axis, 1/s².
    pub kp: Many,
    /// Velocity gains per task axis, 1/s.
    pub kv: Many,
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
    pub torque_limit: Option<Many>,
    /// The null-space posture (N > D only; absent: none).
    pub posture: Option<PostureSpec>,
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

/// The reference path. Points are task-space positions (2 values for a planar task, 3 for a
/// position or pose task); a pose task also takes orientations as URDF roll-pitch-yaw.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(tag = "kind", rename_all = "lowercase", deny_unknown_fields)]
pub enum TrajectorySpec {
    /// Stay at `point`.
    Hold {
        /// m.
        point: Vec<f64>,
        /// Pose task: rpy, rad.
        orientation: Option<[f64; 3]>,
    },
    /// A circle traversed counter-clockwise about `normal`, with a fixed orientation.
    Circle {
        /// m.
        center: Vec<f64>,
        /// m.
        radius: f64,
        /// s per revolution.
        period: f64,
        /// Angle at t = 0, rad.
        #[serde(default)]
        phase: f64,
        /// 3-D tasks: the plane's normal (default z).
        normal: Option<[f64; 3]>,
        /// Pose task: rpy, rad.
        orientation: Option<[f64; 3]>,
    },
    /// Constant speed from `from` to `to`, then hold; a pose's orientation slerps.
    Line {
        /// m.
        from: Vec<f64>,
        /// m.
        to: Vec<f64>,
        /// s.
        duration: f64,
        /// Pose task: rpy at the start, rad.
        from_orientation: Option<[f64; 3]>,
        /// Pose task: rpy at the end, rad (default: the start's).
        to_orientation: Option<[f64; 3]>,
    },
    /// Quintic point-to-point, then hold; a pose's orientation slerps with the same timing.
    Quintic {
        /// m.
        from: Vec<f64>,
        /// m.
        to: Vec<f64>,
        /// s.
        duration: f64,
        /// Pose task: rpy at the start, rad.
        from_orientation: Option<[f64; 3]>,
        /// Pose task: rpy at the end, rad (default: the start's).
        to_orientation: Option<[f64; 3]>,
    },
}

/// Where the arm starts: at rest, at the inverse kinematics of Xd(0) + offset.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct StartSpec {
    /// Offset of the start point from Xd(0) along each task axis (m; rad for a pose's
    /// orientation, as a rotation vector); absent: none.
    pub offset: Option<Many>,
    /// 2-link: elbow solution.
    pub elbow: ElbowSpec,
    /// URDF: the joint configuration the inverse kinematics starts from, rad (default 0).
    pub q: Option<Vec<f64>>,
}
impl Default for StartSpec {
    fn default() -> Self {
        Self {
            offset: None,
            elbow: ElbowSpec::Up,
            q: None,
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

/// Sensor noise standard deviations (`[noise]`): the plant's own settings, serialised
/// through its `serde` feature (no mirror type): `seed`; `q` rad, `qd` rad/s, `qdd` rad/s²,
/// `x` m, `xd` m/s, `xdd` m/s².
pub type NoiseSpec = armloop_plant::Noise;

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

pub(crate) fn err(field: &str, message: impl Into<String>) -> ScenarioError {
    ScenarioError {
        field: field.into(),
        message: message.into(),
    }
}

impl Scenario {
    /// Reads the URDF of a `kind = "urdf"` arm into `self.urdf`.
    pub(crate) fn load_urdf(&mut self) -> Result<(), ScenarioError> {
        let a = &self.arm;
        if a.kind != ArmKind::Urdf {
            for (f, set) in [
                ("arm.path", a.path.is_some()),
                ("arm.base", a.base.is_some()),
                ("arm.tip", a.tip.is_some()),
                ("arm.tool", a.tool.is_some()),
                ("arm.task", a.task.is_some()),
                ("arm.gravity", a.gravity.is_some()),
                ("arm.lock", !a.lock.is_empty()),
            ] {
                if set {
                    return Err(err(f, "is for `kind = \"urdf\"` arms only"));
                }
            }
            return Ok(());
        }
        let need = |f: &str, v: &Option<String>| {
            v.clone()
                .ok_or_else(|| err(f, "is required for `kind = \"urdf\"`"))
        };
        let path = a
            .path
            .clone()
            .ok_or_else(|| err("arm.path", "is required for `kind = \"urdf\"`"))?;
        let sel = armloop_urdf::Selection {
            base: need("arm.base", &a.base)?,
            tip: need("arm.tip", &a.tip)?,
            tool: a.tool.map(|t| t.frame()),
            locks: a.lock.iter().map(|(k, v)| (k.clone(), *v)).collect(),
        };
        let file = self.dir.join(path);
        let arm = armloop_urdf::load(&file, &sel).map_err(|e| err("arm.path", e.to_string()))?;
        self.urdf = Some(arm);
        Ok(())
    }

    /// (N, D): joints and task dimensions.
    pub fn dims(&self) -> (usize, usize) {
        match &self.urdf {
            Some(u) => (u.dof(), self.arm.task.unwrap_or_default().dim()),
            None => (2, 2),
        }
    }

    /// Gravity of a URDF arm, base frame.
    pub fn gravity(&self) -> [f64; 3] {
        self.arm.gravity.unwrap_or(armloop_urdf::URDF_GRAVITY)
    }

    /// Checks every value against its rule, before anything is built; the first failure
    /// names its field. [`Scenario::validate`] then builds the arms and checks what only the
    /// built value shows.
    pub(crate) fn validate_fields(&self) -> Result<(), ScenarioError> {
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
        let (n, d) = self.dims();
        let urdf = self.urdf.is_some();
        if d > n {
            return Err(err(
                "arm.task",
                format!("a {d}-dimensional task needs at least {d} joints; the arm has {n}"),
            ));
        }
        pos("duration", self.duration)?;
        if self.duration > MAX_DURATION {
            return Err(err(
                "duration",
                format!("must be <= {MAX_DURATION} s (24 h), got {}", self.duration),
            ));
        }
        pos("rates.control_hz", self.rates.control_hz)?;
        if self.rates.control_hz > MAX_CONTROL_HZ {
            return Err(err(
                "rates.control_hz",
                format!(
                    "must be <= {MAX_CONTROL_HZ} Hz, got {}",
                    self.rates.control_hz
                ),
            ));
        }
        if self.rates.substeps == 0 || self.rates.substeps > MAX_SUBSTEPS {
            return Err(err(
                "rates.substeps",
                format!("must be in 1..={MAX_SUBSTEPS}, got {}", self.rates.substeps),
            ));
        }
        if self.ticks() == 0 {
            return Err(err("duration", "is shorter than one control period"));
        }
        // Physical ranges: within them every value is finite (and a positive one nonzero) in
        // f32 as well as f64, so the run's precision cannot turn a mass into infinity.
        let at_most = |field: &str, v: f64, max: f64, unit: &str| {
            if v.abs() <= max {
                Ok(())
            } else {
                Err(err(
                    field,
                    format!("must be at most {max} {unit}, got {v:?}"),
                ))
            }
        };
        let length = |field: &str, v: f64| {
            pos(field, v)?;
            if (bounds::MIN_LENGTH..=bounds::LENGTH).contains(&v) {
                Ok(())
            } else {
                Err(err(
                    field,
                    format!(
                        "must be in [{}, {}] m, got {v:?}",
                        bounds::MIN_LENGTH,
                        bounds::LENGTH
                    ),
                ))
            }
        };
        let a = &self.arm;
        pos("arm.m1", a.m1)?;
        pos("arm.m2", a.m2)?;
        at_most("arm.m1", a.m1, bounds::MASS, "kg")?;
        at_most("arm.m2", a.m2, bounds::MASS, "kg")?;
        length("arm.l1", a.l1)?;
        length("arm.l2", a.l2)?;
        nonneg("arm.g", a.g)?;
        at_most("arm.g", a.g, bounds::GRAVITY, "m/s²")?;
        for i in 0..2 {
            nonneg("arm.viscous", a.viscous[i])?;
            nonneg("arm.coulomb", a.coulomb[i])?;
            at_most("arm.viscous", a.viscous[i], bounds::FRICTION, "N·m·s/rad")?;
            at_most("arm.coulomb", a.coulomb[i], bounds::FRICTION, "N·m")?;
        }
        pos("arm.coulomb_velocity", a.coulomb_velocity)?;
        if let Some(t) = &a.tool {
            finite("arm.tool", &t.xyz)?;
            finite("arm.tool", &t.rpy)?;
            for v in t.xyz {
                at_most("arm.tool", v, bounds::TOOL, "m")?;
            }
        }
        if let Some(g) = &a.gravity {
            finite("arm.gravity", g)?;
            let norm = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
            at_most("arm.gravity", norm, bounds::GRAVITY, "m/s² in norm")?;
        }
        if let Some(m) = self.tracking.max_error {
            pos("tracking.max_error", m)?;
        }
        match &self.jacobian_error {
            JacobianErrorSpec::None => {}
            JacobianErrorSpec::Scalar { k, change } => {
                if !(0.0..1.0).contains(k) {
                    return Err(err(
                        "jacobian_error.k",
                        format!("must be in [0, 1), got {k}"),
                    ));
                }
                if let Some(c) = change {
                    if !(c.at.is_finite() && c.at >= 0.0 && c.at < self.duration) {
                        return Err(err(
                            "jacobian_error.change.at",
                            format!(
                                "must be in [0, duration = {} s), got {}",
                                self.duration, c.at
                            ),
                        ));
                    }
                    if !(0.0..1.0).contains(&c.k) {
                        return Err(err(
                            "jacobian_error.change.k",
                            format!("must be in [0, 1), got {}", c.k),
                        ));
                    }
                    if let Some(l) = c.relaxation {
                        if !((bounds::MIN_RELAXATION..2.0).contains(&l)) {
                            return Err(err(
                                "jacobian_error.change.relaxation",
                                format!("must be in [{}, 2), got {l:?}", bounds::MIN_RELAXATION),
                            ));
                        }
                    }
                }
            }
            JacobianErrorSpec::Parametric {
                l1,
                l2,
                tool,
                joint_offset,
            } => {
                if urdf && (l1.is_some() || l2.is_some()) {
                    return Err(err(
                        "jacobian_error.l1",
                        "is for the 2-link arm; a URDF arm takes `tool` and `joint_offset`",
                    ));
                }
                if !urdf && (tool.is_some() || joint_offset.is_some()) {
                    return Err(err(
                        "jacobian_error.tool",
                        "is for a URDF arm; the 2-link arm takes `l1` and `l2`",
                    ));
                }
                if let Some(v) = l1 {
                    length("jacobian_error.l1", *v)?;
                }
                if let Some(v) = l2 {
                    length("jacobian_error.l2", *v)?;
                }
                if let Some(t) = tool {
                    finite("jacobian_error.tool", &t.xyz)?;
                    finite("jacobian_error.tool", &t.rpy)?;
                    for v in t.xyz {
                        at_most("jacobian_error.tool", v, bounds::TOOL, "m")?;
                    }
                }
                if let Some(o) = joint_offset {
                    if o.len() != n {
                        return Err(err(
                            "jacobian_error.joint_offset",
                            format!("needs {n} values, got {}", o.len()),
                        ));
                    }
                    finite("jacobian_error.joint_offset", o)?;
                }
            }
        }
        if let Some(o) = &self.dynamics_error {
            if urdf && (o.m1.is_some() || o.m2.is_some() || o.l1.is_some() || o.l2.is_some()) {
                return Err(err(
                    "dynamics_error.m1",
                    "is for the 2-link arm; a URDF arm takes `payload`",
                ));
            }
            if !urdf && o.payload.is_some() {
                return Err(err("dynamics_error.payload", "is for a URDF arm"));
            }
            if let Some(p) = o.payload {
                nonneg("dynamics_error.payload", p)?;
                at_most("dynamics_error.payload", p, bounds::MASS, "kg")?;
            }
            for (f, v) in [("dynamics_error.m1", o.m1), ("dynamics_error.m2", o.m2)] {
                if let Some(v) = v {
                    pos(f, v)?;
                    at_most(f, v, bounds::MASS, "kg")?;
                }
            }
            for (f, v) in [("dynamics_error.l1", o.l1), ("dynamics_error.l2", o.l2)] {
                if let Some(v) = v {
                    length(f, v)?;
                }
            }
        }
        let c = &self.controller;
        for v in c.kp.values("controller.kp", d)? {
            nonneg("controller.kp", v)?;
            at_most("controller.kp", v, bounds::KP, "1/s²")?;
        }
        for v in c.kv.values("controller.kv", d)? {
            nonneg("controller.kv", v)?;
            at_most("controller.kv", v, bounds::KV, "1/s")?;
        }
        // λ = 1 − k_max must stay a relaxation, not vanish: in f32, 0.99999999 is 1.
        let k_max_top = 1.0 - bounds::MIN_RELAXATION;
        if !(0.0..=k_max_top).contains(&c.k_max) {
            return Err(err(
                "controller.k_max",
                format!(
                    "must be in [0, {k_max_top}] (λ = 1 − k_max at least {}), got {:?}",
                    bounds::MIN_RELAXATION,
                    c.k_max
                ),
            ));
        }
        if let Some(l) = c.relaxation {
            if c.literal {
                return Err(err(
                    "controller.relaxation",
                    "give either `literal = true` or `relaxation`, not both",
                ));
            }
            if !((bounds::MIN_RELAXATION..2.0).contains(&l)) {
                return Err(err(
                    "controller.relaxation",
                    format!("must be in [{}, 2), got {l:?}", bounds::MIN_RELAXATION),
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
        if let Some(t) = &c.torque_limit {
            for v in t.values("controller.torque_limit", n)? {
                pos("controller.torque_limit", v)?;
                if v < bounds::MIN_TORQUE {
                    return Err(err(
                        "controller.torque_limit",
                        format!("must be at least {} N·m, got {v:?}", bounds::MIN_TORQUE),
                    ));
                }
            }
        }
        if let Some(p) = &c.posture {
            if n == d {
                return Err(err(
                    "controller.posture",
                    "needs a redundant arm (more joints than task dimensions)",
                ));
            }
            if let Some(q0) = &p.q0 {
                if q0.len() != n {
                    return Err(err(
                        "controller.posture.q0",
                        format!("needs {n} values, got {}", q0.len()),
                    ));
                }
                finite("controller.posture.q0", q0)?;
            }
            for v in p.kp.values("controller.posture.kp", n)? {
                nonneg("controller.posture.kp", v)?;
            }
            for v in p.kv.values("controller.posture.kv", n)? {
                nonneg("controller.posture.kv", v)?;
            }
        }
        let pdim = d.min(3);
        let point = |field: &str, v: &[f64]| {
            if v.len() != pdim {
                return Err(err(
                    field,
                    format!("needs {pdim} coordinates for this task, got {}", v.len()),
                ));
            }
            finite(field, v)
        };
        let orient = |field: &str, v: &Option<[f64; 3]>| match v {
            Some(_) if d != 6 => Err(err(field, "is for a pose task (`arm.task = \"pose\"`)")),
            Some(o) => finite(field, o),
            None => Ok(()),
        };
        match &self.trajectory {
            TrajectorySpec::Hold {
                point: p,
                orientation,
            } => {
                point("trajectory.point", p)?;
                orient("trajectory.orientation", orientation)?;
            }
            TrajectorySpec::Circle {
                center,
                radius,
                period,
                phase,
                normal,
                orientation,
            } => {
                point("trajectory.center", center)?;
                pos("trajectory.radius", *radius)?;
                pos("trajectory.period", *period)?;
                // The reference's rates: a circle the loop samples fewer than 20 times a turn
                // moves further between ticks than the loop can follow.
                if *period < 20.0 * self.dt() {
                    return Err(err(
                        "trajectory.period",
                        format!(
                            "must be at least 20 control periods ({} s), got {period} s",
                            20.0 * self.dt()
                        ),
                    ));
                }
                let (speed, accel) = (
                    radius * std::f64::consts::TAU / period,
                    radius * (std::f64::consts::TAU / period).powi(2),
                );
                if !(speed.is_finite() && accel.is_finite()) {
                    return Err(err("trajectory.radius", "gives a non-finite speed"));
                }
                finite("trajectory.phase", &[*phase])?;
                orient("trajectory.orientation", orientation)?;
                if let Some(nv) = normal {
                    if d == 2 {
                        return Err(err("trajectory.normal", "is for 3-D tasks"));
                    }
                    finite("trajectory.normal", nv)?;
                    if (nv[0] * nv[0] + nv[1] * nv[1] + nv[2] * nv[2]).sqrt() < 1e-9 {
                        return Err(err("trajectory.normal", "must not be zero"));
                    }
                }
            }
            TrajectorySpec::Line {
                from,
                to,
                duration,
                from_orientation,
                to_orientation,
            }
            | TrajectorySpec::Quintic {
                from,
                to,
                duration,
                from_orientation,
                to_orientation,
            } => {
                point("trajectory.from", from)?;
                point("trajectory.to", to)?;
                pos("trajectory.duration", *duration)?;
                if *duration < 10.0 * self.dt() {
                    return Err(err(
                        "trajectory.duration",
                        format!(
                            "must be at least 10 control periods ({} s), got {duration} s",
                            10.0 * self.dt()
                        ),
                    ));
                }
                orient("trajectory.from_orientation", from_orientation)?;
                orient("trajectory.to_orientation", to_orientation)?;
            }
        }
        if let Some(o) = &self.start.offset {
            finite("start.offset", &o.values("start.offset", d)?)?;
        }
        if let Some(q) = &self.start.q {
            if !urdf {
                return Err(err(
                    "start.q",
                    "is for a URDF arm; the 2-link arm takes `elbow`",
                ));
            }
            if q.len() != n {
                return Err(err("start.q", format!("needs {n} values, got {}", q.len())));
            }
            finite("start.q", q)?;
        }
        nonneg("workspace_margin", self.workspace_margin)?;
        if !(1..=1_000_000).contains(&self.log_every) {
            return Err(err("log_every", "must be in 1..=1000000"));
        }
        let nz = &self.noise;
        for (f, v) in [
            ("noise.q", nz.q),
            ("noise.qd", nz.qd),
            ("noise.qdd", nz.qdd),
            ("noise.x", nz.x),
            ("noise.xd", nz.xd),
            ("noise.xdd", nz.xdd),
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
        if !(1..=1_000_000).contains(&r.max_consecutive_misses) {
            return Err(err(
                "realtime.max_consecutive_misses",
                "must be in 1..=1000000",
            ));
        }
        if !(1..=1_000_000).contains(&r.rearm_ticks) {
            return Err(err("realtime.rearm_ticks", "must be in 1..=1000000"));
        }
        for (f, w) in [
            ("faults.outage", &self.faults.outage),
            ("faults.nan_commands", &self.faults.nan_commands),
            ("faults.huge_commands", &self.faults.huge_commands),
        ] {
            if let Some([start, dur]) = w {
                if !(start.is_finite() && *start >= 0.0 && dur.is_finite() && *dur > 0.0) {
                    return Err(err(f, "needs [start >= 0, duration > 0], finite, in s"));
                }
            }
        }
        let sf = &self.safety;
        if let Some(f) = sf.lowpass_hz {
            if !(f.is_finite() && f > 0.0 && f <= 0.5 * self.rates.control_hz) {
                return Err(err(
                    "safety.lowpass_hz",
                    format!("must be in (0, control_hz / 2], got {f}"),
                ));
            }
        }
        if !(sf.reflex_ratio.is_finite() && sf.reflex_ratio > 0.0) {
            return Err(err("safety.reflex_ratio", "must be finite and > 0"));
        }
        if !(1..=10_000).contains(&sf.reflex_ticks) {
            return Err(err("safety.reflex_ticks", "must be in 1..=10000"));
        }
        if !(sf.rearm_ramp.is_finite() && sf.rearm_ramp > 0.0 && sf.rearm_ramp <= 60.0) {
            return Err(err("safety.rearm_ramp", "must be in (0, 60] s"));
        }
        for (f, m) in [("safety.lower", &sf.lower), ("safety.upper", &sf.upper)] {
            if let Some(m) = m {
                for v in m.values(f, n)? {
                    if v.is_nan() {
                        return Err(err(f, "must not be NaN"));
                    }
                }
            }
        }
        for (f, m) in [
            ("safety.velocity", &sf.velocity),
            ("safety.torque", &sf.torque),
            ("safety.torque_rate", &sf.torque_rate),
        ] {
            if let Some(m) = m {
                for v in m.values(f, n)? {
                    if v.is_nan() || v <= 0.0 || (f != "safety.velocity" && !v.is_finite()) {
                        return Err(err(f, format!("must be > 0 (finite for torques), got {v}")));
                    }
                    if f == "safety.torque" && v < bounds::MIN_TORQUE {
                        return Err(err(
                            f,
                            format!("must be at least {} N·m, got {v:?}", bounds::MIN_TORQUE),
                        ));
                    }
                }
            }
        }
        for v in self.safe_stop_damping()? {
            nonneg("realtime.safe_stop_damping", v)?;
        }
        Ok(())
    }

    /// The safe stop's joint damping, one per joint.
    pub fn safe_stop_damping(&self) -> Result<Vec<f64>, ScenarioError> {
        let (n, _) = self.dims();
        match (&self.realtime.safe_stop_damping, self.urdf.is_some()) {
            (Some(m), _) => m.values("realtime.safe_stop_damping", n),
            (None, false) => Ok(vec![200.0, 50.0]),
            (None, true) => Ok(vec![10.0; n]),
        }
    }

    /// Rejects a 2-link reference that leaves the workspace or comes within the margin of its
    /// edge, from the range of |X| along its whole path, found analytically (so it costs the
    /// same for any duration and cannot miss an excursion between ticks): a circle's full
    /// ring, a segment's nearest point and its ends, a hold's point.
    pub(crate) fn check_reachable_two_link(&self) -> Result<(), ScenarioError> {
        let arm = self.plant_arm();
        let norm = |p: &[f64]| p.iter().take(2).map(|v| v * v).sum::<f64>().sqrt();
        let (lo, hi) = match &self.trajectory {
            TrajectorySpec::Hold { point, .. } => (norm(point), norm(point)),
            TrajectorySpec::Circle { center, radius, .. } => {
                let c = norm(center);
                ((c - radius).abs(), c + radius)
            }
            TrajectorySpec::Line { from, to, .. } | TrajectorySpec::Quintic { from, to, .. } => {
                let d = [to[0] - from[0], to[1] - from[1]];
                let dd = d[0] * d[0] + d[1] * d[1];
                let s = if dd > 0.0 {
                    (-(from[0] * d[0] + from[1] * d[1]) / dd).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                let near = norm(&[from[0] + s * d[0], from[1] + s * d[1]]);
                (near, norm(from).max(norm(to)))
            }
        };
        let inner = (arm.l1 - arm.l2).abs();
        let outer = arm.l1 + arm.l2;
        let clearance = (lo - inner).min(outer - hi);
        if clearance < self.workspace_margin {
            return Err(err(
                "trajectory",
                format!(
                    "the reference's path spans {lo:.3} <= |X| <= {hi:.3} m, which comes {clearance:.3} m \
                     from the workspace edge ({inner:.1} <= |X| <= {outer:.1} m), less than \
                     workspace_margin = {} m",
                    self.workspace_margin
                ),
            ));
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
        self.noise
    }

    /// The plant's true 2-link arm (the paper's arm and its variants).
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

    /// The 2-link arm with the dynamics error applied.
    pub(crate) fn with_override(&self, o: Option<&ArmOverride>) -> TwoLink<f64> {
        let mut a = self.plant_arm();
        if let Some(o) = o {
            a.m1 = o.m1.unwrap_or(a.m1);
            a.m2 = o.m2.unwrap_or(a.m2);
            a.l1 = o.l1.unwrap_or(a.l1);
            a.l2 = o.l2.unwrap_or(a.l2);
        }
        a
    }

    /// The scenario after its `[jacobian_error.change]`, if it has one: k replaced, and λ
    /// where the change gives one.
    pub fn after_change(&self) -> Option<(f64, Scenario)> {
        let JacobianErrorSpec::Scalar {
            change: Some(c), ..
        } = &self.jacobian_error
        else {
            return None;
        };
        let mut sc = self.clone();
        sc.jacobian_error = JacobianErrorSpec::Scalar {
            k: c.k,
            change: None,
        };
        if let Some(l) = c.relaxation {
            sc.controller.relaxation = Some(l);
            sc.controller.literal = false;
        }
        Some((c.at, sc))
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

    /// The tracking bound of a run of this scenario: `[tracking] max_error`, or twice the
    /// initial error plus a tenth of the arm's reach.
    pub fn tracking_bound(&self) -> armloop_log::TrackingBound {
        armloop_log::TrackingBound {
            max_error: self.tracking.max_error,
            margin: 0.1 * self.reach(),
        }
    }

    /// The arm's reach, m: the 2-link arm's l1 + l2, or a URDF chain's joint offsets and tip
    /// added up.
    pub fn reach(&self) -> f64 {
        let norm = |p: &[f64; 3]| (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        match &self.urdf {
            Some(u) => {
                u.joints
                    .iter()
                    .map(|j| norm(&j.spec.origin.pos))
                    .sum::<f64>()
                    + norm(&u.tip.pos)
            }
            None => self.arm.l1 + self.arm.l2,
        }
    }

    /// The law of the scenario in scalar `T`.
    pub fn law<T: Real>(&self) -> Law<T> {
        match self.controller.law {
            LawKind::Paper => Law::Paper(PaperLaw {
                relaxation: T::lit(self.relaxation()),
            }),
            LawKind::Naive | LawKind::Exact => Law::ComputedTorque(ComputedTorque),
        }
    }

    /// The guarded inverse of the scenario in scalar `T`.
    pub fn inverse<T: Real>(&self) -> GuardedInverse<T> {
        GuardedInverse {
            ratio_min: T::lit(self.controller.singular_ratio),
            damping: T::lit(self.controller.damping),
        }
    }

    /// Task gains for D axes (validated).
    pub fn gains<T: Real, const D: usize>(&self) -> Gains<T, D> {
        let v = |m: &Many| {
            let vals = m.values("", D).unwrap_or(vec![0.0; D]);
            SVector::<T, D>::from_fn(|i, _| T::lit(vals[i]))
        };
        Gains {
            kp: v(&self.controller.kp),
            kv: v(&self.controller.kv),
        }
    }
}
