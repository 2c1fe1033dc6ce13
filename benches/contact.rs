//! Tooth contact that can open (issue 12's speed targets) on the reference gearbox:
//! - a steady run at 870 rpm (a bevel critical speed) with `contact = "nonlinear"`, where
//!   the teeth separate and strike again, with the exact engine: target at least 20x real
//!   time (simulated s per wall s; the best of several runs with the in-memory recorder,
//!   as in `benches/simulate.rs`), beside the linear law and dop853 with contact events;
//! - `geardyn runup --contact nonlinear --direction both` end to end (the binary: modes,
//!   both sweeps, logs, reports, plots): target under 10 s wall.
//!
//! Run: `cargo bench --bench contact`.

use std::time::Instant;

use geardyn::dynamics::record::Recorder;
use geardyn::dynamics::run::{self, Integrator, RunSettings};
use geardyn::scenario::ContactModel;

mod common;
use common::reference;

const STEADY_S: f64 = 2.0;

fn main() {
    common::main_with_summary(summary);
}

fn at_870(integrator: Integrator, duration_s: f64) -> RunSettings {
    RunSettings {
        integrator,
        ..RunSettings::steady(870.0 * std::f64::consts::PI / 30.0, duration_s)
    }
}

/// 0.2 s at 870 rpm, nonlinear contact, the exact engine, no recorder.
#[divan::bench(sample_count = 10)]
fn exact_870_rpm_nonlinear(bencher: divan::Bencher) {
    let (mut s, k) = reference();
    s.loaded.scenario.options.contact = ContactModel::Nonlinear;
    let settings = at_870(Integrator::Exact, 0.2);
    bencher.bench(|| {
        run::run(&s.loaded.scenario, &s.model, &s.modal, &k, &settings, &mut ())
            .unwrap()
            .stats
            .steps
    });
}

/// Simulated s per wall s: the best of up to 10 runs within about 2 s, with the recorder;
/// and the run's summary.
fn real_time_factor(contact: ContactModel, integrator: Integrator, duration_s: f64) -> (f64, run::RunSummary) {
    let (mut s, k) = reference();
    s.loaded.scenario.options.contact = contact;
    let settings = at_870(integrator, duration_s);
    let timed = || {
        let mut r = Recorder::default();
        let started = Instant::now();
        let summary = run::run(&s.loaded.scenario, &s.model, &s.modal, &k, &settings, &mut r).unwrap();
        (summary, started.elapsed().as_secs_f64())
    };
    let (summary, wall) = common::best_wall(2.0, timed);
    (duration_s / wall, summary)
}

/// Wall time of `geardyn runup --contact nonlinear --direction both` into a temporary
/// folder (s).
fn runup_both() -> f64 {
    let dir = std::env::temp_dir().join(format!("geardyn-bench-contact-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let started = Instant::now();
    let status = std::process::Command::new(env!("CARGO_BIN_EXE_geardyn"))
        .args(["runup", "--contact", "nonlinear", "--direction", "both", "--out"])
        .arg(&dir)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .expect("geardyn runs");
    let wall = started.elapsed().as_secs_f64();
    assert!(status.success(), "geardyn runup failed");
    let _ = std::fs::remove_dir_all(&dir);
    wall
}

fn summary() {
    println!(
        "\nsummary: the reference at 870 rpm, 4000 N m, {STEADY_S} s simulated (best of up to 10 runs, recorder on):"
    );
    let (exact, s) = real_time_factor(ContactModel::Nonlinear, Integrator::Exact, STEADY_S);
    let bevel = &s.contact.meshes[0];
    println!(
        "  nonlinear, exact engine: {exact:.1}x real time (target >= 20x); bevel contact loss {:.1} % of the time, \
         {} impacts; {} events located, {} of {} steps searched",
        100.0 * bevel.contact_loss_share.unwrap_or(0.0),
        bevel.impacts.unwrap_or(0),
        s.stats.contact_events,
        s.stats.event_searches,
        s.stats.steps
    );
    let (linear, _) = real_time_factor(ContactModel::Linear, Integrator::Exact, STEADY_S);
    println!("  linear, exact engine: {linear:.1}x real time");
    let (dop853, _) = real_time_factor(ContactModel::Nonlinear, run::CONTACT_FALLBACK, 0.2);
    println!(
        "  nonlinear, {:?} with contact events: {dop853:.2}x real time",
        run::CONTACT_FALLBACK
    );
    let best = (0..2).map(|_| runup_both()).fold(f64::INFINITY, f64::min);
    println!(
        "  geardyn runup --contact nonlinear --direction both, end to end: {best:.2} s wall (best of 2; target < 10 s)"
    );
}
