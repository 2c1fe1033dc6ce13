//! MCAP logging cost (issue 4): the reference gearbox at 1000 rpm, the CLI's default
//! integrator and rates (10 kHz samples, 2 kHz log rate, 3D view at 100 Hz), with and
//! without the logger. Prints the overhead as a share of the simulation time and the log
//! size per simulated second. Run: `cargo bench --bench logging`.

use std::time::Instant;

use geardyn::dynamics::kinematics::Kinematics;
use geardyn::dynamics::run::{self, RunSettings};
use geardyn::output::logger::{LogOptions, McapLogger, Provenance};
use geardyn::pipeline::Study;

const DURATION_S: f64 = 0.5;

/// A longer run: with [`DURATION_S`], the cost per simulated second, fixed costs aside.
const LONG_S: f64 = 4.0;

mod common;
use common::reference;

fn main() {
    common::main_with_summary(summary);
}

/// The settings `geardyn simulate --rpm 1000 --duration 0.5` uses.
fn settings(duration_s: f64) -> RunSettings {
    RunSettings::steady(1000.0 * std::f64::consts::PI / 30.0, duration_s)
}

/// Wall time (s) and log size (bytes) of one run, logged with `options` or not at all.
fn one_run(s: &Study, k: &Kinematics, options: Option<LogOptions>) -> (f64, u64) {
    run_for(s, k, options, DURATION_S)
}

fn run_for(s: &Study, k: &Kinematics, options: Option<LogOptions>, duration_s: f64) -> (f64, u64) {
    let settings = settings(duration_s);
    let path = std::env::temp_dir().join("geardyn-bench-logging.mcap");
    let started = Instant::now();
    let size = match options {
        None => {
            run::run(&s.loaded.scenario, &s.model, &s.modal, k, &settings, &mut ()).unwrap();
            0
        }
        Some(options) => {
            let provenance = Provenance::of(&s.loaded, &s.model, &s.modal, "bench".into());
            let mut log = McapLogger::create(&path, &s.model, k, &s.loaded.scenario, provenance, options).unwrap();
            run::run(&s.loaded.scenario, &s.model, &s.modal, k, &settings, &mut log).unwrap();
            log.close(&geardyn::output::logger::Ending::Finished).unwrap();
            std::fs::metadata(&path).unwrap().len()
        }
    };
    (started.elapsed().as_secs_f64(), size)
}

#[divan::bench(sample_count = 3)]
fn logged_default_rates(bencher: divan::Bencher) {
    let (s, k) = reference();
    bencher.bench(|| one_run(&s, &k, Some(LogOptions::default())));
}

fn summary() {
    let (s, k) = reference();
    // Best of 7 wall times (s) and the log size (bytes) of a run of `duration_s`: the
    // machine's noise (other builds, I/O) only ever adds time.
    let best = |options: Option<LogOptions>, duration_s: f64| {
        (0..7)
            .map(|_| run_for(&s, &k, options, duration_s))
            .fold((f64::INFINITY, 0), |a, b| if b.0 < a.0 { b } else { a })
    };
    let (short, long) = (DURATION_S, LONG_S);
    println!("\nMCAP logging on the reference at 1000 rpm, default exact integrator (best of 7):");
    let fixed = best(Some(LogOptions::default()), 1e-3).0 - best(None, 1e-3).0;
    println!(
        "  fixed cost of a log (file, provenance, modes.json attachment, finish): {:.1} ms",
        fixed * 1e3
    );
    for (label, options) in [
        ("default (2 kHz, states 500 Hz, 3D 100 Hz)", LogOptions::default()),
        (
            "no 3D view",
            LogOptions {
                scene_rate_hz: 0.0,
                ..LogOptions::default()
            },
        ),
        (
            "meshes and energy only (2 kHz)",
            LogOptions {
                state_rate_hz: 1e-9,
                scene_rate_hz: 0.0,
                ..LogOptions::default()
            },
        ),
        (
            "2 kHz, states 100 Hz, 3D 50 Hz",
            LogOptions {
                state_rate_hz: 100.0,
                scene_rate_hz: 50.0,
                ..LogOptions::default()
            },
        ),
        (
            "2 kHz, no states, 3D 50 Hz",
            LogOptions {
                state_rate_hz: 1e-9,
                scene_rate_hz: 50.0,
                ..LogOptions::default()
            },
        ),
        (
            "1 kHz, states 250 Hz, 3D 50 Hz",
            LogOptions {
                rate_hz: 1000.0,
                state_rate_hz: 250.0,
                scene_rate_hz: 50.0,
                ..LogOptions::default()
            },
        ),
    ] {
        let (plain_short, _) = best(None, short);
        let (plain_long, _) = best(None, long);
        let (logged_short, bytes_short) = best(Some(options), short);
        let (logged_long, bytes_long) = best(Some(options), long);
        // Per simulated second, from the difference of the two run lengths: the fixed
        // costs (and the attachments' bytes) cancel.
        let plain_rate = (plain_long - plain_short) / (long - short);
        let logged_rate = (logged_long - logged_short) / (long - short);
        println!("  {label}:");
        println!(
            "    {short} s run: {:.1} ms without log, {:.1} ms with: overhead {:.0} %",
            plain_short * 1e3,
            logged_short * 1e3,
            100.0 * (logged_short - plain_short) / plain_short
        );
        println!(
            "    {long} s run: {:.1} ms without log, {:.1} ms with: overhead {:.0} %",
            plain_long * 1e3,
            logged_long * 1e3,
            100.0 * (logged_long - plain_long) / plain_long
        );
        println!(
            "    per simulated second: {:.1} ms without log, {:.1} ms with: overhead {:.0} %; log {:.2} MB",
            plain_rate * 1e3,
            logged_rate * 1e3,
            100.0 * (logged_rate - plain_rate) / plain_rate,
            (bytes_long - bytes_short) as f64 / (long - short) / 1e6
        );
    }
}
