//! The robot and what acts on it: the model of the chain, the wrench it must exert (eqs. 35 and
//! 38), a payload body, and which model (the plant's, the controller's) carries that body.

use super::spec::{ActuatorSpec, PayloadSpec, PlantSpec, ScenarioFile, WrenchAxesSpec, WrenchSpec};
use super::{short, Fields, ScenarioError};
use crate::actuators::{actuators_of, with_actuators, MAX_ARMATURE, MAX_DAMPING, MAX_EFFORT, MAX_FRICTION};
use crate::model::{FrameId, Model};
use crate::payload::{PayloadBody, PayloadModel};
use crate::plant::PlantActuation;
use crate::wrench::{ExternalWrench, WrenchAxes};
use nalgebra::{Matrix3, Vector3};
use std::collections::BTreeMap;
use std::path::Path;

/// `robot`, `base` and `task_frame`: the chain from the base to the task frame of the URDF file
/// (relative to `dir`), refused when no joint moves the task frame.
pub(super) fn robot(f: Fields, spec: &ScenarioFile, dir: &Path) -> Result<Model, ScenarioError> {
    let model = Model::from_urdf_file(dir.join(&spec.robot), &spec.base, &spec.task_frame)
        .map_err(|source| ScenarioError::Urdf { file: f.file.to_path_buf(), source: Box::new(source) })?;
    if model.nv() == 0 {
        return Err(f.error(
            "task_frame",
            format!("\"{}\" is fixed to base \"{}\": the chain between them has no moving joint; expected a link below the base that joints move", short(&spec.task_frame), short(&spec.base)),
        ));
    }
    Ok(model)
}

/// `[actuators.<joint>]`: `model` with each named physical joint's facts replaced by those given
/// (the others keep the URDF's). An unknown or virtual joint, or a value out of range, is refused
/// naming `actuators.<joint>.<key>`.
pub(super) fn actuators(f: Fields, model: Model, specs: &BTreeMap<String, ActuatorSpec>) -> Result<Model, ScenarioError> {
    if specs.is_empty() {
        return Ok(model);
    }
    let physical = model.physical_joints();
    let mut facts = actuators_of(&model);
    for (name, spec) in specs {
        let field = format!("actuators.{}", short(name));
        let Some(k) = physical.iter().position(|&i| model.joints[i].name == *name) else {
            let names: Vec<&str> = physical.iter().map(|&i| model.joints[i].name.as_str()).collect();
            let problem = if model.joints.iter().any(|j| j.is_virtual && j.name == *name) {
                "is a virtual joint: it has no actuator (Sec. 6.2)".to_string()
            } else {
                format!("no physical joint of that name; expected one of {}", names.join(", "))
            };
            return Err(f.error(&field, problem));
        };
        let a = &mut facts[k];
        for (key, given, slot, max) in [
            ("armature", spec.armature, &mut a.armature, MAX_ARMATURE),
            ("damping", spec.damping, &mut a.damping, MAX_DAMPING),
            ("friction", spec.friction, &mut a.friction, MAX_FRICTION),
            ("effort", spec.effort, &mut a.effort, MAX_EFFORT),
        ] {
            if let Some(v) = given {
                let key = format!("{field}.{key}");
                *slot = f.at_least(&key, v, 0.0, key.ends_with(".effort"))?;
                if v > max {
                    return Err(f.error(&key, format!("expected at most {max:e}, got {}", crate::limits::num(v))));
                }
            }
        }
    }
    with_actuators(&model, &facts).map_err(|(_, problem)| f.error("actuators", problem))
}

/// `[plant]`: the plant's actuators from the model's (scaled) and how it applies torque.
pub(super) fn plant_actuators(
    f: Fields,
    plant_model: &Model,
    p: &PlantSpec,
    integrator: crate::plant::Integrator,
) -> Result<(Model, PlantActuation), ScenarioError> {
    if p.friction && integrator != crate::plant::Integrator::SemiImplicitEuler {
        return Err(f.error(
            "plant.friction",
            "needs timing.integrator = \"semi-implicit-euler\" (stiction is a velocity-level constraint)".into(),
        ));
    }
    let mut facts = actuators_of(plant_model);
    let armature = f.at_least("plant.armature_scale", p.armature_scale, 0.0, false)?;
    let damping = f.at_least("plant.damping_scale", p.damping_scale, 0.0, false)?;
    let friction = f.at_least("plant.friction_scale", p.friction_scale, 0.0, false)?;
    for a in &mut facts {
        a.armature *= armature;
        a.damping *= damping;
        a.friction *= friction;
    }
    let model = with_actuators(plant_model, &facts).map_err(|(_, problem)| f.error("plant", problem))?;
    Ok((model, PlantActuation { friction: p.friction, clamp_effort: p.clamp_effort }))
}

