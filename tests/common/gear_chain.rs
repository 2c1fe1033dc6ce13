//! The synthetic gear-train-like chain of the eigensolver benchmark and accuracy tests
//! (`benches/eigen.rs`, `tests/eigen_accuracy.rs`, and `benches/scipy_eigh.py`, which
//! reproduces the generator in Python from the same random stream): a chain of rigid bodies
//! with 6 DOF each, on bearings to ground (all DOF but the shaft rotation), neighbours
//! coupled by a shaft (6 diagonal springs) and a helical gear mesh (a rank-one spring along
//! the line of action, with the lever arm coupling translations to rotations). One free
//! torsional rigid-body mode, as in a real drive train; parameters vary from body to body,
//! so the spectrum has no accidental degeneracy.
#![allow(dead_code)]

use faer::Mat;
use geardyn::modal::partial::SparseModel;

/// Lumped model: full symmetric `K` as triplets, diagonal `M`.
pub struct Model {
    pub n: usize,
    pub k: Vec<(usize, usize, f64)>,
    pub m: Vec<f64>,
}

impl Model {
    pub fn sparse(&self) -> SparseModel<'_> {
        SparseModel {
            n: self.n,
            k_triplets: &self.k,
            m_diag: &self.m,
        }
    }

    pub fn dense_k(&self) -> Mat<f64> {
        let mut k = Mat::<f64>::zeros(self.n, self.n);
        for &(i, j, v) in &self.k {
            k[(i, j)] += v;
        }
        k
    }
}

/// splitmix64, uniform in [0, 1) (53-bit mantissa): same stream in Python.
pub struct SplitMix(pub u64);

impl SplitMix {
    pub fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// The gear-train-like chain with `dof` degrees of freedom (see the module
/// doc): `ceil(dof / 6)` bodies; when `dof` is not a multiple of 6 the last
/// body's trailing DOFs are clamped (removed). Within a body the DOFs are
/// stored as (rz, x, y, z, rx, ry), so a clamped last body keeps its shaft
/// rotation and the torsional rigid-body mode survives.
/// Units: kg, kg m^2, N/m, N m/rad, m.
pub fn gear_chain(dof: usize) -> Model {
    assert!(dof >= 12);
    let bodies = dof.div_ceil(6);
    // Storage slot of local DOF x, y, z, rx, ry, rz.
    let slot = |b: usize, d: usize| 6 * b + [1, 2, 3, 4, 5, 0][d];
    let mut rng = SplitMix(0x5EED);
    let mut k = Vec::with_capacity(bodies * 180);
    let mut m = vec![0.0; 6 * bodies];
    let helix = 0.35f64; // helix angle [rad], about 20 degrees
    for b in 0..bodies {
        let mass = 2.0 + 3.0 * rng.next();
        let j_xy = 0.01 * (1.0 + rng.next());
        let j_z = 0.02 * (1.0 + rng.next());
        for (d, v) in [mass, mass, mass, j_xy, j_xy, j_z].into_iter().enumerate() {
            m[slot(b, d)] = v;
        }
        // Bearings to ground: translations and tilts, not the shaft rotation.
        let k_bearing = 1e7 * (1.0 + rng.next());
        let k_tilt = 1e4 * (1.0 + rng.next());
        for d in 0..5 {
            let i = slot(b, d);
            k.push((i, i, if d < 3 { k_bearing } else { k_tilt }));
        }
        if b + 1 == bodies {
            break;
        }
        // Shaft / coupling to the next body: six diagonal springs.
        let k_shaft = 5e7 * (1.0 + rng.next());
        let k_torsion = 5e4 * (1.0 + rng.next());
        for d in 0..6 {
            let s = if d < 3 { k_shaft } else { k_torsion };
            let (i, j) = (slot(b, d), slot(b + 1, d));
            k.extend([(i, i, s), (j, j, s), (i, j, -s), (j, i, -s)]);
        }
        // Helical mesh: line of action nv at pitch radius r, lever c = r x nv.
        let k_mesh = 2e8 * (1.0 + rng.next());
        let angle = 2.0 * std::f64::consts::PI * rng.next();
        let radius = 0.05 * (1.0 + rng.next());
        let (sa, ca) = angle.sin_cos();
        let (sh, ch) = helix.sin_cos();
        let nv = [ch * ca, ch * sa, sh];
        let c = [radius * ca * sh, radius * sa * sh, -radius * ch];
        let v = [
            nv[0], nv[1], nv[2], c[0], c[1], c[2], -nv[0], -nv[1], -nv[2], -c[0], -c[1], -c[2],
        ];
        let dofs: Vec<usize> = (0..12).map(|a| slot(b + a / 6, a % 6)).collect();
        for (a, &va) in v.iter().enumerate() {
            for (bb, &vb) in v.iter().enumerate() {
                k.push((dofs[a], dofs[bb], k_mesh * va * vb));
            }
        }
    }
    k.retain(|&(i, j, _)| i < dof && j < dof);
    m.truncate(dof);
    Model { n: dof, k, m }
}

/// `A = M^-1/2 K M^-1/2` of [`gear_chain`]: norm ~1e9, the case where faer's unscaled divide
/// and conquer lost 5 to 10 digits.
pub fn mass_scaled_chain(dof: usize) -> Mat<f64> {
    let model = gear_chain(dof);
    let k = model.dense_k();
    Mat::from_fn(dof, dof, |i, j| k[(i, j)] / (model.m[i] * model.m[j]).sqrt())
}
