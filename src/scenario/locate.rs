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

/// The path of the field at byte `offset`: names the field a type error, an unknown key
/// or a missing key sits in. Table spans cover only their headers, so the search takes,
/// at each level, the last entry that starts at or before `offset`.
pub fn path_at(source: &str, offset: usize) -> Option<FieldPath> {
    let root = DeTable::parse(source).ok()?;
    let mut path = FieldPath::root();
    let mut current = DeValue::Table(root.into_inner());
    loop {
        let next = match &current {
            DeValue::Table(table) => table
                .iter()
                .map(|(k, v)| (path.key(k.get_ref()), v, k.span().start.min(v.span().start)))
                .filter(|entry| entry.2 <= offset)
                .max_by_key(|entry| entry.2),
            DeValue::Array(array) => array
                .iter()
                .enumerate()
                .map(|(i, v)| (path.index(i), v, v.span().start))
                .filter(|entry| entry.2 <= offset)
                .max_by_key(|entry| entry.2),
            _ => None,
        };
        let Some((next_path, value, entry_start)) = next else {
            return Some(path);
        };
        if !matches!(value.get_ref(), DeValue::Table(_) | DeValue::Array(_)) {
            // A scalar: the field itself if the offset is on its line, else its table.
            let same_line = source.get(entry_start..offset).is_some_and(|text| !text.contains('\n'));
            return Some(if same_line { next_path } else { path });
        }
        path = next_path;
        current = value.get_ref().clone();
    }
}
