//! Accuracy of the dense symmetric eigensolver `modal::solve::symmetric_eigen` (the blocked
//! two-thread tridiagonalization of `modal::tridiagonal` from n = 256, faer's divide and
//! conquer on scaled unreduced blocks, see its doc):
//! residual ||A V - V L||_F / ||A||_F and orthogonality ||V^T V - I||_F below 100 n eps on
//! the benchmark's gear-chain matrices, on matrices with exact multiplicities (repeated
//! blocks hidden by a random rotation, gearboxes with equally spaced planets, unsplit) and
//! on Wilkinson-type matrices with tight clusters. Sizes stay at n <= 800 so the file runs in
//! a few seconds in release.

use faer::Mat;
use geardyn::modal::solve::{self, TridiagonalMethod, symmetric_eigen, symmetric_eigen_with};
use geardyn::model::{self, assemble};
use geardyn::pipeline;
use geardyn::scenario::{self, synthetic};

mod common;
use common::gear_chain::{SplitMix, mass_scaled_chain};

fn frobenius(a: &Mat<f64>) -> f64 {
    let mut s = 0.0;
    for j in 0..a.ncols() {
        for i in 0..a.nrows() {
            s += a[(i, j)] * a[(i, j)];
        }
    }
    s.sqrt()
}

/// (residual / (n eps), orthogonality / (n eps)) of an eigendecomposition of `a`.
fn quality(a: &Mat<f64>, lambda: &[f64], v: &Mat<f64>) -> (f64, f64) {
    let n = a.nrows();
    let mut r = a * v;
    for j in 0..n {
        for i in 0..n {
            r[(i, j)] -= v[(i, j)] * lambda[j];
        }
    }
    let mut o = v.transpose() * v;
    for i in 0..n {
        o[(i, i)] -= 1.0;
    }
    let unit = n as f64 * f64::EPSILON;
    (
        frobenius(&r) / frobenius(a).max(f64::MIN_POSITIVE) / unit,
        frobenius(&o) / unit,
    )
}

/// Checks ascending order and both bounds (100 n eps); returns the figures for messages.
#[track_caller]
fn check(label: &str, a: &Mat<f64>, method: TridiagonalMethod) -> Vec<f64> {
    let (lambda, v) = symmetric_eigen_with(a.as_ref(), method).unwrap();
    assert_eq!(lambda.len(), a.nrows());
    assert!(
        lambda.windows(2).all(|w| w[0] <= w[1]),
        "{label}: eigenvalues not ascending"
    );
    let (res, orth) = quality(a, &lambda, &v);
    eprintln!("{label} ({method:?}): residual {res:.3} n eps ||A||, orthogonality {orth:.3} n eps");
    assert!(res < 100.0, "{label} ({method:?}): residual {res} n eps ||A||");
    assert!(orth < 100.0, "{label} ({method:?}): ||V^T V - I|| = {orth} n eps");
    lambda
}

/// `A = M^-1/2 K M^-1/2` of a built model (lumped, diagonal M).
fn mass_scaled(model: &geardyn::model::Model) -> Mat<f64> {
    let (k, m) = (assemble::stiffness(model), assemble::mass(model));
    let n = k.nrows();
    for j in 0..n {
        for i in 0..n {
            assert!(i == j || m[(i, j)] == 0.0, "lumped mass expected");
        }
    }
    Mat::from_fn(n, n, |i, j| k[(i, j)] / (m[(i, i)] * m[(j, j)]).sqrt())
}

/// A random orthogonal matrix (Q of a QR of a matrix with uniform entries).
fn random_orthogonal(n: usize, seed: u64) -> Mat<f64> {
    let mut rng = SplitMix(seed);
    let g = Mat::from_fn(n, n, |_, _| rng.next() - 0.5);
    g.qr().compute_Q()
}

#[test]
fn gear_chains_300_to_800() {
    for n in [300, 450, 600, 800] {
        let a = mass_scaled_chain(n);
        let dc = check(&format!("gear chain {n}"), &a, TridiagonalMethod::DivideAndConquer);
        if n == 300 {
            let qr = check(&format!("gear chain {n}"), &a, TridiagonalMethod::Qr);
            let scale = dc[n - 1].abs();
            for (x, y) in dc.iter().zip(&qr) {
                assert!((x - y).abs() <= 100.0 * n as f64 * f64::EPSILON * scale, "{x} vs {y}");
            }
        }
    }
}

