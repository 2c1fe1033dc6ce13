//! Bad scenarios are rejected with the file, line and column, the field, and what is
//! expected; never a panic, never a silent default. The messages are pinned here.

use std::path::Path;

use geardyn::modal;
use geardyn::pipeline;
use geardyn::scenario;

mod common;

use common::{LIN_PARKER, REFERENCE, edited, line_of, reject};

#[test]
fn not_toml() {
    let text = edited(LIN_PARKER, "planets = 3\n", "planets = 3\nfoo = [1,\n");
    assert_eq!(
        reject(&text),
        "bad.toml:27:1: `held` is not a value: expected a number, true, false, a date, or a string in quotes \
         (\"held\") (in the array opened at line 26, column 7)"
    );
}

#[test]
fn wrong_type_names_the_field() {
    let text = edited(LIN_PARKER, "mass_kg = 0.4", "mass_kg = \"heavy\"");
    assert_eq!(
        reject(&text),
        "bad.toml:40:11: field `stage[0].sun.mass_kg`: invalid type: string \"heavy\", expected f64"
    );
}

#[test]
fn unknown_key() {
    let text = edited(LIN_PARKER, "mass_kg = 0.4", "mas_kg = 0.4");
    assert_eq!(
        reject(&text),
        "bad.toml:40:1: field `stage[0].sun.mas_kg`: unknown field `mas_kg`, expected one of `mass_kg`, \
         `inertia_over_r2_kg`, `tilt_inertia_over_r2_kg`, `radius_m`, `bearing`"
    );
}

#[test]
fn missing_key() {
    let text = edited(LIN_PARKER, "mass_kg = 0.4\n", "");
    let e = reject(&text);
    assert!(
        e.starts_with("bad.toml:39:1: field `stage[0].sun`: missing field `mass_kg`"),
        "{e}"
    );
}

#[test]
fn empty_file() {
    assert_eq!(reject(""), "bad.toml:1:1: missing field `name`");
}

#[test]
fn non_positive_mass_and_inertia() {
    let text = edited(LIN_PARKER, "mass_kg = 0.4", "mass_kg = -0.4");
    let text = edited(&text, "inertia_over_r2_kg = 3.00", "inertia_over_r2_kg = 0");
    assert_eq!(
        reject(&text),
        "scenario bad.toml has 2 problems:\n  \
         bad.toml:40:11: field `stage[0].sun.mass_kg`: expected a mass in kg > 0, found -0.4\n  \
         bad.toml:49:22: field `stage[0].ring.inertia_over_r2_kg`: expected an inertia J/R^2 in kg > 0, found 0"
    );
}

#[test]
fn not_a_number() {
    let text = edited(LIN_PARKER, "mass_kg = 0.4", "mass_kg = nan");
    assert_eq!(
        reject(&text),
        "scenario bad.toml has 1 problem:\n  bad.toml:40:11: field `stage[0].sun.mass_kg`: expected a mass in kg > 0, found NaN"
    );
}

#[test]
fn negative_stiffness() {
    let text = edited(
        LIN_PARKER,
        "[stage.carrier.bearing]\nu_n_per_m = 1e8",
        "[stage.carrier.bearing]\nu_n_per_m = -1e8",
    );
    assert_eq!(
        reject(&text),
        "scenario bad.toml has 1 problem:\n  bad.toml:60:13: field `stage[0].carrier.bearing.u_n_per_m`: \
         expected a stiffness >= 0 (0 means no spring), found -1e8"
    );
}

#[test]
fn zero_planets() {
    let text = edited(LIN_PARKER, "planets = 3", "planets = 0");
    assert_eq!(
        reject(&text),
        "scenario bad.toml has 1 problem:\n  bad.toml:25:11: field `stage[0].planets`: expected 1 to 64 planets, found 0"
    );
}

#[test]
fn planets_that_cannot_be_assembled_equally_spaced() {
    let text = edited(LIN_PARKER, "sun_teeth = 26", "sun_teeth = 27");
    let text = edited(&text, "planets = 3", "planets = 4");
    assert_eq!(
        reject(&text),
        "scenario bad.toml has 1 problem:\n  bad.toml:25:11: field `stage[0].planets`: 4 planets cannot be assembled \
         equally spaced: (Zs + Zr) / N = (27 + 94) / 4 = 30.250 is not an integer; expected a planet count dividing \
         121, or planet_angles_deg"
    );
}

