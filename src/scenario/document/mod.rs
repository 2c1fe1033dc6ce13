//! A scenario's TOML text, parsed into a compact tree that refers back to the text.
//!
//! Why our own parser: the `toml` crate splits the whole file into tokens and events and
//! builds a tree of owned values with spans, 100-200 bytes per token at its peak; a text of
//! n bytes must cost a few times n. Here a table, an entry (`key = value`) or an element of
//! an array of tables is one [`Node`] of 20 bytes that stores offsets into the text, and an
//! array of plain values (numbers, strings, arrays of them: a bearing matrix, a speed table)
//! is one node however long it is: its values are read from the text when they are
//! deserialized ([`de`]). Keys and strings are decoded when read, so nothing of the text is
//! copied. `cargo bench --bench parser_memory` measures the peak: at most about 12 bytes
//! per byte of text, for a text of nothing but short keys.
//!
//! The grammar is TOML 1.1 (<https://toml.io/en/v1.1.0>), all of it: [`lex`] has the tokens,
//! [`parse`] the tables (headers, arrays of tables, dotted keys, inline tables) and the rules
//! on defining a table twice. Every syntax error has the offset it is at and says what was
//! expected.

pub mod de;
pub mod lex;
mod parse;

use std::borrow::Cow;

pub use lex::SyntaxError;

/// An index into [`Document`]'s nodes.
pub type NodeId = u32;

/// No node (the end of a list, an element's missing key).
const NONE: u32 = u32::MAX;

/// What a node holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    /// A scalar or an array of plain values: its value is read from the text at [`Node::at`].
    Text,
    /// An array written in place (`[...]`) that holds an inline table: its elements are nodes.
    InlineArray,
    /// An array of tables (`[[name]]`): its elements are the tables, one per header.
    ArrayOfTables,
    /// A table, and how it came to be.
    Table(Origin),
}

/// How a table was defined: the rules on extending it depend on it (TOML 1.1, "Table").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Origin {
    Root,
    /// By its header, `[name]`, or as an element of an array of tables.
    Header,
    /// As the parent of a header's table (`a` in `[a.b]`): a header may still define it.
    Implicit,
    /// By a dotted key (`a` in `a.b = 1`): more dotted keys may add to it, headers may not.
    Dotted,
    /// In place, `{ ... }`: closed, nothing may add to it.
    Inline,
}

/// A table, an entry of one, or an element of an array of tables or inline array.
#[derive(Debug, Clone, Copy)]
pub struct Node {
    /// Where the value is: the first byte of a scalar or plain array, the `[` of an inline
    /// array, the `{` of an inline table, the `[` of the header that defined a table (for
    /// a table made by a dotted key, that key).
    pub at: u32,
    /// The first byte of the key that names this node in its table (`NONE` for an
    /// element of an array or the root).
    key: u32,
    /// The next node of the same table or array.
    next: u32,
    /// A container's first child (children keep the order of the text).
    first: u32,
    pub kind: Kind,
}

/// A value of the document: a node, or a value inside a plain array (read from the text).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Value {
    Node(NodeId),
    /// A scalar or plain array at this byte offset.
    Text(usize),
}

/// A parsed TOML text.
pub struct Document<'s> {
    pub text: &'s str,
    nodes: Vec<Node>,
}

impl<'s> Document<'s> {
    /// Parses `text`, or the first syntax error in it. The text must be free of the control
    /// characters TOML forbids (`scenario::load_str` refuses them before, with their place);
    /// here they are refused only where the grammar meets them.
    pub fn parse(text: &'s str) -> Result<Self, SyntaxError> {
        parse::parse(text)
    }

    /// The root table.
    pub fn root(&self) -> Value {
        Value::Node(0)
    }

    /// The node `id`.
    pub fn node(&self, id: NodeId) -> &Node {
        &self.nodes[id as usize]
    }

    /// The byte offset where `value` is (see [`Node::at`]).
    pub fn offset(&self, value: Value) -> usize {
        match value {
            Value::Node(id) => self.node(id).at as usize,
            Value::Text(at) => at,
        }
    }

