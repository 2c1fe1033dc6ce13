//! Our TOML parser (`geardyn::scenario::document`) against the `toml` crate on arbitrary
//! text: both accept or both refuse it, and what both accept holds the same keys, arrays and
//! scalars. (A float beyond f64 is accepted by our parser and refused by its deserializer,
//! where the `toml` crate's parser refuses it; the comparison counts it as refused.)
//!
//! Run from the project root, seeded by the shipped scenarios:
//! `cargo +nightly fuzz run -s none toml_document fuzz/corpus-toml scenarios -- -dict=fuzz/scenario.dict`.
#![no_main]

use geardyn::scenario::document::{Document, Shape, Value, lex};
use libfuzzer_sys::fuzz_target;

/// A value as both parsers can be compared on: tables as sorted entries, floats by their
/// bits (all NaNs one), dates as written with `T`, `Z` and seconds made explicit.
#[derive(Debug, PartialEq)]
enum Tree {
    Str(String),
    Int(i64),
    Float(u64),
    Bool(bool),
    Date(String),
    Array(Vec<Tree>),
    Table(Vec<(String, Tree)>),
}

fn float(x: f64) -> Tree {
    Tree::Float(if x.is_nan() { f64::NAN.to_bits() } else { x.to_bits() })
}

fn normal_date(token: &str) -> String {
    let mut s: String = token
        .char_indices()
        .map(|(i, c)| match c {
            't' | ' ' if i == 10 => 'T',
            'z' => 'Z',
            c => c,
        })
        .collect();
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

fn ours(document: &Document<'_>, value: Value) -> Option<Tree> {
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
        Shape::TextArray(_) | Shape::NodeArray(_) => {
            Tree::Array(document.elements(value).map(|v| ours(document, v)).collect::<Option<_>>()?)
        }
        Shape::Table(id) => {
            let mut entries: Vec<(String, Tree)> = document
                .children(id)
                .map(|c| Some((document.key(c)?.into_owned(), ours(document, document.value(c))?)))
                .collect::<Option<_>>()?;
            entries.sort_by(|a, b| a.0.cmp(&b.0));
            Tree::Table(entries)
        }
    })
}

fn theirs(value: toml::Value) -> Tree {
    match value {
        toml::Value::String(s) => Tree::Str(s),
        toml::Value::Integer(n) => Tree::Int(n),
        toml::Value::Float(x) => float(x),
        toml::Value::Boolean(b) => Tree::Bool(b),
        toml::Value::Datetime(d) => Tree::Date(normal_date(&d.to_string())),
        toml::Value::Array(a) => Tree::Array(a.into_iter().map(theirs).collect()),
        toml::Value::Table(t) => {
            let mut entries: Vec<(String, Tree)> = t.into_iter().map(|(k, v)| (k, theirs(v))).collect();
            entries.sort_by(|a, b| a.0.cmp(&b.0));
            Tree::Table(entries)
        }
    }
}

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    // The loader refuses control characters (and deep nesting) before the parser; the
    // comparison is on what reaches it.
    if text.chars().any(|c| c.is_control() && c != '\t' && c != '\n' && c != '\r') || text.contains('\r') {
        return;
    }
    if geardyn::scenario::prescan::excess(text).is_some() {
        return;
    }
    let ours = Document::parse(text).ok().and_then(|d| ours(&d, d.root()));
    let theirs = toml::from_str::<toml::Table>(text).ok().map(|t| theirs(toml::Value::Table(t)));
    assert_eq!(ours, theirs, "the parsers differ on {text:?}");
});
