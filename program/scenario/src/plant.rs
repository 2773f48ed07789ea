//! The plant a scenario runs on (`[plant]`): armloop's own simulator (the default) or MuJoCo.
//!
//! The MuJoCo plant's model is read (as a bounded regular file) when the scenario is loaded,
//! and its configuration is checked then, every error naming its `plant.` field; MuJoCo itself
//! compiles it when a run starts (`armloop_sim::scenario_plant`), and a model it refuses is
//! reported as `plant.model`.
use crate::schema::{err, ArmKind, Many, Scenario, ScenarioError};
use armloop_mujoco_model::{Contact, Integrator, ModelSource, MujocoConfig};
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Which simulator plays the arm.
#[derive(Clone, Copy, Debug, Default, Deserialize, Serialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum PlantKind {
    /// armloop's RK4 on the chain's own dynamics.
    #[default]
    Builtin,
    /// MuJoCo 3.17 (the `mujoco` feature).
    Mujoco,
}

/// `[plant]`.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct PlantSpec {
    /// `builtin` (default) or `mujoco`.
    pub kind: PlantKind,
    /// MuJoCo: an MJCF file or a URDF, relative to the scenario file (default: the arm's URDF;
    /// the 2-link arm is written out as MJCF).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub model: Option<PathBuf>,
    /// MuJoCo: the model's joint for each of the chain's joints (default: the chain's names).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub joints: Option<Vec<String>>,
    /// MuJoCo: the body of the base frame (default: the arm's base link).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub base: Option<String>,
    /// MuJoCo: the body of the chain's last joint, which carries the task frame (default: that
    /// joint's link in the URDF).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub body: Option<String>,
    /// MuJoCo: its timestep, s (default: the control period / substeps).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub timestep: Option<f64>,
    /// MuJoCo: steps per control period (default 1).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub substeps: Option<u32>,
    /// MuJoCo: `euler`, `rk4`, `implicit` or `implicitfast` (default).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub integrator: Option<Integrator>,
    /// MuJoCo: dry friction per joint, N·m (default: the model's own).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frictionloss: Option<Many>,
    /// MuJoCo: rotor inertia per joint, kg·m² (default: the model's own).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub armature: Option<Many>,
    /// MuJoCo: viscous damping per joint, N·m·s/rad (default: the model's own).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub damping: Option<Many>,
    /// MuJoCo: the joints' ranges as hard stops (default true).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub limits: Option<bool>,
    /// MuJoCo: a box fixed to the base and a sphere at the task frame (`[plant.contact]`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub contact: Option<Contact>,
}

impl Scenario {
    /// The same scenario on MuJoCo with its default model (the arm's URDF, or the 2-link
    /// arm's MJCF) and the other `[plant]` fields at their defaults, checked as a file's would
    /// be: what a study runs to compare the plants.
    pub fn on_mujoco(&self) -> Result<Scenario, ScenarioError> {
        let mut sc = self.clone();
        sc.plant = PlantSpec {
            kind: PlantKind::Mujoco,
            ..PlantSpec::default()
        };
        sc.plant_model = None;
        sc.load_plant()?;
        sc.validate()?;
        Ok(sc)
    }

    /// Reads the MuJoCo plant's model (`plant.kind = "mujoco"`), and refuses MuJoCo fields on
    /// the built-in plant.
    pub(crate) fn load_plant(&mut self) -> Result<(), ScenarioError> {
        let p = &self.plant;
        if p.kind == PlantKind::Builtin {
            for (f, set) in [
                ("plant.model", p.model.is_some()),
                ("plant.joints", p.joints.is_some()),
                ("plant.base", p.base.is_some()),
                ("plant.body", p.body.is_some()),
                ("plant.timestep", p.timestep.is_some()),
                ("plant.substeps", p.substeps.is_some()),
                ("plant.integrator", p.integrator.is_some()),
                ("plant.frictionloss", p.frictionloss.is_some()),
                ("plant.armature", p.armature.is_some()),
                ("plant.damping", p.damping.is_some()),
                ("plant.limits", p.limits.is_some()),
                ("plant.contact", p.contact.is_some()),
            ] {
                if set {
                    return Err(err(f, "is for `kind = \"mujoco\"` plants only"));
                }
            }
            return Ok(());
        }
        let source = match (&p.model, &self.arm.path, self.arm.kind) {
            (Some(model), ..) => {
                let file = self.dir.join(model);
                let text = armloop_io::read::read_text(&file, armloop_io::read::MJCF)
                    .map_err(|e| err("plant.model", e.to_string()))?;
                if text.trim_start().starts_with("<robot")
                    || file.extension().is_some_and(|e| e == "urdf")
                {
                    ModelSource::Urdf(text)
                } else {
                    ModelSource::Mjcf(text)
                }
            }
            (None, Some(urdf), ArmKind::Urdf) => {
                let file = self.dir.join(urdf);
                let text = armloop_io::read::read_text(&file, armloop_io::read::URDF)
                    .map_err(|e| err("arm.path", e.to_string()))?;
                ModelSource::Urdf(text)
            }
            _ => ModelSource::TwoLink(self.plant_arm()),
        };
        self.plant_model = Some(source);
        Ok(())
    }

