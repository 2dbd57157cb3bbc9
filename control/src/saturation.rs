//! Torque bounds met through the redundancy: saturation in the null space of the task, at the
//! torque level (after Flacco, De Luca and Khatib's SNS for velocities, 2012).
//!
//! A method answers with accelerations `qdd*` and torques `tau* = M_e qdd* + n` (eq. 8, `M_e`
//! the mass matrix with the armature and, when damping is compensated, `D T/2` on its diagonal,
//! so that `tau` is affine in `qdd`). A change `dq` of the accelerations changes the torques by
//! `M_e dq` and the task acceleration by `J dq`. When some `tau*_i` is outside its bounds
//! `[lo_i, hi_i]` (effort limit, torque-rate limit), the joints are saturated one at a time, the
//! worst first, and the change is solved as a prioritised least-squares problem:
//!
//! ```text
//! 1. M_e,i dq = b_i - tau*_i   for each saturated joint i (b_i its violated bound): exact
//! 2. J_p dq = 0                the task's linear acceleration (m/s^2): kept where possible
//! 3. J_o dq = 0                the task's angular acceleration (rad/s^2): kept where possible
//! ```
//!
//! each level in the null space of the ones above it, and the smallest `|dq|` among the
//! solutions. With one saturated joint and a 7-joint arm on a 6-D task the null space of `J` is
//! one-dimensional and the task is kept exactly: the load moves onto the other joints. When the
//! saturated joints leave too few free ones, the orientation gives way first, then the
//! position; `J dq` is the part of the task acceleration given up (`shortfall`). Levels 2 and 3
//! are solved through their 3x3 Gram matrix `G` in the remaining null space: exactly by its
//! Cholesky factor when `1 / trace(G^-1)`, a lower bound of its smallest eigenvalue, shows every
//! direction's singular value above 1 % of the level's largest row norm; otherwise through its
//! eigen-decomposition, with a damping that only acts on directions below that 1 % (damped least
//! squares after Chiaverini), so a direction that is almost lost costs a bounded torque rather
//! than an unbounded one. The loop ends when no joint is outside its bounds; the first two passes
//! hold the worst joint each, later ones every joint still outside at once, so that a step with
//! many joints at their rate bounds costs a few passes, not one per joint. Each pass solves only
//! the rows it adds and the two task levels. The caller then clamps exactly.
//!
//! Allocation-free after [`NullSpaceSaturation::new`].

use nalgebra::{DMatrix, Matrix3, Matrix6xX, Vector3, Vector6};

/// A direction whose singular value is below this fraction of its level's largest row norm is
/// damped (see the module docs).
const DAMPING_START: f64 = 1e-2;

/// Passes that hold one joint each (the worst); later passes hold every joint still outside its
/// bounds.
const ONE_AT_A_TIME: usize = 2;

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// `y += alpha x`.
fn axpy(alpha: f64, x: &[f64], y: &mut [f64]) {
    y.iter_mut().zip(x).for_each(|(y, x)| *y += alpha * x);
}

fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

/// The inverse of a symmetric 3x3 matrix by its adjugate, when the matrix is positive definite
/// (every leading minor > 0); a few dozen flops, no iteration.
fn symmetric_positive_inverse(g: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let (a, b, c, d, e, f) = (g[(0, 0)], g[(0, 1)], g[(0, 2)], g[(1, 1)], g[(1, 2)], g[(2, 2)]);
    let (m00, m01, m02) = (d * f - e * e, c * e - b * f, b * e - c * d);
    let det = a * m00 + b * m01 + c * m02;
    if !(a > 0.0 && a * d - b * b > 0.0 && det > 0.0) {
        return None;
    }
    let (m11, m12, m22) = (a * f - c * c, b * c - a * e, a * d - b * b);
    Some(Matrix3::new(m00, m01, m02, m01, m11, m12, m02, m12, m22) / det)
}

