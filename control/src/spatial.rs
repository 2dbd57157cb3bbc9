//! Fixed-size spatial algebra (Featherstone, *Rigid Body Dynamics Algorithms*, ch. 2).
//!
//! Everything here lives on the stack: 3-vectors and 3x3 blocks, no 6x6 matrices. Conventions:
//!
//! | type | meaning | fields |
//! |---|---|---|
//! | [`Transform`] | `parent_from_child`: a point `x_c` in child coordinates is `rotation * x_c + translation` in the parent | `rotation` (3x3), `translation` (m) |
//! | [`Motion`] | spatial velocity / acceleration at the frame origin, in frame coordinates | `angular` (rad/s), `linear` (m/s, velocity of the point at the origin) |
//! | [`Force`] | spatial force at the frame origin, in frame coordinates | `moment` (N m, about the origin), `force` (N) |
//! | [`SpatialInertia`] | rigid-body inertia about the frame origin | `mass` (kg), `first_moment` = m c (kg m), `rotational` = inertia about the origin (kg m^2) |
//!
//! We write these by hand rather than take a crate: no maintained Rust crate offers spatial algebra with
//! the motion/force duality and the fixed-size layout the recursive algorithms need (nalgebra gives the
//! 3-vectors and 3x3 blocks we build on).

use nalgebra::{Matrix3, Rotation3, Unit, Vector3};

/// Skew-symmetric cross-product matrix: `skew(a) * b == a.cross(&b)`.
#[inline]
pub fn skew(a: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -a.z, a.y, a.z, 0.0, -a.x, -a.y, a.x, 0.0)
}

/// Rigid transform `parent_from_child` (an element of SE(3)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transform {
    /// Rotation taking child coordinates to parent coordinates.
    pub rotation: Matrix3<f64>,
    /// Position of the child origin in parent coordinates (m).
    pub translation: Vector3<f64>,
}

impl Default for Transform {
    fn default() -> Self {
        Self::identity()
    }
}

impl Transform {
    /// The identity transform.
    pub fn identity() -> Self {
        Self { rotation: Matrix3::identity(), translation: Vector3::zeros() }
    }

    /// URDF `<origin xyz rpy>`: `R = Rz(yaw) Ry(pitch) Rx(roll)` (fixed-axis roll, pitch, yaw).
    pub fn from_xyz_rpy(xyz: [f64; 3], rpy: [f64; 3]) -> Self {
        let rotation = Rotation3::from_axis_angle(&Vector3::z_axis(), rpy[2])
            * Rotation3::from_axis_angle(&Vector3::y_axis(), rpy[1])
            * Rotation3::from_axis_angle(&Vector3::x_axis(), rpy[0]);
        Self { rotation: rotation.into_inner(), translation: Vector3::from(xyz) }
    }

    /// Rotation by `angle` (rad) about the unit `axis`, no translation (Rodrigues' formula,
    /// `R = c I + s [k]x + (1 - c) k k^T`, written out entry by entry).
    #[inline]
    pub fn rotation_about(axis: &Unit<Vector3<f64>>, angle: f64) -> Matrix3<f64> {
        let (s, c) = angle.sin_cos();
        let (x, y, z) = (axis.x, axis.y, axis.z);
        let t = 1.0 - c;
        Matrix3::new(
            c + t * x * x,
            t * x * y - s * z,
            t * x * z + s * y,
            t * x * y + s * z,
            c + t * y * y,
            t * y * z - s * x,
            t * x * z - s * y,
            t * y * z + s * x,
            c + t * z * z,
        )
    }

    /// Composition `self * other` (`a_from_b * b_from_c = a_from_c`).
    #[inline]
    pub fn compose(&self, other: &Transform) -> Transform {
        Transform { rotation: self.rotation * other.rotation, translation: self.rotation * other.translation + self.translation }
    }

    /// Inverse transform (`child_from_parent`).
    #[inline]
    pub fn inverse(&self) -> Transform {
        let rt = self.rotation.transpose();
        Transform { rotation: rt, translation: -(rt * self.translation) }
    }

