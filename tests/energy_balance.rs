//! The energy balance E(t) - E(0) = input - dissipated + parametric for the engines that
//! do not step with Newmark's rule: the exact propagator (work in closed form) and the
//! Dormand-Prince integrators (work by augmented quadratures). On the reference gearbox
//! with rectangular-wave stiffness: the balance closes; undamped, the exact engine
//! dissipates nothing over many mesh periods; the dissipation and the input work of the
//! exact, Dormand-Prince and Newmark engines agree; from rest under constant torque and
//! constant stiffness, the input work tends to f . y_s = 2 E_s and half of it is
//! dissipated. Ramped and Fourier stiffness (continuously varying, parametric power
//! integrated) close the balance too, and Newmark closes it with ramps to round-off.

use std::f64::consts::PI;

use geardyn::dynamics::drive::SpeedProfile;
use geardyn::dynamics::explicit::{Method, Segmented};
use geardyn::dynamics::generalized_alpha::{State, Work};
use geardyn::dynamics::kinematics::Kinematics;
use geardyn::dynamics::mesh_stiffness::Shape;
use geardyn::dynamics::record::Recorder;
use geardyn::dynamics::run::{self, Integrator, RunSettings, RunSummary, Start, StiffnessModel};
use geardyn::dynamics::system::{Damping, ModalSystem};
use geardyn::pipeline::{self, Study};
use geardyn::scenario;

mod common;
use common::one_dof;

fn reference() -> (Study, Kinematics) {
    let study = pipeline::study(scenario::load_reference().unwrap(), &Default::default()).unwrap();
    let k = Kinematics::new(&study.model, &study.modal).unwrap();
    (study, k)
}

/// 1000 rpm, rectangular-wave stiffness, 2 % modal damping, 4 kN m, 10 kHz samples, from
/// static equilibrium (`RunSettings::steady`).
fn settings(integrator: Integrator, duration_s: f64) -> RunSettings {
    RunSettings {
        integrator,
        ..RunSettings::steady(1000.0 * PI / 30.0, duration_s)
    }
}

fn simulate(s: &Study, k: &Kinematics, settings: &RunSettings) -> (RunSummary, Recorder) {
    let mut recorder = Recorder::default();
    let summary = run::run(&s.loaded.scenario, &s.model, &s.modal, k, settings, &mut recorder).unwrap();
    (summary, recorder)
}

/// The balance of a recorded run.
struct Balance {
    /// Largest |E(t) - E(0) - (input - dissipated + parametric)| over the samples (J).
    residual_j: f64,
    /// Largest magnitude of any of the four terms over the samples (J).
    largest_term_j: f64,
    last: Work,
    largest_parametric_j: f64,
}

fn balance(r: &Recorder) -> Balance {
    let energy: Vec<f64> = r.kinetic_j.iter().zip(&r.strain_j).map(|(a, b)| a + b).collect();
    let (mut residual_j, mut largest_term_j, mut largest_parametric_j) = (0.0f64, 0.0f64, 0.0f64);
    for (e, w) in energy.iter().zip(&r.work) {
        let w = w.expect("every integrator reports the work");
        let change = e - energy[0];
        residual_j = residual_j.max((change - (w.input_j - w.dissipated_j + w.parametric_j)).abs());
        largest_term_j = [change, w.input_j, w.dissipated_j, w.parametric_j]
            .iter()
            .fold(largest_term_j, |a, x| a.max(x.abs()));
        largest_parametric_j = largest_parametric_j.max(w.parametric_j.abs());
    }
    Balance {
        residual_j,
        largest_term_j,
        last: r.work.last().unwrap().unwrap(),
        largest_parametric_j,
    }
}

