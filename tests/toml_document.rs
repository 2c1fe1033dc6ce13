//! Our TOML parser (`scenario::document`) against the `toml` crate (spec 1.1.0) as an
//! oracle, and both against documents whose content is known:
//! - generated documents (tables, arrays of tables, inline tables over lines, dotted and
//!   quoted keys, every string form with escapes, integers in every base, floats, dates),
//!   rendered in randomly chosen syntax: both parsers read exactly the generated content;
//! - the shipped scenarios, and mutants of them (bytes inserted, deleted, lines doubled):
//!   both parsers accept or refuse the same texts and read the same values;
//! - the shipped scenarios read into `Scenario` through our serde deserializer and through
//!   the `toml` crate's give the same scenario.

use std::collections::BTreeMap;

use geardyn::scenario::document::Document;
use proptest::prelude::*;

mod common;
#[path = "common/toml_tree.rs"]
mod toml_tree;

use toml_tree::{Tree, float, oracle, ours};

// ---- Generated documents ---------------------------------------------------------------

fn leaf() -> impl Strategy<Value = Tree> {
    prop_oneof![
        "[ -~\\t\\n\"\\\\é\u{1b}\u{7f}😀]{0,12}".prop_map(Tree::Str),
        any::<i64>().prop_map(Tree::Int),
        prop_oneof![
            any::<f64>().prop_filter("finite", |x| x.is_finite()),
            Just(f64::INFINITY),
            Just(f64::NEG_INFINITY),
            Just(f64::NAN),
            (-1000i32..1000).prop_map(|n| f64::from(n) / 8.0),
        ]
        .prop_map(float),
        any::<bool>().prop_map(Tree::Bool),
        prop_oneof![
            Just("1979-05-27T07:32:00Z"),
            Just("1979-05-27T00:32:00.999999-07:00"),
            Just("1979-05-27T07:32:00"),
            Just("1979-05-27"),
            Just("07:32:00"),
            Just("00:32:00.5"),
        ]
        .prop_map(|d| Tree::Date(d.to_string())),
    ]
}

fn key() -> impl Strategy<Value = String> {
    prop_oneof![
        4 => "[a-z_][a-z0-9_-]{0,6}",
        1 => "[A-Z0-9]{1,3}",
        1 => "[ -~é]{0,6}",
    ]
}

fn document_tree() -> impl Strategy<Value = BTreeMap<String, Tree>> {
    let value = leaf().prop_recursive(4, 40, 5, |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..5).prop_map(Tree::Array),
            prop::collection::btree_map(key(), inner, 0..5).prop_map(Tree::Table),
        ]
    });
    prop::collection::btree_map(key(), value, 0..8)
}

/// The choices of syntax a rendering makes, drawn from a stream of random numbers.
struct Style(Vec<u8>, usize);

impl Style {
    fn pick(&mut self, n: u8) -> u8 {
        let b = self.0[self.1 % self.0.len()];
        self.1 += 1;
        b % n
    }
}

fn render_key(key: &str, style: &mut Style) -> String {
    let bare = !key.is_empty() && key.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-');
    match style.pick(3) {
        0 if bare => key.to_string(),
        1 if !key.contains('\'') && !key.chars().any(char::is_control) => format!("'{key}'"),
        _ => basic_string(key, style),
    }
}

