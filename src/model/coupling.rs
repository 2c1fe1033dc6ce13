//! Couplings: a torsional or an axial spring between two named DOFs of different stages.
//!
//! Torsional: delta = angle_a - angle_b (rad), rho coordinates turned into angles with
//! their body's radius; axial: delta = x_a - x_b (m). Positive rotations of the joined
//! bodies are taken in the same sense (the stages share their axis).

use super::{Builder, SpringGroup};
use crate::scenario::{Coupling, FieldPath, Problem};

pub fn build(b: &mut Builder, c: &Coupling, at: &FieldPath) {
    let mut coefficients = Vec::with_capacity(2);
    for (side, name) in c.dofs.iter().enumerate() {
        let path = at.key("dofs").index(side);
        let Some(index) = b.dof_named(name) else {
            let known: Vec<&str> = b
                .dofs
                .iter()
                .map(|d| d.name.as_str())
                .filter(|n| {
                    n.ends_with("rho_z")
                        || n.ends_with(".w")
                        || n.ends_with("theta")
                        || n.ends_with(".z")
                })
                .collect();
            b.problems.push(Problem::new(path, format!("expected the name of a DOF, found {name:?}; DOFs that couplings usually join: {}", known.join(", "))));
            return;
        };
        let dof = &b.dofs[index];
        let body = &b.bodies[dof.body];
        let sign = if side == 0 { 1.0 } else { -1.0 };
        match (
            c.torsional_stiffness_n_m_per_rad.is_some(),
            dof.is_rotation(),
        ) {
            (true, true) => {
                if body.rho_radius_m.is_none() && name.contains(".rho_") {
                    b.problems.push(Problem::new(path, format!("expected a body with a known radius: {name} is R * angle and the torsional coupling needs the angle; give the body's radius_m or the stage's normal_module_m")));
                    return;
                }
                coefficients.push((index, sign * body.angle_per_coordinate()));
            }
            (false, false) => coefficients.push((index, sign)),
            (true, false) => {
                b.problems.push(Problem::new(path, format!("expected a rotation DOF for a torsional coupling, found the translation {name:?}")));
                return;
            }
            (false, true) => {
                b.problems.push(Problem::new(path, format!("expected a translation DOF for an axial coupling, found the rotation {name:?}")));
                return;
            }
        }
    }
    if b.dofs[coefficients[0].0].body == b.dofs[coefficients[1].0].body {
        b.problems.push(Problem::new(
            at.key("dofs"),
            "expected DOFs of two different bodies",
        ));
        return;
    }
    let k = c
        .torsional_stiffness_n_m_per_rad
        .or(c.axial_stiffness_n_per_m)
        .unwrap_or(0.0);
    b.add_spring(
        format!("coupling.{}", c.name),
        SpringGroup::Coupling,
        format!("coupling.{}", c.name),
        k,
        coefficients,
    );
}