#[test]
fn planet_at_an_angle_where_it_cannot_mesh() {
    let text = edited(
        LIN_PARKER,
        "planets = 3\n",
        "planets = 3\nplanet_angles_deg = [0.0, 120.0, 241.0]\n",
    );
    assert_eq!(
        reject(&text),
        "scenario bad.toml has 1 problem:\n  bad.toml:26:34: field `stage[0].planet_angles_deg[2]`: a planet cannot be \
         assembled at 241 deg: (Zs + Zr) x angle / 360 = 80.3333 is not an integer; expected a multiple of 3.0000 deg"
    );
}

#[test]
fn unknown_body_in_a_coupling() {
    let text = edited(
        REFERENCE,
        "dofs = [\"wheel.theta\", \"stage1.sun.rho_z\"]",
        "dofs = [\"wheel.theta\", \"stage1.sunn.rho_z\"]",
    );
    let line = line_of(&text, "stage1.sunn.rho_z");
    assert_eq!(
        reject(&text),
        format!(
            "scenario bad.toml has 1 problem:\n  bad.toml:{line}:24: field `coupling[0].dofs[1]`: expected the name of a \
             DOF such as \"stage1.sun.rho_z\" or \"wheel.theta\", found \"stage1.sunn.rho_z\" (did you mean \
             \"stage1.sun.rho_z\"?)"
        )
    );
}

#[test]
fn coupling_of_a_rotation_to_a_translation() {
    let text = edited(
        REFERENCE,
        "dofs = [\"wheel.z\", \"stage1.sun.w\"]",
        "dofs = [\"wheel.theta\", \"stage1.sun.w\"]",
    );
    let line = line_of(&text, "dofs = [\"wheel.theta\", \"stage1.sun.w\"]");
    assert_eq!(
        reject(&text),
        format!(
            "scenario bad.toml has 1 problem:\n  bad.toml:{line}:9: field `coupling[1].dofs[0]`: expected a translation \
             DOF for an axial coupling, found the rotation \"wheel.theta\""
        )
    );
}

/// No in-plane support anywhere: the whole stage can translate, a singular model that is
/// not a free rotation of the drive line.
#[test]
fn body_without_support() {
    let mut text = LIN_PARKER.to_string();
    for body in ["sun", "ring", "carrier"] {
        let from = format!("[stage.{body}.bearing]\nu_n_per_m = 1e8\nv_n_per_m = 1e8");
        text = edited(
            &text,
            &from,
            &format!("[stage.{body}.bearing]\nu_n_per_m = 0\nv_n_per_m = 0"),
        );
    }
    let e = reject(&text);
    assert!(e.starts_with("scenario bad.toml has 1 problem:\n  bad.toml:"), "{e}");
    // The stage can translate in x and in y: either direction may be named.
    assert!(e.contains("_n_per_m`: expected a stiffness > 0: planetary."), "{e}");
    assert!(
        e.contains(".bearing.u_n_per_m`") || e.contains(".bearing.v_n_per_m`"),
        "{e}"
    );
    assert!(e.contains("moves freely"), "{e}");
    assert!(
        e.contains("which is not a free rotation of the drive line), so the model is singular"),
        "{e}"
    );
}

#[test]
fn held_member_needs_torsional_support() {
    let text = edited(LIN_PARKER, "rho_z_n_per_m = 1e9", "rho_z_n_per_m = 0.0");
    assert_eq!(
        reject(&text),
        "scenario bad.toml has 1 problem:\n  bad.toml:53:17: field `stage[0].ring.bearing.rho_z_n_per_m`: expected a \
         torsional support stiffness > 0 for the held member (ring), found 0"
    );
}

#[test]
fn helical_gears_in_a_planar_model() {
    let text = edited(LIN_PARKER, "helix_angle_deg = 0.0", "helix_angle_deg = 15.0");
    assert_eq!(
        reject(&text),
        "scenario bad.toml has 1 problem:\n  bad.toml:31:19: field `stage[0].helix_angle_deg`: expected 0 (spur gears) \
         in a planar model, found 15"
    );
}

