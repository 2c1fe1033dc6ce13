//! Synthetic gearboxes of any size, for benchmarks and scaling tests: the reference's
//! bevel stage driving a chain of identical helical planetary stages (the reference's
//! stage 2 data) with N planets each, carrier i coupled to sun i + 1.
//!
//! Tooth counts Zs = 4N, Zp = 2N, Zr = 8N keep Zr = Zs + 2 Zp and let N planets be
//! equally spaced ((Zs + Zr) / N = 12).

use super::schema::{Coupling, Scenario};

/// `stages` planetary stages of `planets` planets behind the reference bevel stage.
pub fn planetary_chain(stages: usize, planets: u32) -> Scenario {
    let reference: Scenario = super::document::Document::parse(super::REFERENCE_TOML)
        .ok()
        .and_then(|doc| super::document::de::from_document(&doc).ok())
        .expect("the embedded reference parses");
    let template = reference.stages[1].clone();
    let mut scenario = reference.clone();
    scenario.name = format!("synthetic: bevel + {stages} stages of {planets} planets");
    scenario.stages.clear();
    scenario.couplings.clear();
    for i in 0..stages {
        let mut stage = template.clone();
        stage.name = format!("stage{}", i + 1);
        stage.planets = planets;
        stage.sun_teeth = 4 * planets;
        stage.planet_teeth = 2 * planets;
        stage.ring_teeth = 8 * planets;
        stage.normal_module_m = Some(0.016 * 27.0 / f64::from(4 * planets));
        scenario.stages.push(stage);
    }
    let join = |name: &str, a: String, b: String, torsion: bool| Coupling {
        name: name.to_string(),
        dofs: [a, b],
        torsional_stiffness_n_m_per_rad: torsion.then_some(2.5e7),
        axial_stiffness_n_per_m: (!torsion).then_some(1e9),
    };
    scenario.couplings.push(join(
        "wheel_sun1_torsion",
        "wheel.theta".into(),
        "stage1.sun.rho_z".into(),
        true,
    ));
    scenario
        .couplings
        .push(join("wheel_sun1_axial", "wheel.z".into(), "stage1.sun.w".into(), false));
    for i in 1..stages {
        let (c, s) = (format!("stage{i}.carrier"), format!("stage{}.sun", i + 1));
        scenario.couplings.push(join(
            &format!("carrier{i}_sun{}_torsion", i + 1),
            format!("{c}.rho_z"),
            format!("{s}.rho_z"),
            true,
        ));
        scenario.couplings.push(join(
            &format!("carrier{i}_sun{}_axial", i + 1),
            format!("{c}.w"),
            format!("{s}.w"),
            false,
        ));
    }
    scenario
}
