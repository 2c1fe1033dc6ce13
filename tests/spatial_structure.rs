//! Eritenel & Parker (2009): the spatial helical planetary stage has 12 rotational-axial
//! modes, 12 translational-tilting pairs and 6 planet-mode frequencies of multiplicity
//! N - 3, 6 (N + 3) modes in all. Checked by class counts and, independently of the
//! classifier, by the mode shapes themselves and by an unsplit dense solve.

mod common;

use common::{distinct, helical_stage, rel, study_text, unsplit_eigenvalues};
use geardyn::modal::ModeClass;
use geardyn::model::Role;
use geardyn::model::dof::{RX, RY, RZ, U, V, W};

#[test]
fn class_counts_for_three_to_six_planets() {
    for n in 3..=6 {
        let study = study_text("helical", &helical_stage(n, None, 5e8));
        let modal = &study.modal;
        assert_eq!(modal.modes.len(), 6 * (n + 3));
        let ra = distinct(modal, ModeClass::RotationalAxial);
        assert_eq!(ra.len(), 12, "N={n}: rotational-axial");
        assert!(ra.iter().all(|r| r.1 == 1));
        let tt = distinct(modal, ModeClass::TranslationalTilting);
        assert_eq!(tt.len(), 12, "N={n}: translational-tilting pairs");
        assert!(tt.iter().all(|r| r.1 == 2), "N={n}: T-T modes are pairs");
        let planet = distinct(modal, ModeClass::Planet);
        if n == 3 {
            assert!(planet.is_empty());
        } else {
            assert_eq!(planet.len(), 6, "N={n}: planet-mode frequencies");
            assert!(planet.iter().all(|r| r.1 == n - 3), "N={n}: multiplicity N - 3");
        }
    }
}

/// The block-wise solve gives the same spectrum as the unsplit problem.
#[test]
fn split_solve_equals_unsplit_solve() {
    for n in [3, 4, 5] {
        let study = study_text("helical", &helical_stage(n, None, 5e8));
        let full = unsplit_eigenvalues(&study.model);
        let split: Vec<f64> = study.modal.modes.iter().map(|m| m.eigenvalue).collect();
        let scale = full.last().copied().unwrap();
        for (a, b) in split.iter().zip(&full) {
            assert!((a - b).abs() <= 1e-10 * scale, "N={n}: split {a} vs unsplit {b}");
        }
    }
}

/// Mode shapes have the structure their class claims (Eritenel & Parker 2009):
/// R-A: central bodies neither translate in plane nor tilt, planets move identically;
/// T-T: central bodies neither rotate nor move axially; planet: central bodies still.
#[test]
fn mode_shapes_have_their_class_structure() {
    let study = study_text("helical", &helical_stage(5, None, 5e8));
    let model = &study.model;
    let shapes = &study.modal.shapes;
    for (j, mode) in study.modal.modes.iter().enumerate() {
        let central = |locals: &[usize]| -> f64 {
            model
                .dofs
                .iter()
                .enumerate()
                .filter(|(_, d)| !matches!(model.bodies[d.body].role, Role::Planet(_)) && locals.contains(&d.local))
                .map(|(i, _)| shapes[(i, j)].abs())
                .fold(0.0, f64::max)
        };
        let size = (0..model.n_dofs()).map(|i| shapes[(i, j)].abs()).fold(0.0, f64::max);
        let tiny = 1e-9 * size;
        match mode.class {
            ModeClass::RotationalAxial => {
                assert!(
                    central(&[U, V, RX, RY]) < tiny,
                    "mode {} R-A moves central bodies in plane",
                    mode.index
                );
                let planets: Vec<usize> = model
                    .bodies
                    .iter()
                    .enumerate()
                    .filter(|(_, b)| matches!(b.role, Role::Planet(_)))
                    .map(|(i, _)| i)
                    .collect();
                for local in 0..6 {
                    let first = shapes[(model.bodies[planets[0]].dofs[local].unwrap(), j)];
                    for &p in &planets[1..] {
                        let other = shapes[(model.bodies[p].dofs[local].unwrap(), j)];
                        assert!(
                            (first - other).abs() < tiny,
                            "mode {}: planets differ in R-A mode",
                            mode.index
                        );
                    }
                }
            }
            ModeClass::TranslationalTilting => {
                assert!(
                    central(&[W, RZ]) < tiny,
                    "mode {} T-T rotates central bodies",
                    mode.index
                );
            }
            ModeClass::Planet => {
                assert!(
                    central(&[U, V, W, RX, RY, RZ]) < tiny,
                    "mode {} planet mode moves central bodies",
                    mode.index
                );
            }
            other => {
                panic!("unexpected class {other:?} in a single stage with grounded carrier torsion")
            }
        }
    }
}

/// Unequal spacing in the spatial model: planet-mode frequencies stay; with opposed
/// pairs the rotational-axial ones stay too.
#[test]
fn spatial_unequal_spacing() {
    let equal = study_text("equal", &helical_stage(4, None, 5e8));
    // Zs + Zr = 120: positions must be multiples of 3 deg.
    let unequal = study_text("opposed", &helical_stage(4, Some(&[0.0, 81.0, 180.0, 261.0]), 5e8));
    let all: Vec<f64> = unequal.modal.modes.iter().map(|m| m.frequency_hz).collect();
    let contains = |f: f64| all.iter().any(|&g| rel(g, f) < 1e-8);
    for (f, _) in distinct(&equal.modal, ModeClass::Planet) {
        assert!(contains(f), "planet frequency {f} lost");
    }
    for (f, _) in distinct(&equal.modal, ModeClass::RotationalAxial) {
        assert!(contains(f), "rotational-axial frequency {f} lost with opposed pairs");
    }
    let arbitrary = study_text("arbitrary", &helical_stage(4, Some(&[0.0, 81.0, 165.0, 279.0]), 5e8));
    let all: Vec<f64> = arbitrary.modal.modes.iter().map(|m| m.frequency_hz).collect();
    for (f, _) in distinct(&equal.modal, ModeClass::Planet) {
        assert!(
            all.iter().any(|&g| rel(g, f) < 1e-8),
            "planet frequency {f} lost with arbitrary spacing"
        );
    }
}
