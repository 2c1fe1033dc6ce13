//! What the time-domain benchmarks share: the reference study, and divan's table followed
//! by the printed summary of figures.
#![allow(dead_code)]

use geardyn::dynamics::kinematics::Kinematics;
use geardyn::pipeline::{self, Study};
use geardyn::scenario;

/// Runs divan's benchmarks, then `summary` (the figures the README states) when run as a
/// benchmark: `cargo bench` passes `--bench`; `cargo test --benches` does not, and divan
/// then runs each benchmark once, as a test.
pub fn main_with_summary(summary: fn()) {
    geardyn::single_threaded_faer_by_default();
    divan::main();
    if std::env::args().any(|a| a == "--bench") {
        summary();
    }
}

/// The embedded reference gearbox, studied, and its kinematics.
pub fn reference() -> (Study, Kinematics) {
    let study = pipeline::study(scenario::load_reference().unwrap(), &Default::default()).unwrap();
    let k = Kinematics::new(&study.model, &study.modal).unwrap();
    (study, k)
}

/// Runs `timed` (which returns its result and its wall time, s) once, then again as many
/// times as fit in about `budget_s` (at most 9 more): the first result and the best wall
/// time (the machine may be shared).
pub fn best_wall<T>(budget_s: f64, mut timed: impl FnMut() -> (T, f64)) -> (T, f64) {
    let (result, mut wall) = timed();
    let repeats = ((budget_s / wall) as usize).min(9);
    for _ in 0..repeats {
        wall = wall.min(timed().1);
    }
    (result, wall)
}