#[test]
fn production_path_is_divide_and_conquer() {
    // symmetric_eigen is the default method: same bits as asking for it.
    let a = mass_scaled_chain(300);
    let (l0, v0) = symmetric_eigen(a.as_ref()).unwrap();
    let (l1, v1) = symmetric_eigen_with(a.as_ref(), TridiagonalMethod::DivideAndConquer).unwrap();
    assert_eq!(l0, l1);
    assert_eq!(frobenius(&(&v0 - &v1)), 0.0);
}

#[test]
fn repeated_blocks_hidden_by_a_rotation() {
    // Q diag(B, B, B, B) Q^T: every eigenvalue of B exactly 4 times (up to the rounding of
    // the product), and a tridiagonal form that does not split cleanly.
    let b = mass_scaled_chain(90);
    let copies = 4;
    let n = 90 * copies;
    let blocks = Mat::from_fn(n, n, |i, j| if i / 90 == j / 90 { b[(i % 90, j % 90)] } else { 0.0 });
    let q = random_orthogonal(n, 7);
    let a = &q * &blocks * q.transpose();
    let a = Mat::from_fn(n, n, |i, j| 0.5 * (a[(i, j)] + a[(j, i)]));
    let lambda = check("4 copies of chain 90, rotated", &a, TridiagonalMethod::DivideAndConquer);
    // Each eigenvalue of B appears 4 times.
    let (lb, _) = symmetric_eigen(b.as_ref()).unwrap();
    let scale = lb[89].abs();
    for (i, l) in lambda.iter().enumerate() {
        let want = lb[i / copies];
        assert!(
            (l - want).abs() <= 1e3 * n as f64 * f64::EPSILON * scale,
            "{i}: {l} vs {want}"
        );
    }
    // Unrotated too (the tridiagonal splits into the blocks).
    check("4 copies of chain 90", &blocks, TridiagonalMethod::DivideAndConquer);
}

#[test]
fn identity_and_zero_multiples() {
    // Fully degenerate: one eigenvalue of multiplicity n.
    for n in [200, 333] {
        let q = random_orthogonal(n, 11);
        let a = &q * (Mat::<f64>::identity(n, n) * faer::Scale(3.0)) * q.transpose();
        let a = Mat::from_fn(n, n, |i, j| 0.5 * (a[(i, j)] + a[(j, i)]));
        let lambda = check(&format!("3 I_{n} rotated"), &a, TridiagonalMethod::DivideAndConquer);
        assert!(lambda.iter().all(|l| (l - 3.0).abs() < 1e-12));
    }
    check("zero 150", &Mat::zeros(150, 150), TridiagonalMethod::DivideAndConquer);
}

#[test]
fn wilkinson_clusters() {
    // W+_(2m+1): diag |m - i|, off-diagonal 1; its largest eigenvalues come in pairs
    // agreeing to ~ 1/m! (Wilkinson, The Algebraic Eigenvalue Problem, 1965, ch. 5).
    for m in [100usize, 200] {
        let n = 2 * m + 1;
        let a = Mat::from_fn(n, n, |i, j| {
            if i == j {
                (m as f64 - i as f64).abs()
            } else if i.abs_diff(j) == 1 {
                1.0
            } else {
                0.0
            }
        });
        check(&format!("Wilkinson W+_{n}"), &a, TridiagonalMethod::DivideAndConquer);
    }
    // Glued Wilkinson matrices: 20 copies of W+_21 joined by 1e-10 (clusters of 20
    // eigenvalues within ~1e-10), the classic test for divide and conquer and MRRR
    // (Dhillon, Parlett & Voemel, LAPACK Working Note 163, 2005), plain and rotated.
    let (w, copies, glue) = (21, 20, 1e-10);
    let n = w * copies;
    let glued = Mat::from_fn(n, n, |i, j| {
        if i == j {
            (10.0 - (i % w) as f64).abs()
        } else if i.abs_diff(j) == 1 {
            if i.max(j) % w == 0 { glue } else { 1.0 }
        } else {
            0.0
        }
    });
    check(
        "glued Wilkinson 20 x W+_21",
        &glued,
        TridiagonalMethod::DivideAndConquer,
    );
    let q = random_orthogonal(n, 3);
    let rotated = &q * &glued * q.transpose();
    let rotated = Mat::from_fn(n, n, |i, j| 0.5 * (rotated[(i, j)] + rotated[(j, i)]));
    check(
        "glued Wilkinson 20 x W+_21, rotated",
        &rotated,
        TridiagonalMethod::DivideAndConquer,
    );
}

