//! Modal analysis cost: the reference gearbox end to end (parse, validate, build,
//! assemble, solve, classify), and synthetic larger gearboxes (bevel + chains of helical
//! planetary stages), with the symmetry split (default) and without it (one dense solve).
//!
//! Run: `cargo bench --bench modal`. Targets (issue 2): the reference end to end under
//! 5 ms on the project's 2-core machine; (issue 11) `modes --json` on the 1989-DOF
//! gearbox within 2x the solve: after divan's table the summary prints the solve, the JSON
//! work and the ratio side by side (minima and medians of alternating runs).

use std::path::Path;

use geardyn::modal::{self, solve};
use geardyn::model::{self, assemble};
use geardyn::output::json;
use geardyn::pipeline;
use geardyn::scenario::{self, synthetic};

mod common;

fn main() {
    common::main_with_summary(summary);
}

/// Reference: from TOML text to classified modes.
#[divan::bench]
fn reference_end_to_end() -> usize {
    let loaded = scenario::load_str(Path::new("reference"), scenario::REFERENCE_TOML.to_string()).unwrap();
    let study = pipeline::study(divan::black_box(loaded), &modal::Options::default()).unwrap();
    study.modal.modes.len()
}

/// Reference: the unsplit dense symmetric-definite solve alone (81 DOF).
#[divan::bench]
fn reference_dense_solve_only(bencher: divan::Bencher) {
    let model = pipeline::build_model(&scenario::load_reference().unwrap()).unwrap();
    let (k, m) = (assemble::stiffness(&model), assemble::mass(&model));
    bencher.bench(|| solve::solve(k.as_ref(), m.as_ref()).unwrap().eigenvalues.len());
}

/// (stages, planets): 4 x 7 = 273 DOF; 12 x 24 = 1953 DOF.
const SIZES: [(usize, u32); 2] = [(4, 7), (12, 24)];

/// Synthetic gearbox: build + split solve + classify.
#[divan::bench(args = SIZES, sample_count = 10)]
fn synthetic_split(bencher: divan::Bencher, (stages, planets): (usize, u32)) {
    let scenario = synthetic::planetary_chain(stages, planets);
    bencher.bench(|| {
        let model = model::build(&scenario).unwrap();
        modal::analyze(&model, &modal::Options::default()).unwrap().modes.len()
    });
}

/// Synthetic gearbox: one dense solve of the whole problem, no symmetry.
#[divan::bench(args = SIZES, sample_count = 5)]
fn synthetic_dense_unsplit(bencher: divan::Bencher, (stages, planets): (usize, u32)) {
    let model = model::build(&synthetic::planetary_chain(stages, planets)).unwrap();
    let (k, m) = (assemble::stiffness(&model), assemble::mass(&model));
    eprintln!("synthetic {stages} x {planets}: {} DOF", model.n_dofs());
    bencher.bench(|| solve::solve(k.as_ref(), m.as_ref()).unwrap().eigenvalues.len());
}

/// The 1989-DOF gearbox of the reference bevel plus 55 stages of 3 planets: what
/// `geardyn modes --json` does beyond the solve (energies are part of the solve; the JSON
/// adds the per-mode sensitivities, the publication layout and the text,
/// `geardyn::output::json::write_modal_json`) against the solve alone (split solve +
/// classify).
const JSON_SIZE: (usize, u32) = (55, 3);

#[divan::bench(sample_count = 5)]
fn json_2000_dof_solve_only(bencher: divan::Bencher) {
    let (stages, planets) = JSON_SIZE;
    let model = model::build(&synthetic::planetary_chain(stages, planets)).unwrap();
    eprintln!("json bench: {} DOF", model.n_dofs());
    bencher.bench(|| modal::analyze(&model, &modal::Options::default()).unwrap().modes.len());
}

#[divan::bench(sample_count = 5)]
fn json_2000_dof_solve_and_json(bencher: divan::Bencher) {
    let (stages, planets) = JSON_SIZE;
    let model = model::build(&synthetic::planetary_chain(stages, planets)).unwrap();
    bencher.bench(|| {
        let modal = modal::analyze(&model, &modal::Options::default()).unwrap();
        json_work(&model, &modal)
    });
}

/// What `geardyn modes --json` adds to the solve: the JSON, formatted and streamed (into a
/// sink here: the disk's speed is the summary's separate figure). Returns the bytes.
fn json_work(model: &geardyn::model::Model, modal: &modal::ModalResult) -> u64 {
    let mut out = Counting(0);
    json::write_modal_json(std::io::BufWriter::with_capacity(1 << 20, &mut out), model, modal).unwrap();
    out.0
}

/// A sink that counts the bytes.
struct Counting(u64);

impl std::io::Write for Counting {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0 += buf.len() as u64;
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// The figure the README states: solve and JSON side by side, alternating, on the 1989-DOF
/// gearbox; then the same JSON written to a file (what the disk adds).
fn summary() {
    let (stages, planets) = JSON_SIZE;
    let model = model::build(&synthetic::planetary_chain(stages, planets)).unwrap();
    let runs = 7;
    let (mut solve, mut json_s) = (Vec::new(), Vec::new());
    let mut bytes = 0;
    for _ in 0..runs {
        let t = std::time::Instant::now();
        let modal = modal::analyze(&model, &modal::Options::default()).unwrap();
        solve.push(t.elapsed().as_secs_f64());
        let t = std::time::Instant::now();
        bytes = json_work(&model, &modal);
        json_s.push(t.elapsed().as_secs_f64());
    }
    let modal = modal::analyze(&model, &modal::Options::default()).unwrap();
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("target/tmp");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bench-modes.json");
    let t = std::time::Instant::now();
    geardyn::output::atomic::write_with(&path, |out| json::write_modal_json(out, &model, &modal)).unwrap();
    let t_file = t.elapsed().as_secs_f64();
    let _ = std::fs::remove_file(&path);
    let stats = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        (v[0], v[v.len() / 2])
    };
    let (solve_min, solve_med) = stats(&mut solve);
    let (json_min, json_med) = stats(&mut json_s);
    println!(
        "\nsummary: modes --json at {} DOF ({} modes, {:.0} MB of JSON), {runs} alternating runs:",
        model.n_dofs(),
        modal.modes.len(),
        bytes as f64 / 1e6
    );
    println!(
        "  solve (split solve + classify, what `modes` does before its output): min {solve_min:.3} s, median {solve_med:.3} s"
    );
    println!("  JSON (sensitivities, layout, formatting): min {json_min:.3} s, median {json_med:.3} s");
    println!(
        "  (solve + JSON) / solve: {:.2} (minima), {:.2} (medians); target <= 2",
        (solve_min + json_min) / solve_min,
        (solve_med + json_med) / solve_med
    );
    println!("  the same JSON written to a file (target/tmp, fsync, rename): {t_file:.3} s");
}
