//! From a field path to its line and column in the scenario's TOML text.
//!
//! Uses the parsed [`Document`], which keeps every value's offset. A field that is absent
//! (a required value left out, or a default that does not fit) is located at the nearest
//! enclosing table that is present, so the user still lands in the right place.

use super::document::{Document, Shape};
use super::error::Location;
use super::path::{FieldPath, Segment};

/// A scenario's text parsed once, to locate any number of field paths in it: each lookup
/// costs the entries on the path's tables (and a binary search for the line), not a parse
/// of the file.
pub struct Locator<'s> {
    source: &'s str,
    /// The document; `None` when the text is not TOML.
    document: Option<Document<'s>>,
    /// Byte offset of the start of every line.
    line_starts: Vec<usize>,
}

impl<'s> Locator<'s> {
    /// Parses `source` to locate paths in it.
    pub fn new(source: &'s str) -> Self {
        Self::from_parse(source, Document::parse(source).ok())
    }

    /// Locates paths in `source` through `document`, its parse.
    pub fn with_document(source: &'s str, document: Document<'s>) -> Self {
        Self::from_parse(source, Some(document))
    }

    fn from_parse(source: &'s str, document: Option<Document<'s>>) -> Self {
        let line_starts = std::iter::once(0)
            .chain(source.match_indices('\n').map(|(i, _)| i + 1))
            .collect();
        Self {
            source,
            document,
            line_starts,
        }
    }

    /// The byte offset of the deepest present prefix of `path`.
    pub fn offset_of(&self, path: &FieldPath) -> Option<usize> {
        let document = self.document.as_ref()?;
        let mut current = document.root();
        for segment in &path.0 {
            let next = match segment {
                Segment::Key(k) => document.get(current, k),
                Segment::Index(i) => document.index(current, *i),
            };
            match next {
                Some(value) => current = value,
                None => break,
            }
        }
        Some(document.offset(current))
    }

    /// 1-based line and column (in characters; a leading byte-order mark is not one) of
    /// byte `offset`.
    pub fn line_column(&self, offset: usize) -> Location {
        let offset = char_boundary(self.source, offset);
        let line = self.line_starts.partition_point(|&start| start <= offset);
        location(self.source, line, self.line_starts[line - 1], offset)
    }

    /// Location of a field path, if the source is TOML at all.
    pub fn locate(&self, path: &FieldPath) -> Option<Location> {
        self.offset_of(path).map(|at| self.line_column(at))
    }
}

/// 1-based line and column of byte `offset` in `source`.
pub fn line_column(source: &str, offset: usize) -> Location {
    // Only the text before the offset, nothing allocated: a hostile file may hold a
    // million line ends.
    let offset = char_boundary(source, offset);
    let before = &source[..offset];
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    location(source, before.matches('\n').count() + 1, line_start, offset)
}

/// `offset` moved back to the start of the character it falls in (and into the text).
fn char_boundary(source: &str, offset: usize) -> usize {
    let mut offset = offset.min(source.len());
    while !source.is_char_boundary(offset) {
        offset -= 1;
    }
    offset
}

/// The location of byte `offset` on line `line` (1-based) that starts at byte
/// `line_start`: the column counts characters, and a leading byte-order mark is not one.
fn location(source: &str, line: usize, mut line_start: usize, offset: usize) -> Location {
    if line_start == 0 && source.starts_with('\u{feff}') {
        line_start = '\u{feff}'.len_utf8().min(offset);
    }
    let column = source[line_start..offset].chars().count() + 1;
    Location { line, column }
}

/// The path of the field at byte `offset` of `document`: names the field a type error, an
/// unknown key or a missing key sits in. A table's entries are searched for the last one
/// that starts at or before `offset` (a table starts at its header, an entry at its key),
/// level by level.
pub fn path_in(document: &Document<'_>, offset: usize) -> FieldPath {
    let mut path = FieldPath::root();
    let mut current = document.root();
    loop {
        // The entry (a table's child, or an array's element and its index) that starts last
        // at or before the offset; its path is made only for it.
        let next = match document.shape(current) {
            Shape::Table(id) => document
                .children(id)
                .map(|child| {
                    let start = match document.shape(document.value(child)) {
                        Shape::Table(_) => document.node(child).at as usize,
                        _ => document.key_offset(child).unwrap_or(document.node(child).at as usize),
                    };
                    (Err(child), document.value(child), start)
                })
                .filter(|entry| entry.2 <= offset)
                .max_by_key(|entry| entry.2),
            Shape::NodeArray(_) | Shape::TextArray(_) => document
                .elements(current)
                .enumerate()
                .map(|(i, value)| (Ok(i), value, document.offset(value)))
                .filter(|entry| entry.2 <= offset)
                .max_by_key(|entry| entry.2),
            Shape::Scalar { .. } => None,
        };
        let Some((entry, value, entry_start)) = next else {
            return path;
        };
        let next_path = match entry {
            Ok(index) => path.index(index),
            Err(child) => path.key(&document.key(child).unwrap_or_default()),
        };
        if matches!(document.shape(value), Shape::Scalar { .. }) {
            // A scalar: the field itself if the offset is on its line, else its table.
            let same_line = document
                .text
                .get(entry_start..offset)
                .is_some_and(|text| !text.contains('\n'));
            return if same_line { next_path } else { path };
        }
        path = next_path;
        current = value;
    }
}
