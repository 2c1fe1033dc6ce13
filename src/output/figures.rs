//! The modal energy figures (like the reference publication's figures 8-10): the
//! model's DOFs and springs grouped by body and kind, handed to [`super::plots`].

use std::path::{Path, PathBuf};

use super::plots::{EnergyFigure, ModeBars, PlotError, SlotGroup, write_energy_figure};
use super::report::{hz, stage_name};
use crate::modal::{ModalResult, Mode};
use crate::model::{Model, SpringGroup};

/// Consecutive runs of equal keys as named slot groups.
fn groups(keys: &[String]) -> Vec<SlotGroup> {
    let mut out: Vec<SlotGroup> = Vec::new();
    for (i, key) in keys.iter().enumerate() {
        match out.last_mut() {
            Some(g) if g.name == *key => g.slots.end = i + 1,
            _ => out.push(SlotGroup {
                name: key.clone(),
                slots: i..i + 1,
            }),
        }
    }
    out
}

fn title(model: &Model, m: &Mode) -> String {
    format!(
        "mode {}, {} Hz, {} {}",
        m.index,
        hz(m.frequency_hz),
        stage_name(model, m),
        m.class.as_str()
    )
}

/// Kinetic energy per DOF, grouped by body.
pub fn kinetic_figure(model: &Model, modes: &[&Mode]) -> EnergyFigure {
    let keys: Vec<String> = model.dofs.iter().map(|d| model.bodies[d.body].name.clone()).collect();
    EnergyFigure {
        quantity: "modal kinetic energy".into(),
        slot_labels: model
            .dofs
            .iter()
            .map(|d| d.name.rsplit('.').next().unwrap_or("").to_string())
            .collect(),
        groups: groups(&keys),
        modes: modes
            .iter()
            .map(|m| ModeBars {
                title: title(model, m),
                fractions: m.kinetic.clone(),
            })
            .collect(),
    }
}

/// Strain energy per spring, grouped by the body a bearing holds, or by kind.
pub fn strain_figure(model: &Model, modes: &[&Mode]) -> EnergyFigure {
    let key = |name: &str, group: SpringGroup| match group {
        SpringGroup::Bearing => name.split(".bearing").next().unwrap_or(name).to_string(),
        SpringGroup::Shaft => "shafts".to_string(),
        SpringGroup::Coupling => "couplings".to_string(),
        SpringGroup::Mesh => format!("{} meshes", name.split('.').next().unwrap_or("")),
    };
    let label = |name: &str, group: SpringGroup| match group {
        SpringGroup::Bearing | SpringGroup::Mesh => name.rsplit('.').next().unwrap_or(name).to_string(),
        _ => name.trim_start_matches("coupling.").to_string(),
    };
    let keys: Vec<String> = model.springs.iter().map(|s| key(&s.name, s.group)).collect();
    EnergyFigure {
        quantity: "modal strain energy".into(),
        slot_labels: model.springs.iter().map(|s| label(&s.name, s.group)).collect(),
        groups: groups(&keys),
        modes: modes
            .iter()
            .map(|m| ModeBars {
                title: title(model, m),
                fractions: m.strain.clone(),
            })
            .collect(),
    }
}

/// Writes kinetic and strain figures for modes `first..=last` (1-based), `per_figure`
/// modes to a PNG; returns the files written.
pub fn write_mode_figures(
    dir: &Path,
    model: &Model,
    modal: &ModalResult,
    first: usize,
    last: usize,
    per_figure: usize,
) -> Result<Vec<PathBuf>, PlotError> {
    std::fs::create_dir_all(dir).map_err(|e| PlotError::Write {
        path: dir.to_path_buf(),
        reason: e.to_string(),
    })?;
    let chosen: Vec<&Mode> = modal
        .modes
        .iter()
        .filter(|m| m.index >= first && m.index <= last)
        .collect();
    let mut written = Vec::new();
    for chunk in chosen.chunks(per_figure.max(1)) {
        let (a, b) = (chunk[0].index, chunk[chunk.len() - 1].index);
        let kinetic = dir.join(format!("kinetic_modes_{a:02}-{b:02}.png"));
        write_energy_figure(&kinetic, &kinetic_figure(model, chunk))?;
        let strain = dir.join(format!("strain_modes_{a:02}-{b:02}.png"));
        write_energy_figure(&strain, &strain_figure(model, chunk))?;
        written.extend([kinetic, strain]);
    }
    Ok(written)
}
