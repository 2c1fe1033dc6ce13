//! A helical (or spur) planetary stage: carrier, ring, sun and N planets.
//!
//! Spatial model: Eritenel & Parker (2009), "Modal properties of three-dimensional
//! helical planetary gears", J. Sound Vib. 325: six coordinates per body in the carrier
//! frame (u, v, w, rho_x, rho_y, rho_z; rho = R * angle), planet coordinates in each
//! planet's own radial / tangential / axial frame, meshes as springs along the helical
//! line of action. Planar model: Lin & Parker (1999), J. Vib. Acoust. 121, eqs. (1)-(3):
//! the same with only u, v and rho_z. The b vectors are built from rigid-body kinematics
//! ([`super::kinematics`]), which reproduces Lin & Parker's mesh deflections
//! delta_sn = -x_s sin(psi_sn) + y_s cos(psi_sn) + u_s - zeta_n sin(a_s) - eta_n cos(a_s) + u_n
//! and delta_rn likewise (checked by the Lin & Parker frequencies in the tests).

use nalgebra::{Matrix3, Vector3};

use super::dof::{RX, RY, RZ, Role, STAGE_NAMES, U, V, W};
use super::kinematics::{point_motion, rotation_about};
use super::{Builder, Deflection, MeshKind, Planetary, Spring, SpringGroup, StageKind};
use crate::scenario::{Body as BodySpec, FieldPath, Hand, ModelKind, PlanetTiltSupport, PlanetaryStage, Problem};

/// Transverse pressure angle and base helix angle (rad) from the normal pressure angle
/// and the pitch helix angle: tan a_t = tan a_n / cos b, tan b_b = tan b cos a_t
/// (standard involute helical geometry, e.g. ISO 21771).
pub fn transverse_angles(normal_pressure_rad: f64, helix_rad: f64) -> (f64, f64) {
    let transverse = (normal_pressure_rad.tan() / helix_rad.cos()).atan();
    let base_helix = (helix_rad.tan() * transverse.cos()).atan();
    (transverse, base_helix)
}

/// Radii (base radii of sun, ring, planet; planet-centre radius of the carrier), each
/// as given or from the normal module: pitch r = m_n Z / (2 cos b), base r cos a_t,
/// carrier r_s + r_p at the pitch circles (profile shift ignored).
struct Radii {
    sun: Option<f64>,
    ring: Option<f64>,
    planet: Option<f64>,
    carrier: Option<f64>,
}

fn radii(s: &PlanetaryStage, transverse: f64) -> Radii {
    let helix = s.helix_angle_deg.to_radians();
    let pitch = |z: u32| s.normal_module_m.map(|m| m * f64::from(z) / (2.0 * helix.cos()));
    let base = |z: u32| pitch(z).map(|r| r * transverse.cos());
    let carrier = pitch(s.sun_teeth).zip(pitch(s.planet_teeth)).map(|(a, b)| a + b);
    Radii {
        sun: s.sun.radius_m.or(base(s.sun_teeth)),
        ring: s.ring.radius_m.or(base(s.ring_teeth)),
        planet: s.planet.radius_m.or(base(s.planet_teeth)),
        carrier: s.carrier.radius_m.or(carrier),
    }
}

/// Which local coordinates the model kind keeps.
fn present(kind: ModelKind) -> [bool; 6] {
    match kind {
        ModelKind::Spatial => [true; 6],
        ModelKind::Planar => [true, true, false, false, false, true],
    }
}