/// Eigenvalues and eigenvectors (columns) of a symmetric 3x3 matrix by cyclic Jacobi rotations:
/// each rotation zeroes one off-diagonal entry, the off-diagonal norm falls quadratically, and a
/// few sweeps reach rounding; no allocation, a bounded loop (at most 12 sweeps).
fn symmetric_eigen3(g: &Matrix3<f64>) -> (Vector3<f64>, Matrix3<f64>) {
    let mut a = *g;
    let mut v = Matrix3::identity();
    let scale = a.norm();
    for _ in 0..12 {
        let off = a[(0, 1)].powi(2) + a[(0, 2)].powi(2) + a[(1, 2)].powi(2);
        if off <= (f64::EPSILON * scale).powi(2) {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            let apq = a[(p, q)];
            if apq == 0.0 {
                continue;
            }
            let theta = (a[(q, q)] - a[(p, p)]) / (2.0 * apq);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            // A <- J^T A J with J the rotation in the (p, q) plane; V <- V J.
            for k in 0..3 {
                let (akp, akq) = (a[(k, p)], a[(k, q)]);
                a[(k, p)] = c * akp - s * akq;
                a[(k, q)] = s * akp + c * akq;
            }
            for k in 0..3 {
                let (apk, aqk) = (a[(p, k)], a[(q, k)]);
                a[(p, k)] = c * apk - s * aqk;
                a[(q, k)] = s * apk + c * aqk;
            }
            for k in 0..3 {
                let (vkp, vkq) = (v[(k, p)], v[(k, q)]);
                v[(k, p)] = c * vkp - s * vkq;
                v[(k, q)] = s * vkp + c * vkq;
            }
        }
    }
    (Vector3::new(a[(0, 0)], a[(1, 1)], a[(2, 2)]), v)
}

/// What [`NullSpaceSaturation::apply`] did.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct SaturationReport {
    /// Joints put on a bound.
    pub saturated: usize,
    /// Task acceleration given up, `J dq`: linear (m/s^2) then angular (rad/s^2), task axes.
    pub shortfall: Vector6<f64>,
}

/// Workspace for one model size.
#[derive(Clone, Debug)]
pub struct NullSpaceSaturation {
    n: usize,
    /// Orthonormal basis of the constrained directions so far: `rank` columns of n, packed.
    basis: Vec<f64>,
    rank: usize,
    /// The change `dq`.
    delta: Vec<f64>,
    /// Scratch row.
    row: Vec<f64>,
    /// Rows of the current level (3 x n, packed), projected on the remaining null space.
    block: Vec<f64>,
    /// Saturated joints in the order they were saturated, with the bound each is held at.
    active: Vec<(usize, f64)>,
    /// Whether joint i is saturated.
    is_active: Vec<bool>,
    /// Torques after the change.
    tau: Vec<f64>,
    /// Cholesky factor of `M_e` (lower, packed row-major) for [`NullSpaceSaturation::clamp_shortfall`].
    factor: Vec<f64>,
    /// The held joints' rows already in the basis, the basis rank they make and the change
    /// they alone ask for: a pass adds only its new rows to these.
    exact_rows: usize,
    exact_rank: usize,
    exact_delta: Vec<f64>,
}

/// `len` zeros written one by one: unlike `vec![0.0; len]` (zeroed pages the allocator may map
/// lazily), the memory is touched here, so the first control step that needs the workspace does
/// not take the page faults (measured: the first saturated step of a run cost 3-4 us more).
fn touched(len: usize) -> Vec<f64> {
    let mut v = Vec::with_capacity(len);
    v.resize(len, 0.0);
    v
}

impl NullSpaceSaturation {
    /// A workspace for `n` joints.
    pub fn new(n: usize) -> Self {
        let mut is_active = Vec::with_capacity(n);
        is_active.resize(n, false);
        let mut active = Vec::with_capacity(n);
        active.resize(n, (0, 0.0));
        active.clear();
        Self {
            n,
            basis: touched(n * n),
            rank: 0,
            delta: touched(n),
            row: touched(n),
            block: touched(3 * n),
            active,
            is_active,
            tau: touched(n),
            factor: touched(n * n),
            exact_rows: 0,
            exact_rank: 0,
            exact_delta: touched(n),
        }
    }

