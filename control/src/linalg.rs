//! Linear algebra of redundancy resolution on nalgebra's decompositions (Woolfrey et al., eqs. 4-7).
//!
//! Everything works in preallocated buffers: after construction nothing allocates.
//!
//! | function | equation |
//! |---|---|
//! | [`weighted_pseudoinverse`] | `J_W^+ = W^-1 J^T (J W^-1 J^T + lambda I)^-1` (eqs. 5, 7) |
//! | [`null_space_projector`] | `N_W = I - J_W^+ J` (eq. 6) |
//! | [`CholeskyFactor::solve_mut`] | `M^-1 b` through `M = L L^T` |
//! | [`FactoredPseudoInverse`] | `J_W^+ u` and `N_W v` without forming either matrix (what the controllers use) |
//!
//! Matrix-matrix products are done column by column with `gemv`: nalgebra's `gemm` and `mul_to`
//! on these sizes go through `matrixmultiply`, which allocates packing buffers on every call
//! (matrix-vector products do not).
//!
//! The paper prints eq. (7) as `(J W^-1 J^T - lambda I)^-1`; damped least squares (its refs. [21],
//! [22]) adds the damping, `+ lambda I`, which is what we do: subtracting would push the smallest
//! eigenvalue towards zero instead of away from it.

use crate::error::ModelError;
use nalgebra::{Cholesky, DMatrix, Dyn, Matrix6, Matrix6xX, MatrixXx6, SymmetricEigen};

/// A reusable Cholesky factorisation `A = L L^T` of an n x n symmetric positive-definite matrix.
#[derive(Clone, Debug)]
pub struct CholeskyFactor {
    factor: Option<Cholesky<f64, Dyn>>,
    storage: DMatrix<f64>,
}

impl CholeskyFactor {
    /// Space for an n x n factor.
    pub fn new(n: usize) -> Self {
        Self { factor: None, storage: DMatrix::zeros(n, n) }
    }

    /// Factors `a` (only its lower triangle is read) in place of the previous factor.
    ///
    /// Fails with [`ModelError::NotPositiveDefinite`] naming `what` when a pivot is not positive;
    /// the factor is then unusable until the next successful call.
    pub fn factor(&mut self, a: &DMatrix<f64>, what: &'static str) -> Result<(), ModelError> {
        let shape = self.factor.as_ref().map_or(self.storage.shape(), |f| f.l_dirty().shape());
        if shape != a.shape() || a.nrows() != a.ncols() {
            return Err(ModelError::WrongLength { what, expected: shape.0, actual: a.nrows() });
        }
        let mut buffer = match self.factor.take() {
            Some(f) => f.unpack_dirty(),
            None => std::mem::replace(&mut self.storage, DMatrix::zeros(0, 0)),
        };
        buffer.copy_from(a);
        // new_unchecked keeps the storage whatever happens; we check the pivots ourselves.
        let factor = Cholesky::new_unchecked(buffer);
        let l = factor.l_dirty();
        let ok = (0..l.nrows()).all(|i| l[(i, i)].is_finite() && l[(i, i)] > 0.0);
        if ok {
            self.factor = Some(factor);
            Ok(())
        } else {
            self.storage = factor.unpack_dirty();
            Err(ModelError::NotPositiveDefinite { what })
        }
    }

    /// Whether the last [`CholeskyFactor::factor`] succeeded.
    pub fn is_factored(&self) -> bool {
        self.factor.is_some()
    }

    /// `b <- A^-1 b` for a vector or matrix `b` with n rows. Does nothing useful (returns false)
    /// when no valid factor is held.
    pub fn solve_mut<C: nalgebra::Dim, S>(&self, b: &mut nalgebra::Matrix<f64, Dyn, C, S>) -> bool
    where
        S: nalgebra::StorageMut<f64, Dyn, C>,
    {
        match &self.factor {
            Some(f) => {
                f.solve_mut(b);
                true
            }
            None => false,
        }
    }
}

/// The weighting matrix `W` of eq. (5).
#[derive(Clone, Copy, Debug)]
pub enum Weighting<'a> {
    /// `W = I`: the ordinary Moore-Penrose pseudoinverse (eq. 16).
    Identity,
    /// A factored positive-definite `W` (e.g. `M`, eq. 14, or eqs. 33-34, 37).
    Factored(&'a CholeskyFactor),
}

/// Singularity-dependent damping for eq. (7) after Chiaverini et al. (the paper's ref. [22]):
/// `lambda = lambda_max (1 - (sigma_min / epsilon)^2)` when the smallest singular value `sigma_min`
/// of `J W^-1/2` is below `epsilon`, else 0. `lambda` enters as `J W^-1 J^T + lambda I`, so it
/// plays the role of the squared damping factor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Damping {
    /// Singular-value threshold `epsilon` below which damping starts.
    pub threshold: f64,
    /// Damping at a singularity, `lambda_max`.
    pub max: f64,
}