fn basic_string(s: &str, style: &mut Style) -> String {
    let mut out = String::from("\"");
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\t' if style.pick(2) == 0 => out.push_str("\\t"),
            '\u{1b}' if style.pick(2) == 0 => out.push_str("\\e"),
            c if c.is_control() || style.pick(8) == 0 => match u32::from(c) {
                n if n < 0x100 && style.pick(2) == 0 => out.push_str(&format!("\\x{n:02x}")),
                n if n < 0x10000 => out.push_str(&format!("\\u{n:04X}")),
                n => out.push_str(&format!("\\U{n:08x}")),
            },
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

fn render_string(s: &str, style: &mut Style) -> String {
    let plain = !s.chars().any(|c| c.is_control() && c != '\t');
    match style.pick(4) {
        0 if plain && !s.contains('\'') => format!("'{s}'"),
        1 if !s.chars().any(|c| c.is_control() && c != '\t' && c != '\n')
            && !s.contains("'''")
            && !s.ends_with('\'') =>
        {
            format!("'''\n{s}'''")
        }
        2 => {
            // Multi-line basic: newlines written as line ends, a line-ending backslash
            // before the content now and then (it would eat leading blanks: not then).
            let mut inner = String::new();
            for c in s.chars() {
                match c {
                    '\n' => inner.push('\n'),
                    '"' => inner.push_str("\\\""),
                    '\\' => inner.push_str("\\\\"),
                    c if c.is_control() && c != '\t' => inner.push_str(&format!("\\u{:04X}", u32::from(c))),
                    c => inner.push(c),
                }
            }
            let join = if style.pick(2) == 0 && !s.starts_with([' ', '\t', '\n']) {
                "\\\n   \t "
            } else {
                ""
            };
            format!("\"\"\"\n{join}{inner}\"\"\"")
        }
        _ => basic_string(s, style),
    }
}

fn render_value(value: &Tree, style: &mut Style) -> String {
    match value {
        Tree::Str(s) => render_string(s, style),
        Tree::Int(n) => match style.pick(5) {
            0 if *n >= 0 => format!("0x{n:X}"),
            1 if *n >= 0 => format!("0o{n:o}"),
            2 if *n >= 0 => format!("0b{n:b}"),
            3 if n.unsigned_abs() >= 1000 => {
                let digits = n.unsigned_abs().to_string();
                let mut grouped = String::new();
                for (i, d) in digits.chars().enumerate() {
                    if i > 0 && (digits.len() - i) % 3 == 0 {
                        grouped.push('_');
                    }
                    grouped.push(d);
                }
                format!("{}{grouped}", if *n < 0 { "-" } else { "+" })
            }
            _ => n.to_string(),
        },
        Tree::Float(bits) => {
            let x = f64::from_bits(*bits);
            if x.is_nan() {
                ["nan", "+nan", "-nan"][style.pick(3) as usize].to_string()
            } else if x.is_infinite() {
                if x > 0.0 {
                    ["inf", "+inf"][style.pick(2) as usize].to_string()
                } else {
                    "-inf".to_string()
                }
            } else if style.pick(2) == 0 {
                format!("{x:e}")
                    .replace('e', ["e", "E", "e+"][style.pick(3) as usize])
                    .replace("+-", "-")
            } else {
                format!("{x:?}")
            }
        }
        Tree::Bool(b) => b.to_string(),
        Tree::Date(d) => d.clone(),
        Tree::Array(items) => {
            let sep = if style.pick(2) == 0 {
                ",\n  # a comment\n  "
            } else {
                ", "
            };
            let body: Vec<String> = items.iter().map(|v| render_value(v, style)).collect();
            let trailing = if !items.is_empty() && style.pick(2) == 0 {
                ","
            } else {
                ""
            };
            format!("[{}{trailing}]", body.join(sep))
        }
        Tree::Table(table) => {
            let sep = if style.pick(2) == 0 { ",\n  " } else { ", " };
            let body: Vec<String> = table
                .iter()
                .map(|(k, v)| format!("{} = {}", render_key(k, style), render_value(v, style)))
                .collect();
            let trailing = if !table.is_empty() && style.pick(3) == 0 {
                ","
            } else {
                ""
            };
            format!("{{{}{trailing}}}", body.join(sep))
        }
    }
}

/// Renders `table` (at `path`): its plain values as `key = value` lines (a subtable now and
/// then as dotted keys), then its subtables as `[path.key]` sections and its arrays of
/// tables as `[[path.key]]` sections, or in place.
fn render_table(path: &[String], table: &BTreeMap<String, Tree>, style: &mut Style, out: &mut String) {
    let is_tables =
        |v: &Tree| matches!(v, Tree::Array(a) if !a.is_empty() && a.iter().all(|t| matches!(t, Tree::Table(_))));
    let mut sections = Vec::new();
    for (k, v) in table {
        match v {
            Tree::Table(_) if style.pick(3) > 0 => sections.push((k, v)),
            Tree::Table(sub) if !sub.is_empty() && sub.values().all(|v| !matches!(v, Tree::Table(_))) => {
                // Dotted keys: `k.a = 1`, `k.b = 2`.
                let prefix = render_key(k, style);
                for (k2, v2) in sub {
                    out.push_str(&format!(
                        "{prefix} . {} = {}\n",
                        render_key(k2, style),
                        render_value(v2, style)
                    ));
                }
            }
            v if is_tables(v) && style.pick(2) == 0 => sections.push((k, v)),
            v => out.push_str(&format!(
                "{}\t= {} # comment\n",
                render_key(k, style),
                render_value(v, style)
            )),
        }
    }
    for (k, v) in sections {
        let mut sub_path = path.to_vec();
        sub_path.push(render_key(k, style));
        match v {
            Tree::Table(sub) => {
                out.push_str(&format!("\n[ {} ]\n", sub_path.join(".")));
                render_table(&sub_path, sub, style, out);
            }
            Tree::Array(elements) => {
                for element in elements {
                    let Tree::Table(sub) = element else { unreachable!() };
                    out.push_str(&format!("\r\n[[{}]]\r\n", sub_path.join(".")));
                    render_table(&sub_path, sub, style, out);
                }
            }
            _ => unreachable!(),
        }
    }
}

/// Tables rendered as sections must come after the plain values of their parent; a
/// subtable rendered as a section after another section of the parent is still the
/// parent's, as the headers name the full path.
fn render(table: &BTreeMap<String, Tree>, style: Vec<u8>) -> String {
    let mut out = String::new();
    render_table(&[], table, &mut Style(style, 0), &mut out);
    out
}

proptest! {
    // 600 cases each unless PROPTEST_CASES says otherwise (a longer hunt).
    #![proptest_config(ProptestConfig {
        cases: std::env::var("PROPTEST_CASES").ok().and_then(|n| n.parse().ok()).unwrap_or(600),
        ..ProptestConfig::default()
    })]

    /// Both parsers read a generated document as generated.
    #[test]
    fn generated_documents_are_read_as_written(
        table in document_tree(),
        style in prop::collection::vec(any::<u8>(), 1..64),
    ) {
        let text = render(&table, style);
        if std::env::var_os("SHOW_TOML").is_some() {
            eprintln!("----\n{text}");
        }
        let expected = Tree::Table(table);
        let expected = Some(expected);
        prop_assert_eq!(&oracle(&text), &expected, "the oracle read:\n{}", text);
        prop_assert_eq!(&ours(&text), &expected, "we read:\n{}", text);
    }

    /// On mutants of the shipped scenarios, both parsers accept the same texts, with the
    /// same values.
    #[test]
    fn mutated_scenarios_are_read_as_the_oracle_reads_them(
        which in 0usize..16,
        edits in prop::collection::vec((any::<prop::sample::Index>(), 0usize..4, 0usize..ALPHABET.len()), 1..4),
    ) {
        let scenarios = shipped_texts();
        let mut text = scenarios[which % scenarios.len()].clone().into_bytes();
        for (at, edit, c) in edits {
            let at = at.index(text.len() + 1);
            match edit {
                0 => text.insert(at.min(text.len()), ALPHABET[c]),
                1 if at < text.len() => { text.remove(at); }
                2 => {
                    // Double the line holding `at`.
                    let start = text[..at.min(text.len())].iter().rposition(|&b| b == b'\n').map_or(0, |p| p + 1);
                    let end = text[start..].iter().position(|&b| b == b'\n').map_or(text.len(), |p| start + p + 1);
                    let line = text[start..end].to_vec();
                    text.splice(start..start, line);
                }
                _ => { if at < text.len() { text[at] = ALPHABET[c]; } }
            }
        }
        let Ok(text) = String::from_utf8(text) else { return Ok(()) };
        prop_assert_eq!(ours(&text), oracle(&text), "on:\n{}", text);
    }
}