    /// What a user should know about the plant that is not an error: on MuJoCo, the URDF's
    /// mesh geometries that were dropped.
    pub fn plant_note(&self) -> Option<String> {
        let n = self
            .plant_model
            .as_ref()
            .map_or(0, armloop_mujoco_model::source::urdf_meshes);
        (n > 0).then(|| {
            format!(
                "note: the MuJoCo plant dropped the URDF's {n} mesh geometries (MuJoCo cannot load \
                 `package://` meshes): the arm has no collision shapes but those armloop adds"
            )
        })
    }

    /// The MuJoCo plant's configuration (None for the built-in plant), checked: an error
    /// names its `plant.` field.
    pub fn mujoco(&self) -> Result<Option<MujocoConfig>, ScenarioError> {
        if self.plant.kind != PlantKind::Mujoco {
            return Ok(None);
        }
        let p = &self.plant;
        let source = self
            .plant_model
            .clone()
            .ok_or_else(|| err("plant.model", "was not read (Scenario::load)"))?;
        let (names, base, body, site) = match &self.urdf {
            Some(u) => (
                u.joints.iter().map(|j| j.name.clone()).collect::<Vec<_>>(),
                u.base.clone(),
                u.joints
                    .last()
                    .and_then(|j| j.links.first())
                    .cloned()
                    .unwrap_or_default(),
                u.tip.placement(),
            ),
            None => (
                vec!["q1".into(), "q2".into()],
                "base".into(),
                "tip".into(),
                armloop_shared::spatial::Placement::identity(),
            ),
        };
        if let Some(m) = self.dynamics_error.as_ref().and_then(|d| d.payload) {
            if m != 0.0 {
                return Err(err(
                    "dynamics_error.payload",
                    "is not modelled on the MuJoCo plant (add the payload's body to the model)",
                ));
            }
        }
        if let Some((j, v)) = self
            .urdf
            .as_ref()
            .and_then(|u| u.locked.iter().find(|(_, v)| *v != 0.0))
        {
            return Err(err(
                "arm.lock",
                format!(
                    "`{j}` is held at {v}, and the MuJoCo plant welds the joints off the chain at 0 \
                     (hold it at 0, or drive it)"
                ),
            ));
        }
        let n = names.len();
        let substeps = p.substeps.unwrap_or(1);
        let joints = p.joints.clone().unwrap_or(names);
        let per_joint =
            |field: &str, v: &Option<Many>| -> Result<Option<Vec<f64>>, ScenarioError> {
                v.as_ref().map(|m| m.values(field, n)).transpose()
            };
        let gravity = match self.arm.kind {
            ArmKind::Urdf => self.gravity(),
            ArmKind::TwoLink => [0.0, -self.arm.g, 0.0],
        };
        let config = MujocoConfig {
            source,
            joints,
            base: p.base.clone().unwrap_or(base),
            body: p.body.clone().unwrap_or(body),
            site,
            timestep: p.timestep.unwrap_or(self.dt() / f64::from(substeps.max(1))),
            substeps,
            integrator: p.integrator.unwrap_or_default(),
            frictionloss: per_joint("plant.frictionloss", &p.frictionloss)?,
            armature: per_joint("plant.armature", &p.armature)?,
            damping: per_joint("plant.damping", &p.damping)?,
            gravity,
            limits: p.limits.unwrap_or(true),
            contact: p.contact,
            qd_limit: self.plant_config().qd_limit,
        };
        if config.joints.len() != n {
            return Err(err(
                "plant.joints",
                format!(
                    "needs {n} names (one per joint of the chain), got {}",
                    config.joints.len()
                ),
            ));
        }
        config
            .validate(self.dt())
            .map_err(|e| err(&format!("plant.{}", e.field), e.reason))?;
        Ok(Some(config))
    }
}