impl Damping {
    /// No damping: the exact pseudoinverse of eq. (5).
    pub const NONE: Damping = Damping { threshold: 0.0, max: 0.0 };

    /// `lambda` for the smallest singular value `sigma_min`.
    #[inline]
    pub fn lambda(&self, sigma_min: f64) -> f64 {
        if sigma_min >= self.threshold || self.threshold <= 0.0 {
            0.0
        } else {
            let r = sigma_min / self.threshold;
            self.max * (1.0 - r * r)
        }
    }
}

/// Workspace and result of [`weighted_pseudoinverse`] for a 6 x n Jacobian.
#[derive(Clone, Debug)]
pub struct PseudoInverse {
    /// `J_W^+` (n x 6).
    pub matrix: MatrixXx6<f64>,
    /// `W^-1 J^T` (n x 6).
    pub weighted_transpose: MatrixXx6<f64>,
    /// `J W^-1 J^T` before damping (6 x 6).
    pub gram: Matrix6<f64>,
    /// Smallest singular value of `J W^-1/2` (the square root of the smallest eigenvalue of the gram).
    pub min_singular_value: f64,
    /// Damping `lambda` that was added (0 when none).
    pub damping: f64,
}

impl PseudoInverse {
    /// Buffers for n joints.
    pub fn new(n: usize) -> Self {
        Self {
            matrix: MatrixXx6::zeros(n),
            weighted_transpose: MatrixXx6::zeros(n),
            gram: Matrix6::zeros(),
            min_singular_value: 0.0,
            damping: 0.0,
        }
    }
}

/// Smallest eigenvalue of a symmetric 6 x 6 matrix, with a bounded iteration count: a matrix with
/// non-finite entries, or one the QR iteration cannot settle, is an error rather than a hang.
fn smallest_eigenvalue(m: &Matrix6<f64>) -> Result<f64, ModelError> {
    let bad = ModelError::NotPositiveDefinite { what: "J W^-1 J^T (not finite)" };
    if m.iter().any(|v| !v.is_finite()) {
        return Err(bad);
    }
    SymmetricEigen::try_new(*m, f64::EPSILON, 200).map(|e| e.eigenvalues.min()).ok_or(bad)
}

/// `X = W^-1 J^T` into `transpose` and the symmetrised gram `J X` (eq. 5's inner matrix).
fn weighted_gram(jacobian: &Matrix6xX<f64>, weighting: Weighting<'_>, transpose: &mut MatrixXx6<f64>) -> Result<Matrix6<f64>, ModelError> {
    jacobian.transpose_to(transpose);
    if let Weighting::Factored(w) = weighting {
        if !w.solve_mut(transpose) {
            return Err(ModelError::NotPositiveDefinite { what: "W" });
        }
    }
    let mut gram = Matrix6::zeros();
    for c in 0..6 {
        gram.column_mut(c).gemv(1.0, jacobian, &transpose.column(c), 0.0);
    }
    // Symmetrise against round-off before factoring or taking eigenvalues.
    Ok((gram + gram.transpose()) * 0.5)
}

/// Weighted (and damped) pseudoinverse `J_W^+ = W^-1 J^T (J W^-1 J^T + lambda I)^-1`
/// (eqs. 5 and 7), into `out.matrix`.
///
/// Fails when `J W^-1 J^T + lambda I` is singular (a rank-deficient `J` without damping) or when
/// `W` is not factored.
///
/// ```
/// use brace_control::linalg::{weighted_pseudoinverse, Damping, PseudoInverse, Weighting};
/// let j = nalgebra::Matrix6xX::from_fn(7, |r, c| ((r * 7 + c) as f64).sin() + if r == c { 2.0 } else { 0.0 });
/// let mut pinv = PseudoInverse::new(7);
/// weighted_pseudoinverse(&j, Weighting::Identity, Damping::NONE, &mut pinv).unwrap();
/// approx::assert_relative_eq!(&j * &pinv.matrix, nalgebra::Matrix6::identity(), epsilon = 1e-10);
/// ```
pub fn weighted_pseudoinverse(
    jacobian: &Matrix6xX<f64>,
    weighting: Weighting<'_>,
    damping: Damping,
    out: &mut PseudoInverse,
) -> Result<(), ModelError> {
    let gram = weighted_gram(jacobian, weighting, &mut out.weighted_transpose)?;
    out.gram = gram;
    let smallest = smallest_eigenvalue(&gram)?.max(0.0);
    out.min_singular_value = smallest.sqrt();
    out.damping = damping.lambda(out.min_singular_value);
    let damped = gram + Matrix6::identity() * out.damping;
    let factor = Cholesky::new(damped).ok_or(ModelError::NotPositiveDefinite { what: "J W^-1 J^T + lambda I" })?;
    let inverse = factor.inverse();
    for c in 0..6 {
        out.matrix.column_mut(c).gemv(1.0, &out.weighted_transpose, &inverse.column(c), 0.0);
    }
    Ok(())
}

