//! Global matrices: every spring stamps k b b^T, every DOF its mass.
//!
//! The only place that knows both the model and the matrix type (faer, dense here; the
//! sparse triplets serve the large-model solvers).

use faer::Mat;

use super::{Model, SpringGroup};

/// Dense diagonal mass matrix.
pub fn mass(model: &Model) -> Mat<f64> {
    let m = model.mass_diagonal();
    Mat::from_fn(m.len(), m.len(), |i, j| if i == j { m[i] } else { 0.0 })
}

/// Dense stiffness of the springs `include` selects, k as stored (mean mesh stiffness).
pub fn stiffness_where(model: &Model, include: impl Fn(SpringGroup) -> bool) -> Mat<f64> {
    let n = model.n_dofs();
    let mut k = Mat::<f64>::zeros(n, n);
    for spring in model.springs.iter().filter(|s| include(s.group)) {
        spring.stamp(|i, j, v| k[(i, j)] += v);
    }
    k
}

/// Kp + mean Ke: the stiffness of the modal problem.
pub fn stiffness(model: &Model) -> Mat<f64> {
    stiffness_where(model, |_| true)
}

/// Kp: bearings, shafts and couplings.
pub fn support_stiffness(model: &Model) -> Mat<f64> {
    stiffness_where(model, |g| g != SpringGroup::Mesh)
}

/// Mean Ke = sum over meshes of k_m b_m b_m^T.
pub fn mesh_stiffness(model: &Model) -> Mat<f64> {
    stiffness_where(model, |g| g == SpringGroup::Mesh)
}

/// Stiffness as (row, column, value) triplets of the full symmetric matrix, duplicates
/// to be summed.
pub fn stiffness_triplets(model: &Model) -> Vec<(usize, usize, f64)> {
    let mut out = Vec::new();
    for spring in &model.springs {
        spring.stamp(|i, j, v| out.push((i, j, v)));
    }
    out
}