    /// Maps a point from child to parent coordinates.
    #[inline]
    pub fn transform_point(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rotation * p + self.translation
    }

    /// A body inertia in child coordinates -> its spatial inertia about the parent origin, in
    /// parent coordinates: `c' = R c + p`, `I' = R I_c R^T + m (|c'|^2 E - c' c'^T)`.
    #[inline(always)]
    pub fn act_body_inertia(&self, body: &BodyInertia) -> SpatialInertia {
        let r = &self.rotation;
        let m = body.mass;
        let c = r * body.com + self.translation;
        let ri = r * body.inertia_com;
        let c2 = c.norm_squared();
        let mut out = Matrix3::zeros();
        for i in 0..3 {
            for j in i..3 {
                let mut v = ri.row(i).dot(&r.row(j)) - m * c[i] * c[j];
                if i == j {
                    v += m * c2;
                }
                out[(i, j)] = v;
                out[(j, i)] = v;
            }
        }
        SpatialInertia { mass: m, first_moment: c * m, rotational: out }
    }

    /// Motion in child coordinates -> the same motion in parent coordinates.
    #[inline]
    pub fn act_motion(&self, m: &Motion) -> Motion {
        let angular = self.rotation * m.angular;
        Motion { angular, linear: self.rotation * m.linear + self.translation.cross(&angular) }
    }

    /// Motion in parent coordinates -> the same motion in child coordinates.
    #[inline]
    pub fn inv_act_motion(&self, m: &Motion) -> Motion {
        let rt = self.rotation.transpose();
        Motion { angular: rt * m.angular, linear: rt * (m.linear - self.translation.cross(&m.angular)) }
    }

    /// Force in child coordinates -> the same force in parent coordinates.
    #[inline]
    pub fn act_force(&self, f: &Force) -> Force {
        let force = self.rotation * f.force;
        Force { moment: self.rotation * f.moment + self.translation.cross(&force), force }
    }

    /// Force in parent coordinates -> the same force in child coordinates.
    #[inline]
    pub fn inv_act_force(&self, f: &Force) -> Force {
        let rt = self.rotation.transpose();
        Force { moment: rt * (f.moment - self.translation.cross(&f.force)), force: rt * f.force }
    }

    /// Inertia in child coordinates -> the same inertia in parent coordinates.
    ///
    /// With `y = R h` and `p` the translation, the rotational inertia about the parent origin is
    /// `R I R^T - [y][p] - [p][y] - m [p]^2` (parallel-axis theorem without dividing by the mass,
    /// so massless bodies need no special case). Using `[a][b] = b a^T - (a.b) I`, that is
    /// `R I R^T + (2 y.p + m |p|^2) I - (p y^T + y p^T + m p p^T)`, which we evaluate on the six
    /// distinct entries of the symmetric result.
    #[inline(always)]
    pub fn act_inertia(&self, inertia: &SpatialInertia) -> SpatialInertia {
        let r = &self.rotation;
        let p = &self.translation;
        let m = inertia.mass;
        let y = r * inertia.first_moment;
        let ri = r * inertia.rotational;
        let diagonal = 2.0 * y.dot(p) + m * p.norm_squared();
        let mut out = Matrix3::zeros();
        for i in 0..3 {
            for j in i..3 {
                let rotated = ri.row(i).dot(&r.row(j));
                let shift = p[i] * y[j] + y[i] * p[j] + m * p[i] * p[j];
                let v = rotated - shift + if i == j { diagonal } else { 0.0 };
                out[(i, j)] = v;
                out[(j, i)] = v;
            }
        }
        SpatialInertia { mass: m, first_moment: y + p * m, rotational: out }
    }
}

/// Spatial motion vector (velocity or acceleration) at a frame origin, in that frame's coordinates.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Motion {
    /// Angular part (rad/s or rad/s^2).
    pub angular: Vector3<f64>,
    /// Linear part: velocity (or spatial acceleration) of the body point at the origin (m/s, m/s^2).
    pub linear: Vector3<f64>,
}

