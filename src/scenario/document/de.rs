//! serde over a [`Document`]: a scenario's types are read straight from the tree and the
//! text, with no tree of owned values between. Strings without escapes are borrowed from
//! the text.
//!
//! Every error carries the offset of the value it is about: a value of the wrong type (its
//! first byte), an unknown key (the key), a missing key (the table's header or `{`).

use std::borrow::Cow;
use std::fmt;

use serde::de::value::{BorrowedStrDeserializer, StringDeserializer};
use serde::de::{self, DeserializeSeed, MapAccess, SeqAccess, Unexpected, Visitor};

use super::lex::{self, ScalarKind};
use super::{Document, NodeId, Shape, Value};

/// What went wrong reading a value, and where.
#[derive(Debug, Clone, PartialEq)]
pub struct Error {
    pub message: String,
    /// The byte offset of the value, key or table it is about.
    pub at: Option<usize>,
}

impl Error {
    /// This error, placed at `at` unless a deeper value placed it already.
    fn or_at(mut self, at: usize) -> Self {
        self.at.get_or_insert(at);
        self
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for Error {}

impl de::Error for Error {
    fn custom<T: fmt::Display>(message: T) -> Self {
        Self {
            message: message.to_string(),
            at: None,
        }
    }
}

/// Reads a `T` from the document's root table.
pub fn from_document<'s, T: de::Deserialize<'s>>(document: &Document<'s>) -> Result<T, Error> {
    T::deserialize(ValueDeserializer {
        document,
        value: document.root(),
    })
}

/// One value of the document, to be read as whatever the caller's type asks.
struct ValueDeserializer<'d, 's> {
    document: &'d Document<'s>,
    value: Value,
}

impl<'d, 's> ValueDeserializer<'d, 's> {
    fn at(&self) -> usize {
        self.document.offset(self.value)
    }

    /// The decoded string, if the value is one.
    fn string(&self) -> Option<Cow<'s, str>> {
        match self.document.shape(self.value) {
            Shape::Scalar {
                kind: ScalarKind::String,
                at,
                ..
            } => Some(lex::string_value(self.document.text, at)),
            _ => None,
        }
    }
}

impl<'de> de::Deserializer<'de> for ValueDeserializer<'_, 'de> {
    type Error = Error;

    fn deserialize_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, Error> {
        let document = self.document;
        let at = self.at();
        let result = match document.shape(self.value) {
            Shape::Scalar { kind, at, end } => {
                let token = &document.text.as_bytes()[at..end];
                match kind {
                    ScalarKind::String => match lex::string_value(document.text, at) {
                        Cow::Borrowed(s) => visitor.visit_borrowed_str(s),
                        Cow::Owned(s) => visitor.visit_string(s),
                    },
                    ScalarKind::Integer => match lex::integer_value(token) {
                        Some(n) => visitor.visit_i64(n),
                        None => Err(de::Error::custom("integer out of range")),
                    },
                    ScalarKind::Float => match lex::float_value(token) {
                        x if x.is_infinite() && !token.ends_with(b"inf") => Err(de::Error::custom(format!(
                            "`{}` is beyond the largest double-precision number (1.7976931348623157e308): expected \
                             a finite number",
                            String::from_utf8_lossy(token)
                        ))),
                        x => visitor.visit_f64(x),
                    },
                    ScalarKind::Boolean => visitor.visit_bool(token == b"true"),
                    ScalarKind::Datetime => Err(de::Error::invalid_type(Unexpected::Other("date or time"), &visitor)),
                }
            }
            Shape::TextArray(at) => {
                let len = document.text_items(at).count();
                let mut seq = Elements {
                    document,
                    items: Items::Text(document.text_items(at)),
                    len,
                    read: 0,
                };
                visitor.visit_seq(&mut seq).and_then(|v| seq.end().map(|()| v))
            }
            Shape::NodeArray(id) => {
                let len = document.children(id).count();
                let mut seq = Elements {
                    document,
                    items: Items::Nodes(Box::new(document.children(id))),
                    len,
                    read: 0,
                };
                visitor.visit_seq(&mut seq).and_then(|v| seq.end().map(|()| v))
            }
            Shape::Table(id) => visitor.visit_map(Entries {
                document,
                children: Box::new(document.children(id)),
                value: None,
            }),
        };
        result.map_err(|e| e.or_at(at))
    }