fn bearing_values(spec: &BodySpec) -> [(f64, &'static str); 6] {
    let k = &spec.bearing;
    [
        (k.u_n_per_m, "u_n_per_m"),
        (k.v_n_per_m, "v_n_per_m"),
        (k.w_n_per_m, "w_n_per_m"),
        (k.rho_x_n_per_m, "rho_x_n_per_m"),
        (k.rho_y_n_per_m, "rho_y_n_per_m"),
        (k.rho_z_n_per_m, "rho_z_n_per_m"),
    ]
}

fn masses(spec: &BodySpec) -> [f64; 6] {
    let m = spec.mass_kg;
    let tilt = spec.tilt_inertia_over_r2_kg.unwrap_or(0.0);
    [m, m, m, tilt, tilt, spec.inertia_over_r2_kg]
}

/// Builds one planetary stage into `b`.
pub fn build(b: &mut Builder, s: &PlanetaryStage, at: &FieldPath) {
    let kind = b.scenario.model;
    let keep = present(kind);
    let (transverse, base_helix) = transverse_angles(s.pressure_angle_deg.to_radians(), s.helix_angle_deg.to_radians());
    let r = radii(s, transverse);
    let n = s.planets as usize;
    let angles: Vec<f64> = match &s.planet_angles_deg {
        Some(a) => a.iter().map(|d| d.to_radians()).collect(),
        None => (0..n)
            .map(|i| 2.0 * std::f64::consts::PI * i as f64 / n as f64)
            .collect(),
    };
    let equally_spaced = angles
        .iter()
        .enumerate()
        .all(|(i, &psi)| (psi - 2.0 * std::f64::consts::PI * i as f64 / n as f64).abs() < 1e-9);
    let stage = b.add_stage(&s.name);

    let identity = Matrix3::identity();
    let zero = Vector3::zeros();
    let central = |b: &mut Builder, member: &str, role, spec: &BodySpec, radius| {
        let body = b.add_body(format!("{}.{member}", s.name), stage, role, identity, zero, radius);
        let m = masses(spec);
        for local in (0..6).filter(|&l| keep[l]) {
            let key = bearing_values(spec)[local].1;
            let support = at.key(member).key("bearing").key(key);
            b.add_dof(body, local, STAGE_NAMES[local], m[local], local == RZ, support);
        }
        for (local, &(k, key)) in bearing_values(spec).iter().enumerate().filter(|(l, _)| keep[*l]) {
            let dof = b.bodies[body].dofs[local].expect("kept coordinate");
            b.add_spring(
                format!("{}.{member}.bearing.{}", s.name, STAGE_NAMES[local]),
                SpringGroup::Bearing,
                format!("{}.{member}.bearing.{key}", s.name),
                k,
                vec![(dof, 1.0)],
            );
        }
        body
    };
    let carrier = central(b, "carrier", Role::Carrier, &s.carrier, r.carrier);
    let ring = central(b, "ring", Role::Ring, &s.ring, r.ring);
    let sun = central(b, "sun", Role::Sun, &s.sun, r.sun);

    let mut planets = Vec::with_capacity(n);
    for (i, &psi) in angles.iter().enumerate() {
        let planet = add_planet(b, s, at, stage, i, psi, r.carrier, r.planet, keep);
        planet_supports(b, s, at, carrier, planet, i, &r);
        planets.push(planet);
    }
    let hand = if s.sun_hand == Hand::Right { 1.0 } else { -1.0 };
    // Publication order: all ring-planet meshes, then all sun-planet meshes.
    let mut ring_meshes = Vec::with_capacity(n);
    let mut sun_meshes = Vec::with_capacity(n);
    for (i, &planet) in planets.iter().enumerate() {
        let geometry = MeshGeometry {
            psi: angles[i],
            transverse,
            base_helix,
            hand,
        };
        let (sun_b, ring_b) = mesh_vectors(b, sun, ring, planet, &geometry);
        let spring = |pair: &str, k: f64, b| Spring {
            name: format!("{}.mesh.{pair}_planet{}", s.name, i + 1),
            group: SpringGroup::Mesh,
            parameter: format!("{}.{pair}_planet_mesh_stiffness_n_per_m", s.name),
            stiffness: k,
            b,
        };
        ring_meshes.push((
            spring("ring", s.ring_planet_mesh_stiffness_n_per_m, ring_b),
            MeshKind::RingPlanet(i + 1),
        ));
        sun_meshes.push((
            spring("sun", s.sun_planet_mesh_stiffness_n_per_m, sun_b),
            MeshKind::SunPlanet(i + 1),
        ));
    }
    for (spring, kind) in ring_meshes.into_iter().chain(sun_meshes) {
        b.add_mesh(spring, stage, kind);
    }
    b.set_stage_kind(
        stage,
        StageKind::Planetary(Planetary {
            carrier,
            ring,
            sun,
            planets,
            planet_angles_rad: angles,
            equally_spaced,
            sun_teeth: s.sun_teeth,
            ring_teeth: s.ring_teeth,
            planet_teeth: s.planet_teeth,
        }),
    );
}

/// Planet `i` (0-based) at angle `psi`, with coordinates in its radial (x), tangential
/// (y) and axial (z) frame.
#[allow(clippy::too_many_arguments)]
fn add_planet(
    b: &mut Builder,
    s: &PlanetaryStage,
    at: &FieldPath,
    stage: usize,
    i: usize,
    psi: f64,
    carrier_radius: Option<f64>,
    planet_radius: Option<f64>,
    keep: [bool; 6],
) -> usize {
    let (e_r, e_t) = radial_tangential(psi);
    let frame = Matrix3::from_columns(&[e_r, e_t, Vector3::z()]);
    let origin = e_r * carrier_radius.unwrap_or(1.0);
    let name = format!("{}.planet{}", s.name, i + 1);
    let body = b.add_body(name, stage, Role::Planet(i + 1), frame, origin, planet_radius);
    let m = masses(&s.planet);
    for local in (0..6).filter(|&l| keep[l]) {
        let support = at.key("planet").key("bearing").key(bearing_values(&s.planet)[local].1);
        b.add_dof(
            body,
            local,
            STAGE_NAMES[local],
            m[local],
            local == RZ || local == V,
            support,
        );
    }
    body
}

fn radial_tangential(psi: f64) -> (Vector3<f64>, Vector3<f64>) {
    (
        Vector3::new(psi.cos(), psi.sin(), 0.0),
        Vector3::new(-psi.sin(), psi.cos(), 0.0),
    )
}

/// The planet's bearing on its carrier pin: translations relative to the carrier point
/// at the planet centre; tilts and spin about the pin relative to the carrier or the
/// ground (`options.planet_tilt_support`). Rotational springs are in rho units:
/// delta = R_p (angle_planet - angle_carrier).
fn planet_supports(
    b: &mut Builder,
    s: &PlanetaryStage,
    at: &FieldPath,
    carrier: usize,
    planet: usize,
    i: usize,
    r: &Radii,
) {
    let values = bearing_values(&s.planet);
    let frame = b.bodies[planet].frame;
    let pin = b.bodies[planet].origin_m;
    for local in [U, V, W] {
        let (k, key) = values[local];
        let direction = frame.column(local).into_owned();
        let deflection = Deflection::new()
            .add(&point_motion(&b.bodies[carrier], pin, direction), 1.0)
            .add(&point_motion(&b.bodies[planet], Vector3::zeros(), direction), -1.0)
            .finish();
        let name = format!("{}.planet{}.bearing.{}", s.name, i + 1, STAGE_NAMES[local]);
        b.add_spring(
            name,
            SpringGroup::Bearing,
            format!("{}.planet.bearing.{key}", s.name),
            k,
            deflection,
        );
    }
    let tilt_support = b.scenario.options.planet_tilt_support;
    for local in [RX, RY, RZ] {
        let (k, key) = values[local];
        if k == 0.0 || b.bodies[planet].dofs[local].is_none() {
            continue;
        }
        let axis = frame.column(local - RX).into_owned();
        let own = rotation_about(&b.bodies[planet], axis);
        let planet_radius = r.planet.unwrap_or(1.0);
        let mut deflection = Deflection::new().add(&own, planet_radius);
        let against_carrier = local == RZ || tilt_support == PlanetTiltSupport::Carrier;
        if against_carrier {
            match (r.planet, r.carrier) {
                (Some(rp), Some(_)) => {
                    deflection = deflection.add(&rotation_about(&b.bodies[carrier], axis), -rp);
                }
                _ => {
                    b.problems.push(Problem::new(
                        at.key("normal_module_m"),
                        format!(
                            "expected the planet and carrier radii (planet.radius_m and carrier.radius_m, or \
                             normal_module_m): the planet's {} spring acts against the carrier",
                            STAGE_NAMES[local]
                        ),
                    ));
                    continue;
                }
            }
        }
        let name = format!("{}.planet{}.bearing.{}", s.name, i + 1, STAGE_NAMES[local]);
        b.add_spring(
            name,
            SpringGroup::Bearing,
            format!("{}.planet.bearing.{key}", s.name),
            k,
            deflection.finish(),
        );
    }
}

/// Where planet n's meshes act.
struct MeshGeometry {
    psi: f64,
    transverse: f64,
    base_helix: f64,
    /// +1 for a right-hand sun, -1 for left.
    hand: f64,
}

/// A mesh's line-of-action vector b, sparse: (DOF index, coefficient) pairs.
type SparseVector = Vec<(usize, f64)>;

/// Sun-planet and ring-planet deflection vectors of one planet.
///
/// Sun mesh: the line of action is tangent to the sun base circle at angle
/// psi - a_t (Lin & Parker's psi_sn); its unit vector is
/// n = cos b_b t + h sin b_b z (helical: tilted out of the transverse plane by the base
/// helix angle, Eritenel & Parker 2009). Ring mesh: tangent at psi + a_t, with the
/// opposite axial component (the planet flank touching the ring has the other
/// inclination). Deflection = (motion of the sun / ring contact point - motion of the
/// planet contact point) . n; compression positive. Contact points lie in the mid plane.
fn mesh_vectors(b: &Builder, sun: usize, ring: usize, planet: usize, g: &MeshGeometry) -> (SparseVector, SparseVector) {
    let (cb, sb) = (g.base_helix.cos(), g.base_helix.sin());
    let radius = |body: usize| b.bodies[body].rho_radius_m.unwrap_or(1.0);
    let one_mesh = |gear: usize, angle: f64, axial: f64, planet_side: f64| {
        let (radial, tangent) = radial_tangential(angle);
        let n = tangent * cb + Vector3::z() * (axial * sb);
        let on_gear = radial * radius(gear);
        let on_planet = radial * (planet_side * radius(planet));
        Deflection::new()
            .add(&point_motion(&b.bodies[gear], on_gear, n), 1.0)
            .add(&point_motion(&b.bodies[planet], on_planet, n), -1.0)
            .finish()
    };
    let sun_mesh = one_mesh(sun, g.psi - g.transverse, g.hand, -1.0);
    let ring_mesh = one_mesh(ring, g.psi + g.transverse, -g.hand, 1.0);
    (sun_mesh, ring_mesh)
}
