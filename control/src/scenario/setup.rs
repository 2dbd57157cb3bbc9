//! What a controller runtime is built from: the part of a scenario that is the controller's.

use super::Scenario;
use crate::controllers::ControllerParams;
use crate::model::Model;
use crate::observer::ObserverOptions;
use crate::payload::PayloadBody;
use crate::plant::Integrator;
use crate::runtime::SafetyOptions;
use crate::trajectory::Trajectory;

/// Everything a controller runtime ([`crate::runtime::Runtime::new`]) reads of a scenario: the
/// robot, the controller parameters (the wrench `F_R` and the task frame among them), the task
/// and the start configuration. Nothing of the plant it runs against: no plant model or wrench,
/// duration or recording rate. The FMU and the service build their controller from it alone.
#[derive(Clone, Debug)]
pub struct ControllerSetup {
    /// The scenario's name (snapshots are checked against it).
    pub name: String,
    /// One line on what it is.
    pub description: String,
    /// The robot: the chain from the base to the task frame, virtual joints included.
    pub model: Model,
    /// The body the robot carries, if any: the controller's model carries it when
    /// `params.payload_model` is [`crate::payload::PayloadModel::Inertia`].
    pub payload: Option<PayloadBody>,
    /// Controller parameters shared by every method; `params.wrench` is `F_R`.
    pub params: ControllerParams,
    /// The safety layer the runtime starts with: merged with the caller's
    /// [`crate::runtime::RuntimeOptions::safety`], the stricter of the two
    /// ([`crate::runtime::SafetyOptions::stricter`]).
    pub safety: SafetyOptions,
    /// The disturbance observer the runtime starts with (the `observer_*` parameters change it).
    pub observer: ObserverOptions,
    /// Task trajectory.
    pub trajectory: Trajectory,
    /// Start configuration, every joint (virtual ones included).
    pub q0: Vec<f64>,
    /// Controller rate (Hz); `params.control_period` is its inverse.
    pub control_rate: f64,
    /// Integrator of the virtual joints (the controller's own state, Sec. 6.2).
    pub virtual_integrator: Integrator,
    /// Rate the virtual joints are integrated at (Hz), a multiple of `control_rate`.
    pub virtual_rate: f64,
}

impl Scenario {
    /// The controller's part of the scenario. The virtual joints are integrated as the plant
    /// integrates the physical ones (`timing.integrator` at `timing.plant_rate`), so a simulated
    /// run moves them exactly as the plant would.
    pub fn controller_setup(&self) -> ControllerSetup {
        ControllerSetup {
            name: self.name.clone(),
            description: self.description.clone(),
            model: self.model.clone(),
            payload: self.payload,
            params: self.params.clone(),
            safety: self.safety,
            observer: self.observer,
            trajectory: self.trajectory.clone(),
            q0: self.q0.clone(),
            control_rate: self.control_rate,
            virtual_integrator: self.integrator,
            virtual_rate: self.plant_rate,
        }
    }
}
