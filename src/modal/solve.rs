//! The symmetric-definite eigenproblem K phi = lambda M phi, dense.
//!
//! Reduced to a standard one with the Cholesky factor of M (M = L L^T):
//! A = L^-1 K L^-T, A y = lambda y, phi = L^-T y. faer's self-adjoint eigensolver gives
//! sorted eigenvalues and orthonormal y, so the phi are mass-normalised
//! (Phi^T M Phi = I). This is LAPACK's dsygv reduction; faer has no generalized
//! symmetric driver, and its general QZ path is slow and fails at a few hundred DOF.

use faer::diag::Diag;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::evd::{ComputeEigenvectors, SelfAdjointEvdParams, self_adjoint_evd, self_adjoint_evd_scratch};
use faer::{Mat, MatRef, Par, Side};

/// Eigenvalues lambda = w^2 (rad^2/s^2, ascending) and mass-normalised modes (columns).
#[derive(Debug, Clone)]
pub struct Eigen {
    pub eigenvalues: Vec<f64>,
    pub modes: Mat<f64>,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SolveError {
    #[error("the mass matrix is not positive definite (Cholesky failed): a DOF has no mass")]
    MassNotPositive,
    #[error("the eigensolver did not converge")]
    NoConvergence,
    #[error("not enough memory for the dense eigensolver at {0} DOF")]
    OutOfMemory(usize),
    #[error("the matrices are not square and of equal size ({0} x {1} and {2} x {3})")]
    Shape(usize, usize, usize, usize),
}

/// Solves K phi = lambda M phi for symmetric K and symmetric positive definite M.
pub fn solve(k: MatRef<'_, f64>, m: MatRef<'_, f64>) -> Result<Eigen, SolveError> {
    let n = k.nrows();
    if k.ncols() != n || m.nrows() != n || m.ncols() != n {
        return Err(SolveError::Shape(k.nrows(), k.ncols(), m.nrows(), m.ncols()));
    }
    if n == 0 {
        return Ok(Eigen {
            eigenvalues: Vec::new(),
            modes: Mat::zeros(0, 0),
        });
    }
    let llt = m.llt(Side::Lower).map_err(|_| SolveError::MassNotPositive)?;
    let l = llt.L();
    // X = L^-1 K, then A = L^-1 X^T = L^-1 K L^-T (K symmetric).
    let mut x = k.to_owned();
    l.solve_lower_triangular_in_place(x.as_mut());
    let mut a = x.transpose().to_owned();
    l.solve_lower_triangular_in_place(a.as_mut());
    let a = Mat::from_fn(n, n, |i, j| 0.5 * (a[(i, j)] + a[(j, i)]));
    let (eigenvalues, mut modes) = symmetric_eigen(a.as_ref())?;
    l.transpose().solve_upper_triangular_in_place(modes.as_mut());
    Ok(Eigen { eigenvalues, modes })
}

/// Eigenvalues (ascending) and orthonormal eigenvectors of a symmetric matrix (lower
/// triangle read), by faer's tridiagonal QR algorithm. faer's default divide-and-conquer
/// stage is about 3x faster at 2000 DOF but leaves eigenvector residuals of ~1e-8 ||A||
/// at n = 300 and ~2e-5 ||A|| at n = 2000 on chain-like gear models (measured; LAPACK's
/// divide and conquer: ~1e-15); the QR algorithm reaches ~4e-14 at n = 2000.
pub fn symmetric_eigen(a: MatRef<'_, f64>) -> Result<(Vec<f64>, Mat<f64>), SolveError> {
    let n = a.nrows();
    let mut params: SelfAdjointEvdParams = faer::Auto::<f64>::auto();
    params.recursion_threshold = usize::MAX;
    let par = Par::Seq;
    let mut s = Diag::<f64>::zeros(n);
    let mut u = Mat::<f64>::zeros(n, n);
    let scratch = self_adjoint_evd_scratch::<f64>(n, ComputeEigenvectors::Yes, par, params.into());
    let mut memory = MemBuffer::try_new(scratch).map_err(|_| SolveError::OutOfMemory(n))?;
    self_adjoint_evd(
        a,
        s.as_mut(),
        Some(u.as_mut()),
        par,
        MemStack::new(&mut memory),
        params.into(),
    )
    .map_err(|_| SolveError::NoConvergence)?;
    let s = s.column_vector();
    Ok(((0..n).map(|i| s[i]).collect(), u))
}
