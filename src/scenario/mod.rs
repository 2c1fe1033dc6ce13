//! Scenario files: the TOML description of a transmission, parsed and validated.
//!
//! [`load_file`] reads, parses ([`document`], into the types of [`schema`]) and validates
//! ([`validate`]) a scenario and locates every problem in the file ([`locate`]). No physics
//! lives here.

pub mod document;
pub mod error;
pub mod locate;
pub mod path;
pub mod prescan;
pub mod ranges;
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

/// The largest scenario file read (1 MiB; the largest shipped one is 9 KB); a larger file is
/// refused before it is read whole. Byte offsets in the parsed document fit 32 bits.
pub const MAX_FILE_BYTES: usize = 1 << 20;

/// An error report lists at most this many problems, then says how many more there are.
pub const MAX_REPORTED: usize = 20;

impl Source {
    /// Locates problems in this source (the text is parsed once for all of them).
    pub fn locate(&self, problems: Vec<Problem>) -> Vec<Located> {
        locate_in(&locate::Locator::new(&self.text), problems)
    }

    /// The error that rejects this scenario for `problems`: the first [`MAX_REPORTED`]
    /// located, the rest counted.
    pub fn invalid(&self, problems: Vec<Problem>) -> ScenarioError {
        self.invalid_in(&locate::Locator::new(&self.text), problems)
    }

    /// [`Source::invalid`], located by `locator` (a parse of this source's text).
    fn invalid_in(&self, locator: &locate::Locator<'_>, mut problems: Vec<Problem>) -> ScenarioError {
        let omitted = problems.len().saturating_sub(MAX_REPORTED);
        problems.truncate(MAX_REPORTED);
        ScenarioError::Invalid {
            file: self.file.clone(),
            problems: locate_in(locator, problems),
            omitted,
        }
    }
}

/// `problems`, each with its place from `locator`.
fn locate_in(locator: &locate::Locator<'_>, problems: Vec<Problem>) -> Vec<Located> {
    problems
        .into_iter()
        .map(|problem| {
            let location = locator.locate(&problem.path);
            Located { problem, location }
        })
        .collect()
}

/// A parsed, validated scenario with its source and warnings.
#[derive(Debug, Clone)]
pub struct Loaded {
    pub scenario: Scenario,
    pub source: Source,
    pub warnings: Vec<Located>,
}

/// Reads and validates the scenario at `path`. Text that is not UTF-8 is rejected at its
/// first bad byte, with line and column.
pub fn load_file(path: &Path) -> Result<Loaded, ScenarioError> {
    use std::io::Read as _;
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(MAX_FILE_BYTES as u64 + 1).read_to_end(&mut bytes))
        .map_err(|e| ScenarioError::Read {
            file: path.to_path_buf(),
            reason: e.to_string(),
        })?;
    load_bytes(path, bytes)
}

/// Decodes (UTF-8, with the errors [`load_file`] gives) and validates the scenario `bytes`,
/// reported as coming from `file`.
pub fn load_bytes(file: &Path, bytes: Vec<u8>) -> Result<Loaded, ScenarioError> {
    too_large(file, bytes.len())?;
    let text = decode(file, bytes)?;
    load_str(file, text)
}

/// The file's bytes as UTF-8 text (a UTF-8 byte-order mark is allowed), or where they stop
/// being UTF-8 and what was expected.
fn decode(file: &Path, bytes: Vec<u8>) -> Result<String, ScenarioError> {
    let at = |bytes: &[u8], offset: usize, message: String| {
        // The valid prefix locates the bad byte.
        let prefix = std::str::from_utf8(&bytes[..offset]).unwrap_or_default();
        ScenarioError::Syntax {
            file: file.to_path_buf(),
            location: Some(locate::line_column(prefix, offset)),
            field: None,
            message,
        }
    };
    if bytes.starts_with(&[0xff, 0xfe]) || bytes.starts_with(&[0xfe, 0xff]) {
        return Err(at(
            &bytes,
            0,
            "the file starts with a UTF-16 byte-order mark: expected UTF-8 text (TOML is UTF-8; save the file as \
             UTF-8)"
                .to_string(),
        ));
    }
    String::from_utf8(bytes).map_err(|e| {
        let utf8 = e.utf8_error();
        let offset = utf8.valid_up_to();
        let bytes = e.as_bytes();
        let bad = &bytes[offset..(offset + utf8.error_len().unwrap_or(bytes.len() - offset)).min(offset + 4)];
        let hex: Vec<String> = bad.iter().map(|b| format!("0x{b:02X}")).collect();
        at(
            bytes,
            offset,
            format!(
                "byte {} is not UTF-8 text: expected UTF-8 (TOML is UTF-8; save the file as UTF-8)",
                hex.join(" ")
            ),
        )
    })
}

