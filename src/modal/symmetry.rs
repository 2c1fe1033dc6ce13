//! Invariant subspaces of planetary stages, so that modes are classified by structure,
//! not by thresholds that accidental near-degeneracies defeat.
//!
//! For N >= 3 identical, equally spaced planets with coordinates in their own
//! radial / tangential frames, a real discrete Fourier transform over the planets splits
//! each stage's coordinates into (Lin & Parker 1999; Eritenel & Parker 2009):
//! - harmonic 0 of the planets with the central bodies' rotation and axial motion: the
//!   rotational-axial family, which the couplings join to the rest of the drive line;
//! - harmonic 1 with the central bodies' translations and tilts: translational-tilting;
//! - harmonics 2..N-2: planet modes, central bodies still.
//!
//! The transform is orthogonal, so each subspace gets an orthonormal basis. Whether K
//! and M really are block-diagonal in it is checked, not assumed (see `super::analyze`).

use faer::{Mat, MatRef};

use crate::model::dof::{RX, RY, RZ, U, V, W};
use crate::model::{Model, StageKind};

/// What a subspace holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Family {
    /// Everything not in a stage's translational-tilting or planet subspace.
    Rest,
    TranslationalTilting {
        stage: usize,
    },
    Planet {
        stage: usize,
    },
}

/// An invariant subspace candidate: its family and an orthonormal basis (n x d).
#[derive(Debug, Clone)]
pub struct Subspace {
    pub family: Family,
    pub basis: SparseBasis,
}

/// Orthonormal basis vectors with few non-zeros each (one DOF, or one coordinate of
/// every planet), so that products with it cost O(n nnz), not O(n^2 d).
#[derive(Debug, Clone)]
pub struct SparseBasis {
    pub n: usize,
    pub columns: Vec<Vec<(usize, f64)>>,
}

impl SparseBasis {
    pub fn dim(&self) -> usize {
        self.columns.len()
    }

    /// A V (n x d) for a dense n x n A.
    pub fn left_product(&self, a: MatRef<'_, f64>) -> Mat<f64> {
        let mut out = Mat::zeros(a.nrows(), self.dim());
        for (c, column) in self.columns.iter().enumerate() {
            for &(i, v) in column {
                for r in 0..a.nrows() {
                    out[(r, c)] += v * a[(r, i)];
                }
            }
        }
        out
    }

    /// V^T W (d x m) for a dense n x m W.
    pub fn transpose_product(&self, w: MatRef<'_, f64>) -> Mat<f64> {
        Mat::from_fn(self.dim(), w.ncols(), |r, c| {
            self.columns[r].iter().map(|&(i, v)| v * w[(i, c)]).sum()
        })
    }

    /// V y for a dense d x m y (n x m).
    pub fn expand(&self, y: MatRef<'_, f64>) -> Mat<f64> {
        let mut out = Mat::zeros(self.n, y.ncols());
        for c in 0..y.ncols() {
            for (r, column) in self.columns.iter().enumerate() {
                let coefficient = y[(r, c)];
                for &(i, v) in column {
                    out[(i, c)] += v * coefficient;
                }
            }
        }
        out
    }
}

/// The candidate split of the model's coordinates; the subspaces' bases together form
/// an orthogonal matrix. `stages` lists the stages that were split.
pub fn split(model: &Model, exclude: &[usize]) -> (Vec<Subspace>, Vec<usize>) {
    let n = model.n_dofs();
    let mut rest: Vec<Vec<(usize, f64)>> = Vec::new();
    let mut subspaces = Vec::new();
    let mut split_stages = Vec::new();
    let mut in_split = vec![false; n];
    for (s, stage) in model.stages.iter().enumerate() {
        let StageKind::Planetary(p) = &stage.kind else {
            continue;
        };
        let count = p.planets.len();
        if count < 3 || !p.equally_spaced || exclude.contains(&s) {
            continue;
        }
        split_stages.push(s);
        let mut tt: Vec<Vec<(usize, f64)>> = Vec::new();
        let mut planet: Vec<Vec<(usize, f64)>> = Vec::new();
        for &body in &[p.carrier, p.ring, p.sun] {
            for local in 0..6 {
                if let Some(i) = model.bodies[body].dofs[local] {
                    in_split[i] = true;
                    let unit = vec![(i, 1.0)];
                    match local {
                        U | V | RX | RY => tt.push(unit),
                        W | RZ => rest.push(unit),
                        _ => unreachable!("local coordinates are 0..6"),
                    }
                }
            }
        }
        for local in 0..6 {
            let dofs: Vec<usize> = p.planets.iter().filter_map(|&b| model.bodies[b].dofs[local]).collect();
            if dofs.len() != count {
                continue;
            }
            dofs.iter().for_each(|&i| in_split[i] = true);
            for (harmonic, vector) in planet_harmonics(&dofs) {
                match harmonic {
                    0 => rest.push(vector),
                    1 => tt.push(vector),
                    _ if harmonic == count - 1 => tt.push(vector),
                    _ => planet.push(vector),
                }
            }
        }
        subspaces.push(Subspace {
            family: Family::TranslationalTilting { stage: s },
            basis: SparseBasis { n, columns: tt },
        });
        if !planet.is_empty() {
            subspaces.push(Subspace {
                family: Family::Planet { stage: s },
                basis: SparseBasis { n, columns: planet },
            });
        }
    }
    rest.extend((0..n).filter(|&i| !in_split[i]).map(|i| vec![(i, 1.0)]));
    rest.sort_by_key(|v| v[0].0);
    subspaces.insert(
        0,
        Subspace {
            family: Family::Rest,
            basis: SparseBasis { n, columns: rest },
        },
    );
    (subspaces, split_stages)
}

/// Real DFT over N planets of one local coordinate: (harmonic, unit vector) pairs.
/// Harmonic k in 1..N/2 gives a cosine and a sine vector; harmonic N/2 (N even) one
/// alternating vector. Sines are labelled N - k so that harmonic 1's pair is (1, N-1).
fn planet_harmonics(dofs: &[usize]) -> Vec<(usize, Vec<(usize, f64)>)> {
    let n = dofs.len();
    let nf = n as f64;
    let mut out = vec![(0, dofs.iter().map(|&i| (i, 1.0 / nf.sqrt())).collect())];
    for k in 1..=n / 2 {
        let angle = |j: usize| 2.0 * std::f64::consts::PI * (k * j) as f64 / nf;
        if 2 * k == n {
            out.push((
                k,
                dofs.iter()
                    .enumerate()
                    .map(|(j, &i)| (i, angle(j).cos() / nf.sqrt()))
                    .collect(),
            ));
        } else {
            let scale = (2.0 / nf).sqrt();
            out.push((
                k,
                dofs.iter()
                    .enumerate()
                    .map(|(j, &i)| (i, scale * angle(j).cos()))
                    .collect(),
            ));
            out.push((
                n - k,
                dofs.iter()
                    .enumerate()
                    .map(|(j, &i)| (i, scale * angle(j).sin()))
                    .collect(),
            ));
        }
    }
    out
}
