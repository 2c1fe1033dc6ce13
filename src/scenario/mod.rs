//! Scenario files: the TOML description of a transmission, parsed and validated.
//!
//! [`load_file`] reads, parses ([`schema`]) and validates ([`validate`]) a scenario and
//! locates every problem in the file ([`locate`]). No physics lives here.

pub mod error;
pub mod locate;
pub mod path;
pub mod schema;
pub mod synthetic;
pub mod validate;

use std::path::{Path, PathBuf};

pub use error::{Located, Location, Problem, ScenarioError};
pub use path::FieldPath;
pub use schema::*;

/// The reference scenario (bucket wheel excavator gearbox), embedded in the binary.
pub const REFERENCE_TOML: &str = include_str!("../../scenarios/bucket_wheel_excavator.toml");
/// The name under which the embedded reference is reported.
pub const REFERENCE_FILE: &str = "scenarios/bucket_wheel_excavator.toml (embedded)";

/// The text of a scenario and the file it came from, kept to locate later problems
/// (those found while building the model) in it.
#[derive(Debug, Clone)]
pub struct Source {
    pub file: PathBuf,
    pub text: String,
}

impl Source {
    /// Locates problems in this source.
    pub fn locate(&self, problems: Vec<Problem>) -> Vec<Located> {
        problems
            .into_iter()
            .map(|problem| {
                let location = locate::locate(&self.text, &problem.path);
                Located { problem, location }
            })
            .collect()
    }

    /// The error that rejects this scenario for `problems`.
    pub fn invalid(&self, problems: Vec<Problem>) -> ScenarioError {
        ScenarioError::Invalid {
            file: self.file.clone(),
            problems: self.locate(problems),
        }
    }
}

/// A parsed, validated scenario with its source and warnings.
#[derive(Debug, Clone)]
pub struct Loaded {
    pub scenario: Scenario,
    pub source: Source,
    pub warnings: Vec<Located>,
}

/// Reads and validates the scenario at `path`.
pub fn load_file(path: &Path) -> Result<Loaded, ScenarioError> {
    let text = std::fs::read_to_string(path).map_err(|e| ScenarioError::Read {
        file: path.to_path_buf(),
        reason: e.to_string(),
    })?;
    load_str(path, text)
}

/// The embedded reference scenario.
pub fn load_reference() -> Result<Loaded, ScenarioError> {
    load_str(Path::new(REFERENCE_FILE), REFERENCE_TOML.to_string())
}

/// Parses and validates scenario `text`, reported as coming from `file`.
pub fn load_str(file: &Path, text: String) -> Result<Loaded, ScenarioError> {
    let source = Source {
        file: file.to_path_buf(),
        text,
    };
    let scenario: Scenario = toml::from_str(&source.text).map_err(|e| {
        let start = e.span().map(|s| s.start);
        let field = start
            .and_then(|at| locate::path_at(&source.text, at))
            .filter(|p| !p.0.is_empty());
        ScenarioError::Syntax {
            file: source.file.clone(),
            location: start.map(|at| locate::line_column(&source.text, at)),
            field,
            message: e.message().trim_end().to_string(),
        }
    })?;
    let findings = validate::validate(&scenario);
    if !findings.errors.is_empty() {
        return Err(source.invalid(findings.errors));
    }
    let warnings = source.locate(findings.warnings);
    Ok(Loaded {
        scenario,
        source,
        warnings,
    })
}
