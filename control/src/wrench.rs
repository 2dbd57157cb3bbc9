//! The external load: `tau_R = J^T R_i nu_i` (Woolfrey et al., eqs. 11-12) and the torque cost
//! `h = 1/2 tau_R^T A tau_R` with its gradient (eqs. 28-30).

use crate::data::Data;
use crate::error::ModelError;
use crate::kinematics::{forward_kinematics, frame_jacobian, frame_rotation, supporting_joints};
use crate::model::{FrameId, JointKind, Model};
use nalgebra::{DMatrix, DVector, Vector3, Vector6};

/// The frame whose axes the wrench components are given in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum WrenchAxes {
    /// Base frame {0}: `R_i = I` (case study 1, eq. 35).
    Base,
    /// Axes of a frame of the model, which turn with `q` (case study 2, frame {6}, eq. 38).
    Frame(FrameId),
}

/// A wrench `nu_i = [force; moment]` that the robot exerts on its environment at a point fixed on a
/// frame (the paper's sign: the torques needed to oppose the load are `+J^T nu`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExternalWrench {
    /// Frame the point is fixed on.
    pub at: FrameId,
    /// The point in `at` coordinates (m); zero for the frame origin.
    pub offset: Vector3<f64>,
    /// Axes of `force` and `moment`.
    pub axes: WrenchAxes,
    /// Force (N).
    pub force: Vector3<f64>,
    /// Moment about the point (N m).
    pub moment: Vector3<f64>,
}

impl ExternalWrench {
    /// A pure force at the origin of `at`, expressed in `axes`.
    pub fn force_at(at: FrameId, axes: WrenchAxes, force: Vector3<f64>) -> Self {
        Self { at, offset: Vector3::zeros(), axes, force, moment: Vector3::zeros() }
    }

    /// `(R_i f, R_i m)`: the wrench in base axes (eq. 12). Needs [`forward_kinematics`].
    pub fn in_base(&self, model: &Model, data: &Data) -> (Vector3<f64>, Vector3<f64>) {
        match self.axes {
            WrenchAxes::Base => (self.force, self.moment),
            WrenchAxes::Frame(f) => {
                let r = frame_rotation(model, data, f);
                (r * self.force, r * self.moment)
            }
        }
    }

    /// Checks that the components are finite.
    pub fn validate(&self) -> Result<(), ModelError> {
        for (i, v) in self.force.iter().chain(self.moment.iter()).chain(self.offset.iter()).enumerate() {
            if !v.is_finite() {
                return Err(ModelError::NonFinite { what: "wrench", index: i, value: *v });
            }
        }
        Ok(())
    }
}

/// The positive-definite torque weighting `A` of eq. (28).
#[derive(Clone, Debug, PartialEq)]
pub enum TorqueWeight {
    /// `A = I` (Tables 2 and 4).
    Identity,
    /// `A = diag(a)`, every `a_i > 0`.
    Diagonal(DVector<f64>),
    /// A full symmetric positive-definite `A`.
    Full(DMatrix<f64>),
}

impl TorqueWeight {
    /// `A = diag(a)`, checked positive.
    pub fn diagonal(a: DVector<f64>) -> Result<Self, ModelError> {
        if let Some((index, &value)) = a.iter().enumerate().find(|(_, v)| !(v.is_finite() && **v > 0.0)) {
            if !value.is_finite() {
                return Err(ModelError::NonFinite { what: "A", index, value });
            }
            return Err(ModelError::NotPositiveDefinite { what: "A (diagonal)" });
        }
        Ok(Self::Diagonal(a))
    }

    /// A full `A`, checked symmetric positive definite.
    pub fn full(a: DMatrix<f64>) -> Result<Self, ModelError> {
        let symmetric = (&a - a.transpose()).amax() <= 1e-12 * a.amax().max(1.0);
        if !a.is_square() || !symmetric || a.clone().cholesky().is_none() {
            return Err(ModelError::NotPositiveDefinite { what: "A" });
        }
        Ok(Self::Full(a))
    }

    /// `out = A x` without allocating.
    pub fn apply(&self, x: &DVector<f64>, out: &mut DVector<f64>) {
        match self {
            TorqueWeight::Identity => out.copy_from(x),
            TorqueWeight::Diagonal(a) => x.zip_map_to(a, out),
            TorqueWeight::Full(a) => a.mul_to(x, out),
        }
    }

    /// Dimension check against the model.
    pub fn check(&self, model: &Model) -> Result<(), ModelError> {
        let len = match self {
            TorqueWeight::Identity => return Ok(()),
            TorqueWeight::Diagonal(a) => a.len(),
            TorqueWeight::Full(a) => a.nrows(),
        };
        if len != model.nv() {
            return Err(ModelError::WrongLength { what: "A", expected: model.nv(), actual: len });
        }
        Ok(())
    }
}

trait ZipMapTo {
    fn zip_map_to(&self, other: &DVector<f64>, out: &mut DVector<f64>);
}

impl ZipMapTo for DVector<f64> {
    fn zip_map_to(&self, other: &DVector<f64>, out: &mut DVector<f64>) {
        for ((o, x), a) in out.iter_mut().zip(self.iter()).zip(other.iter()) {
            *o = x * a;
        }
    }
}

fn check_frame(model: &Model, frame: FrameId) -> Result<(), ModelError> {
    if frame.0 >= model.frames.len() {
        return Err(ModelError::UnknownFrame { name: format!("#{}", frame.0), available: model.frame_names() });
    }
    Ok(())
}

