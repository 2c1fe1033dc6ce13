//! A TOML value as both our parser (`geardyn::scenario::document`) and the `toml` crate read
//! it, to compare the two: shared by `tests/toml_document.rs` and the fuzz target
//! `fuzz/fuzz_targets/toml_document.rs` (each includes this file by its path).

use std::collections::BTreeMap;

use geardyn::scenario::document::{Document, Shape, Value, lex};

/// A TOML value as both parsers can be compared on.
#[derive(Debug, Clone, PartialEq)]
pub enum Tree {
    Str(String),
    Int(i64),
    /// The bits of the float (NaNs compare equal whatever their sign and payload).
    Float(u64),
    Bool(bool),
    /// A date or time as written, with the separators normalised (`T`, `Z`).
    Date(String),
    Array(Vec<Tree>),
    Table(BTreeMap<String, Tree>),
}

pub fn float(x: f64) -> Tree {
    Tree::Float(if x.is_nan() { f64::NAN.to_bits() } else { x.to_bits() })
}

/// What our parser read, or `None` if it refused the text. A float beyond f64 is a refusal:
/// the deserializer refuses it where the `toml` crate's parser does.
pub fn ours(text: &str) -> Option<Tree> {
    let document = Document::parse(text).ok()?;
    tree(&document, document.root())
}

fn tree(document: &Document<'_>, value: Value) -> Option<Tree> {
    Some(match document.shape(value) {
        Shape::Scalar { kind, at, end } => {
            let token = &document.text[at..end];
            match kind {
                lex::ScalarKind::String => Tree::Str(lex::string_value(document.text, at).into_owned()),
                lex::ScalarKind::Integer => Tree::Int(lex::integer_value(token.as_bytes())?),
                lex::ScalarKind::Float => {
                    let x = lex::float_value(token.as_bytes());
                    if x.is_infinite() && !token.ends_with("inf") {
                        return None;
                    }
                    float(x)
                }
                lex::ScalarKind::Boolean => Tree::Bool(token == "true"),
                lex::ScalarKind::Datetime => Tree::Date(normal_date(token)),
            }
        }
        Shape::TextArray(_) | Shape::NodeArray(_) => Tree::Array(
            document
                .elements(value)
                .map(|v| tree(document, v))
                .collect::<Option<_>>()?,
        ),
        Shape::Table(id) => Tree::Table(
            document
                .children(id)
                .map(|c| Some((document.key(c)?.into_owned(), tree(document, document.value(c))?)))
                .collect::<Option<_>>()?,
        ),
    })
}

/// What the `toml` crate read, or `None` if it refused the text.
pub fn oracle(text: &str) -> Option<Tree> {
    fn convert(value: toml::Value) -> Tree {
        match value {
            toml::Value::String(s) => Tree::Str(s),
            toml::Value::Integer(n) => Tree::Int(n),
            toml::Value::Float(x) => float(x),
            toml::Value::Boolean(b) => Tree::Bool(b),
            toml::Value::Datetime(d) => Tree::Date(normal_date(&d.to_string())),
            toml::Value::Array(a) => Tree::Array(a.into_iter().map(convert).collect()),
            toml::Value::Table(t) => Tree::Table(t.into_iter().map(|(k, v)| (k, convert(v))).collect()),
        }
    }
    toml::from_str::<toml::Table>(text)
        .ok()
        .map(|t| convert(toml::Value::Table(t)))
}

/// A date as written, with `t` and the space between date and time as `T`, `z` as `Z`, and
/// the seconds that TOML 1.1 lets a time leave out as `:00`.
pub fn normal_date(token: &str) -> String {
    let mut s: String = token
        .char_indices()
        .map(|(i, c)| match c {
            't' | ' ' if i == 10 => 'T',
            'z' => 'Z',
            c => c,
        })
        .collect();
    // The time part: after the `T`, or all of a local time.
    let time_start = if s.len() > 10 && s.as_bytes()[10] == b'T' {
        11
    } else if s.as_bytes().get(2) == Some(&b':') {
        0
    } else {
        return s;
    };
    if s.len() == time_start + 5 || !matches!(s.as_bytes().get(time_start + 5), Some(b':')) {
        s.insert_str(time_start + 5, ":00");
    }
    s
}
