//! Modal analysis of the mean-stiffness model: (K - w^2 M) phi = 0.
//!
//! [`analyze`] splits the coordinates into the invariant subspaces of the planetary
//! stages ([`symmetry`]), checks that K and M are block-diagonal in them, solves each
//! block ([`solve`]), and classifies and explains every mode ([`classify`],
//! [`energy`]). [`sensitivity`] turns modal strain energies into frequency derivatives.
//! Nothing here knows about gears beyond the model's stage layout.

pub mod classify;
pub mod energy;
pub mod partial;
pub mod sensitivity;
pub mod solve;
pub mod symmetry;

use faer::{Mat, MatRef};

pub use classify::ModeClass;
pub use symmetry::Family;

use crate::model::{Model, assemble};

/// Tolerances of the analysis, with their meaning.
#[derive(Debug, Clone)]
pub struct Options {
    /// Two modes of the same family are one multiple frequency when their frequencies
    /// differ by at most this fraction. Symmetry-degenerate pairs agree to ~1e-12.
    pub multiplicity_tolerance: f64,
    /// A mode of the rotational-axial family belongs to one stage (bevel, or R-A of a
    /// planetary stage) when that stage holds at least this share of its kinetic
    /// energy; otherwise it is `coupled`.
    pub stage_share: f64,
    /// Eigenvalues below this fraction of the largest are rigid-body modes (0 Hz).
    pub rigid_tolerance: f64,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            multiplicity_tolerance: 1e-6,
            stage_share: 0.9,
            rigid_tolerance: 1e-10,
        }
    }
}

/// One natural mode.
#[derive(Debug, Clone)]
pub struct Mode {
    /// 1-based, in ascending frequency.
    pub index: usize,
    pub frequency_hz: f64,
    /// w^2 (rad^2/s^2), 0 for rigid-body modes.
    pub eigenvalue: f64,
    pub multiplicity: usize,
    pub class: ModeClass,
    /// The stage the mode belongs to, if one.
    pub stage: Option<usize>,
    pub family: Family,
    /// Share of the modal kinetic energy per DOF (sums to 1).
    pub kinetic: Vec<f64>,
    /// Share of the modal strain energy per spring (sums to 1; all 0 for rigid modes).
    pub strain: Vec<f64>,
}

impl Mode {
    /// The DOF with the largest share of kinetic energy.
    pub fn dominant_dof(&self) -> usize {
        energy::argmax(&self.kinetic).unwrap_or(0)
    }
    /// The spring with the largest share of strain energy (none for rigid modes).
    pub fn dominant_spring(&self) -> Option<usize> {
        if self.strain.iter().all(|&s| s == 0.0) {
            None
        } else {
            energy::argmax(&self.strain)
        }
    }
}

/// Every mode of the model, with the mode shapes.
#[derive(Debug, Clone)]
pub struct ModalResult {
    pub modes: Vec<Mode>,
    /// Mass-normalised mode shapes, column i for `modes[i]`.
    pub shapes: Mat<f64>,
    /// Stages whose symmetry split the problem.
    pub split_stages: Vec<usize>,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ModalError {
    #[error(transparent)]
    Solve(#[from] solve::SolveError),
    /// A 0 Hz mode that moves more than a free rotation of the drive line could.
    #[error(
        "the model is singular: a 0 Hz mode moves DOF {dof} ({share_percent:.1} % of its motion), which no spring holds"
    )]
    Unsupported { dof: usize, share_percent: f64 },
}

