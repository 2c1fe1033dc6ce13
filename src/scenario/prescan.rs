//! What a scenario's text will cost to read, found before the parser sees it: how deep its
//! arrays and inline tables nest, and how many tokens it holds.
//!
//! Why: a scenario nests values at most two deep (a bearing matrix, a speed table) and holds
//! a few thousand tokens (the reference about 3 000), but a hostile file can open a million
//! brackets (a parser's recursion) or write a million tokens (each a value to read and
//! check). This scan costs one pass over the text and no memory, and refuses a file nested
//! deeper than [`MAX_NESTING`] or holding more than [`MAX_TOKENS`] tokens at the bracket or
//! token that goes too far, with its line and column. The parser (`super::document`) holds
//! at most about 12 bytes per byte of what passes (`cargo bench --bench parser_memory`).
//!
//! It knows just enough TOML to count: strings (basic, literal and their multi-line forms,
//! with escapes) and comments are skipped, one token each. Table headers (`[stage]`,
//! `[[stage]]`) open and close on their line, so they count as one or two levels while
//! they are read. A token is what a TOML lexer makes one of: a run of spaces and tabs,
//! a line end, a comment, a string, one punctuation character (`[ ] { } = , .`), or a run of
//! anything else (a bare key, a number, a date). A text that the scan misreads is still
//! parsed (and refused, if it is not TOML) by the parser: the scan only ever refuses size.

/// The deepest nesting of arrays and inline tables a scenario may have: its own values nest
/// two deep; the margin is for inline tables written in place of sections.
pub const MAX_NESTING: usize = 16;

/// The most tokens a scenario may hold: 40 times the reference's, room for a speed table of
/// 20 000 points.
pub const MAX_TOKENS: usize = 131_072;

/// What makes a text too costly to parse, at the byte offset where it starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Excess {
    /// The bracket or brace that opens a level deeper than [`MAX_NESTING`].
    Nesting(usize),
    /// The token past [`MAX_TOKENS`].
    Tokens(usize),
}

/// The first excess of the text, if any.
pub fn excess(text: &str) -> Option<Excess> {
    let bytes = text.as_bytes();
    let mut depth = 0usize;
    let mut tokens = 0usize;
    let mut i = 0;
    while i < bytes.len() {
        tokens += 1;
        if tokens > MAX_TOKENS {
            return Some(Excess::Tokens(i));
        }
        match bytes[i] {
            b'#' => {
                // A comment: to the end of the line.
                i = line_end(bytes, i);
                continue;
            }
            b'"' | b'\'' => {
                i = string_end(bytes, i);
                continue;
            }
            b' ' | b'\t' => {
                i = run_end(bytes, i, |b| b == b' ' || b == b'\t');
                continue;
            }
            b'[' | b'{' => {
                depth += 1;
                if depth > MAX_NESTING {
                    return Some(Excess::Nesting(i));
                }
            }
            b']' | b'}' => depth = depth.saturating_sub(1),
            b'\n' | b'=' | b',' | b'.' => {}
            _ => {
                i = run_end(bytes, i, |b| !b" \t\r\n#\"'[]{}=,.".contains(&b));
                continue;
            }
        }
        i += 1;
    }
    None
}

/// The offset past the run of bytes from `from` that `inside` accepts (at least one).
fn run_end(bytes: &[u8], from: usize, inside: impl Fn(u8) -> bool) -> usize {
    bytes[from + 1..]
        .iter()
        .position(|&b| !inside(b))
        .map_or(bytes.len(), |p| from + 1 + p)
}

/// The offset of the line feed that ends the line holding `from` (or the text's end).
fn line_end(bytes: &[u8], from: usize) -> usize {
    bytes[from..]
        .iter()
        .position(|&b| b == b'\n')
        .map_or(bytes.len(), |p| from + p)
}