    /// The task acceleration a torque change `change` (n, every joint; zero where nothing
    /// changed) gives up when nothing else moves: `J M_e^-1 change`, linear (m/s^2) then angular
    /// (rad/s^2). It measures what a plain clamp costs the task. `M_e` is symmetric positive
    /// definite (a mass matrix plus non-negative diagonal terms); were it not, the answer is
    /// NaN, never a silent zero.
    pub fn clamp_shortfall(&mut self, jacobian: &Matrix6xX<f64>, mass: &DMatrix<f64>, change: &[f64]) -> Vector6<f64> {
        let n = self.n;
        if change.iter().all(|&c| c == 0.0) {
            return Vector6::zeros();
        }
        // In-place Cholesky M_e = L L^T, then L y = change, L^T x = y (x into `delta`).
        let l = &mut self.factor;
        for i in 0..n {
            for j in 0..=i {
                let mut sum = mass[(i, j)];
                for k in 0..j {
                    sum -= l[i * n + k] * l[j * n + k];
                }
                l[i * n + j] = if i == j {
                    if sum > 0.0 {
                        sum.sqrt()
                    } else {
                        f64::NAN
                    }
                } else {
                    sum / l[j * n + j]
                };
            }
        }
        let x = &mut self.delta;
        for i in 0..n {
            let mut sum = change[i];
            for k in 0..i {
                sum -= l[i * n + k] * x[k];
            }
            x[i] = sum / l[i * n + i];
        }
        for i in (0..n).rev() {
            let mut sum = x[i];
            for k in i + 1..n {
                sum -= l[k * n + i] * x[k];
            }
            x[i] = sum / l[i * n + i];
        }
        let mut out = Vector6::zeros();
        for r in 0..6 {
            out[r] = (0..n).map(|c| jacobian[(r, c)] * x[c]).sum();
        }
        out
    }

    /// Moves `tau` and `qdd` (both n, every joint) so that no torque is outside `[lower, upper]`
    /// (use infinite bounds for joints without any, e.g. virtual ones), keeping the task
    /// acceleration `J qdd` where the bounds allow. `mass` is `M_e` (see the module docs),
    /// `jacobian` the task Jacobian. Does nothing when every torque is within its bounds.
    /// Panics only if the sizes differ from [`NullSpaceSaturation::new`]'s.
    pub fn apply(
        &mut self,
        jacobian: &Matrix6xX<f64>,
        mass: &DMatrix<f64>,
        lower: &[f64],
        upper: &[f64],
        tau: &mut [f64],
        qdd: &mut [f64],
    ) -> SaturationReport {
        let n = tau.len();
        self.active.clear();
        self.is_active.fill(false);
        self.delta.fill(0.0);
        let mut report = SaturationReport::default();
        self.tau.copy_from_slice(tau);
        self.exact_rows = 0;
        self.exact_rank = 0;
        self.exact_delta.fill(0.0);
        // One joint more per pass, the worst, for the first ONE_AT_A_TIME passes; after that every
        // joint still outside its bounds at once, which bounds the work (at most ONE_AT_A_TIME +
        // a few passes, not one per joint). A joint on its bound stays there.
        for pass in 0..=n {
            let Some((joint, bound)) = self.worst_violation(lower, upper) else { break };
            self.active.push((joint, bound));
            self.is_active[joint] = true;
            if pass >= ONE_AT_A_TIME {
                self.hold_every_violation(lower, upper);
            }
            self.solve(jacobian, mass, tau);
            // M_e is symmetric: its column i is row i.
            for i in 0..n {
                self.tau[i] = tau[i] + dot(mass.column(i).as_slice(), &self.delta);
            }
        }
        report.saturated = self.active.len();
        if report.saturated == 0 {
            return report;
        }
        tau.copy_from_slice(&self.tau);
        axpy(1.0, &self.delta, qdd);
        // Held joints land on their bound exactly, not within rounding of it.
        for &(i, bound) in &self.active {
            tau[i] = bound;
        }
        for r in 0..6 {
            report.shortfall[r] = (0..n).map(|c| jacobian[(r, c)] * self.delta[c]).sum();
        }
        report
    }

    /// Whether the last [`NullSpaceSaturation::apply`] held `joint` on a bound.
    pub fn held(&self, joint: usize) -> bool {
        self.is_active[joint]
    }

