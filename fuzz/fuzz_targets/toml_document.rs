//! Our TOML parser (`geardyn::scenario::document`) against the `toml` crate on arbitrary
//! text: both accept or both refuse it, and what both accept holds the same keys, arrays and
//! scalars. (A float beyond f64 is accepted by our parser and refused by its deserializer,
//! where the `toml` crate's parser refuses it; the comparison counts it as refused.)
//!
//! Run from the project root, seeded by the shipped scenarios:
//! `cargo +nightly fuzz run -s none toml_document fuzz/corpus-toml scenarios -- -dict=fuzz/scenario.dict`.
#![no_main]

use libfuzzer_sys::fuzz_target;

#[path = "../../tests/common/toml_tree.rs"]
mod toml_tree;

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
    assert_eq!(
        toml_tree::ours(text),
        toml_tree::oracle(text),
        "the parsers differ on {text:?}"
    );
});
