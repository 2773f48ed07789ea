//! What a MuJoCo plant is made of, validated on construction ([`MujocoConfig::validate`]);
//! every error names its field.
use crate::error::ConfigError;
use armloop_shared::spatial::Placement;
use armloop_shared::TwoLink;

/// The name of the task frame's site (MJCF) or link (URDF) that armloop adds to the model.
pub const TASK_FRAME: &str = "armloop_task";

/// Largest substeps per control period.
pub const MAX_SUBSTEPS: u32 = 1000;

/// The model MuJoCo compiles.
#[derive(Clone, Debug, PartialEq)]
pub enum ModelSource {
    /// An MJCF file's text (self-contained: no `<include>`, no asset files).
    Mjcf(String),
    /// A URDF's text (MuJoCo's compiler reads URDF; its meshes are dropped).
    Urdf(String),
    /// The paper's 2-link arm, written out as MJCF.
    TwoLink(TwoLink<f64>),
}

/// MuJoCo's integrators (`mjtIntegrator`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(rename_all = "lowercase")
)]
pub enum Integrator {
    /// Semi-implicit Euler (`mjINT_EULER`).
    Euler,
    /// Fourth-order Runge–Kutta (`mjINT_RK4`).
    Rk4,
    /// Implicit in velocity, with the full derivatives (`mjINT_IMPLICIT`).
    Implicit,
    /// Implicit in velocity, without the Coriolis derivatives (`mjINT_IMPLICITFAST`):
    /// MuJoCo's recommendation for most models.
    #[default]
    ImplicitFast,
}

impl Integrator {
    /// MuJoCo's number for it.
    pub fn mjt(self) -> i32 {
        match self {
            Self::Euler => 0,
            Self::Rk4 => 1,
            Self::Implicit => 2,
            Self::ImplicitFast => 3,
        }
    }
}

/// A contact scene: a box fixed to the base (a table, or an obstacle on the path) and a
/// sphere at the task frame that touches it. With the `serde` feature it is a scenario's
/// `[plant.contact]` table.
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(
    feature = "serde",
    derive(serde::Serialize, serde::Deserialize),
    serde(deny_unknown_fields)
)]
pub struct Contact {
    /// The box's centre in the base frame, m.
    pub pos: [f64; 3],
    /// Its half sizes, m.
    pub half_size: [f64; 3],
    /// Sliding friction coefficient of both geoms (default 1).
    #[cfg_attr(feature = "serde", serde(default = "default_friction"))]
    pub friction: f64,
    /// Radius of the sphere at the task frame, m (default 0.01).
    #[cfg_attr(feature = "serde", serde(default = "default_tool_radius"))]
    pub tool_radius: f64,
}

#[cfg(feature = "serde")]
fn default_friction() -> f64 {
    1.0
}

#[cfg(feature = "serde")]
fn default_tool_radius() -> f64 {
    0.01
}

/// A MuJoCo plant.
#[derive(Clone, Debug, PartialEq)]
pub struct MujocoConfig {
    /// The model.
    pub source: ModelSource,
    /// The MuJoCo joint that drives each of the chain's joints, base to tip. Every other joint
    /// of the model is welded (held at 0), as the chain holds the joints off its path.
    pub joints: Vec<String>,
    /// The body of the chain's base frame: X is measured in it.
    pub base: String,
    /// The body of the chain's last joint, which carries the task frame.
    pub body: String,
    /// The task frame in that body.
    pub site: Placement<f64>,
    /// MuJoCo's timestep, s; `timestep × substeps` is the control period.
    pub timestep: f64,
    /// MuJoCo steps per control period.
    pub substeps: u32,
    /// The integrator.
    pub integrator: Integrator,
    /// Dry friction per joint, N·m (None: the model's own).
    pub frictionloss: Option<Vec<f64>>,
    /// Rotor inertia per joint, kg·m² (None: the model's own).
    pub armature: Option<Vec<f64>>,
    /// Viscous damping per joint, N·m·s/rad (None: the model's own).
    pub damping: Option<Vec<f64>>,
    /// Gravity in the world frame, m/s².
    pub gravity: [f64; 3],
    /// Joint limits as MuJoCo's hard stops (constraints), where the model has ranges.
    pub limits: bool,
    /// The contact scene (None: contacts as the model has them).
    pub contact: Option<Contact>,
    /// A joint speed above this is reported as divergence, rad/s.
    pub qd_limit: f64,
}

