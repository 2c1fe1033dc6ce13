//! Sensitivity of each natural frequency to each stiffness parameter.
//!
//! K is linear in every stiffness parameter p (each spring's k is one parameter's value),
//! so for a mass-normalised mode d(lambda)/dp = phi^T (dK/dp) phi = (1/p) sum over the
//! parameter's springs of k_s (b_s . phi)^2 (Fox & Kapoor 1968; for repeated
//! frequencies this holds for parameters that keep the symmetry, as all per-planet
//! parameters here do). With lambda = (2 pi f)^2: df/dp = (d lambda/dp) / (8 pi^2 f), and
//! the normalised (p / f) df/dp = 1/2 x (the parameter's share of modal strain energy).

use serde::Serialize;

use super::Mode;
use crate::model::Model;

/// One parameter's effect on one frequency.
#[derive(Debug, Clone, Serialize)]
pub struct Sensitivity {
    pub parameter: String,
    /// The parameter's value (N/m or N m/rad).
    pub value: f64,
    /// df/dp in Hz per unit of the parameter.
    pub df_dp: f64,
    /// (p / f) df/dp: the fractional change of f per fractional change of p.
    pub normalized: f64,
}

/// The model's stiffness parameters in first-appearance order, with their values.
pub fn parameters(model: &Model) -> Vec<(String, f64)> {
    let mut out: Vec<(String, f64)> = Vec::new();
    for s in &model.springs {
        if !out.iter().any(|(p, _)| *p == s.parameter) {
            out.push((s.parameter.clone(), s.stiffness));
        }
    }
    out
}

/// Sensitivities of `mode` to every parameter, largest normalised first. Empty for
/// rigid modes (their frequency stays 0).
pub fn of_mode(model: &Model, mode: &Mode) -> Vec<Sensitivity> {
    if mode.eigenvalue == 0.0 {
        return Vec::new();
    }
    let mut out: Vec<Sensitivity> = parameters(model)
        .into_iter()
        .map(|(parameter, value)| {
            let share: f64 = model
                .springs
                .iter()
                .zip(&mode.strain)
                .filter(|(s, _)| s.parameter == parameter)
                .map(|(_, e)| e)
                .sum();
            let normalized = 0.5 * share;
            Sensitivity {
                df_dp: normalized * mode.frequency_hz / value,
                parameter,
                value,
                normalized,
            }
        })
        .collect();
    out.sort_by(|a, b| b.normalized.total_cmp(&a.normalized));
    out
}