impl Motion {
    /// The zero motion.
    pub const ZERO: Motion = Motion { angular: Vector3::new(0.0, 0.0, 0.0), linear: Vector3::new(0.0, 0.0, 0.0) };

    /// Spatial cross product `self x m` (motion on motion).
    #[inline]
    pub fn cross_motion(&self, m: &Motion) -> Motion {
        Motion { angular: self.angular.cross(&m.angular), linear: self.angular.cross(&m.linear) + self.linear.cross(&m.angular) }
    }

    /// Spatial cross product `self x* f` (motion on force).
    #[inline]
    pub fn cross_force(&self, f: &Force) -> Force {
        Force { moment: self.angular.cross(&f.moment) + self.linear.cross(&f.force), force: self.angular.cross(&f.force) }
    }

    /// `self * s` for a scalar `s`.
    #[inline]
    pub fn scale(&self, s: f64) -> Motion {
        Motion { angular: self.angular * s, linear: self.linear * s }
    }

    /// Sum of two motions.
    #[inline]
    pub fn add(&self, m: &Motion) -> Motion {
        Motion { angular: self.angular + m.angular, linear: self.linear + m.linear }
    }
}

/// Spatial force (wrench) at a frame origin, in that frame's coordinates.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Force {
    /// Moment about the frame origin (N m).
    pub moment: Vector3<f64>,
    /// Force (N).
    pub force: Vector3<f64>,
}

impl Force {
    /// The zero force.
    pub const ZERO: Force = Force { moment: Vector3::new(0.0, 0.0, 0.0), force: Vector3::new(0.0, 0.0, 0.0) };

    /// Sum of two forces.
    #[inline]
    pub fn add(&self, f: &Force) -> Force {
        Force { moment: self.moment + f.moment, force: self.force + f.force }
    }

    /// Power pairing `m . f` with a motion.
    #[inline]
    pub fn dot(&self, m: &Motion) -> f64 {
        self.moment.dot(&m.angular) + self.force.dot(&m.linear)
    }
}

/// A rigid body's inertia as mass, centre of mass and rotational inertia about the centre of mass
/// (the form that is cheapest to move to another frame, see [`Transform::act_body_inertia`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BodyInertia {
    /// Mass (kg).
    pub mass: f64,
    /// Centre of mass (m).
    pub com: Vector3<f64>,
    /// Rotational inertia about the centre of mass (kg m^2), symmetric.
    pub inertia_com: Matrix3<f64>,
}

impl BodyInertia {
    /// The same inertia in centre-of-mass form; a massless body gives zeros.
    pub fn from_spatial(i: &SpatialInertia) -> Self {
        match i.center_of_mass() {
            Some(com) => {
                let sc = skew(&com);
                Self { mass: i.mass, com, inertia_com: i.rotational + sc * sc * i.mass }
            }
            None => Self::default(),
        }
    }
}

/// Rigid-body spatial inertia about a frame origin, in that frame's coordinates.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SpatialInertia {
    /// Mass (kg).
    pub mass: f64,
    /// First moment of mass `m c`, with `c` the centre of mass (kg m).
    pub first_moment: Vector3<f64>,
    /// Rotational inertia about the frame origin (kg m^2), symmetric.
    pub rotational: Matrix3<f64>,
}

impl SpatialInertia {
    /// A massless body.
    pub const ZERO: SpatialInertia = SpatialInertia {
        mass: 0.0,
        first_moment: Vector3::new(0.0, 0.0, 0.0),
        rotational: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    };

    /// From mass, centre of mass `com` and inertia `inertia_com` about the centre of mass, both in
    /// frame coordinates.
    pub fn from_com(mass: f64, com: Vector3<f64>, inertia_com: Matrix3<f64>) -> Self {
        let sc = skew(&com);
        SpatialInertia { mass, first_moment: com * mass, rotational: inertia_com - sc * sc * mass }
    }

    /// Momentum `I v` of the body moving with `v`.
    #[inline]
    pub fn mul_motion(&self, v: &Motion) -> Force {
        let h = &self.first_moment;
        Force { moment: self.rotational * v.angular + h.cross(&v.linear), force: v.linear * self.mass - h.cross(&v.angular) }
    }

