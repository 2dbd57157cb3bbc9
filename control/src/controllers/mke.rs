//! Minimum kinetic energy (eq. 14) and its null-space damped form (eq. 15).

use super::core::Core;
use super::{ControlError, ControlInput, ControlOutput, Controller, ControllerMemory, ControllerParams, Method, MEMORY_VERSION};
use crate::linalg::{FactoredPseudoInverse, Weighting};
use crate::model::Model;
use nalgebra::{DVector, Vector3, Vector6};

/// Shared body of [`Mke`] and [`MkeDamped`].
#[derive(Clone, Debug)]
struct MkeCore {
    core: Core,
    mass_pinv: FactoredPseudoInverse,
    null_term: DVector<f64>,
    projected: DVector<f64>,
}

impl MkeCore {
    fn new(model: &Model, params: ControllerParams) -> Self {
        let n = model.nv();
        Self {
            core: Core::new(model, params),
            mass_pinv: FactoredPseudoInverse::new(n),
            null_term: DVector::zeros(n),
            projected: DVector::zeros(n),
        }
    }

    /// `qdd = J_M^+ (xdd - Jdot qd) - N_M (M^-1 (c + tau_R) + beta qd)` (eqs. 14, 15).
    fn step(&mut self, model: &Model, input: &ControlInput<'_>, out: &mut ControlOutput, beta: f64) -> Result<(), ControlError> {
        self.core.prepare(model, input, out, false, true)?;
        let c = &mut self.core;
        // W = M (with the virtual-joint regularisation, Sec. 6.2).
        self.mass_pinv.compute(&c.jacobian, Weighting::Factored(&c.mass_factor), c.params.singularity_damping)?;
        // zdd = M^-1 (c + tau_R) + beta qd.
        self.null_term.copy_from(&c.coriolis);
        self.null_term += &c.tau_external;
        c.mass_factor.solve_mut(&mut self.null_term);
        self.null_term.axpy(beta, &c.joint_velocity, 1.0);
        let task: Vector6<f64> = c.task_acceleration - c.jdot_qd;
        self.mass_pinv.apply(1.0, &task, 0.0, &mut out.qdd);
        self.mass_pinv.project_null(&c.jacobian, &self.null_term, &mut self.projected);
        out.qdd -= &self.projected;
        c.finish(model, input.q, input.qd, out)
    }
}

fn check_memory(method: Method, memory: &ControllerMemory) -> Result<(), ControlError> {
    if memory.version != MEMORY_VERSION || memory.method != method {
        return Err(ControlError::BadMemory(format!(
            "memory of {} version {}, expected {} version {MEMORY_VERSION}",
            memory.method, memory.version, method
        )));
    }
    Ok(())
}

macro_rules! mke_controller {
    ($name:ident, $method:expr, $beta:expr, $doc:literal) => {
        #[doc = $doc]
        #[derive(Clone, Debug)]
        pub struct $name(MkeCore);

        impl $name {
            /// Builds the controller and its workspace for `model`, after checking `params`.
            pub fn new(model: &Model, params: ControllerParams) -> Result<Self, ControlError> {
                params.validate(model)?;
                Ok(Self(MkeCore::new(model, params)))
            }
        }

        impl Controller for $name {
            fn method(&self) -> Method {
                $method
            }
            fn compute(&mut self, model: &Model, input: &ControlInput<'_>, out: &mut ControlOutput) -> Result<(), ControlError> {
                let beta: fn(&ControllerParams) -> f64 = $beta;
                let b = beta(&self.0.core.params);
                self.0.step(model, input, out, b)
            }
            fn commit(&mut self) {}
            fn reset(&mut self) {}
            fn memory_into(&self, out: &mut ControllerMemory) {
                // Stateless: the empty memory, written in place.
                out.clear_to($method);
            }
            fn restore(&mut self, memory: &ControllerMemory) -> Result<(), ControlError> {
                check_memory($method, memory)
            }
            fn params(&self) -> &ControllerParams {
                &self.0.core.params
            }
            fn set_params(&mut self, model: &Model, params: ControllerParams) -> Result<(), ControlError> {
                self.0.core.set_params(model, params)
            }
            fn set_wrench(&mut self, force: Vector3<f64>, moment: Vector3<f64>) -> Result<(), ControlError> {
                self.0.core.set_wrench(force, moment)
            }
        }
    };
}

mke_controller!(
    Mke,
    Method::Mke,
    |_| 0.0,
    "Minimum kinetic energy, eq. (14): `qdd = J_M^+ (xdd - Jdot qd) - N_M M^-1 (c + tau_R)`. Stateless."
);
mke_controller!(
    MkeDamped,
    Method::MkeDamped,
    |p| p.beta,
    "MKE with null-space damping, eq. (15): adds `- N_M beta qd`. The paper's baseline. Stateless."
);
