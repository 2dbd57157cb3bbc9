//! The immutable robot model: a serial chain of moving joints from a base frame to a tip frame.
//!
//! Built once from URDF ([`Model::from_urdf_file`]); no algorithm changes it. Every result and
//! temporary lives in [`crate::Data`].
//!
//! Body `i` is the rigid body moved by joint `i`; its frame is the joint frame after the joint's
//! motion (URDF: `parent_link * origin * Rot(axis, q)`). Links rigidly attached to a body (fixed
//! joints, and moving joints off the base-to-tip chain, which are locked at zero) are merged into
//! it: their inertia is added and their frames are kept as named [`Frame`]s.
//!
//! **Virtual joints** (Woolfrey et al., Sec. 6.2 and eq. 37): a joint whose name starts with
//! `virtual_` and whose child link has no `<inertial>`. Dynamics treat it as massless and
//! torque-free: it has no torque limit, and the rows and columns of `M`, `c`, `g` that belong to it
//! are zero, so `M` is singular in it.

use crate::spatial::{BodyInertia, SpatialInertia, Transform};
use nalgebra::{Unit, Vector3};

/// Joint-name prefix that marks a virtual (massless, torque-free) joint.
pub const VIRTUAL_PREFIX: &str = "virtual_";

/// How a joint moves.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    /// Rotation about the axis (rad). URDF `revolute` and `continuous`.
    Revolute,
    /// Translation along the axis (m). URDF `prismatic`.
    Prismatic,
}

/// Limits of one joint. Continuous joints have infinite position limits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimits {
    /// Lower position limit (rad or m).
    pub lower: f64,
    /// Upper position limit (rad or m).
    pub upper: f64,
    /// Velocity limit (rad/s or m/s).
    pub velocity: f64,
    /// Effort limit (N m or N). Zero for virtual joints (no torque limit applies).
    pub effort: f64,
}

impl JointLimits {
    /// `q` moved inside `[lower + margin, upper - margin]`; the middle of the range when the range
    /// is narrower than `2 margin` (never panics, unlike `f64::clamp`; NaN limits leave `q` as is).
    pub fn clamp_inside(&self, q: f64, margin: f64) -> f64 {
        let (lo, hi) = (self.lower + margin, self.upper - margin);
        if lo > hi {
            0.5 * (self.lower + self.upper)
        } else if q < lo {
            lo
        } else if q > hi {
            hi
        } else {
            q
        }
    }
}

/// One moving joint of the chain.
#[derive(Clone, Debug)]
pub struct Joint {
    /// URDF name.
    pub name: String,
    /// Revolute or prismatic.
    pub kind: JointKind,
    /// Index of the parent body, `None` for the base.
    pub parent: Option<usize>,
    /// `parent_body_from_joint` at q = 0 (the URDF origin composed with any fixed joints between).
    pub placement: Transform,
    /// Unit axis in the joint frame.
    pub axis: Unit<Vector3<f64>>,
    /// Position, velocity and effort limits.
    pub limits: JointLimits,
    /// Viscous damping (N m s/rad or N s/m) from `<dynamics damping>`, 0 when absent.
    pub damping: f64,
    /// Coulomb friction (N m or N) from `<dynamics friction>`, 0 when absent.
    pub friction: f64,
    /// Armature: the reflected rotor inertia of the joint's actuator (kg m^2 or kg), added to the
    /// joint's diagonal entry of `M(q)` (as Pinocchio's `model.armature`). URDF has no such field:
    /// 0 unless a scenario's `[actuators]` declares it.
    pub armature: f64,
    /// Virtual joint: massless and torque-free (see the module docs).
    pub is_virtual: bool,
    /// Name of the URDF link this joint moves.
    pub child_link: String,
}

/// A named frame rigidly attached to a body (or to the base).
#[derive(Clone, Debug)]
pub struct Frame {
    /// URDF link name.
    pub name: String,
    /// Body the frame is attached to, `None` for the base.
    pub body: Option<usize>,
    /// `body_from_frame`.
    pub placement: Transform,
}

/// Index of a frame in [`Model::frames`]. Obtained from [`Model::frame_id`] (or `model.base`,
/// `model.tip`), so it always names a frame of the model it came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct FrameId(pub(crate) usize);

impl FrameId {
    /// The position in [`Model::frames`].
    pub fn index(self) -> usize {
        self.0
    }
}

/// The robot model. Immutable once built.
#[derive(Clone, Debug)]
pub struct Model {
    /// URDF robot name.
    pub name: String,
    /// Moving joints, base to tip; joint `i` moves body `i`.
    pub joints: Vec<Joint>,
    /// Spatial inertia of each body about its own frame origin, links merged.
    pub inertias: Vec<SpatialInertia>,
    /// The same inertias in centre-of-mass form (what CRBA moves to the base frame).
    pub body_inertias: Vec<BodyInertia>,
    /// Every link below the base, as a frame. `frames[0]` is the base.
    pub frames: Vec<Frame>,
    /// The base frame.
    pub base: FrameId,
    /// The tip frame chosen at load time.
    pub tip: FrameId,
    /// Gravity acceleration in base coordinates (m/s^2); (0, 0, -9.81) by default.
    pub gravity: Vector3<f64>,
    /// Names of moving joints off the base-to-tip chain, locked at zero and merged.
    pub locked_joints: Vec<String>,
    /// Non-fatal findings from loading (locked joints, inertias that break the triangle inequality).
    pub warnings: Vec<String>,
}

