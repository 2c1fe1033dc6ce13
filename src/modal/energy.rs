//! Modal energies: kinetic energy per DOF and strain energy per spring.
//!
//! For a mass-normalised mode phi with w^2 = lambda (the publication's eqs. 4.2, 4.3):
//! kinetic T_i = 1/2 w^2 phi_i (M phi)_i, strain U_s = 1/2 k_s (b_s . phi)^2, with
//! sum T_i = sum U_s = lambda / 2 (Rayleigh). Reported as shares of the total, so rigid
//! modes (w = 0) still show their motion.

use faer::MatRef;

use crate::model::Model;

/// Share of kinetic energy per DOF (M is diagonal).
pub fn kinetic_shares(model: &Model, phi: &[f64]) -> Vec<f64> {
    let raw: Vec<f64> = model.dofs.iter().zip(phi).map(|(d, &p)| d.mass * p * p).collect();
    normalise(raw)
}

/// Strain energy 2 U_s = k_s (b_s . phi)^2 per spring, unnormalised.
pub fn strain_energies(model: &Model, phi: &[f64]) -> Vec<f64> {
    model
        .springs
        .iter()
        .map(|s| {
            let d = s.deflection(|i| phi[i]);
            s.stiffness * d * d
        })
        .collect()
}

/// Share of strain energy per spring.
pub fn strain_shares(model: &Model, phi: &[f64]) -> Vec<f64> {
    normalise(strain_energies(model, phi))
}

fn normalise(mut values: Vec<f64>) -> Vec<f64> {
    let total: f64 = values.iter().sum();
    if total > 0.0 {
        values.iter_mut().for_each(|v| *v /= total);
    }
    values
}

/// Index of the largest value.
pub fn argmax(values: &[f64]) -> Option<usize> {
    values
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .map(|(i, _)| i)
}

/// Largest absolute entry.
pub fn max_abs(a: MatRef<'_, f64>) -> f64 {
    let mut best = 0.0f64;
    for j in 0..a.ncols() {
        for i in 0..a.nrows() {
            best = best.max(a[(i, j)].abs());
        }
    }
    best
}