/// The text of every shipped scenario.
fn shipped_texts() -> Vec<String> {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    common::shipped_scenarios()
        .iter()
        .map(|path| std::fs::read_to_string(root.join(path)).expect("a shipped scenario"))
        .collect()
}

/// The bytes the mutants insert: TOML's punctuation, quotes, escapes, digits, letters of
/// keywords, blanks and line ends.
const ALPHABET: &[u8] = b"[]{}=,.#\"'\\ \t\n\r0123456789eExobtrufalsni+-_:TZ";

#[test]
fn shipped_scenarios_are_read_as_the_oracle_reads_them() {
    for text in shipped_texts() {
        assert_eq!(ours(&text), oracle(&text));
        assert!(ours(&text).is_some());
        let document = Document::parse(&text).unwrap();
        let ours: geardyn::scenario::Scenario = geardyn::scenario::document::de::from_document(&document).unwrap();
        let theirs: geardyn::scenario::Scenario = toml::from_str(&text).unwrap();
        assert_eq!(format!("{ours:?}"), format!("{theirs:?}"));
    }
}

/// TOML's rules on defining tables: each refused by both parsers, and by ours with the
/// place of the clash.
#[test]
fn tables_defined_twice_are_refused() {
    for (text, at, message) in [
        ("[a]\nx = 1\n[a]\n", "[a]\n", "`a` is already a table (line 1)"),
        (
            "a = 1\na = 2\n",
            "a = 2",
            "`a` is already a value (line 1): expected each key once",
        ),
        (
            "a.b = 1\n[a]\n",
            "[a]",
            "`a` is already a table made by dotted keys (line 1)",
        ),
        (
            "[a]\nb.c = 1\n[a.b]\n",
            "[a.b]",
            "`a.b` is already a table made by dotted keys",
        ),
        ("a = {b = 1}\na.c = 2\n", "a.c", "`a` is already an inline table"),
        ("a = {b = 1}\n[a.c]\n", "a.c]", "`a` is already an inline table"),
        ("a = [1]\n[[a]]\n", "[[a]]", "`a` is already a value"),
        ("[[a]]\n[a]\n", "[a]\n", "`a` is already an array of tables"),
        (
            "[a.b]\n[a]\nb.c = 1\n",
            "b.c",
            "`b` is already a table (line 1): expected a dotted key",
        ),
        ("\"a\" = 1\na = 2\n", "a = 2", "`a` is already a value"),
    ] {
        assert_eq!(oracle(text), None, "the oracle accepted {text:?}");
        let error = Document::parse(text)
            .err()
            .unwrap_or_else(|| panic!("we accepted {text:?}"));
        assert_eq!(error.at, text.rfind(at).unwrap(), "{text:?}: {}", error.message);
        assert!(error.message.contains(message), "{text:?}: {}", error.message);
    }
    // What the rules allow: a header after its implicit creation, a header through dotted
    // keys' table, arrays of tables with sub-tables.
    for text in [
        "[a.b]\n[a]\nc = 1\n",
        "[fruit]\napple.color = \"red\"\n[fruit.apple.texture]\nsmooth = true\n",
        "[[a]]\n[a.b]\nx = 1\n[[a]]\n[a.b]\nx = 2\n",
    ] {
        assert!(ours(text).is_some(), "{text:?}");
        assert_eq!(ours(text), oracle(text), "{text:?}");
    }
}
