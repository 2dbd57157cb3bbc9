//! A payload body: mass, centre of mass and inertia attached rigidly at a frame of the robot.
//!
//! The paper models a payload as the wrench `F_R` the robot must exert (eq. 35); its inertia never
//! reaches the dynamics. [`PayloadBody::attach`] gives the model of the robot carrying the body:
//! the body's spatial inertia, moved from the attachment frame into the coordinates of the body
//! (link) that frame is fixed on, is added to that link's inertia. Every algorithm on the new model
//! (RNEA, CRBA, `c`, `g`) then includes the payload, its weight among it, so a plant on that model
//! must not also apply the wrench.
//!
//! ```text
//! I_body += X_body_from_frame * I_payload(frame)      (spatial inertias about the body origin)
//! ```

use crate::model::{FrameId, Model};
use crate::spatial::{BodyInertia, SpatialInertia};
use crate::wrench::{ExternalWrench, WrenchAxes};
use nalgebra::{Matrix3, Vector3};

/// A payload that cannot be attached.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("payload {field}: {problem}")]
pub struct PayloadError {
    /// Which field (`mass`, `com`, `inertia`, `frame`).
    pub field: &'static str,
    /// What is wrong.
    pub problem: String,
}

/// What a controller knows of a carried [`PayloadBody`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum PayloadModel {
    /// Only its weight, in `F_R` (the paper, eq. 35). The default.
    #[default]
    Wrench,
    /// Also its inertia, in `M` and `c`: the model carries the body
    /// ([`PayloadBody::attach`]) and the body's weight is cancelled there
    /// ([`PayloadBody::weight`]), since `F_R` already holds it.
    Inertia,
}

impl PayloadModel {
    /// Every model, with its name as scenario files and runtime parameters spell it.
    pub const NAMES: [(&'static str, PayloadModel); 2] = [("wrench", PayloadModel::Wrench), ("inertia", PayloadModel::Inertia)];

    /// The controller's model of `robot` carrying `body` under this choice, and the weight it
    /// must cancel (`ControllerParams::carried_weight`): the robot itself and none for
    /// [`PayloadModel::Wrench`] (or without a body), the robot carrying the body and its weight
    /// for [`PayloadModel::Inertia`]. `Inertia` without a body is refused (field `payload_model`).
    pub fn controller_model(self, robot: &Model, body: Option<&PayloadBody>) -> Result<(Model, Option<ExternalWrench>), PayloadError> {
        match (self, body) {
            (PayloadModel::Wrench, _) => Ok((robot.clone(), None)),
            (PayloadModel::Inertia, Some(body)) => Ok((body.attach(robot)?, Some(body.weight(robot)))),
            (PayloadModel::Inertia, None) => {
                Err(PayloadError { field: "payload_model", problem: "\"inertia\" needs a payload body".into() })
            }
        }
    }
}

/// A rigid body carried at a frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PayloadBody {
    /// The frame it is attached to (it moves with that frame's link).
    pub frame: FrameId,
    /// Mass (kg), > 0.
    pub mass: f64,
    /// Centre of mass in the frame's coordinates (m).
    pub com: Vector3<f64>,
    /// Rotational inertia about the centre of mass, in the frame's axes (kg m^2): symmetric,
    /// positive semi-definite, principal moments satisfying the triangle inequality.
    pub inertia: Matrix3<f64>,
}

impl PayloadBody {
    /// Checks the numbers and that the frame can carry a load: a link of `model` moved by real
    /// joints only (virtual joints are torque-free, Sec. 6.2, and the base carries nothing).
    pub fn validate(&self, model: &Model) -> Result<(), PayloadError> {
        let bad = |field, problem: String| Err(PayloadError { field, problem });
        if !(self.mass.is_finite() && self.mass > 0.0) {
            return bad("mass", format!("expected a mass > 0 (kg), got {}", crate::limits::num(self.mass)));
        }
        if let Some(v) = self.com.iter().find(|v| !v.is_finite()) {
            return bad("com", format!("expected finite coordinates (m), got {v}"));
        }
        let i = &self.inertia;
        if let Some(v) = i.iter().find(|v| !v.is_finite()) {
            return bad("inertia", format!("expected finite entries (kg m^2), got {v}"));
        }
        if (i - i.transpose()).amax() > 1e-12 * i.amax().max(1e-12) {
            return bad("inertia", "must be symmetric".into());
        }
        let moments = i.symmetric_eigenvalues();
        let scale = moments.amax().max(f64::MIN_POSITIVE);
        if moments.iter().any(|&m| m < -1e-12 * scale) {
            return bad("inertia", format!("must be positive semi-definite; principal moments {:?}", moments.as_slice()));
        }
        let (a, b, c) = (moments[0], moments[1], moments[2]);
        if a + b < c - 1e-9 * scale || a + c < b - 1e-9 * scale || b + c < a - 1e-9 * scale {
            return bad(
                "inertia",
                format!("principal moments {:?} break the triangle inequality (no rigid body has them)", moments.as_slice()),
            );
        }
        if self.frame.index() >= model.frames.len() {
            return bad("frame", format!("frame #{} does not exist", self.frame.index()));
        }
        let frame = model.frame(self.frame);
        let Some(body) = frame.body else {
            return bad("frame", format!("'{}' is the base or fixed to it; a payload there loads no joint", frame.name));
        };
        if let Some(j) = (0..=body).find(|&j| model.joints[j].is_virtual) {
            return bad(
                "frame",
                format!(
                    "'{}' is moved by virtual joint '{}', which cannot carry a load; attach it to the last real link",
                    frame.name, model.joints[j].name
                ),
            );
        }
        Ok(())
    }

    /// The body's spatial inertia about the attachment frame's origin, in its coordinates.
    pub fn spatial_inertia(&self) -> SpatialInertia {
        SpatialInertia::from_com(self.mass, self.com, self.inertia)
    }

    /// `model` with the body merged rigidly into the link its frame is fixed on.
    pub fn attach(&self, model: &Model) -> Result<Model, PayloadError> {
        self.validate(model)?;
        let frame = model.frame(self.frame);
        let body = frame.body.ok_or_else(|| PayloadError { field: "frame", problem: "on the base".into() })?;
        let mut carrying = model.clone();
        let added = frame.placement.act_inertia(&self.spatial_inertia());
        carrying.inertias[body].add_assign(&added);
        carrying.body_inertias[body] = BodyInertia::from_spatial(&carrying.inertias[body]);
        Ok(carrying)
    }

    /// The wrench the robot exerts to hold the body still against gravity: `-m g` at the centre of
    /// mass, base axes. With the heavy lift's body at the hand this is eq. (35)'s `F_R`.
    pub fn holding_wrench(&self, model: &Model) -> ExternalWrench {
        ExternalWrench {
            at: self.frame,
            offset: self.com,
            axes: WrenchAxes::Base,
            force: -self.mass * model.gravity,
            moment: Vector3::zeros(),
        }
    }

    /// The body's weight `m g` at its centre of mass as a wrench the robot exerts: added to a
    /// carrying model's RNEA (`rnea_with_wrench`), it cancels the body's weight and leaves its
    /// inertia (for a controller whose `F_R` already carries the weight).
    pub fn weight(&self, model: &Model) -> ExternalWrench {
        ExternalWrench { force: self.mass * model.gravity, ..self.holding_wrench(model) }
    }
}
