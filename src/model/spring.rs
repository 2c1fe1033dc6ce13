//! The one elastic element: a linear spring whose deflection is delta = b^T q.
//!
//! Bearings, shafts, couplings and gear meshes are all springs of this kind; each adds
//! k b b^T to the stiffness matrix. A mesh keeps its line-of-action vector b so that the
//! time-varying stiffness is Ke(t) = sum_m k_m(t) b_m b_m^T with b_m constant.

/// What a spring is, for grouping energies and sensitivities.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SpringGroup {
    Bearing,
    Shaft,
    Coupling,
    Mesh,
}

/// A spring: stiffness k along the deflection delta = sum_i b_i q_i.
#[derive(Debug, Clone)]
pub struct Spring {
    /// Stable name, e.g. `stage1.sun.bearing.u`, `stage1.mesh.sun_planet2`.
    pub name: String,
    pub group: SpringGroup,
    /// The scenario parameter that sets k (sensitivities are per parameter), e.g.
    /// `stage1.sun_planet_mesh_stiffness_n_per_m`.
    pub parameter: String,
    /// N/m for translational deflections and rho units; N m/rad for angles.
    pub stiffness: f64,
    /// Sparse deflection vector: (global DOF, coefficient).
    pub b: Vec<(usize, f64)>,
}

impl Spring {
    /// delta = b^T q.
    pub fn deflection(&self, q: impl Fn(usize) -> f64) -> f64 {
        self.b.iter().map(|&(i, c)| c * q(i)).sum()
    }

    /// Adds k b b^T into a dense matrix through `add(i, j, value)`.
    pub fn stamp(&self, mut add: impl FnMut(usize, usize, f64)) {
        for &(i, ci) in &self.b {
            for &(j, cj) in &self.b {
                add(i, j, self.stiffness * (ci * cj));
            }
        }
    }
}

/// Builds a deflection vector, merging repeated DOFs and dropping exact zeros.
#[derive(Debug, Default)]
pub struct Deflection(Vec<(usize, f64)>);

impl Deflection {
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds `scale` times the given coefficients.
    pub fn add(mut self, coefficients: &[(usize, f64)], scale: f64) -> Self {
        for &(i, c) in coefficients {
            match self.0.iter_mut().find(|(j, _)| *j == i) {
                Some(entry) => entry.1 += scale * c,
                None => self.0.push((i, scale * c)),
            }
        }
        self
    }

    pub fn finish(mut self) -> Vec<(usize, f64)> {
        let size: f64 = self.0.iter().map(|(_, c)| c.abs()).fold(0.0, f64::max);
        self.0.retain(|(_, c)| c.abs() > 1e-14 * size);
        self.0.sort_by_key(|(i, _)| *i);
        self.0
    }
}