/// Null-space projector `N_W = I - J_W^+ J` (eq. 6), into `out` (n x n).
pub fn null_space_projector(pinv: &MatrixXx6<f64>, jacobian: &Matrix6xX<f64>, out: &mut DMatrix<f64>) {
    out.fill_with_identity();
    for c in 0..out.ncols() {
        out.column_mut(c).gemv(-1.0, pinv, &jacobian.column(c), 1.0);
    }
}

/// The pseudoinverse of eqs. (5) and (7) kept in factored form, `J_W^+ = X G^-1` with
/// `X = W^-1 J^T` (n x 6) and `G = J X + lambda I = L L^T` (6 x 6), for the controllers, which only
/// ever need `J_W^+` and `N_W` applied to vectors: `J_W^+ u = X (G^-1 u)` and
/// `N_W v = v - J_W^+ (J v)` (eq. 6) cost O(6 n) each, with no n x n projector formed.
///
/// The damping decision needs the smallest singular value `sigma_min` of `J W^-1/2`. Since
/// `tr(G^-1) = sum 1/sigma_i^2 >= 1/sigma_min^2`, `sigma_low = tr(G^-1)^-1/2` is a lower bound
/// from the factor we have anyway; only when it falls below the damping threshold do we pay for
/// the eigenvalues of `G`. `min_singular_value` is therefore exact when damping may apply and a
/// lower bound (within a factor sqrt(6)) otherwise.
#[derive(Clone, Debug)]
pub struct FactoredPseudoInverse {
    /// `X = W^-1 J^T` (n x 6).
    pub weighted_transpose: MatrixXx6<f64>,
    gram_factor: Matrix6<f64>,
    /// `sigma_min` of `J W^-1/2`, or a lower bound of it (see the type docs).
    pub min_singular_value: f64,
    /// Damping `lambda` added to `G`.
    pub damping: f64,
}

impl FactoredPseudoInverse {
    /// Buffers for n joints.
    pub fn new(n: usize) -> Self {
        Self { weighted_transpose: MatrixXx6::zeros(n), gram_factor: Matrix6::identity(), min_singular_value: 0.0, damping: 0.0 }
    }

    /// Factors `J_W^+` for this step (eqs. 5, 7).
    pub fn compute(&mut self, jacobian: &Matrix6xX<f64>, weighting: Weighting<'_>, damping: Damping) -> Result<(), ModelError> {
        let gram = weighted_gram(jacobian, weighting, &mut self.weighted_transpose)?;
        // Undamped factor first: its inverse trace bounds sigma_min from below.
        let mut lambda = 0.0;
        let mut factor = Cholesky::new(gram);
        let low = factor.as_ref().map_or(0.0, |f| {
            let l_inv = f.l().solve_lower_triangular(&Matrix6::identity()).unwrap_or_else(Matrix6::zeros);
            let trace = l_inv.norm_squared();
            if trace > 0.0 {
                (1.0 / trace).sqrt()
            } else {
                0.0
            }
        });
        self.min_singular_value = low;
        if factor.is_none() || low < damping.threshold {
            let sigma_min = smallest_eigenvalue(&gram)?.max(0.0).sqrt();
            self.min_singular_value = sigma_min;
            lambda = damping.lambda(sigma_min);
            if lambda > 0.0 {
                factor = Cholesky::new(gram + Matrix6::identity() * lambda);
            }
        }
        let factor = factor.ok_or(ModelError::NotPositiveDefinite { what: "J W^-1 J^T + lambda I" })?;
        self.gram_factor = factor.unpack();
        self.damping = lambda;
        Ok(())
    }

    /// `G^-1 u`.
    pub fn gram_solve(&self, u: &nalgebra::Vector6<f64>) -> nalgebra::Vector6<f64> {
        let l = &self.gram_factor;
        let y = l.solve_lower_triangular(u).unwrap_or_else(nalgebra::Vector6::zeros);
        l.tr_solve_lower_triangular(&y).unwrap_or_else(nalgebra::Vector6::zeros)
    }

    /// `out = alpha J_W^+ u + beta out`.
    pub fn apply(&self, alpha: f64, u: &nalgebra::Vector6<f64>, beta: f64, out: &mut nalgebra::DVector<f64>) {
        let w = self.gram_solve(u);
        out.gemv(alpha, &self.weighted_transpose, &w, beta);
    }

    /// `out = N_W v = v - J_W^+ (J v)` (eq. 6).
    pub fn project_null(&self, jacobian: &Matrix6xX<f64>, v: &nalgebra::DVector<f64>, out: &mut nalgebra::DVector<f64>) {
        let mut jv = nalgebra::Vector6::zeros();
        jv.gemv(1.0, jacobian, v, 0.0);
        out.copy_from(v);
        self.apply(-1.0, &jv, 1.0, out);
    }
}