/// The balance closes for the exact engine (to round-off: its work is in closed form) and
/// for Dopri5 and Dop853 (to their tolerance: the work is integrated alongside the state,
/// independently of the energy computed from it), with jumping stiffness and 2 % damping;
/// also with mesh damping (a full damping matrix), through a run-up (exact), and with
/// transmission error forcing and mesh damping (Dopri5, the engine that runs it).
#[test]
fn balance_closes_for_the_exact_and_dormand_prince_engines() {
    let (s, k) = reference();
    let with_mesh_damping = |integrator, mesh_damping_s| RunSettings {
        mesh_damping_s,
        ..settings(integrator, 0.05)
    };
    let run_up = RunSettings {
        speed: SpeedProfile::Ramp {
            from_rad_s: 600.0 * PI / 30.0,
            to_rad_s: 1500.0 * PI / 30.0,
            duration_s: 0.05,
        },
        ..settings(Integrator::Exact, 0.05)
    };
    let ste = RunSettings {
        ste_amplitude_m: 5e-6,
        mesh_damping_s: 1e-5,
        ..settings(Integrator::Dopri5 { rtol: 1e-8 }, 0.05)
    };
    let cases = [
        ("exact", settings(Integrator::Exact, 0.05), 1e-12),
        ("exact, mesh damping", with_mesh_damping(Integrator::Exact, 2e-6), 1e-12),
        ("exact, run-up", run_up, 1e-12),
        ("dopri5", settings(Integrator::Dopri5 { rtol: 1e-8 }, 0.05), 1e-7),
        ("dop853", settings(Integrator::Dop853 { rtol: 1e-8 }, 0.05), 1e-7),
        ("dopri5, transmission error", ste, 1e-7),
    ];
    for (label, cfg, tolerance) in cases {
        let (summary, r) = simulate(&s, &k, &cfg);
        assert_eq!(summary.integrator, cfg.integrator, "{label}: {:?}", summary.fallback);
        let b = balance(&r);
        eprintln!(
            "{label}: residual {:.2e} of the largest term {:.3e} J; last {:?}; steps {}",
            b.residual_j / b.largest_term_j,
            b.largest_term_j,
            b.last,
            summary.stats.steps
        );
        assert!(
            b.last.dissipated_j > 0.0 && b.largest_parametric_j > 1e-3 * b.largest_term_j,
            "{label}: terms exercised: {:?}",
            b.last
        );
        assert!(
            b.residual_j < tolerance * b.largest_term_j,
            "{label}: balance residual {:.2e} J against {:.2e} J",
            b.residual_j,
            b.largest_term_j
        );
    }
}

/// Undamped, over 200 bevel mesh periods with stiffness jumps: the exact engine dissipates
/// nothing (round-off), so it conserves the energy but for the jumps' parametric work.
#[test]
fn the_undamped_exact_engine_dissipates_nothing() {
    let (s, k) = reference();
    let mut cfg = settings(Integrator::Exact, 0.45);
    cfg.damping = Damping::Modal { ratio: 0.0 };
    let (summary, r) = simulate(&s, &k, &cfg);
    assert_eq!(summary.integrator, Integrator::Exact);
    let b = balance(&r);
    let worst = r.work.iter().map(|w| w.unwrap().dissipated_j.abs()).fold(0.0, f64::max);
    eprintln!(
        "undamped exact: |dissipated| <= {:.2e} of the largest term {:.3e} J, residual {:.2e}; {:?}",
        worst / b.largest_term_j,
        b.largest_term_j,
        b.residual_j / b.largest_term_j,
        summary.stats
    );
    assert!(summary.stats.landing_steps > 500, "{:?}", summary.stats);
    assert!(b.largest_parametric_j > 1e-2 * b.largest_term_j, "{:?}", b.last);
    assert!(worst < 1e-12 * b.largest_term_j, "dissipated {worst:e} J");
    assert!(b.residual_j < 1e-12 * b.largest_term_j, "residual {:e} J", b.residual_j);
}

/// The same run by three independent computations of the dissipation: closed form
/// (exact), quadrature by the Runge-Kutta pair (Dopri5), midpoint rule (Newmark, fine
/// step). The input and parametric work agree too.
#[test]
fn engines_agree_on_the_work() {
    let (s, k) = reference();
    let (_, exact) = simulate(&s, &k, &settings(Integrator::Exact, 0.05));
    let (_, dopri) = simulate(&s, &k, &settings(Integrator::Dopri5 { rtol: 1e-9 }, 0.05));
    let mut newmark = settings(Integrator::Newmark, 0.05);
    newmark.step_s = Some(1.25e-6);
    let (_, newmark) = simulate(&s, &k, &newmark);
    compare_work("rectangular, static start", &exact, &dopri, &newmark, (1e-7, 1e-4));
}