    /// A value that is present is `Some` (TOML has no null: an absent key is `None`).
    fn deserialize_option<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, Error> {
        visitor.visit_some(self)
    }

    /// An enum is written as its variant's name, a string.
    fn deserialize_enum<V: Visitor<'de>>(
        self,
        _name: &'static str,
        _variants: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, Error> {
        let at = self.at();
        let result = match self.string() {
            Some(Cow::Borrowed(s)) => visitor.visit_enum(BorrowedStrDeserializer::<Error>::new(s)),
            Some(Cow::Owned(s)) => visitor.visit_enum(StringDeserializer::<Error>::new(s)),
            None => return self.deserialize_any(visitor),
        };
        result.map_err(|e| e.or_at(at))
    }

    fn deserialize_newtype_struct<V: Visitor<'de>>(self, _name: &'static str, visitor: V) -> Result<V::Value, Error> {
        visitor.visit_newtype_struct(self)
    }

    fn deserialize_ignored_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, Error> {
        visitor.visit_unit()
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string
        bytes byte_buf unit unit_struct seq tuple tuple_struct map struct identifier
    }
}

/// The elements of an array: values in the text, or nodes.
enum Items<'d> {
    Text(super::TextItems<'d>),
    Nodes(Box<dyn Iterator<Item = NodeId> + 'd>),
}

struct Elements<'d, 's> {
    document: &'d Document<'s>,
    items: Items<'d>,
    len: usize,
    read: usize,
}

impl Elements<'_, '_> {
    /// An array longer than the type takes (a `[f64; 2]` given three numbers) is an error.
    fn end(&mut self) -> Result<(), Error> {
        if self.read < self.len {
            return Err(de::Error::invalid_length(self.len, &"fewer elements in the array"));
        }
        Ok(())
    }
}

impl<'de> SeqAccess<'de> for &mut Elements<'_, 'de> {
    type Error = Error;

    fn next_element_seed<T: DeserializeSeed<'de>>(&mut self, seed: T) -> Result<Option<T::Value>, Error> {
        let value = match &mut self.items {
            Items::Text(items) => items.next().map(Value::Text),
            Items::Nodes(nodes) => nodes.next().map(|id| self.document.value(id)),
        };
        let Some(value) = value else {
            return Ok(None);
        };
        self.read += 1;
        seed.deserialize(ValueDeserializer {
            document: self.document,
            value,
        })
        .map(Some)
    }

    fn size_hint(&self) -> Option<usize> {
        Some(self.len - self.read)
    }
}

/// The entries of a table, in the order of the text.
struct Entries<'d, 's> {
    document: &'d Document<'s>,
    children: Box<dyn Iterator<Item = NodeId> + 'd>,
    /// The entry whose key was read last.
    value: Option<NodeId>,
}

impl<'de> MapAccess<'de> for Entries<'_, 'de> {
    type Error = Error;

    fn next_key_seed<K: DeserializeSeed<'de>>(&mut self, seed: K) -> Result<Option<K::Value>, Error> {
        let Some(child) = self.children.next() else {
            return Ok(None);
        };
        self.value = Some(child);
        let at = self
            .document
            .key_offset(child)
            .unwrap_or(self.document.node(child).at as usize);
        let key = self.document.key(child).unwrap_or_default();
        let result = match key {
            Cow::Borrowed(s) => seed.deserialize(BorrowedStrDeserializer::<Error>::new(s)),
            Cow::Owned(s) => seed.deserialize(StringDeserializer::<Error>::new(s)),
        };
        result.map(Some).map_err(|e| e.or_at(at))
    }

    fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> Result<V::Value, Error> {
        let child = self
            .value
            .take()
            .ok_or_else(|| de::Error::custom("a value was read before its key"))?;
        seed.deserialize(ValueDeserializer {
            document: self.document,
            value: self.document.value(child),
        })
    }
}