/// The offset just past the string that starts at `from` (a quote): basic strings (`"`)
/// take backslash escapes, literal ones (`'`) do not; the tripled quotes open multi-line
/// strings, the single ones end at the line's end if not before.
fn string_end(bytes: &[u8], from: usize) -> usize {
    let quote = bytes[from];
    let escapes = quote == b'"';
    let tripled = bytes.get(from..from + 3).is_some_and(|q| q.iter().all(|&b| b == quote));
    let mut i = from + if tripled { 3 } else { 1 };
    while i < bytes.len() {
        let b = bytes[i];
        if escapes && b == b'\\' {
            i += 2;
            continue;
        }
        if b == b'\n' && !tripled {
            return i;
        }
        if b == quote {
            if !tripled {
                return i + 1;
            }
            if bytes.get(i..i + 3).is_some_and(|q| q.iter().all(|&c| c == quote)) {
                // Up to two more quotes may end the content ("""a""""" is `a""`).
                let mut end = i + 3;
                while end < bytes.len() && bytes[end] == quote && end < i + 5 {
                    end += 1;
                }
                return end;
            }
        }
        i += 1;
    }
    bytes.len()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn too_deep(text: &str) -> Option<usize> {
        match excess(text) {
            Some(Excess::Nesting(at)) => Some(at),
            _ => None,
        }
    }

    #[test]
    fn shallow_text_passes() {
        assert_eq!(too_deep("a = [[1, 2], [3, 4]]\n[t]\n[[u]]\nb = {c = {d = 1}}\n"), None);
        assert_eq!(too_deep(""), None);
    }

    #[test]
    fn the_first_bracket_too_deep_is_found() {
        let text = format!("name = \"x\"\nm = {}{}\n", "[".repeat(100), "]".repeat(100));
        assert_eq!(too_deep(&text), Some(text.find('[').unwrap() + MAX_NESTING));
        let text = format!("t = {}", "{a = ".repeat(MAX_NESTING + 1));
        assert_eq!(too_deep(&text), Some(4 + 5 * MAX_NESTING));
        // Exactly the limit is allowed.
        let text = format!("m = {}{}", "[".repeat(MAX_NESTING), "]".repeat(MAX_NESTING));
        assert_eq!(too_deep(&text), None);
    }

    /// Brackets in strings and comments are not nesting.
    #[test]
    fn strings_and_comments_are_skipped() {
        let many = "[".repeat(100);
        for text in [
            format!("a = \"{many}\"\n"),
            format!("a = '{many}'\n"),
            format!("a = \"\"\"\n{many}\n\"\"\"\n"),
            format!("a = '''\n{many}\n'''\n"),
            format!("a = \"\\\"{many}\"\n"),
            format!("# {many}\na = 1\n"),
            format!("\"{many}\" = 1\n"),
            format!("a = \"\"\"x\"\"\"\"\"\nb = \"{many}\"\n"),
        ] {
            assert_eq!(too_deep(&text), None, "{text}");
        }
        // An unterminated one-line string ends at its line: what follows still counts.
        let text = format!("a = \"open\nb = {many}\n");
        assert!(too_deep(&text).is_some());
    }

    /// The count follows the lexer: a text of exactly the limit passes, one token more is
    /// refused at that token; strings and comments are one token however long.
    #[test]
    fn tokens_are_counted_as_the_lexer_makes_them() {
        // k, space, =, space, [, 1, comma, space, 2, ., 5e3, comma, space, "s,t", ], space,
        // the comment, the line end.
        let line = "k = [1, 2.5e3, \"s,t\"] # c, d\n";
        let per_line = 18;
        let lines = MAX_TOKENS / per_line;
        let text = line.repeat(lines);
        assert_eq!(excess(&text), None);
        let fill = "\n".repeat(MAX_TOKENS - lines * per_line);
        assert_eq!(excess(&format!("{text}{fill}")), None);
        let over = format!("{text}{fill}x");
        assert_eq!(excess(&over), Some(Excess::Tokens(over.len() - 1)));
        assert_eq!(
            excess(&format!(
                "a = \"{}\"\n# {}\n",
                "x, ".repeat(100_000),
                ".".repeat(100_000)
            )),
            None
        );
    }
}