/// A file of `len` bytes is refused beyond [`MAX_FILE_BYTES`].
fn too_large(file: &Path, len: usize) -> Result<(), ScenarioError> {
    if len <= MAX_FILE_BYTES {
        return Ok(());
    }
    Err(ScenarioError::Syntax {
        file: file.to_path_buf(),
        location: None,
        field: None,
        message: format!(
            "the file is larger than {} MiB: expected a scenario of at most {} bytes (a gearbox of many stages \
             takes some 10 KB)",
            MAX_FILE_BYTES >> 20,
            MAX_FILE_BYTES
        ),
    })
}

/// The first character that TOML allows nowhere in a file, not even in comments or strings:
/// the control characters other than tab, line feed and the carriage return of a CRLF
/// line end (a control character in a string is written as an escape, e.g. `\u0007`).
fn forbidden_character(text: &str) -> Option<(usize, char)> {
    let mut chars = text.char_indices().peekable();
    while let Some((i, c)) = chars.next() {
        let allowed = match c {
            '\t' | '\n' => true,
            '\r' => chars.peek().is_some_and(|&(_, next)| next == '\n'),
            c => !c.is_control(),
        };
        if !allowed {
            return Some((i, c));
        }
    }
    None
}

/// The scenario in `source`'s text and the document it was read from (kept to locate
/// validation's problems), or the first syntax or type error, located and with the field it
/// sits in.
fn parse(source: &Source) -> Result<(Scenario, document::Document<'_>), ScenarioError> {
    let located = |at: usize, field: Option<FieldPath>, message: String| ScenarioError::Syntax {
        file: source.file.clone(),
        location: Some(locate::line_column(&source.text, at)),
        field: field.filter(|p| !p.0.is_empty()),
        message,
    };
    let doc = document::Document::parse(&source.text).map_err(|e| located(e.at, None, e.message))?;
    match document::de::from_document(&doc) {
        Ok(scenario) => Ok((scenario, doc)),
        Err(e) => {
            let at = e.at.unwrap_or(0);
            Err(located(at, Some(locate::path_in(&doc, at)), e.message))
        }
    }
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
    too_large(&source.file, source.text.len())?;
    if let Some((at, c)) = forbidden_character(&source.text) {
        return Err(ScenarioError::Syntax {
            file: source.file.clone(),
            location: Some(locate::line_column(&source.text, at)),
            field: None,
            message: format!(
                "control character U+{:04X} is not allowed in TOML: expected printable text, tabs and line ends \
                 (inside a string, write it as the escape \\u{:04X})",
                u32::from(c),
                u32::from(c)
            ),
        });
    }
    if let Some(excess) = prescan::excess(&source.text) {
        let (at, message) = match excess {
            prescan::Excess::Nesting(at) => (
                at,
                format!(
                    "arrays and inline tables nested more than {} deep: expected at most {} levels (a scenario's \
                     values nest 2 deep)",
                    prescan::MAX_NESTING,
                    prescan::MAX_NESTING
                ),
            ),
            prescan::Excess::Tokens(at) => (
                at,
                format!(
                    "more than {} tokens (keys, values, punctuation, line ends): expected a scenario of at most that \
                     many (the reference has about 3000)",
                    prescan::MAX_TOKENS
                ),
            ),
        };
        return Err(ScenarioError::Syntax {
            file: source.file.clone(),
            location: Some(locate::line_column(&source.text, at)),
            field: None,
            message,
        });
    }
    let (scenario, doc) = parse(&source)?;
    let findings = validate::validate(&scenario);
    // The parsed document locates the problems: the text is not parsed again.
    let locator = locate::Locator::with_document(&source.text, doc);
    if !findings.errors.is_empty() {
        return Err(source.invalid_in(&locator, findings.errors));
    }
    let warnings = locate_in(&locator, findings.warnings);
    drop(locator);
    Ok(Loaded {
        scenario,
        source,
        warnings,
    })
}
