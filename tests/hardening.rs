//! Hostile input: values beyond any gearbox, models double precision cannot solve, huge
//! arrays, bytes that are not text. Each gets a located error (or a finite, worded result),
//! in time and memory linear in its size: never a late solver failure, a NaN, or a panic.

use std::path::{Path, PathBuf};
use std::process::Command;

use geardyn::modal;
use geardyn::pipeline;
use geardyn::scenario::{self, MAX_REPORTED, validate::MAX_PER_KIND};

mod common;

use common::{LIN_PARKER, REFERENCE, edited, line_of, reject};

/// A fresh temporary folder for one test.
fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("geardyn-hardening-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn geardyn(dir: &Path, args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_geardyn"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("run geardyn")
}

/// Whether `text` holds an infinite or NaN number as Rust or serde would print it.
fn has_non_finite(text: &str) -> bool {
    text.split(|c: char| !c.is_ascii_alphanumeric())
        .any(|w| matches!(w, "inf" | "NaN" | "nan" | "Infinity"))
}

#[test]
fn bearing_stiffness_beyond_any_gearbox() {
    let text = edited(
        LIN_PARKER,
        "[stage.carrier.bearing]\nu_n_per_m = 1e8",
        "[stage.carrier.bearing]\nu_n_per_m = 1.7e308",
    );
    assert_eq!(
        reject(&text),
        "scenario bad.toml has 1 problem:\n  bad.toml:60:13: field `stage[0].carrier.bearing.u_n_per_m`: expected a \
         stiffness from 100 to 1e16 N/m, found 1.7e308"
    );
    // Beyond the largest double: the parser's own error, located.
    let text = edited(
        LIN_PARKER,
        "[stage.carrier.bearing]\nu_n_per_m = 1e8",
        "[stage.carrier.bearing]\nu_n_per_m = 1.8e308",
    );
    assert_eq!(
        reject(&text),
        "bad.toml:60:13: field `stage[0].carrier.bearing.u_n_per_m`: `1.8e308` is beyond the largest \
         double-precision number (1.7976931348623157e308): expected a finite number"
    );
}

#[test]
fn sun_mass_beyond_any_gearbox() {
    let text = edited(LIN_PARKER, "mass_kg = 0.4", "mass_kg = 1e-300");
    assert_eq!(
        reject(&text),
        "scenario bad.toml has 1 problem:\n  bad.toml:40:11: field `stage[0].sun.mass_kg`: expected a mass from \
         1e-6 to 1e6 kg, found 1e-300"
    );
}

#[test]
fn carrier_radius_and_inertia_beyond_any_gearbox() {
    let text = edited(
        REFERENCE,
        "inertia_over_r2_kg = 990.0\n",
        "inertia_over_r2_kg = 990.0\nradius_m = 2e-308\n",
    );
    let line = line_of(&text, "radius_m = 2e-308");
    assert_eq!(
        reject(&text),
        format!(
            "scenario bad.toml has 1 problem:\n  bad.toml:{line}:12: field `stage[0].carrier.radius_m`: expected a \
             radius from 0.0001 to 10 m, found 2e-308"
        )
    );
    let text = edited(REFERENCE, "inertia_over_r2_kg = 990.0", "inertia_over_r2_kg = 1e300");
    let line = line_of(&text, "inertia_over_r2_kg = 1e300");
    assert_eq!(
        reject(&text),
        format!(
            "scenario bad.toml has 1 problem:\n  bad.toml:{line}:22: field `stage[0].carrier.inertia_over_r2_kg`: \
             expected an inertia over radius squared from 1e-7 to 1e7 kg, found 1e300"
        )
    );
}