    /// The joint outside its bounds by the largest amount relative to its range (free joints
    /// only), and the bound it passes.
    fn worst_violation(&self, lower: &[f64], upper: &[f64]) -> Option<(usize, f64)> {
        let mut worst: Option<(usize, f64, f64)> = None;
        for i in 0..lower.len() {
            if self.is_active[i] {
                continue;
            }
            let t = self.tau[i];
            let (excess, bound) = if t > upper[i] {
                (t - upper[i], upper[i])
            } else if t < lower[i] {
                (lower[i] - t, lower[i])
            } else {
                continue;
            };
            let range = (upper[i] - lower[i]).max(f64::MIN_POSITIVE);
            let relative = if range.is_finite() { excess / range } else { excess };
            if worst.is_none_or(|(_, r, _)| relative > r) {
                worst = Some((i, relative, bound));
            }
        }
        worst.map(|(i, _, b)| (i, b))
    }

    /// Puts every free joint outside its bounds on the bound it passes.
    fn hold_every_violation(&mut self, lower: &[f64], upper: &[f64]) {
        for i in 0..lower.len() {
            if self.is_active[i] {
                continue;
            }
            let t = self.tau[i];
            let bound = if t > upper[i] {
                upper[i]
            } else if t < lower[i] {
                lower[i]
            } else {
                continue;
            };
            self.active.push((i, bound));
            self.is_active[i] = true;
        }
    }

    /// The prioritised least-squares change for the current saturated set, into `delta`. The
    /// held joints' rows come first and in the order they were held, so the rows of earlier
    /// passes keep their basis and change: only the new rows and the task levels are solved.
    fn solve(&mut self, jacobian: &Matrix6xX<f64>, mass: &DMatrix<f64>, tau: &[f64]) {
        let n = self.n;
        self.rank = self.exact_rank;
        self.delta.copy_from_slice(&self.exact_delta);
        for k in self.exact_rows..self.active.len() {
            let (joint, bound) = self.active[k];
            self.row.copy_from_slice(mass.column(joint).as_slice());
            self.add_exact_row(bound - tau[joint]);
        }
        self.exact_rows = self.active.len();
        self.exact_rank = self.rank;
        self.exact_delta.copy_from_slice(&self.delta);
        for level in 0..2 {
            for r in 0..3 {
                for c in 0..n {
                    self.block[r * n + c] = jacobian[(3 * level + r, c)];
                }
            }
            // The last level leaves nothing below it: its directions need not join the basis.
            self.add_level(level == 0);
        }
    }

    /// Removes from `v` its components along basis vectors `from..rank` (modified Gram-Schmidt).
    fn project_out(basis: &[f64], from: usize, rank: usize, v: &mut [f64]) {
        let n = v.len();
        for k in from..rank {
            let b = &basis[k * n..(k + 1) * n];
            let along = dot(b, v);
            axpy(-along, b, v);
        }
    }

    /// Appends the unit vector `row / norm` to the basis, if there is room.
    fn push_basis(&mut self, norm: f64) {
        let n = self.n;
        if self.rank < n {
            for c in 0..n {
                self.basis[self.rank * n + c] = self.row[c] / norm;
            }
            self.rank += 1;
        }
    }

    /// One exact constraint `row . dq = target` (a saturated joint's torque row).
    fn add_exact_row(&mut self, target: f64) {
        let scale = norm(&self.row);
        let residual = target - dot(&self.row, &self.delta);
        Self::project_out(&self.basis, 0, self.rank, &mut self.row);
        let length = norm(&self.row);
        if length <= 1e-12 * scale || self.rank == self.n {
            return;
        }
        axpy(residual / (length * length), &self.row, &mut self.delta);
        self.push_basis(length);
    }