/// Largest difference over the samples of each work term between `a` and the others,
/// relative to the largest magnitude of that term in `a`; below `tolerances` (Dopri5,
/// Newmark).
fn compare_work(label: &str, a: &Recorder, dopri: &Recorder, newmark: &Recorder, tolerances: (f64, f64)) {
    type Term = fn(&Work) -> f64;
    let terms: [(&str, Term); 3] = [
        ("input", |w| w.input_j),
        ("dissipated", |w| w.dissipated_j),
        ("parametric", |w| w.parametric_j),
    ];
    for (name, term) in terms {
        let largest = a.work.iter().map(|w| term(&w.unwrap()).abs()).fold(0.0, f64::max);
        for (other, tolerance, engine) in [(dopri, tolerances.0, "Dopri5"), (newmark, tolerances.1, "Newmark")] {
            assert_eq!(a.t.len(), other.t.len());
            let worst = a
                .work
                .iter()
                .zip(&other.work)
                .map(|(x, y)| (term(&x.unwrap()) - term(&y.unwrap())).abs())
                .fold(0.0, f64::max);
            eprintln!(
                "{label}: {name} work, exact vs {engine}: {:.2e} of {largest:.3e} J",
                worst / largest
            );
            assert!(
                worst < tolerance * largest,
                "{label}: {name} work, exact vs {engine}: {:.2e} of {largest:.3e} J",
                worst / largest
            );
        }
    }
}

/// From rest under the constant torque, with constant stiffness and heavy damping: the
/// input work f . y(t) tends to f . y_s = 2 E_s and the dissipation to E_s (the static
/// strain energy is E_s = 1/2 y_s^T K y_s = 1/2 f . y_s: half the work is dissipated;
/// derived here). With rectangular-wave stiffness from rest the engines agree on the work.
#[test]
fn input_work_from_rest() {
    let (s, k) = reference();
    let mut cfg = settings(Integrator::Exact, 0.2);
    cfg.start = Start::Rest;
    cfg.stiffness = StiffnessModel::Constant;
    cfg.damping = Damping::Modal { ratio: 0.5 };
    let sys = ModalSystem::new(&s.model, &s.modal, None, &cfg.damping, 0.0).unwrap();
    let force = run::static_force(&s.model, &k, &sys, cfg.motor_torque_n_m);
    let static_energy: f64 = 0.5 * force.iter().zip(&sys.omega2).map(|(f, w2)| f * f / w2).sum::<f64>();
    // The slowest decay: e^(-zeta w_min t) of the lowest mode.
    let w_min = sys.omega2.iter().fold(f64::INFINITY, |a, &w2| a.min(w2.sqrt()));
    let settled = (-0.5 * w_min * cfg.duration_s).exp();
    for integrator in [
        Integrator::Exact,
        Integrator::Dopri5 { rtol: 1e-9 },
        Integrator::Newmark,
    ] {
        let mut c = cfg.clone();
        c.integrator = integrator;
        let (_, r) = simulate(&s, &k, &c);
        let w = r.work.last().unwrap().unwrap();
        let (input, dissipated) = (
            w.input_j / (2.0 * static_energy) - 1.0,
            w.dissipated_j / static_energy - 1.0,
        );
        eprintln!(
            "{integrator:?} from rest: input {:.6e} J = 2 E_s (1 {input:+.2e}), dissipated E_s (1 \
             {dissipated:+.2e}), settled to {settled:.1e}; parametric {:e}",
            w.input_j, w.parametric_j
        );
        assert!(settled < 1e-7);
        assert!(input.abs() < 1e-9, "{integrator:?}: input work {input:e} from 2 E_s");
        assert!(
            dissipated.abs() < 1e-9,
            "{integrator:?}: dissipated {dissipated:e} from E_s"
        );
        assert_eq!(w.parametric_j, 0.0);
    }
    let mut rest = settings(Integrator::Exact, 0.05);
    rest.start = Start::Rest;
    let (_, exact) = simulate(&s, &k, &rest);
    let (_, dopri) = simulate(
        &s,
        &k,
        &RunSettings {
            integrator: Integrator::Dopri5 { rtol: 1e-9 },
            ..rest.clone()
        },
    );
    let (_, newmark) = simulate(
        &s,
        &k,
        &RunSettings {
            integrator: Integrator::Newmark,
            step_s: Some(1.25e-6),
            ..rest.clone()
        },
    );
    compare_work("rectangular, from rest", &exact, &dopri, &newmark, (1e-7, 1e-4));
}