#[test]
fn unreadable_file() {
    let e = scenario::load_file(Path::new("no/such/scenario.toml"))
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("cannot read scenario no/such/scenario.toml: "), "{e}");
}

/// Garbage of every kind gives an error, never a panic.
#[test]
fn never_panics_on_mangled_input() {
    let lines: Vec<&str> = REFERENCE.lines().collect();
    for cut in (0..lines.len()).step_by(7) {
        let mut mangled = lines.clone();
        mangled.remove(cut);
        let text = mangled.join("\n");
        let _ = scenario::load_str(Path::new("bad.toml"), text.clone())
            .map(|l| pipeline::study(l, &modal::Options::default()).map(|_| ()));
        let truncated: String = REFERENCE.chars().take(cut * 40).collect();
        let _ = scenario::load_str(Path::new("bad.toml"), truncated);
    }
}

/// What serde asks of a value that TOML writes well but the scenario cannot take: an array
/// longer than its fixed length, a date for a number, a table for a name; each at the value.
#[test]
fn well_formed_values_of_the_wrong_shape() {
    let line = line_of(REFERENCE, "operating_rpm = [950.0, 1000.0]");
    let text = edited(
        REFERENCE,
        "operating_rpm = [950.0, 1000.0]",
        "operating_rpm = [950.0, 1000.0, 1050.0]",
    );
    assert_eq!(
        reject(&text),
        format!(
            "bad.toml:{line}:17: field `runup.operating_rpm`: invalid length 3, expected fewer elements in the array"
        )
    );
    let text = edited(REFERENCE, "operating_rpm = [950.0, 1000.0]", "operating_rpm = [950.0]");
    assert_eq!(
        reject(&text),
        format!("bad.toml:{line}:17: field `runup.operating_rpm`: invalid length 1, expected an array of length 2")
    );
    let text = edited(REFERENCE, "from_rpm = 300.0", "from_rpm = 1979-05-27");
    let line = line_of(REFERENCE, "from_rpm = 300.0");
    assert_eq!(
        reject(&text),
        format!("bad.toml:{line}:12: field `runup.from_rpm`: invalid type: date or time, expected f64")
    );
    let line = line_of(LIN_PARKER, "name = ");
    let text = edited(LIN_PARKER, "name = ", "name = { first = 1 }\nold_name = ");
    assert_eq!(
        reject(&text).lines().next().unwrap(),
        format!("bad.toml:{line}:8: field `name`: invalid type: map, expected a string")
    );
}

/// TOML 1.1: an inline table may span lines, hold comments and end with a comma; the
/// scenario reads the same as with the section it replaces.
#[test]
fn inline_tables_over_lines_are_toml() {
    let section = "[stage.sun.bearing]\nu_n_per_m = 1e8\nv_n_per_m = 1e8\nrho_z_n_per_m = 0.0\n";
    let inline = "bearing = {\n  # to the housing\n  u_n_per_m = 1e8,\n  v_n_per_m = 1e8,\n  rho_z_n_per_m = 0.0,\n}\n";
    let text = edited(LIN_PARKER, section, inline);
    let read = |t: &str| match scenario::load_str(Path::new("x.toml"), t.to_string()) {
        Ok(loaded) => format!("{:?}", loaded.scenario),
        Err(e) => panic!("{e}\n{t}"),
    };
    assert_eq!(read(&text), read(LIN_PARKER));
    // The section after the inline table cannot add to it.
    let text = edited(
        LIN_PARKER,
        "[stage.sun.bearing]\n",
        "bearing = { u_n_per_m = 1e8 }\n[stage.sun.bearing]\n",
    );
    let line = line_of(&text, "[stage.sun.bearing]");
    assert_eq!(
        reject(&text),
        format!(
            "bad.toml:{line}:1: `stage.sun.bearing` is already an inline table (line {}): expected its keys inside its \
             braces: an inline table is closed where it is written",
            line - 1
        )
    );
}
