//! Text to [`Document`]: the lines of a TOML file (table headers, `key = value`, comments),
//! the values (scalars, arrays, inline tables), and TOML's rules on tables: a table is
//! defined once, by its header or by dotted keys, an inline table or a value is closed, and
//! `[[name]]` appends to an array of tables.
//!
//! Every key is found through a hash map from (table, key), so a table of many keys or
//! many headers costs linear time; the map is dropped when the parse ends. While the parse
//! runs, a node's children are listed newest first (the last element of an array of tables
//! is the one a later header enters); the lists are turned to the text's order at the end.

use std::borrow::Cow;
use std::collections::HashMap;
use std::hash::{BuildHasher, BuildHasherDefault, Hasher, RandomState};

use super::lex::{self, SyntaxError};
use super::{Document, Kind, NONE, Node, NodeId, Origin};

/// Parses a whole text.
pub fn parse(text: &str) -> Result<Document<'_>, SyntaxError> {
    parse_with(text, RandomState::new())
}

/// Parses a whole text, hashing keys with `seed`.
fn parse_with<S: BuildHasher>(text: &str, seed: S) -> Result<Document<'_>, SyntaxError> {
    if text.len() >= NONE as usize {
        return Err(SyntaxError::new(
            0,
            "the text is 4 GiB or more: expected a scenario file",
        ));
    }
    let root = Node {
        at: 0,
        key: NONE,
        next: NONE,
        first: NONE,
        kind: Kind::Table(Origin::Root),
    };
    let mut parser = Parser {
        text,
        bytes: text.as_bytes(),
        nodes: vec![root],
        keys: HashMap::default(),
        seed,
    };
    parser.lines()?;
    let Parser { mut nodes, .. } = parser;
    in_text_order(&mut nodes);
    Ok(Document { text, nodes })
}

/// Every node's children, listed newest first, put in the order of the text.
fn in_text_order(nodes: &mut [Node]) {
    for parent in 0..nodes.len() {
        let (mut reversed, mut next) = (NONE, nodes[parent].first);
        while next != NONE {
            let after = nodes[next as usize].next;
            nodes[next as usize].next = reversed;
            reversed = next;
            next = after;
        }
        nodes[parent].first = reversed;
    }
}

/// The map's keys are hashes already: hashing them again would cost time for nothing.
#[derive(Default)]
struct Prehashed(u64);

impl Hasher for Prehashed {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.0 = self.0.rotate_left(8) ^ u64::from(b);
        }
    }
    fn write_u64(&mut self, n: u64) {
        self.0 = n;
    }
}

struct Parser<'s, S> {
    text: &'s str,
    bytes: &'s [u8],
    nodes: Vec<Node>,
    /// The hash of (table, decoded key) to that table and its child under the key: 16 bytes
    /// an entry. A hit is checked against the text; another key of the same hash (a 64-bit
    /// collision, never seen in practice) is found by walking the table's children.
    keys: HashMap<u64, (NodeId, NodeId), BuildHasherDefault<Prehashed>>,
    /// Seeds the hash afresh for every parse, so that no text can be made to collide.
    seed: S,
}

/// One part of a dotted key: where it is and its decoded name.
struct Segment<'s> {
    at: usize,
    name: Cow<'s, str>,
}

impl<'s, S: BuildHasher> Parser<'s, S> {
    /// The file line by line: a header, a `key = value`, or nothing, then a comment or not,
    /// then the line's end.
    fn lines(&mut self) -> Result<(), SyntaxError> {
        let mut table: NodeId = 0;
        let mut at = if self.text.starts_with('\u{feff}') { 3 } else { 0 };
        loop {
            at = lex::skip_blanks(self.bytes, at);
            let after = match self.bytes.get(at) {
                None => return Ok(()),
                Some(b'#' | b'\n' | b'\r') => "",
                Some(b'[') => {
                    (table, at) = self.header(at)?;
                    " after the table header"
                }
                Some(_) => {
                    at = self.key_value(table, at, 0)?;
                    " after the value (one `key = value` per line)"
                }
            };
            at = lex::skip_blanks(self.bytes, at);
            if self.bytes.get(at) == Some(&b'#') {
                at = lex::comment_end(self.bytes, at);
            }
            match lex::line_end(self.bytes, at) {
                Some(next) => at = next,
                None if at == self.bytes.len() => return Ok(()),
                None => {
                    return Err(SyntaxError::new(
                        at,
                        format!(
                            "expected the end of the line{after}, found {}",
                            lex::found(self.bytes, at)
                        ),
                    ));
                }
            }
        }
    }