#[test]
fn gearboxes_unsplit_with_planet_multiplicities() {
    // The reference gearbox (81 DOF, QR below faer's 128 threshold) and its block-diagonal
    // triple (243 DOF, divide and conquer, every eigenvalue at least 3 times).
    let reference = pipeline::build_model(&scenario::load_reference().unwrap()).unwrap();
    let r = mass_scaled(&reference);
    check("reference, unsplit", &r, TridiagonalMethod::DivideAndConquer);
    let n0 = r.nrows();
    let triple = Mat::from_fn(
        3 * n0,
        3 * n0,
        |i, j| if i / n0 == j / n0 { r[(i % n0, j % n0)] } else { 0.0 },
    );
    let q = random_orthogonal(3 * n0, 5);
    let rotated = &q * &triple * q.transpose();
    let rotated = Mat::from_fn(3 * n0, 3 * n0, |i, j| 0.5 * (rotated[(i, j)] + rotated[(j, i)]));
    check("3 x reference, rotated", &rotated, TridiagonalMethod::DivideAndConquer);
    // Bevel + 4 helical stages of 7 equally spaced planets (planet modes of multiplicity
    // N - 3 = 4, degenerate pairs), unsplit.
    let synthetic = model::build(&synthetic::planetary_chain(4, 7)).unwrap();
    let s = mass_scaled(&synthetic);
    let dc = check(
        "bevel + 4 x 7 planets, unsplit",
        &s,
        TridiagonalMethod::DivideAndConquer,
    );
    let qr = check("bevel + 4 x 7 planets, unsplit", &s, TridiagonalMethod::Qr);
    let scale = dc[dc.len() - 1].abs();
    for (x, y) in dc.iter().zip(&qr) {
        assert!((x - y).abs() <= 100.0 * s.nrows() as f64 * f64::EPSILON * scale);
    }
}

#[test]
fn generalized_solve_with_full_mass_matrix() {
    // A non-diagonal M takes the Cholesky path: K Phi = M Phi L with Phi^T M Phi = I.
    let n = 200;
    let k = mass_scaled_chain(n);
    let mut rng = SplitMix(99);
    let g = Mat::from_fn(n, n, |_, _| rng.next() - 0.5);
    let m = &g * g.transpose() + Mat::<f64>::identity(n, n) * faer::Scale(n as f64);
    let eig = solve::solve(k.as_ref(), m.as_ref()).unwrap();
    let phi = &eig.modes;
    let mut r = &k * phi;
    let mp = &m * phi;
    for j in 0..n {
        for i in 0..n {
            r[(i, j)] -= mp[(i, j)] * eig.eigenvalues[j];
        }
    }
    let unit = n as f64 * f64::EPSILON;
    let res = frobenius(&r) / (frobenius(&k) + eig.eigenvalues[n - 1].abs() * frobenius(&m)) / unit;
    let mut o = phi.transpose() * &m * phi;
    for i in 0..n {
        o[(i, i)] -= 1.0;
    }
    let orth = frobenius(&o) / unit;
    eprintln!("full M: residual {res:.3} n eps, M-orthogonality {orth:.3} n eps");
    assert!(res < 100.0 && orth < 100.0, "{res} {orth}");
}

/// Degenerate inputs at sizes that take the blocked two-thread reduction: zero and identity
/// matrices (every reflector trivial) are solved exactly; a NaN or an infinity is an error,
/// not a hang or a panic.
#[test]
fn degenerate_and_nonfinite_matrices() {
    for n in [256, 257, 300] {
        let zero = Mat::<f64>::zeros(n, n);
        let (lambda, v) = symmetric_eigen(zero.as_ref()).expect("zero matrix");
        assert!(lambda.iter().all(|&l| l == 0.0), "n = {n}");
        let (_, orthogonality) = quality(&zero, &lambda, &v);
        assert!(orthogonality < 1.0, "n = {n}: {orthogonality}");
        let identity = Mat::<f64>::from_fn(n, n, |i, j| if i == j { 1.0 } else { 0.0 });
        let (lambda, v) = symmetric_eigen(identity.as_ref()).expect("identity");
        assert!(lambda.iter().all(|&l| (l - 1.0).abs() < 1e-15), "n = {n}");
        let (residual, orthogonality) = quality(&identity, &lambda, &v);
        assert!(
            residual < 1.0 && orthogonality < 1.0,
            "n = {n}: {residual} {orthogonality}"
        );
        for bad in [f64::NAN, f64::INFINITY] {
            let mut a = mass_scaled_chain(n);
            a[(n / 2, n / 3)] = bad;
            assert!(symmetric_eigen(a.as_ref()).is_err(), "n = {n}, {bad} accepted");
        }
    }
}