/// The frame `name` of `model`, or an error naming the field `key` and the frames there are.
fn frame(f: Fields, model: &Model, name: &str, key: &str) -> Result<FrameId, ScenarioError> {
    model.frame_id(name).map_err(|e| f.error(key, e.to_string()))
}

/// `[wrench]`: where the wrench acts, the axes of its force and moment, and their values.
pub(super) fn wrench(f: Fields, model: &Model, w: &WrenchSpec) -> Result<ExternalWrench, ScenarioError> {
    let at = frame(f, model, &w.frame, "wrench.frame")?;
    let axes = match &w.axes {
        WrenchAxesSpec::Base => WrenchAxes::Base,
        WrenchAxesSpec::Frame(name) => WrenchAxes::Frame(frame(f, model, name, "wrench.axes")?),
    };
    let wrench = ExternalWrench {
        at,
        offset: Vector3::zeros(),
        axes,
        force: Vector3::from(f.fixed::<3>("wrench.force", "[fx, fy, fz] (N)", &w.force)?),
        moment: Vector3::from(match &w.moment {
            Some(m) => f.fixed::<3>("wrench.moment", "[mx, my, mz] (N m)", m)?,
            None => [0.0; 3],
        }),
    };
    wrench.validate().map_err(|e| f.error("wrench", e.to_string()))?;
    Ok(wrench)
}

/// `[payload]`: the body (mass, centre of mass, inertia about it), checked against the model.
pub(super) fn payload(f: Fields, model: &Model, p: Option<&PayloadSpec>) -> Result<Option<PayloadBody>, ScenarioError> {
    let Some(p) = p else { return Ok(None) };
    let inertia = f.fixed::<6>("payload.inertia", "[ixx, iyy, izz, ixy, ixz, iyz] (kg m^2)", &p.inertia)?;
    let body = PayloadBody {
        frame: frame(f, model, &p.frame, "payload.frame")?,
        mass: p.mass,
        com: Vector3::from(match &p.com {
            Some(c) => f.fixed::<3>("payload.com", "[x, y, z] (m)", c)?,
            None => [0.0; 3],
        }),
        inertia: Matrix3::new(inertia[0], inertia[3], inertia[4], inertia[3], inertia[1], inertia[5], inertia[4], inertia[5], inertia[2]),
    };
    body.validate(model).map_err(|e| f.error(&format!("payload.{}", e.field), e.problem))?;
    Ok(Some(body))
}

/// Where a payload body goes: into the plant's model always, into the controller's on request.
pub(super) struct Carriers {
    /// The plant's model: the robot carrying the body, or the robot itself.
    pub plant_model: Model,
    /// The wrench the plant applies: none (zero) when the body is in `plant_model` (its weight
    /// must not count twice), else the scenario's.
    pub plant_wrench: ExternalWrench,
    /// The controllers' model: the robot, or `plant_model` with `payload_model = "inertia"`.
    pub controller_model: Model,
    /// The body's weight, which the controller with `plant_model` cancels (`F_R` holds it).
    pub carried_weight: Option<ExternalWrench>,
}

/// The models and wrench of plant and controller for `payload` and `controller.payload_model`.
pub(super) fn carriers(
    f: Fields,
    model: &Model,
    payload: Option<&PayloadBody>,
    payload_model: PayloadModel,
    wrench: ExternalWrench,
) -> Result<Carriers, ScenarioError> {
    let plant_model = match payload {
        Some(body) => body.attach(model).map_err(|e| f.error(&format!("payload.{}", e.field), e.problem))?,
        None => model.clone(),
    };
    let plant_wrench =
        if payload.is_some() { ExternalWrench { force: Vector3::zeros(), moment: Vector3::zeros(), ..wrench } } else { wrench };
    if payload_model == PayloadModel::Inertia && payload.is_none() {
        return Err(f.error("controller.payload_model", "\"inertia\" needs a [payload] section".into()));
    }
    let (controller_model, carried_weight) =
        payload_model.controller_model(model, payload).map_err(|e| f.error(&format!("payload.{}", e.field), e.problem))?;
    Ok(Carriers { plant_model, plant_wrench, controller_model, carried_weight })
}