    /// The byte offset of the key that names node `id` in its table, if it has one.
    pub fn key_offset(&self, id: NodeId) -> Option<usize> {
        let key = self.node(id).key;
        (key != NONE).then_some(key as usize)
    }

    /// The decoded key of node `id`, if it has one.
    pub fn key(&self, id: NodeId) -> Option<Cow<'s, str>> {
        self.key_offset(id).map(|at| lex::key_value(self.text, at))
    }

    /// The children of node `id`, in the order of the text.
    pub fn children(&self, id: NodeId) -> impl Iterator<Item = NodeId> + '_ {
        let mut next = self.node(id).first;
        std::iter::from_fn(move || {
            let current = next;
            (current != NONE).then(|| {
                next = self.node(current).next;
                current
            })
        })
    }

    /// What `value` is.
    pub fn shape(&self, value: Value) -> Shape {
        match value {
            Value::Node(id) => match self.node(id).kind {
                Kind::Text => self.shape(Value::Text(self.node(id).at as usize)),
                Kind::Table(_) => Shape::Table(id),
                Kind::InlineArray | Kind::ArrayOfTables => Shape::NodeArray(id),
            },
            Value::Text(at) if self.text.as_bytes().get(at) == Some(&b'[') => Shape::TextArray(at),
            Value::Text(at) => match lex::scalar_end(self.text.as_bytes(), at) {
                Ok((end, kind)) => Shape::Scalar { kind, at, end },
                // Not reached for a parsed document: its every value was checked.
                Err(_) => Shape::Scalar {
                    kind: lex::ScalarKind::String,
                    at,
                    end: at,
                },
            },
        }
    }

    /// The value a node holds (a scalar's or plain array's node is its text).
    pub fn value(&self, id: NodeId) -> Value {
        match self.node(id).kind {
            Kind::Text => Value::Text(self.node(id).at as usize),
            _ => Value::Node(id),
        }
    }

    /// The value under `key` in the table `value`.
    pub fn get(&self, value: Value, key: &str) -> Option<Value> {
        match self.shape(value) {
            Shape::Table(id) => self
                .children(id)
                .find(|&child| self.key(child).as_deref() == Some(key))
                .map(|child| self.value(child)),
            _ => None,
        }
    }

    /// The elements of the array `value` (none for a value that is not an array).
    pub fn elements(&self, value: Value) -> Box<dyn Iterator<Item = Value> + '_> {
        match self.shape(value) {
            Shape::NodeArray(id) => Box::new(self.children(id).map(|c| self.value(c))),
            Shape::TextArray(at) => Box::new(self.text_items(at).map(Value::Text)),
            _ => Box::new(std::iter::empty()),
        }
    }

    /// The element `index` of the array `value`.
    pub fn index(&self, value: Value, index: usize) -> Option<Value> {
        self.elements(value).nth(index)
    }

    /// The offsets of the values of the plain array whose `[` is at `at`.
    pub fn text_items(&self, at: usize) -> TextItems<'_> {
        TextItems {
            text: self.text.as_bytes(),
            at: at + 1,
            first: true,
        }
    }
}

/// What a value is, for reading it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shape {
    Scalar {
        kind: lex::ScalarKind,
        at: usize,
        end: usize,
    },
    /// A plain array whose `[` is at this offset.
    TextArray(usize),
    /// An inline array holding tables, or an array of tables.
    NodeArray(NodeId),
    Table(NodeId),
}

/// The values of a plain array, read from the (already checked) text.
pub struct TextItems<'t> {
    text: &'t [u8],
    /// Just past the `[` (`first`) or past the previous value.
    at: usize,
    first: bool,
}

impl Iterator for TextItems<'_> {
    type Item = usize;

    fn next(&mut self) -> Option<usize> {
        match lex::array_next(self.text, self.at, self.first) {
            Ok(lex::ArrayStep::Item(item)) => {
                self.first = false;
                self.at = lex::plain_value_end(self.text, item).ok().flatten()?;
                Some(item)
            }
            _ => None,
        }
    }
}