/// Ramped rectangular stiffness (the exact engine falls back to Dopri5): the stiffness
/// varies inside the segments, its parametric power 1/2 sum k'(t) delta^2 is integrated,
/// and the balance closes; a fine Newmark run (parametric work 1/2 y_n^T (K_n+1 - K_n)
/// y_n+1 per step) closes it to round-off and agrees on the work and the response.
#[test]
fn ramped_stiffness_closes_the_balance() {
    let (s, k) = reference();
    let mut cfg = settings(Integrator::Exact, 0.05);
    cfg.ramp_cycles = 0.1;
    let (summary, r) = simulate(&s, &k, &cfg);
    assert_eq!(summary.integrator, run::EXACT_FALLBACK);
    let b = balance(&r);
    eprintln!(
        "ramped, {:?}: residual {:.2e} of the largest term {:.3e} J; last {:?}; steps {}",
        summary.integrator,
        b.residual_j / b.largest_term_j,
        b.largest_term_j,
        b.last,
        summary.stats.steps
    );
    assert!(b.largest_parametric_j > 1e-3 * b.largest_term_j, "{:?}", b.last);
    assert!(b.residual_j < 1e-6 * b.largest_term_j, "residual {:e} J", b.residual_j);
    let (_, fine) = simulate(
        &s,
        &k,
        &RunSettings {
            integrator: Integrator::Newmark,
            step_s: Some(1.25e-6),
            ..cfg.clone()
        },
    );
    let nb = balance(&fine);
    eprintln!(
        "ramped, Newmark: residual {:.2e} of the largest term {:.3e} J; last {:?}",
        nb.residual_j / nb.largest_term_j,
        nb.largest_term_j,
        nb.last
    );
    assert!(
        (nb.last.parametric_j - b.last.parametric_j).abs() < 1e-4 * b.largest_term_j,
        "parametric work: Newmark {:?}, Dopri5 {:?}",
        nb.last,
        b.last
    );
    assert!(
        nb.residual_j < 1e-12 * nb.largest_term_j,
        "Newmark residual {:e} J",
        nb.residual_j
    );
    let (a, b) = (r.te_of(0), fine.te_of(0));
    let peak = b.iter().fold(0.0f64, |p, x| p.max(x.abs()));
    let worst = a.iter().zip(&b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
    eprintln!("ramped: Dopri5 vs Newmark bevel TE {:.2e} of peak", worst / peak);
    assert!(worst < 1e-3 * peak, "ramped: {:.2e} of peak", worst / peak);
}

/// One DOF, k(t) = k (1 + 0.3 cos W t) (Fourier), from a displaced start: the
/// parametric power is integrated by Dopri5 and the balance closes to its tolerance.
#[test]
fn fourier_stiffness_closes_the_balance() {
    let w = 2.0 * PI * 40.0;
    let k = w * w;
    let sys = one_dof::system(k, 2.0 * 0.01 * w);
    // 23 mesh cycles per second.
    let shape = Shape::Fourier {
        harmonics: vec![(0.3, 0.4)],
    };
    let drive = one_dof::constant_force_drive(k, shape, 23.0, 2.0);
    let law = drive.laws[0].clone();
    let y0 = 1.0 / k;
    let mut seg = Segmented::new(&sys, Method::Dopri5, 1e-9, y0, 0.5 * k * y0 * y0);
    let mut s = State {
        t: 0.0,
        y: vec![y0],
        v: vec![0.0],
        a: vec![0.0],
    };
    let energy = |s: &State| {
        let kt = law.at(23.0 * s.t);
        0.5 * s.v[0] * s.v[0] + 0.5 * kt * s.y[0] * s.y[0]
    };
    let e0 = energy(&s);
    let (mut worst, mut largest) = (0.0f64, 0.0f64);
    for i in 1..=500 {
        seg.advance_to(&drive, &mut s, i as f64 * 1e-3, 1e-12).unwrap();
        let w = seg.work();
        let change = energy(&s) - e0;
        worst = worst.max((change - (w.input_j - w.dissipated_j + w.parametric_j)).abs());
        largest = [change, w.input_j, w.dissipated_j, w.parametric_j]
            .iter()
            .fold(largest, |a, x| a.max(x.abs()));
    }
    let w = seg.work();
    eprintln!("Fourier: residual {:.2e} of {largest:.3e} J; {w:?}", worst / largest);
    assert!(w.parametric_j.abs() > 1e-2 * largest && w.dissipated_j > 0.0, "{w:?}");
    assert!(worst < 1e-7 * largest, "residual {worst:e} J of {largest:e} J");
}