    /// `self += other`, both about the same origin.
    #[inline]
    pub fn add_assign(&mut self, other: &SpatialInertia) {
        self.mass += other.mass;
        self.first_moment += other.first_moment;
        self.rotational += other.rotational;
    }

    /// Sum of two inertias expressed about the same origin.
    #[inline]
    pub fn add(&self, other: &SpatialInertia) -> SpatialInertia {
        SpatialInertia {
            mass: self.mass + other.mass,
            first_moment: self.first_moment + other.first_moment,
            rotational: self.rotational + other.rotational,
        }
    }

    /// Centre of mass (m), or `None` for a massless body.
    pub fn center_of_mass(&self) -> Option<Vector3<f64>> {
        (self.mass > 0.0).then(|| self.first_moment / self.mass)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    fn sample_transform() -> Transform {
        Transform::from_xyz_rpy([0.1, -0.2, 0.3], [0.4, -0.5, 0.6])
    }

    #[test]
    fn motion_round_trip_and_force_duality() {
        let x = sample_transform();
        let m = Motion { angular: Vector3::new(0.3, -1.0, 0.2), linear: Vector3::new(1.0, 2.0, -0.5) };
        let f = Force { moment: Vector3::new(-0.7, 0.1, 0.4), force: Vector3::new(3.0, -1.0, 2.0) };
        let back = x.inv_act_motion(&x.act_motion(&m));
        assert_relative_eq!(back.angular, m.angular, epsilon = 1e-14);
        assert_relative_eq!(back.linear, m.linear, epsilon = 1e-14);
        // Power is frame independent: (X m) . (X* f) = m . f.
        assert_relative_eq!(x.act_force(&f).dot(&x.act_motion(&m)), f.dot(&m), epsilon = 1e-13);
        let fb = x.inv_act_force(&x.act_force(&f));
        assert_relative_eq!(fb.moment, f.moment, epsilon = 1e-14);
    }

    #[test]
    fn inertia_transform_matches_momentum_transform() {
        // X*(I v) = (X I) (X v): the transformed inertia gives the transformed momentum.
        let x = sample_transform();
        let inertia = SpatialInertia::from_com(
            2.5,
            Vector3::new(0.05, -0.02, 0.1),
            Matrix3::new(0.02, 0.001, -0.002, 0.001, 0.03, 0.0005, -0.002, 0.0005, 0.01),
        );
        let v = Motion { angular: Vector3::new(0.3, -1.0, 0.2), linear: Vector3::new(1.0, 2.0, -0.5) };
        let lhs = x.act_force(&inertia.mul_motion(&v));
        let rhs = x.act_inertia(&inertia).mul_motion(&x.act_motion(&v));
        assert_relative_eq!(lhs.moment, rhs.moment, epsilon = 1e-13);
        assert_relative_eq!(lhs.force, rhs.force, epsilon = 1e-13);
    }

    #[test]
    fn body_inertia_transform_matches_the_spatial_one() {
        let x = sample_transform();
        let inertia = SpatialInertia::from_com(
            2.5,
            Vector3::new(0.05, -0.02, 0.1),
            Matrix3::new(0.02, 0.001, -0.002, 0.001, 0.03, 0.0005, -0.002, 0.0005, 0.01),
        );
        let a = x.act_inertia(&inertia);
        let b = x.act_body_inertia(&BodyInertia::from_spatial(&inertia));
        assert_relative_eq!(a.rotational, b.rotational, epsilon = 1e-14);
        assert_relative_eq!(a.first_moment, b.first_moment, epsilon = 1e-14);
        assert_eq!(BodyInertia::from_spatial(&SpatialInertia::ZERO), BodyInertia::default());
    }

    #[test]
    fn rodrigues_matches_nalgebra() {
        let axis = Unit::new_normalize(Vector3::new(0.2, -0.4, 0.9));
        let r = Transform::rotation_about(&axis, 0.77);
        let expected = Rotation3::from_axis_angle(&axis, 0.77).into_inner();
        assert_relative_eq!(r, expected, epsilon = 1e-15);
    }
}