    /// Three rows of the task (`block`, target 0) solved in the remaining null space; their
    /// directions join the basis when `extend`.
    fn add_level(&mut self, extend: bool) {
        let n = self.n;
        let mut residual = Vector3::zeros();
        let mut scale: f64 = 0.0;
        for r in 0..3 {
            let row = &mut self.block[r * n..(r + 1) * n];
            residual[r] = -dot(row, &self.delta);
            scale = scale.max(norm(row));
            Self::project_out(&self.basis, 0, self.rank, row);
        }
        if scale == 0.0 {
            return;
        }
        let b = |r: usize| &self.block[r * n..(r + 1) * n];
        let mut gram = Matrix3::zeros();
        for r in 0..3 {
            for c in r..3 {
                let g = dot(b(r), b(c));
                gram[(r, c)] = g;
                gram[(c, r)] = g;
            }
        }
        let start = DAMPING_START * scale;
        // Well conditioned (the usual case): lambda_min >= 1 / trace(G^-1) >= start^2, no
        // damping acts, and the exact solution dq += B'^T G^-1 residual needs no eigenvectors.
        if let Some(inverse) = symmetric_positive_inverse(&gram) {
            if inverse.trace() * start * start <= 1.0 {
                let weights = inverse * residual;
                for r in 0..3 {
                    let (block, delta) = (&self.block, &mut self.delta);
                    axpy(weights[r], &block[r * n..(r + 1) * n], delta);
                }
                if extend {
                    // The rows are orthogonal to the basis already; only to each other not.
                    let first = self.rank;
                    for r in 0..3 {
                        self.row.copy_from_slice(&self.block[r * n..(r + 1) * n]);
                        Self::project_out(&self.basis, first, self.rank, &mut self.row);
                        let length = norm(&self.row);
                        if length > 1e-9 {
                            self.push_basis(length);
                        }
                    }
                }
                return;
            }
        }
        let (eigenvalues, eigenvectors) = symmetric_eigen3(&gram);
        for k in 0..3 {
            let sigma = eigenvalues[k].max(0.0).sqrt();
            if sigma <= 1e-12 * scale || self.rank == n {
                continue;
            }
            let u = eigenvectors.column(k);
            // Direction u^T B in joint space, unit length.
            self.row.fill(0.0);
            for r in 0..3 {
                let (block, row) = (&self.block, &mut self.row);
                axpy(u[r] / sigma, &block[r * n..(r + 1) * n], row);
            }
            let damping2 = if sigma < start { start * start * (1.0 - (sigma / start).powi(2)) } else { 0.0 };
            let gain = sigma / (sigma * sigma + damping2);
            axpy(gain * u.dot(&residual), &self.row, &mut self.delta);
            // Later levels stay out of this one's directions, damped ones too (the eigenvectors
            // of G give orthogonal rows: no projection needed).
            if extend {
                let length = norm(&self.row);
                if length > 1e-9 {
                    self.push_basis(length);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobi_eigen_decomposes_symmetric_3x3_matrices() {
        // Well separated, repeated, rank-deficient and zero spectra: G = V diag(l) V^T to
        // rounding, V orthonormal, and the eigenvalues nalgebra's decomposition finds.
        let cases = [
            Matrix3::new(4.0, 1.0, -2.0, 1.0, 3.0, 0.5, -2.0, 0.5, 1.0),
            Matrix3::new(2.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 2.0),
            Matrix3::new(1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0),
            Matrix3::new(1e-8, 2e-9, 0.0, 2e-9, 1e4, 3.0, 0.0, 3.0, 1e-3),
            Matrix3::zeros(),
        ];
        for g in cases {
            let (l, v) = symmetric_eigen3(&g);
            let back = v * Matrix3::from_diagonal(&l) * v.transpose();
            let scale = g.norm().max(f64::MIN_POSITIVE);
            assert!((back - g).norm() <= 1e-14 * scale, "{g}: {back}");
            assert!((v.transpose() * v - Matrix3::identity()).norm() < 1e-14, "{v}");
            let mut ours: Vec<f64> = l.iter().copied().collect();
            let mut theirs: Vec<f64> = nalgebra::SymmetricEigen::new(g).eigenvalues.iter().copied().collect();
            ours.sort_by(f64::total_cmp);
            theirs.sort_by(f64::total_cmp);
            for (a, b) in ours.iter().zip(&theirs) {
                assert!((a - b).abs() <= 1e-13 * scale, "{ours:?} vs {theirs:?}");
            }
        }
    }
}