/// `modes` on those files exits 2 with the error, and prints no infinite or NaN number.
#[test]
fn modes_never_prints_infinite_speeds() {
    let dir = temp("modes");
    for (name, from, to) in [
        (
            "radius.toml",
            "inertia_over_r2_kg = 990.0\n",
            "inertia_over_r2_kg = 990.0\nradius_m = 2e-308\n",
        ),
        (
            "inertia.toml",
            "inertia_over_r2_kg = 990.0",
            "inertia_over_r2_kg = 1e300",
        ),
    ] {
        std::fs::write(dir.join(name), edited(REFERENCE, from, to)).unwrap();
        let out = geardyn(&dir, &["modes", name]);
        let (stdout, stderr) = (
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr),
        );
        assert_eq!(out.status.code(), Some(2), "{name}: {stdout}{stderr}");
        assert!(
            stderr.contains(&format!("error: scenario {name} has 1 problem:")),
            "{stderr}"
        );
        assert!(!has_non_finite(&stdout) && !has_non_finite(&stderr), "{stdout}{stderr}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// In-range values whose stiffness-to-mass ratios no double-precision solve resolves: a
/// 1e-6 kg sun on 1e13 N/m bearings beside 5 kg on 1e8 N/m. Refused before the solve,
/// with both ends named.
#[test]
fn model_double_precision_cannot_solve() {
    let text = edited(LIN_PARKER, "mass_kg = 0.4", "mass_kg = 1e-6");
    let text = edited(
        &text,
        "[stage.sun.bearing]\nu_n_per_m = 1e8\nv_n_per_m = 1e8",
        "[stage.sun.bearing]\nu_n_per_m = 1e13\nv_n_per_m = 1e13",
    );
    let e = reject(&text);
    assert!(e.starts_with("scenario bad.toml has 1 problem:\n  bad.toml:"), "{e}");
    assert!(
        e.contains("field `stage[0].sun`: the model cannot be solved in double precision: its stiffness-to-mass ratios span a factor"),
        "{e}"
    );
    assert!(e.contains("(at most 1e10)"), "{e}");
    // The stiffest end: the light sun on its stiff bearing; the softest: a heavy body.
    assert!(
        e.contains("planetary.sun.u has k/m = 1.000e19 1/s^2 (1.000e13 N/m, most of it from spring planetary.sun.bearing.u, on 1.000e-6 kg)")
            || e.contains("planetary.sun.v has k/m = 1.000e19 1/s^2 (1.000e13 N/m, most of it from spring planetary.sun.bearing.v, on 1.000e-6 kg)"),
        "{e}"
    );
    assert!(e.contains(" and planetary."), "{e}");
    // The light sun alone is only unusual: a warning, and the model solves.
    let text = edited(LIN_PARKER, "mass_kg = 0.4", "mass_kg = 5e-6");
    let loaded = scenario::load_str(Path::new("odd.toml"), text).unwrap();
    let warnings: Vec<String> = loaded
        .warnings
        .iter()
        .map(|w| scenario::error::format_warning(&loaded.source.file, w))
        .collect();
    assert_eq!(
        warnings,
        [
            "warning: odd.toml:40:11: field `stage[0].sun.mass_kg`: 5e-6 kg is unusually small for a gearbox \
          (typical: 1e-5 to 1e5 kg; the limits are 1e-6 to 1e6 kg): check its unit and exponent"
        ]
    );
}

/// The shipped scenarios are inside every range: their only warnings are the profile-shifted
/// tooth counts the reference has on purpose.
#[test]
fn shipped_scenarios_need_no_range_warning() {
    for entry in std::fs::read_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios")).unwrap() {
        let path = entry.unwrap().path();
        let loaded = scenario::load_file(&path).unwrap_or_else(|e| panic!("{e}"));
        for w in &loaded.warnings {
            assert!(
                w.problem.path.to_string().ends_with("ring_teeth"),
                "{}: {}",
                path.display(),
                scenario::error::format_warning(&path, w)
            );
        }
        pipeline::study(loaded, &modal::Options::default()).unwrap_or_else(|e| panic!("{e}"));
    }
}

fn angles(n: usize, value: &str) -> String {
    edited(
        LIN_PARKER,
        "planets = 3\n",
        &format!("planets = 3\nplanet_angles_deg = [{}]\n", vec![value; n].join(", ")),
    )
}

/// Duplicate planet angles are found by sorting, reported MAX_PER_KIND at a time, then
/// counted: the report stays a few lines at 400 and at 10 000 entries.
#[test]
fn many_duplicate_planet_angles() {
    for n in [400usize, 10_000] {
        let e = reject(&angles(n, "0.0"));
        let dup = n - 1;
        assert_eq!(e.lines().count(), 1 + 1 + MAX_PER_KIND + 1, "{e}");
        assert!(
            e.starts_with(&format!(
                "scenario bad.toml has {} problems:\n  bad.toml:26:21: field `stage[0].planet_angles_deg`: expected 3 \
                 angles (one per planet), found {n}\n",
                MAX_PER_KIND + 2
            )),
            "{e}"
        );
        assert!(
            e.contains(
                "bad.toml:26:27: field `stage[0].planet_angles_deg[1]`: expected distinct planet positions, found 0 \
                 deg again (the position of planet_angles_deg[0])"
            ),
            "{e}"
        );
        assert!(
            e.ends_with(&format!(
                "field `stage[0].planet_angles_deg`: and {} more repeated planet positions ({dup} in all; the first \
                 {MAX_PER_KIND} are listed)",
                dup - MAX_PER_KIND
            )),
            "{e}"
        );
    }
}

/// Angles that coincide only modulo a turn, or across 0 / 360 deg, are duplicates too.
#[test]
fn duplicate_planet_angles_modulo_a_turn() {
    let text = edited(
        LIN_PARKER,
        "planets = 3\n",
        "planets = 3\nplanet_angles_deg = [-120.0, 0.0, 240.0]\n",
    );
    assert_eq!(
        reject(&text),
        "scenario bad.toml has 1 problem:\n  bad.toml:26:35: field `stage[0].planet_angles_deg[2]`: expected distinct \
         planet positions, found 240 deg again (the position of planet_angles_deg[0])"
    );
}

/// 60 KB of 1e300: the numbers print in exponent form, and only the first few.
#[test]
fn huge_numbers_print_compactly() {
    let text = angles(10_000, "1e300");
    assert!(text.len() > 60_000);
    let e = reject(&text);
    assert!(e.len() < 1500, "{} bytes:\n{e}", e.len());
    assert!(
        e.contains(
            "bad.toml:26:22: field `stage[0].planet_angles_deg[0]`: expected a planet angle from -360 to 360 deg, \
             found 1e300"
        ),
        "{e}"
    );
    assert!(
        e.ends_with(&format!(
            "and {} more planet angles out of range (10000 in all; the first {MAX_PER_KIND} are listed)",
            10_000 - MAX_PER_KIND
        )),
        "{e}"
    );
}

/// A report lists MAX_REPORTED problems, then counts the rest.
#[test]
fn long_reports_are_capped() {
    let mut text = LIN_PARKER.to_string();
    for i in 0..40 {
        text.push_str(&format!(
            "\n[[coupling]]\nname = \"c{i}\"\ndofs = [\"planetary.sun.u\", \"planetary.ring.u\"]\naxial_stiffness_n_per_m = -1\n"
        ));
    }
    let e = reject(&text);
    assert!(e.starts_with("scenario bad.toml has 40 problems:\n"), "{e}");
    assert_eq!(e.lines().count(), 1 + MAX_REPORTED + 1, "{e}");
    assert!(
        e.ends_with(&format!(
            "\n  ... and {} more problems (the first {MAX_REPORTED} are listed)",
            40 - MAX_REPORTED
        )),
        "{e}"
    );
}

/// Bytes that are not UTF-8, a UTF-16 file, a byte-order mark, control characters and
/// binary files: each located, with what was expected.
#[test]
fn bytes_that_are_not_text() {
    let dir = temp("bytes");
    let write = |name: &str, bytes: &[u8]| {
        let path = dir.join(name);
        std::fs::write(&path, bytes).unwrap();
        path
    };
    let load = |path: &Path| scenario::load_file(path).map(|_| ()).unwrap_err().to_string();
    // A Latin-1 byte (0xFF, "y with diaeresis") in a comment.
    let latin1 = edited(LIN_PARKER, "mass_kg = 0.4", "mass_kg = 0.4 # @");
    let at = latin1.find('@').unwrap();
    let mut bytes = latin1.into_bytes();
    bytes[at] = 0xff;
    let path = write("latin1.toml", &bytes);
    assert_eq!(
        load(&path),
        format!(
            "{}:40:17: byte 0xFF is not UTF-8 text: expected UTF-8 (TOML is UTF-8; save the file as UTF-8)",
            path.display()
        )
    );
    let path = write("utf16.toml", &[0xff, 0xfe, b'n', 0, b'a', 0]);
    assert_eq!(
        load(&path),
        format!(
            "{}:1:1: the file starts with a UTF-16 byte-order mark: expected UTF-8 text (TOML is UTF-8; save the file \
             as UTF-8)",
            path.display()
        )
    );
    let path = write(
        "bell.toml",
        edited(LIN_PARKER, "mass_kg = 0.4", "mass_kg = 0.4\u{7}").as_bytes(),
    );
    assert_eq!(
        load(&path),
        format!(
            "{}:40:14: control character U+0007 is not allowed in TOML: expected printable text, tabs and line ends \
             (inside a string, write it as the escape \\u0007)",
            path.display()
        )
    );
    let mut binary = vec![0x7f, b'E', b'L', b'F', 2, 1, 1, 0];
    binary.extend([0u8; 32]);
    let path = write("binary.toml", &binary);
    assert_eq!(
        load(&path),
        format!(
            "{}:1:1: control character U+007F is not allowed in TOML: expected printable text, tabs and line ends \
             (inside a string, write it as the escape \\u007F)",
            path.display()
        )
    );
    let path = write("json.toml", b"{\"name\": \"gearbox\"}\n");
    assert_eq!(
        load(&path),
        format!(
            "{}:1:1: expected a key (letters, digits, `_` and `-`, or a quoted string), found `{{`",
            path.display()
        )
    );
    // A UTF-8 byte-order mark is allowed, and not counted as a column.
    let mut bom = "\u{feff}".to_string();
    bom.push_str(LIN_PARKER);
    let path = write("bom.toml", bom.as_bytes());
    scenario::load_file(&path).unwrap_or_else(|e| panic!("{e}"));
    let path = write("bom-bad.toml", "\u{feff}name = 5\n".as_bytes());
    assert_eq!(
        load(&path),
        format!(
            "{}:1:8: field `name`: invalid type: integer `5`, expected a string",
            path.display()
        )
    );
    // The command line says the same, with exit code 2.
    let out = geardyn(&dir, &["modes", "latin1.toml"]);
    assert_eq!(out.status.code(), Some(2));
    assert_eq!(
        String::from_utf8_lossy(&out.stderr),
        "error: latin1.toml:40:17: byte 0xFF is not UTF-8 text: expected UTF-8 (TOML is UTF-8; save the file as UTF-8)\n"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A flag beyond its physical range is a usage error (exit 2), printed compactly.
#[test]
fn flags_beyond_any_gearbox() {
    let dir = temp("flags");
    for (args, message) in [
        (
            &["simulate", "--rpm", "1e300"][..],
            "error: --rpm: expected a speed from 0.0001 to 1e6 rpm, found 1e300\n",
        ),
        (
            &["simulate", "--torque=-1e10"][..],
            "error: --torque: expected a torque from 0 to 1e9 N m in magnitude, found -1e10\n",
        ),
        (
            &["simulate", "--duration", "1e-300"][..],
            "error: --duration: expected a duration from 1e-6 to 1e5 s, found 1e-300\n",
        ),
    ] {
        let out = geardyn(&dir, args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        assert_eq!(String::from_utf8_lossy(&out.stderr), message, "{args:?}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

fn simulate_json(dir: &Path, extra: &[&str]) -> serde_json::Value {
    let scenario = concat!(env!("CARGO_MANIFEST_DIR"), "/scenarios/lin_parker_1999_n3.toml");
    let mut args = vec![
        "simulate",
        scenario,
        "--torque",
        "0",
        "--duration",
        "0.01",
        "--json",
        "run.json",
    ];
    args.extend_from_slice(extra);
    let out = geardyn(dir, &args);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{args:?}: {stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(!has_non_finite(&stdout), "{stdout}");
    assert!(stdout.contains("undefined"), "{stdout}");
    assert!(
        stdout.contains("DF undefined: a mesh without static force (zero load) has no dynamic factor"),
        "{stdout}"
    );
    let text = std::fs::read_to_string(dir.join("run.json")).unwrap();
    assert!(!has_non_finite(&text), "{text}");
    serde_json::from_str(&text).unwrap()
}

/// At zero load the dynamic factor is undefined, said so in words (console and JSON).
#[test]
fn zero_load_has_an_undefined_dynamic_factor() {
    let dir = temp("zero-load");
    let json = simulate_json(&dir, &[]);
    let meshes = json["meshes"].as_array().unwrap();
    assert_eq!(meshes.len(), 6);
    for m in meshes {
        assert_eq!(m["static_force_n"], 0.0, "{m}");
        assert_eq!(m["dynamic_factor"], geardyn::dynamics::dynamic_factor::UNDEFINED, "{m}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Zero load with a transmission error is a valid run: it reaches its end, and the error
/// drives finite, non-zero mesh forces.
#[test]
fn zero_load_with_a_transmission_error_runs() {
    let dir = temp("zero-load-te");
    let json = simulate_json(&dir, &["--ste-um", "5"]);
    assert!((json["simulated_s"].as_f64().unwrap() - 0.01).abs() < 1e-9, "{json}");
    for m in json["meshes"].as_array().unwrap() {
        let peak = m["peak_force_n"].as_f64().unwrap();
        let te = m["peak_te_m"].as_f64().unwrap();
        // 5 um against a mesh of 5e8 N/m is of the order of kN.
        assert!(peak.is_finite() && peak > 10.0, "{m}");
        assert!(te.is_finite() && te > 0.0, "{m}");
        assert_eq!(m["dynamic_factor"], geardyn::dynamics::dynamic_factor::UNDEFINED, "{m}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The one guard of what is written: a NaN or an infinity anywhere in a result is refused
/// with the path of its field, instead of being written as `null`. The modal JSON (what
/// `modes --json` writes) and a run summary (the `simulate --json` file) with one number
/// made non-finite.
#[test]
fn the_finiteness_guard_names_the_field() {
    use geardyn::dynamics::{kinematics::Kinematics, run};
    use geardyn::output::{finite, json};
    let mut study = common::study_file("scenarios/lin_parker_1999_n3.toml");
    let mut good = Vec::new();
    json::write_modal_json(&mut good, &study.model, &study.modal).unwrap();
    study.modal.modes[3].frequency_hz = f64::NAN;
    let mut out = Vec::new();
    let e = json::write_modal_json(&mut out, &study.model, &study.modal).unwrap_err();
    assert!(e.to_string().contains("`modes[3].frequency_hz` is NaN"), "{e}");
    study.modal.modes[3].frequency_hz = 1.0;
    study.modal.modes[2].kinetic[5] = f64::INFINITY;
    let e = json::write_modal_json(&mut Vec::new(), &study.model, &study.modal).unwrap_err();
    assert!(e.to_string().contains("`modes[2].kinetic_energy[5]` is inf"), "{e}");
    // The slot rows repeat the strain shares: the first place they appear is named.
    study.modal.modes[2].kinetic[5] = 0.0;
    study.modal.modes[0].strain[0] = f64::NEG_INFINITY;
    let e = json::write_modal_json(&mut Vec::new(), &study.model, &study.modal).unwrap_err();
    assert!(e.to_string().contains("`modes[0].strain_energy[0]` is -inf"), "{e}");
    // A run summary.
    let study = common::study_file("scenarios/lin_parker_1999_n3.toml");
    let k = Kinematics::new(&study.model, &study.modal).unwrap();
    let settings = run::RunSettings::steady(100.0, 0.002);
    let mut summary = run::run(
        &study.loaded.scenario,
        &study.model,
        &study.modal,
        &k,
        &settings,
        &mut (),
    )
    .unwrap();
    let text = finite::to_string_pretty(&summary).unwrap();
    assert!(text.contains("\"peak_force_n\""), "{text}");
    summary.meshes[4].peak_force_n = f64::NAN;
    let e = finite::to_string_pretty(&summary).unwrap_err();
    assert!(
        e.to_string().starts_with(
            "the result `meshes[4].peak_force_n` is NaN, not a finite number: refused rather than written"
        ),
        "{e}"
    );
    assert!(!good.is_empty());
}

/// What every shipped scenario's commands write passes the guard: `modes --json` and a short
/// `simulate --json` exit 0 with finite numbers only (the guard would have made them exit
/// 1), and so does the reference's `runup` report.json.
#[test]
fn shipped_scenarios_write_finite_json() {
    use geardyn::output::{finite, json};
    let dir = temp("finite-json");
    for path in common::shipped_scenarios() {
        let study = common::study_file(&path);
        finite::check(&json::modal_json(&study.model, &study.modal)).unwrap_or_else(|e| panic!("{path}: {e}"));
        let file = Path::new(env!("CARGO_MANIFEST_DIR")).join(&path);
        let file = file.to_str().unwrap();
        for args in [
            &["modes", file, "--json", "modes.json"][..],
            &["simulate", file, "--duration", "0.005", "--json", "run.json"][..],
        ] {
            let out = geardyn(&dir, args);
            let stdout = String::from_utf8_lossy(&out.stdout);
            assert!(
                out.status.success(),
                "{args:?}: {stdout}{}",
                String::from_utf8_lossy(&out.stderr)
            );
            assert!(!has_non_finite(&stdout), "{args:?}: {stdout}");
        }
        for name in ["modes.json", "run.json"] {
            let value: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join(name)).unwrap()).unwrap();
            assert!(value.is_object(), "{path}: {name}");
        }
    }
    let out = geardyn(&dir, &["runup", "--out", "report"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("report/report.json")).unwrap()).unwrap();
    assert!(report["resonances"].is_array(), "{report}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Pressure angles, the sun-ring phase and the number of transmission error harmonics each
/// have a physical range: an error beyond it, located and with the range; a warning near
/// its edges.
#[test]
fn pressure_angles_phases_and_harmonic_counts_are_ranged() {
    let line = |text: &str, needle: &str| line_of(text, needle);
    // Planetary, parallel and bevel pressure angles.
    let text = edited(LIN_PARKER, "pressure_angle_deg = 24.6", "pressure_angle_deg = 60.0");
    assert_eq!(
        reject(&text),
        format!(
            "scenario bad.toml has 1 problem:\n  bad.toml:{}:22: field `stage[0].pressure_angle_deg`: expected a \
             pressure angle from 5 to 45 deg, found 60",
            line(&text, "pressure_angle_deg = 60.0")
        )
    );
    let text = edited(REFERENCE, "pressure_angle_deg = 20.0", "pressure_angle_deg = 2.0");
    assert_eq!(
        reject(&text),
        format!(
            "scenario bad.toml has 1 problem:\n  bad.toml:{}:22: field `bevel.pressure_angle_deg`: expected a \
             pressure angle from 5 to 45 deg, found 2",
            line(&text, "pressure_angle_deg = 2.0")
        )
    );
    let reducer = include_str!("../scenarios/parallel_helical_reducer.toml");
    let text = edited(reducer, "pressure_angle_deg = 20.0", "pressure_angle_deg = -20.0");
    let e = reject(&text);
    assert!(
        e.contains("field `parallel[0].pressure_angle_deg`: expected a pressure angle in deg > 0, found -20"),
        "{e}"
    );
    let warned = |text: &str, field: &str| -> String {
        let loaded = scenario::load_str(Path::new("odd.toml"), text.to_string()).unwrap_or_else(|e| panic!("{e}"));
        let w = loaded
            .warnings
            .iter()
            .find(|w| w.problem.path.to_string() == field)
            .unwrap_or_else(|| panic!("no warning on {field}: {:?}", loaded.warnings));
        scenario::error::format_warning(Path::new("odd.toml"), w)
    };
    let text = edited(LIN_PARKER, "pressure_angle_deg = 24.6", "pressure_angle_deg = 40.0");
    assert_eq!(
        warned(&text, "stage[0].pressure_angle_deg"),
        format!(
            "warning: odd.toml:{}:22: field `stage[0].pressure_angle_deg`: 40 deg is unusually large for a gearbox \
             (typical: 10 to 35 deg; the limits are 5 to 45 deg): check its unit and exponent",
            line(&text, "pressure_angle_deg = 40.0")
        )
    );
    // A phase in cycles: 90 is degrees typed into cycles.
    let text = edited(
        LIN_PARKER,
        "planets = 3\n",
        "planets = 3\nsun_ring_phase_cycles = 90.0\n",
    );
    assert_eq!(
        reject(&text),
        format!(
            "scenario bad.toml has 1 problem:\n  bad.toml:{}:25: field `stage[0].sun_ring_phase_cycles`: expected a \
             phase from 0 to 10 cycles, found 90",
            line(&text, "sun_ring_phase_cycles")
        )
    );
    let text = edited(
        LIN_PARKER,
        "planets = 3\n",
        "planets = 3\nsun_ring_phase_cycles = -2.5\n",
    );
    assert!(
        warned(&text, "stage[0].sun_ring_phase_cycles").contains("-2.5 cycles is unusually large for a gearbox"),
        "{}",
        warned(&text, "stage[0].sun_ring_phase_cycles")
    );
    // Harmonic counts: one message for the whole array, however long.
    for (n, verdict) in [(1000usize, "error"), (30, "warning")] {
        let list = vec!["0.5"; n].join(", ");
        let text = edited(
            LIN_PARKER,
            "planets = 3\n",
            &format!("planets = 3\nsun_planet_transmission_error_um = [{list}]\n"),
        );
        let at = line(&text, "sun_planet_transmission_error_um");
        if verdict == "error" {
            assert_eq!(
                reject(&text),
                format!(
                    "scenario bad.toml has 1 problem:\n  bad.toml:{at}:36: field \
                     `stage[0].sun_planet_transmission_error_um`: expected a harmonic count from 0 to 100 harmonics, \
                     found 1000"
                )
            );
        } else {
            assert!(
                warned(&text, "stage[0].sun_planet_transmission_error_um").contains(
                    ":36: field `stage[0].sun_planet_transmission_error_um`: 30 harmonics is unusually large"
                ),
                "{}",
                warned(&text, "stage[0].sun_planet_transmission_error_um")
            );
        }
    }
}

/// Arrays or inline tables nested a million deep (1 MB): refused before the TOML parser
/// holds any of it, at the bracket that goes too deep. Brackets inside strings and
/// comments are not nesting.
#[test]
fn deep_nesting_is_refused_before_parsing() {
    use geardyn::scenario::prescan::MAX_NESTING;
    let deep = format!("name = \"x\"\nmodel = {}\n", "[".repeat((1 << 20) - 64));
    assert!(deep.len() > 1_000_000 && deep.len() <= scenario::MAX_FILE_BYTES);
    assert_eq!(
        reject(&deep),
        format!(
            "bad.toml:2:{}: arrays and inline tables nested more than {MAX_NESTING} deep: expected at most \
             {MAX_NESTING} levels (a scenario's values nest 2 deep)",
            9 + MAX_NESTING
        )
    );
    let tables = format!(
        "name = \"x\"\n\nmodel = {}1{}\n",
        "{a = ".repeat(100_000),
        "}".repeat(100_000)
    );
    assert!(
        reject(&tables).starts_with(&format!(
            "bad.toml:3:{}: arrays and inline tables nested",
            9 + 5 * MAX_NESTING
        )),
        "{}",
        reject(&tables)
    );
    // In a string or a comment: no nesting; the text is parsed (and refused for its type).
    let in_string = format!(
        "name = \"{}\"\n# {}\nmodel = 5\n",
        "[".repeat(100_000),
        "{".repeat(100_000)
    );
    let e = reject(&in_string);
    assert!(
        e.starts_with("bad.toml:3:9: field `model`: ") && !e.contains("nested"),
        "{e}"
    );
    // Dotted keys nest tables too: 200 000 tokens, refused by their count, located.
    let dotted = format!("a{} = 1\n", ".a".repeat(100_000));
    assert!(reject(&dotted).starts_with("bad.toml:1:"), "{}", reject(&dotted));
}

/// A file beyond MAX_FILE_BYTES is refused before it is read whole (the parser would hold
/// some 50 bytes per byte of it).
#[test]
fn files_beyond_a_mebibyte_are_refused() {
    let dir = temp("large");
    let path = dir.join("large.toml");
    let mut text = LIN_PARKER.to_string();
    while text.len() <= scenario::MAX_FILE_BYTES {
        text.push_str("# a comment line that pads the file beyond the limit of a scenario file\n");
    }
    std::fs::write(&path, &text).unwrap();
    let e = scenario::load_file(&path).map(|_| ()).unwrap_err().to_string();
    assert_eq!(
        e,
        format!(
            "{}: the file is larger than 1 MiB: expected a scenario of at most 1048576 bytes (a gearbox of many \
             stages takes some 10 KB)",
            path.display()
        )
    );
    // Just below the limit it loads.
    text.truncate(scenario::MAX_FILE_BYTES);
    let cut = text.rfind('\n').unwrap() + 1;
    text.truncate(cut);
    std::fs::write(&path, &text).unwrap();
    scenario::load_file(&path).unwrap_or_else(|e| panic!("{e}"));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A run-up keeps its samples for the analysis: a duration and rate whose samples would not
/// fit in memory are refused before anything runs (exit 2), with the figures.
#[test]
fn runups_beyond_the_memory_of_their_samples_are_refused() {
    let dir = temp("runup-memory");
    let out = geardyn(
        &dir,
        &["runup", "--sample-rate", "1e8", "--duration", "100", "--out", "r"],
    );
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains(
            "error: invalid run-up setting: 100 s at 1e8 Hz records 1e10 samples of 13 meshes, about 4619.4 GiB: \
             expected at most 2 GiB of samples (lower --sample-rate or --duration)"
        ),
        "{stderr}"
    );
    assert!(!dir.join("r").exists(), "nothing is written");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Texts from the file echoed in messages (a DOF name, an unknown key) are cut to a line
/// however long, and a suggestion ("did you mean") is looked for only for the problems a
/// report shows.
#[test]
fn long_names_print_short() {
    let long = "a".repeat(900_000);
    let text = format!(
        "{REFERENCE}\n[[coupling]]\nname = \"long\"\ndofs = [\"{long}\", \"stage2.sun.rho_z\"]\n\
         torsional_stiffness_n_m_per_rad = 1e8\n"
    );
    let e = reject(&text);
    assert!(e.len() < 1000, "{} bytes", e.len());
    assert!(
        e.contains(&format!(
            "found {:?}... (900000 characters)",
            "a".repeat(geardyn::scenario::ranges::Quoted::MAX_CHARS)
        )),
        "{e}"
    );
    let e = reject(&format!("{long} = 1\n"));
    assert!(e.len() < 1000, "{} bytes: {}", e.len(), &e[..200]);
    assert!(
        e.starts_with("bad.toml:1:1: field `aaaa") && e.contains("...(900000 characters)`"),
        "{e}"
    );
}

/// A text of more tokens than any scenario holds (a million line ends, or an array of
/// 200 000 numbers) is refused before the TOML parser holds them (it keeps 100-200 bytes per
/// token: `cargo bench --bench parser_memory`), at the token past the limit.
#[test]
fn a_text_of_too_many_tokens_is_refused_before_parsing() {
    use geardyn::scenario::prescan::MAX_TOKENS;
    let lines = format!("name = \"x\"\n{}", "\n".repeat((1 << 20) - 64));
    // name, space, =, space, the string, the line end: 6 tokens on line 1, then one per line.
    assert_eq!(
        reject(&lines),
        format!(
            "bad.toml:{}:1: more than {MAX_TOKENS} tokens (keys, values, punctuation, line ends): expected a scenario \
             of at most that many (the reference has about 3000)",
            MAX_TOKENS - 6 + 2
        )
    );
    // Line 2: a, space, =, space, [ (tokens 7-11), then one token per column from column 6.
    let numbers = format!("name = \"x\"\na = [{}1]\n", "1,".repeat(100_000));
    assert!(
        reject(&numbers).starts_with(&format!(
            "bad.toml:2:{}: more than {MAX_TOKENS} tokens",
            MAX_TOKENS + 1 - 6
        )),
        "{}",
        reject(&numbers)
    );
    // Every shipped scenario is far below the limit.
    for path in common::shipped_scenarios() {
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(geardyn::scenario::prescan::excess(&text).is_none(), "{path}");
    }
}