/// Solves and classifies all modes of `model`.
pub fn analyze(model: &Model, options: &Options) -> Result<ModalResult, ModalError> {
    let m = assemble::mass(model);
    let k = assemble::stiffness(model);
    let (subspaces, split_stages) = invariant_split(model, k.as_ref(), m.as_ref());
    let n = model.n_dofs();
    let mut found: Vec<(f64, Family, Vec<f64>)> = Vec::with_capacity(n);
    for sub in &subspaces {
        let v = sub.basis.as_ref();
        let k_r = v.transpose() * &k * v;
        let m_r = v.transpose() * &m * v;
        let eig = solve::solve(k_r.as_ref(), m_r.as_ref())?;
        let phi = v * &eig.modes;
        for (c, &lambda) in eig.eigenvalues.iter().enumerate() {
            found.push((lambda, sub.family, (0..n).map(|i| phi[(i, c)]).collect()));
        }
    }
    found.sort_by(|a, b| a.0.total_cmp(&b.0));
    let lambda_max = found.iter().map(|f| f.0).fold(0.0, f64::max);
    let mut modes = Vec::with_capacity(n);
    let shapes = Mat::from_fn(n, found.len(), |i, j| found[j].2[i]);
    for (j, (lambda, family, phi)) in found.iter().enumerate() {
        let rigid = *lambda <= options.rigid_tolerance * lambda_max;
        let eigenvalue = if rigid { 0.0 } else { *lambda };
        let kinetic = energy::kinetic_shares(model, phi);
        if rigid {
            check_drive_motion(model, &kinetic)?;
        }
        let strain = if rigid {
            vec![0.0; model.springs.len()]
        } else {
            energy::strain_shares(model, phi)
        };
        let (class, stage) = classify::classify(model, *family, rigid, &kinetic, &split_stages, options);
        modes.push(Mode {
            index: j + 1,
            frequency_hz: eigenvalue.sqrt() / (2.0 * std::f64::consts::PI),
            eigenvalue,
            multiplicity: 1,
            class,
            stage,
            family: *family,
            kinetic,
            strain,
        });
    }
    classify::assign_multiplicities(&mut modes, options.multiplicity_tolerance);
    Ok(ModalResult {
        modes,
        shapes,
        split_stages,
    })
}

/// The symmetry split, with every stage whose blocks are not decoupled in K and M
/// (relative size above 1e-10) folded back into the rest.
fn invariant_split(model: &Model, k: MatRef<'_, f64>, m: MatRef<'_, f64>) -> (Vec<symmetry::Subspace>, Vec<usize>) {
    let mut exclude = Vec::new();
    loop {
        let (subspaces, split) = symmetry::split(model, &exclude);
        match first_coupled_stage(&subspaces, k, m) {
            Some(stage) => exclude.push(stage),
            None => return (subspaces, split),
        }
    }
}

fn first_coupled_stage(subspaces: &[symmetry::Subspace], k: MatRef<'_, f64>, m: MatRef<'_, f64>) -> Option<usize> {
    let scale = |a: MatRef<'_, f64>| energy::max_abs(a).max(f64::MIN_POSITIVE);
    let (k_scale, m_scale) = (scale(k), scale(m));
    for (a, sa) in subspaces.iter().enumerate() {
        let kv = k * sa.basis.as_ref();
        let mv = m * sa.basis.as_ref();
        for sb in subspaces.iter().skip(a + 1) {
            let kc = sb.basis.transpose() * &kv;
            let mc = sb.basis.transpose() * &mv;
            if energy::max_abs(kc.as_ref()) > 1e-10 * k_scale || energy::max_abs(mc.as_ref()) > 1e-10 * m_scale {
                return [sa.family, sb.family].iter().find_map(|f| match f {
                    Family::TranslationalTilting { stage } | Family::Planet { stage } => Some(*stage),
                    Family::Rest => None,
                });
            }
        }
    }
    None
}

/// A rigid-body mode may only move what a free rotation of the drive line moves.
fn check_drive_motion(model: &Model, kinetic: &[f64]) -> Result<(), ModalError> {
    let (dof, share) = kinetic
        .iter()
        .enumerate()
        .filter(|(i, _)| !model.dofs[*i].drive_motion)
        .fold((0, 0.0), |best, (i, &s)| if s > best.1 { (i, s) } else { best });
    if share > 1e-6 {
        return Err(ModalError::Unsupported {
            dof,
            share_percent: 100.0 * share,
        });
    }
    Ok(())
}
