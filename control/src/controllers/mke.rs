//! Minimum kinetic energy (eq. 14) and its null-space damped form (eq. 15).

use super::core::Core;
use super::{ControlError, ControlInput, ControlOutput, Controller, ControllerMemory, ControllerParams, Method, MEMORY_VERSION};
use crate::linalg::{null_space_projector, weighted_pseudoinverse, PseudoInverse, Weighting};
use crate::model::Model;
use nalgebra::{DMatrix, DVector, Vector6};

/// Shared body of [`Mke`] and [`MkeDamped`].
#[derive(Clone, Debug)]
struct MkeCore {
    core: Core,
    mass_pinv: PseudoInverse,
    mass_projector: DMatrix<f64>,
    null_term: DVector<f64>,
    product: DVector<f64>,
}

impl MkeCore {
    fn new(model: &Model, params: ControllerParams) -> Self {
        let n = model.nv();
        Self {
            core: Core::new(model, params),
            mass_pinv: PseudoInverse::new(n),
            mass_projector: DMatrix::zeros(n, n),
            null_term: DVector::zeros(n),
            product: DVector::zeros(n),
        }
    }

    /// `qdd = J_M^+ (xdd - Jdot qd) - N_M (M^-1 (c + tau_R) + beta qd)` (eqs. 14, 15).
    fn step(&mut self, model: &Model, input: &ControlInput<'_>, out: &mut ControlOutput, beta: f64) -> Result<(), ControlError> {
        self.core.prepare(model, input, out, false)?;
        let c = &mut self.core;
        // W = M (with the virtual-joint regularisation, Sec. 6.2).
        weighted_pseudoinverse(&c.jacobian, Weighting::Factored(&c.mass_factor), c.params.singularity_damping, &mut self.mass_pinv)?;
        null_space_projector(&self.mass_pinv.matrix, &c.jacobian, &mut self.mass_projector);
        // zdd = M^-1 (c + tau_R) + beta qd.
        self.null_term.copy_from(&c.coriolis);
        self.null_term += &c.tau_external;
        c.mass_factor.solve_mut(&mut self.null_term);
        self.null_term.axpy(beta, &c.joint_velocity, 1.0);
        let task: Vector6<f64> = c.task_acceleration - c.jdot_qd;
        out.qdd.gemv(1.0, &self.mass_pinv.matrix, &task, 0.0);
        self.product.gemv(1.0, &self.mass_projector, &self.null_term, 0.0);
        out.qdd -= &self.product;
        c.finish(model, input.qd, out)
    }
}

fn stateless_memory(method: Method) -> ControllerMemory {
    ControllerMemory {
        version: MEMORY_VERSION,
        method,
        has_previous: false,
        previous_time: 0.0,
        previous_desired_velocity: Vec::new(),
        previous_limit_pattern: Vec::new(),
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
            /// Builds the controller and its workspace for `model`.
            pub fn new(model: &Model, params: ControllerParams) -> Self {
                Self(MkeCore::new(model, params))
            }
        }

        impl Controller for $name {
            fn method(&self) -> Method {
                $method
            }
            fn step(&mut self, model: &Model, input: &ControlInput<'_>, out: &mut ControlOutput) -> Result<(), ControlError> {
                let beta: fn(&ControllerParams) -> f64 = $beta;
                let b = beta(&self.0.core.params);
                self.0.step(model, input, out, b)
            }
            fn reset(&mut self) {}
            fn memory(&self) -> ControllerMemory {
                stateless_memory($method)
            }
            fn restore(&mut self, memory: &ControllerMemory) -> Result<(), ControlError> {
                check_memory($method, memory)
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
