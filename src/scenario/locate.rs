//! From a field path to its line and column in the scenario's TOML text.
//!
//! Uses the `toml` crate's spanned document. A field that is absent (a required value
//! left out, or a default that does not fit) is located at the nearest enclosing table
//! that is present, so the user still lands in the right place.

use toml::de::{DeTable, DeValue};

use super::error::Location;
use super::path::{FieldPath, Segment};

/// The span (byte range) of the deepest present prefix of `path`.
pub fn span_of(source: &str, path: &FieldPath) -> Option<std::ops::Range<usize>> {
    let root = DeTable::parse(source).ok()?;
    let root_span = root.span();
    let root = DeValue::Table(root.into_inner());
    let mut current = &root;
    let mut best = root_span;
    for segment in &path.0 {
        let next = match segment {
            Segment::Key(k) => current.get(k.as_str()),
            Segment::Index(i) => current.get(*i),
        };
        match next {
            Some(value) => {
                best = value.span();
                current = value.get_ref();
            }
            None => break,
        }
    }
    Some(best)
}

/// 1-based line and column of byte `offset` in `source`.
pub fn line_column(source: &str, offset: usize) -> Location {
    let offset = offset.min(source.len());
    let before = &source[..offset];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let column = before[line_start..].chars().count() + 1;
    Location { line, column }
}

/// Location of a field path in `source`, if the source is TOML at all.
pub fn locate(source: &str, path: &FieldPath) -> Option<Location> {
    span_of(source, path).map(|span| line_column(source, span.start))
}