fn positive(field: &'static str, v: f64) -> Result<(), ConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ConfigError::new(field, "must be finite and positive"))
    }
}

fn per_joint(field: &'static str, v: &Option<Vec<f64>>, n: usize) -> Result<(), ConfigError> {
    let Some(v) = v else { return Ok(()) };
    if v.len() != n {
        return Err(ConfigError::new(field, "needs one value per joint"));
    }
    if v.iter().all(|x| x.is_finite() && *x >= 0.0 && *x <= 1e6) {
        Ok(())
    } else {
        Err(ConfigError::new(
            field,
            "must be finite, 0 or more and at most 1e6",
        ))
    }
}

impl MujocoConfig {
    /// Checks every field; the first failure names it. `period` is the control period, s.
    pub fn validate(&self, period: f64) -> Result<(), ConfigError> {
        let n = self.joints.len();
        if n == 0 {
            return Err(ConfigError::new("joints", "must name the chain's joints"));
        }
        for (i, j) in self.joints.iter().enumerate() {
            if j.is_empty() || j.contains('\0') {
                return Err(ConfigError::new(
                    "joints",
                    "a joint name is empty or holds NUL",
                ));
            }
            if self.joints[..i].contains(j) {
                return Err(ConfigError::new("joints", "names a joint twice"));
            }
        }
        for (field, name) in [("base", &self.base), ("body", &self.body)] {
            if name.is_empty() || name.contains('\0') {
                return Err(ConfigError::new(field, "is empty or holds NUL"));
            }
        }
        positive("timestep", self.timestep)?;
        if self.substeps == 0 || self.substeps > MAX_SUBSTEPS {
            return Err(ConfigError::new("substeps", "must be 1 to 1000"));
        }
        let product = self.timestep * f64::from(self.substeps);
        if (product - period).abs() > 1e-9 * period {
            return Err(ConfigError::new(
                "timestep",
                "times substeps must be the control period (rates.hz)",
            ));
        }
        per_joint("frictionloss", &self.frictionloss, n)?;
        per_joint("armature", &self.armature, n)?;
        per_joint("damping", &self.damping, n)?;
        if !self
            .gravity
            .iter()
            .all(|g| g.is_finite() && g.abs() <= 100.0)
        {
            return Err(ConfigError::new(
                "gravity",
                "must be finite, at most 100 m/s² each",
            ));
        }
        if let Some(c) = &self.contact {
            if !c.pos.iter().all(|x| x.is_finite() && x.abs() <= 100.0) {
                return Err(ConfigError::new(
                    "contact.pos",
                    "must be finite, within 100 m",
                ));
            }
            for h in c.half_size {
                if !(h.is_finite() && h > 0.0 && h <= 100.0) {
                    return Err(ConfigError::new(
                        "contact.half_size",
                        "must be finite, positive and at most 100 m",
                    ));
                }
            }
            if !(c.friction.is_finite() && c.friction >= 0.0 && c.friction <= 10.0) {
                return Err(ConfigError::new("contact.friction", "must be 0 to 10"));
            }
            if !(c.tool_radius.is_finite() && c.tool_radius > 0.0 && c.tool_radius <= 1.0) {
                return Err(ConfigError::new(
                    "contact.tool_radius",
                    "must be positive and at most 1 m",
                ));
            }
        }
        positive("qd_limit", self.qd_limit)
    }
}