    /// `[a.b]` or `[[a.b]]` at `at`: the table it opens and the offset past it.
    fn header(&mut self, at: usize) -> Result<(NodeId, usize), SyntaxError> {
        let array = self.bytes.get(at + 1) == Some(&b'[');
        let (segments, end) = self.dotted_key(at + if array { 2 } else { 1 })?;
        let close = if array { "]]" } else { "]" };
        if !self.bytes[end..].starts_with(close.as_bytes()) {
            return Err(SyntaxError::new(
                end,
                format!(
                    "expected `{close}` to close the table header, found {}",
                    lex::found(self.bytes, end)
                ),
            ));
        }
        let table = self.define_table(at, &segments, array)?;
        Ok((table, end + close.len()))
    }

    /// The table a header names: its parents are entered (made if absent, the last element
    /// of an array of tables), the last part is defined (or appended to its array).
    fn define_table(&mut self, header: usize, segments: &[Segment<'s>], array: bool) -> Result<NodeId, SyntaxError> {
        let (last, parents) = segments.split_last().expect("a dotted key has a part");
        let mut table = 0;
        for (depth, segment) in parents.iter().enumerate() {
            table = match self.child(table, segment) {
                None => self.add(table, Some(segment), Kind::Table(Origin::Implicit), header),
                Some(child) => match self.nodes[child as usize].kind {
                    Kind::Table(Origin::Inline) | Kind::Text | Kind::InlineArray => {
                        return Err(self.conflict(segment.at, &segments[..=depth], child, "a table to add a table to"));
                    }
                    Kind::Table(_) => child,
                    // Children are newest first while parsing: the first is the last table.
                    Kind::ArrayOfTables => self.nodes[child as usize].first,
                },
            };
        }
        let header_kind = Kind::Table(Origin::Header);
        match self.child(table, last) {
            None if array => {
                let tables = self.add(table, Some(last), Kind::ArrayOfTables, header);
                Ok(self.add(tables, None, header_kind, header))
            }
            None => Ok(self.add(table, Some(last), header_kind, header)),
            Some(tables) if array && self.nodes[tables as usize].kind == Kind::ArrayOfTables => {
                Ok(self.add(tables, None, header_kind, header))
            }
            Some(implicit) if !array && self.nodes[implicit as usize].kind == Kind::Table(Origin::Implicit) => {
                let node = &mut self.nodes[implicit as usize];
                node.kind = header_kind;
                node.at = header as u32;
                Ok(implicit)
            }
            Some(existing) => Err(self.conflict(
                header,
                segments,
                existing,
                if array {
                    "a new name for this array of tables"
                } else {
                    "each table's header once (write all its keys under the first one)"
                },
            )),
        }
    }

    /// `key = value` at `at` in `table` (a dotted key makes or enters the tables of its
    /// parts): the offset past the value.
    fn key_value(&mut self, table: NodeId, at: usize, depth: usize) -> Result<usize, SyntaxError> {
        let (segments, end) = self.dotted_key(at)?;
        if self.bytes.get(end) != Some(&b'=') {
            let name = dotted_name(&segments);
            return Err(SyntaxError::new(
                end,
                format!(
                    "expected `=` after the key `{name}`, found {}",
                    lex::found(self.bytes, end)
                ),
            ));
        }
        let (last, parents) = segments.split_last().expect("a dotted key has a part");
        let mut table = table;
        for (depth, segment) in parents.iter().enumerate() {
            table = match self.child(table, segment) {
                None => self.add(table, Some(segment), Kind::Table(Origin::Dotted), segment.at),
                Some(child) if self.nodes[child as usize].kind == Kind::Table(Origin::Dotted) => child,
                Some(child) => {
                    return Err(self.conflict(
                        segment.at,
                        &segments[..=depth],
                        child,
                        "a dotted key to extend only a table made by dotted keys",
                    ));
                }
            };
        }
        if let Some(existing) = self.child(table, last) {
            return Err(self.conflict(last.at, &segments, existing, "each key once in a table"));
        }
        let value = lex::skip_blanks(self.bytes, end + 1);
        self.value(table, Some(last), value, depth)
    }

    /// The parts of the dotted key at `at` (blanks allowed around it and its dots), and the
    /// offset past it and the blanks that follow.
    fn dotted_key(&self, at: usize) -> Result<(Vec<Segment<'s>>, usize), SyntaxError> {
        let mut segments = Vec::new();
        let mut at = lex::skip_blanks(self.bytes, at);
        loop {
            let end = lex::key_end(self.bytes, at)?;
            segments.push(Segment {
                at,
                name: lex::key_value(self.text, at),
            });
            at = lex::skip_blanks(self.bytes, end);
            if self.bytes.get(at) != Some(&b'.') {
                return Ok((segments, at));
            }
            at = lex::skip_blanks(self.bytes, at + 1);
        }
    }

    /// The value at `at`, added to `parent` under `key` (or as an array's element): the
    /// offset past it.
    fn value(
        &mut self,
        parent: NodeId,
        key: Option<&Segment<'s>>,
        at: usize,
        depth: usize,
    ) -> Result<usize, SyntaxError> {
        if depth > lex::MAX_DEPTH {
            return Err(lex::too_deep(at));
        }
        match self.bytes.get(at) {
            Some(b'{') => {
                let table = self.add(parent, key, Kind::Table(Origin::Inline), at);
                self.inline_table(table, at, depth)
            }
            Some(b'[') => {
                let end = match lex::plain_value_end(self.bytes, at).map_err(|e| self.in_array(e, at))? {
                    Some(end) => {
                        self.add(parent, key, Kind::Text, at);
                        end
                    }
                    None => {
                        let array = self.add(parent, key, Kind::InlineArray, at);
                        self.inline_array(array, at, depth).map_err(|e| self.in_array(e, at))?
                    }
                };
                Ok(end)
            }
            _ => {
                let (end, _) = lex::scalar_end(self.bytes, at)?;
                self.add(parent, key, Kind::Text, at);
                Ok(end)
            }
        }
    }

    /// `{ key = value, ... }`, its `{` at `at`: the offset past its `}`. Since TOML 1.1 it
    /// may span lines, hold comments and end with a comma.
    fn inline_table(&mut self, table: NodeId, at: usize, depth: usize) -> Result<usize, SyntaxError> {
        let mut at = lex::skip_blank_lines(self.bytes, at + 1);
        loop {
            if self.bytes.get(at) == Some(&b'}') {
                return Ok(at + 1);
            }
            at = self.key_value(table, at, depth + 1)?;
            at = lex::skip_blank_lines(self.bytes, at);
            match self.bytes.get(at) {
                Some(b',') => at = lex::skip_blank_lines(self.bytes, at + 1),
                Some(b'}') => return Ok(at + 1),
                _ => {
                    return Err(SyntaxError::new(
                        at,
                        format!(
                            "expected `,` or `}}` after a value of the inline table, found {}",
                            lex::found(self.bytes, at)
                        ),
                    ));
                }
            }
        }
    }

    /// `[ value, ... ]` that holds an inline table, its `[` at `at`: each value a node.
    fn inline_array(&mut self, array: NodeId, at: usize, depth: usize) -> Result<usize, SyntaxError> {
        let (mut at, mut first) = (at + 1, true);
        loop {
            match lex::array_next(self.bytes, at, first)? {
                lex::ArrayStep::End(end) => return Ok(end),
                lex::ArrayStep::Item(item) => {
                    at = self.value(array, None, item, depth + 1)?;
                    first = false;
                }
            }
        }
    }

    /// An error inside the array opened at `at`, told where the array opened (an array not
    /// closed makes the error show lines later); said once, for the innermost array.
    fn in_array(&self, mut error: SyntaxError, at: usize) -> SyntaxError {
        const OPENED: &str = " (in the array opened at line";
        if !error.message.contains(OPENED) {
            let (line, column) = self.line_column(at);
            error.message.push_str(&format!("{OPENED} {line}, column {column})"));
        }
        error
    }

    /// The 1-based line and column (in characters) of byte `at`, for a message that points
    /// elsewhere than where it is reported.
    fn line_column(&self, at: usize) -> (usize, usize) {
        let at = at.min(self.bytes.len());
        let line_start = self.bytes[..at].iter().rposition(|&b| b == b'\n').map_or(0, |p| p + 1);
        let line = self.bytes[..line_start].iter().filter(|&&b| b == b'\n').count() + 1;
        (line, self.text[line_start..at].chars().count() + 1)
    }

    /// The child of `table` named by `segment`.
    fn child(&self, table: NodeId, segment: &Segment<'s>) -> Option<NodeId> {
        let named = |child: NodeId| {
            let key = self.nodes[child as usize].key;
            key != NONE && lex::key_value(self.text, key as usize) == segment.name
        };
        match self.keys.get(&self.hash(table, &segment.name)) {
            None => None,
            Some(&(parent, child)) if parent == table && named(child) => Some(child),
            Some(_) => {
                let mut next = self.nodes[table as usize].first;
                while next != NONE {
                    if named(next) {
                        return Some(next);
                    }
                    next = self.nodes[next as usize].next;
                }
                None
            }
        }
    }

    fn hash(&self, table: NodeId, name: &str) -> u64 {
        self.seed.hash_one((table, name))
    }

    /// A new node at `at`, the last child of `parent`, named by `key`.
    fn add(&mut self, parent: NodeId, key: Option<&Segment<'s>>, kind: Kind, at: usize) -> NodeId {
        let id = self.nodes.len() as NodeId;
        self.nodes.push(Node {
            at: at as u32,
            key: key.map_or(NONE, |k| k.at as u32),
            next: self.nodes[parent as usize].first,
            first: NONE,
            kind,
        });
        self.nodes[parent as usize].first = id;
        if let Some(key) = key {
            // A collision keeps the first entry: the other key is found by the walk.
            let hash = self.hash(parent, &key.name);
            self.keys.entry(hash).or_insert((parent, id));
        }
        id
    }

    /// The error for `segments` naming `existing`, which cannot be what they ask for.
    fn conflict(&self, at: usize, segments: &[Segment<'s>], existing: NodeId, expected: &str) -> SyntaxError {
        let node = &self.nodes[existing as usize];
        let what = match node.kind {
            Kind::Text | Kind::InlineArray => "a value",
            Kind::ArrayOfTables => "an array of tables",
            Kind::Table(Origin::Inline) => "an inline table",
            Kind::Table(Origin::Dotted) => "a table made by dotted keys",
            Kind::Table(_) => "a table",
        };
        let expected = match node.kind {
            Kind::Table(Origin::Inline) => "its keys inside its braces: an inline table is closed where it is written",
            _ => expected,
        };
        let first = node.key.min(node.at) as usize;
        let (line, _) = self.line_column(first);
        SyntaxError::new(
            at,
            format!(
                "`{}` is already {what} (line {line}): expected {expected}",
                dotted_name(segments)
            ),
        )
    }
}

/// A dotted key as the messages write it.
fn dotted_name(segments: &[Segment<'_>]) -> String {
    let parts: Vec<&str> = segments.iter().map(|s| s.name.as_ref()).collect();
    parts.join(".")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Hashes every key to 0: every lookup after the first key collides.
    #[derive(Default)]
    struct Constant;

    impl Hasher for Constant {
        fn finish(&self) -> u64 {
            0
        }
        fn write(&mut self, _: &[u8]) {}
    }

    /// With every hash colliding the parser finds keys by walking the tables, and reads
    /// (and refuses) exactly what it does with real hashes.
    #[test]
    fn colliding_hashes_change_nothing() {
        let colliding = |text| parse_with(text, BuildHasherDefault::<Constant>::default());
        let text = "a = 1\nb.c = 2\nb.d = 3\n[e]\nf = 4\n[[g]]\nh = 5\n[g.i]\nj = 6\n[[g]]\nh = 7\n[e.k]\n";
        let (real, slow) = (parse(text).unwrap(), colliding(text).unwrap());
        let root = real.root();
        for path in [&["a"][..], &["b", "d"], &["e", "f"], &["e", "k"], &["g"]] {
            let find = |d: &Document<'_>| path.iter().try_fold(root, |v, k| d.get(v, k)).map(|v| d.offset(v));
            assert!(find(&real).is_some(), "{path:?}");
            assert_eq!(find(&real), find(&slow), "{path:?}");
        }
        assert_eq!(real.elements(real.get(root, "g").unwrap()).count(), 2);
        assert_eq!(slow.elements(slow.get(root, "g").unwrap()).count(), 2);
        for bad in ["a = 1\nb = 2\na = 3\n", "[x]\n[y]\n[x]\n", "b.c = 1\nb.c = 2\n"] {
            assert_eq!(parse(bad).err(), colliding(bad).err(), "{bad:?}");
            assert!(colliding(bad).is_err(), "{bad:?}");
        }
    }
}