/// Standard gravity pointing down the base z axis (m/s^2).
pub const STANDARD_GRAVITY: Vector3<f64> = Vector3::new(0.0, 0.0, -9.81);

impl Model {
    /// Number of moving joints `n` (the dimension of q, qd, qdd and tau).
    #[inline]
    pub fn nv(&self) -> usize {
        self.joints.len()
    }

    /// The frame called `name`.
    pub fn frame_id(&self, name: &str) -> Result<FrameId, crate::ModelError> {
        self.frames.iter().position(|f| f.name == name).map(FrameId).ok_or_else(|| crate::ModelError::UnknownFrame {
            name: crate::limits::excerpt(name, crate::limits::EXCERPT_CHARS),
            available: self.frame_names(),
        })
    }

    /// The frame at `index` in [`Model::frames`], if there is one.
    pub fn frame_at(&self, index: usize) -> Option<FrameId> {
        (index < self.frames.len()).then_some(FrameId(index))
    }

    /// Comma-separated frame names, for error messages (the first 40, then how many more).
    pub fn frame_names(&self) -> String {
        crate::limits::name_list(self.frames.iter().map(|f| f.name.as_str()), 40)
    }

    /// The frame with this id.
    #[inline]
    pub fn frame(&self, id: FrameId) -> &Frame {
        &self.frames[id.0]
    }

    /// Names of the joints, in order.
    pub fn joint_names(&self) -> Vec<&str> {
        self.joints.iter().map(|j| j.name.as_str()).collect()
    }

    /// Total mass of the moving bodies (kg).
    pub fn total_mass(&self) -> f64 {
        self.inertias.iter().map(|i| i.mass).sum()
    }

    /// Whether any joint is virtual (selects eq. 37 over eqs. 33-34 for the weighting matrix).
    pub fn has_virtual_joints(&self) -> bool {
        self.joints.iter().any(|j| j.is_virtual)
    }

    /// Indices of the physical (not virtual) joints, chain order.
    pub fn physical_joints(&self) -> Vec<usize> {
        (0..self.nv()).filter(|&i| !self.joints[i].is_virtual).collect()
    }

    /// The same model with another gravity vector (base coordinates, m/s^2).
    pub fn with_gravity(mut self, gravity: Vector3<f64>) -> Self {
        self.gravity = gravity;
        self
    }

    /// Checks that `values` has one finite entry per joint.
    pub fn check_vector(&self, what: &'static str, values: &[f64]) -> Result<(), crate::ModelError> {
        if values.len() != self.nv() {
            return Err(crate::ModelError::WrongLength { what, expected: self.nv(), actual: values.len() });
        }
        if let Some((index, &value)) = values.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(crate::ModelError::NonFinite { what, index, value });
        }
        Ok(())
    }

    /// `count` deterministic configurations spread over the joint ranges (clipped to +-3 rad), for
    /// benchmarks and examples: configuration `s` puts joint `i` at
    /// `lo + (hi - lo) (0.5 + 0.4 sin(7 s + 3 i))`.
    pub fn spread_configurations(&self, count: usize) -> Vec<Vec<f64>> {
        (0..count)
            .map(|s| {
                self.joints
                    .iter()
                    .enumerate()
                    .map(|(i, j)| {
                        let (lo, hi) = (j.limits.lower.max(-3.0), j.limits.upper.min(3.0));
                        lo + (hi - lo) * (0.5 + 0.4 * ((s * 7 + i * 3) as f64).sin())
                    })
                    .collect()
            })
            .collect()
    }

    /// An upper bound on how far from the base origin the tip can be (m): the sum of the chain's
    /// link lengths (joint placements and the tip's placement) plus the largest travel of each
    /// prismatic joint. A target farther than this is unreachable.
    pub fn reach_bound(&self) -> f64 {
        let links: f64 = self.joints.iter().map(|j| j.placement.translation.norm()).sum();
        let travel: f64 =
            self.joints.iter().filter(|j| j.kind == JointKind::Prismatic).map(|j| j.limits.lower.abs().max(j.limits.upper.abs())).sum();
        links + travel + self.frame(self.tip).placement.translation.norm()
    }

    /// Joints whose position in `q` lies outside their limits, as (index, amount past the limit).
    pub fn limit_excursions(&self, q: &[f64]) -> Vec<(usize, f64)> {
        self.joints
            .iter()
            .zip(q)
            .enumerate()
            .filter_map(|(i, (j, &qi))| {
                if qi < j.limits.lower {
                    Some((i, qi - j.limits.lower))
                } else if qi > j.limits.upper {
                    Some((i, qi - j.limits.upper))
                } else {
                    None
                }
            })
            .collect()
    }
}