/// `tau_R = J^T R_i nu_i` (eq. 11), with `J` the Jacobian of the point the wrench acts at.
///
/// Runs [`forward_kinematics`] and leaves `J` in `data.jacobian`; stored in `data.external_torque`.
///
/// ```
/// use brace_control::{Data, Model, ExternalWrench, WrenchAxes, external_torque};
/// use nalgebra::Vector3;
/// let model = Model::from_urdf_file(
///     concat!(env!("CARGO_MANIFEST_DIR"), "/../robots/sawyer.urdf"), "right_arm_base_link", "right_hand").unwrap();
/// let mut data = Data::new(&model);
/// // Case study 1 (eq. 35): hold 60 N up at the hand, in base axes.
/// let nu = ExternalWrench::force_at(model.tip, WrenchAxes::Base, Vector3::new(0.0, 0.0, 60.0));
/// let tau_r = external_torque(&model, &mut data, &[0.0; 7], &nu).unwrap();
/// // Joint 0 turns about the vertical: a vertical force puts no torque on it.
/// approx::assert_relative_eq!(tau_r[0], 0.0, epsilon = 1e-12);
/// ```
pub fn external_torque<'d>(model: &Model, data: &'d mut Data, q: &[f64], wrench: &ExternalWrench) -> Result<&'d DVector<f64>, ModelError> {
    check_frame(model, wrench.at)?;
    if let WrenchAxes::Frame(f) = wrench.axes {
        check_frame(model, f)?;
    }
    wrench.validate()?;
    forward_kinematics(model, data, q)?;
    let w = base_wrench(model, data, wrench);
    frame_jacobian(model, data, wrench.at, &wrench.offset);
    data.jacobian.tr_mul_to(&w, &mut data.external_torque);
    Ok(&data.external_torque)
}

fn base_wrench(model: &Model, data: &Data, wrench: &ExternalWrench) -> Vector6<f64> {
    let (f, m) = wrench.in_base(model, data);
    Vector6::new(f.x, f.y, f.z, m.x, m.y, m.z)
}

/// Torque cost `h(q) = 1/2 tau_R^T A tau_R` (eq. 28). Also fills `data.external_torque`.
pub fn torque_cost(model: &Model, data: &mut Data, q: &[f64], wrench: &ExternalWrench, weight: &TorqueWeight) -> Result<f64, ModelError> {
    weight.check(model)?;
    external_torque(model, data, q, wrench)?;
    weight.apply(&data.external_torque, &mut data.scratch);
    Ok(0.5 * data.external_torque.dot(&data.scratch))
}

/// Gradient of the torque cost, `grad h = (d tau_R / dq)^T A tau_R` (eqs. 29-30), in O(n) per entry.
///
/// With `u = A tau_R` and `w = R_i nu_i`, eq. (30) reads
/// `dh/dq_k = w^T (dJ/dq_k) u + (dw/dq_k)^T J u`. The analytic `dJ/dq_k` of
/// [`crate::frame_jacobian_derivatives`] contracted with `u` collapses to
/// `[z_k x S_k,lin + P_k x J_k,lin ; z_k x S_k,ang]` for a revolute joint `k`, with the suffix sum
/// `S_k = sum_{j>=k} J_j u_j` and the prefix sum `P_k = sum_{j<k, revolute} z_j u_j`; and
/// `dw/dq_k = [z_k x R f; z_k x R m]` when joint `k` turns the wrench axes (eq. 12), else 0.
///
/// Returns `h`; the gradient is stored in `data.torque_cost_gradient`, `tau_R` in
/// `data.external_torque`, `J` in `data.jacobian`.
pub fn torque_cost_gradient(
    model: &Model,
    data: &mut Data,
    q: &[f64],
    wrench: &ExternalWrench,
    weight: &TorqueWeight,
) -> Result<f64, ModelError> {
    let h = torque_cost(model, data, q, wrench, weight)?;
    let n = model.nv();
    let w = base_wrench(model, data, wrench);
    let (rf, rm) = (w.fixed_rows::<3>(0).into_owned(), w.fixed_rows::<3>(3).into_owned());
    let count = supporting_joints(model, wrench.at);
    let axes_count = match wrench.axes {
        WrenchAxes::Base => 0,
        WrenchAxes::Frame(f) => supporting_joints(model, f),
    };
    // J u, built as the suffix sums S_k from the tip down.
    let u = &data.scratch;
    let total: Vector6<f64> = (0..count).fold(Vector6::zeros(), |acc, j| acc + data.jacobian.fixed_view::<6, 1>(0, j) * u[j]);
    let mut suffix = total;
    let mut prefix = Vector3::zeros();
    for k in 0..n {
        let mut grad = 0.0;
        let z = data.world_axes[k];
        let jk = data.jacobian.fixed_view::<6, 1>(0, k).into_owned();
        if k < count {
            let s = suffix;
            let s_lin = s.fixed_rows::<3>(0).into_owned();
            let s_ang = s.fixed_rows::<3>(3).into_owned();
            let jk_lin = jk.fixed_rows::<3>(0).into_owned();
            let (d_lin, d_ang) = match model.joints[k].kind {
                JointKind::Revolute => (z.cross(&s_lin) + prefix.cross(&jk_lin), z.cross(&s_ang)),
                JointKind::Prismatic => (prefix.cross(&z), Vector3::zeros()),
            };
            grad += rf.dot(&d_lin) + rm.dot(&d_ang);
            suffix -= jk * u[k];
            if model.joints[k].kind == JointKind::Revolute {
                prefix += z * u[k];
            }
        }
        if k < axes_count && model.joints[k].kind == JointKind::Revolute {
            let ju_lin = total.fixed_rows::<3>(0).into_owned();
            let ju_ang = total.fixed_rows::<3>(3).into_owned();
            grad += z.cross(&rf).dot(&ju_lin) + z.cross(&rm).dot(&ju_ang);
        }
        data.torque_cost_gradient[k] = grad;
    }
    Ok(h)
}
