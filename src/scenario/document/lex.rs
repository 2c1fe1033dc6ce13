//! The tokens of TOML 1.1 (<https://toml.io/en/v1.1.0>): where each ends, whether it is
//! well formed, and its decoded value. The parser checks every token once with these
//! functions; the deserializer decodes a value's token again when it reads it, so the
//! document stores offsets, never copies of the text.

use std::borrow::Cow;

/// A syntax error: the byte offset it is at and what was expected there.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SyntaxError {
    pub at: usize,
    pub message: String,
}

impl SyntaxError {
    pub fn new(at: usize, message: impl Into<String>) -> Self {
        Self {
            at,
            message: message.into(),
        }
    }
}

/// What a scalar token is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ScalarKind {
    String,
    Integer,
    Float,
    Boolean,
    /// An offset or local date-time, a local date or a local time.
    Datetime,
}

/// The offset past the spaces and tabs from `at`.
pub fn skip_blanks(text: &[u8], mut at: usize) -> usize {
    while matches!(text.get(at), Some(b' ' | b'\t')) {
        at += 1;
    }
    at
}

/// The offset past the blanks, comments and line ends from `at` (between an array's values).
pub fn skip_blank_lines(text: &[u8], mut at: usize) -> usize {
    loop {
        at = skip_blanks(text, at);
        match text.get(at) {
            Some(b'#') => at = comment_end(text, at),
            Some(b'\n') => at += 1,
            Some(b'\r') if text.get(at + 1) == Some(&b'\n') => at += 2,
            _ => return at,
        }
    }
}

/// The offset of the line end (or the text's end) that ends the comment at `at`.
pub fn comment_end(text: &[u8], at: usize) -> usize {
    text[at..]
        .iter()
        .position(|&b| b == b'\n' || b == b'\r')
        .map_or(text.len(), |p| at + p)
}

/// The offset past the line end at `at`, if one is there (`\n` or `\r\n`).
pub fn line_end(text: &[u8], at: usize) -> Option<usize> {
    match text.get(at) {
        Some(b'\n') => Some(at + 1),
        Some(b'\r') if text.get(at + 1) == Some(&b'\n') => Some(at + 2),
        _ => None,
    }
}

fn is_bare_key_byte(b: u8) -> bool {
    b.is_ascii_alphanumeric() || b == b'_' || b == b'-'
}

/// The offset past the simple key (one segment of a dotted key: bare, basic-quoted or
/// literal-quoted) at `at`.
pub fn key_end(text: &[u8], at: usize) -> Result<usize, SyntaxError> {
    match text.get(at) {
        Some(b'"') | Some(b'\'') => {
            if text[at..].starts_with(b"\"\"\"") || text[at..].starts_with(b"'''") {
                return Err(SyntaxError::new(
                    at,
                    "a multi-line string cannot be a key: expected a bare key or a one-line quoted key",
                ));
            }
            string_end(text, at)
        }
        Some(&b) if is_bare_key_byte(b) => Ok(at
            + text[at..]
                .iter()
                .position(|&b| !is_bare_key_byte(b))
                .unwrap_or(text.len() - at)),
        _ => Err(SyntaxError::new(
            at,
            format!(
                "expected a key (letters, digits, `_` and `-`, or a quoted string), found {}",
                found(text, at)
            ),
        )),
    }
}

/// The decoded simple key at `at` (the parser has checked it).
pub fn key_value(text: &str, at: usize) -> Cow<'_, str> {
    let bytes = text.as_bytes();
    match bytes.get(at) {
        Some(b'"') | Some(b'\'') => string_value(text, at),
        _ => {
            let end = key_end(bytes, at).unwrap_or(at);
            Cow::Borrowed(&text[at..end])
        }
    }
}

/// The offset past the scalar at `at` and its kind; `at` holds its first byte.
pub fn scalar_end(text: &[u8], at: usize) -> Result<(usize, ScalarKind), SyntaxError> {
    match text.get(at) {
        Some(b'"') | Some(b'\'') => Ok((string_end(text, at)?, ScalarKind::String)),
        _ => {
            let end = bare_end(text, at);
            if end == at {
                return Err(SyntaxError::new(
                    at,
                    format!(
                        "expected a value (a number, a quoted string, true or false, a date, an array [..] or an \
                         inline table {{..}}), found {}",
                        found(text, at)
                    ),
                ));
            }
            Ok((end, bare_kind(text, at, end)?))
        }
    }
}

/// The end of an unquoted scalar: a run of the bytes numbers, booleans and dates are made
/// of; a date followed by a space and a time (`1979-05-27 07:32:00`) is one token.
fn bare_end(text: &[u8], at: usize) -> usize {
    let run = |from: usize| {
        from + text[from..]
            .iter()
            .position(|&b| !(b.is_ascii_alphanumeric() || b"_+-.:".contains(&b)))
            .unwrap_or(text.len() - from)
    };
    let end = run(at);
    let is_date = end - at == 10
        && text[at..end].iter().enumerate().all(|(i, b)| match i {
            4 | 7 => *b == b'-',
            _ => b.is_ascii_digit(),
        });
    let time_follows = text.get(end) == Some(&b' ')
        && text
            .get(end + 1..end + 4)
            .is_some_and(|t| t[0].is_ascii_digit() && t[1].is_ascii_digit() && t[2] == b':');
    if is_date && time_follows { run(end + 1) } else { end }
}

/// What the unquoted token `text[at..end]` is, if it is well formed.
fn bare_kind(text: &[u8], at: usize, end: usize) -> Result<ScalarKind, SyntaxError> {
    let token = &text[at..end];
    let bad = |what: &str| {
        SyntaxError::new(
            at,
            format!(
                "`{}` is not a valid {what}: expected a number (e.g. 42, -1.5e3, 1_000, 0x1F, inf), true, false, \
                 or a date and time (1979-05-27T07:32:00Z)",
                String::from_utf8_lossy(token)
            ),
        )
    };
    if token[0].is_ascii_alphabetic() && !matches!(token, b"true" | b"false" | b"inf" | b"nan") {
        return Err(SyntaxError::new(
            at,
            format!(
                "`{}` is not a value: expected a number, true, false, a date, or a string in quotes (\"{}\")",
                String::from_utf8_lossy(token),
                String::from_utf8_lossy(token)
            ),
        ));
    }
    match token {
        b"true" | b"false" => return Ok(ScalarKind::Boolean),
        b"inf" | b"+inf" | b"-inf" | b"nan" | b"+nan" | b"-nan" => return Ok(ScalarKind::Float),
        _ => {}
    }
    let digits_at = |i: usize| token.get(i).is_some_and(u8::is_ascii_digit);
    if (token.len() >= 5 && token[4] == b'-' && (0..4).all(digits_at)) || (token.len() >= 3 && token[2] == b':') {
        return if valid_datetime(token) {
            Ok(ScalarKind::Datetime)
        } else {
            Err(bad("date or time"))
        };
    }
    if let Some(rest) = token
        .strip_prefix(b"0x")
        .or(token.strip_prefix(b"0o"))
        .or(token.strip_prefix(b"0b"))
    {
        let radix = match token[1] {
            b'x' => 16,
            b'o' => 8,
            _ => 2,
        };
        return if digits_with_underscores(rest, |b| char::from(b).is_digit(radix)) {
            integer_value(token)
                .map(|_| ScalarKind::Integer)
                .ok_or_else(|| out_of_range(at, token))
        } else {
            Err(bad("integer"))
        };
    }
    let unsigned = token.strip_prefix(b"+").or(token.strip_prefix(b"-")).unwrap_or(token);
    let int_end = unsigned
        .iter()
        .position(|&b| b == b'.' || b == b'e' || b == b'E')
        .unwrap_or(unsigned.len());
    let (int_part, rest) = unsigned.split_at(int_end);
    if !digits_with_underscores(int_part, |b| b.is_ascii_digit()) || (int_part.len() > 1 && int_part[0] == b'0') {
        return Err(bad("number"));
    }
    if rest.is_empty() {
        return integer_value(token)
            .map(|_| ScalarKind::Integer)
            .ok_or_else(|| out_of_range(at, token));
    }
    let (fraction, exponent) = match rest.iter().position(|&b| b == b'e' || b == b'E') {
        Some(e) => (&rest[..e], Some(&rest[e + 1..])),
        None => (rest, None),
    };
    let fraction_ok = fraction.is_empty()
        || fraction
            .strip_prefix(b".")
            .is_some_and(|f| digits_with_underscores(f, |b| b.is_ascii_digit()));
    let exponent_ok = exponent.is_none_or(|e| {
        let e = e.strip_prefix(b"+").or(e.strip_prefix(b"-")).unwrap_or(e);
        digits_with_underscores(e, |b| b.is_ascii_digit())
    });
    if fraction_ok && exponent_ok {
        Ok(ScalarKind::Float)
    } else {
        Err(bad("number"))
    }
}

fn out_of_range(at: usize, token: &[u8]) -> SyntaxError {
    SyntaxError::new(
        at,
        format!(
            "integer `{}` is out of range: expected -9223372036854775808 to 9223372036854775807 (write a larger \
             number as a float, e.g. 1e20)",
            String::from_utf8_lossy(token)
        ),
    )
}

/// One or more digits, with single underscores only between digits.
fn digits_with_underscores(s: &[u8], digit: impl Fn(u8) -> bool) -> bool {
    !s.is_empty()
        && digit(s[0])
        && digit(s[s.len() - 1])
        && s.iter().all(|&b| b == b'_' || digit(b))
        && !s.windows(2).any(|w| w == b"__")
}

/// The value of a well-formed integer token (decimal with sign, or 0x, 0o, 0b), if it fits.
pub fn integer_value(token: &[u8]) -> Option<i64> {
    let text = std::str::from_utf8(token).ok()?;
    if !text.contains('_') && !text.starts_with("0x") && !text.starts_with("0o") && !text.starts_with("0b") {
        // The common case, without a copy.
        return text.parse().ok();
    }
    let clean: String = token.iter().filter(|&&b| b != b'_').map(|&b| char::from(b)).collect();
    let (radix, digits) = match clean.get(..2) {
        Some("0x") => (16, &clean[2..]),
        Some("0o") => (8, &clean[2..]),
        Some("0b") => (2, &clean[2..]),
        _ => (10, clean.as_str()),
    };
    i64::from_str_radix(digits, radix).ok()
}

/// The value of a well-formed float token (a value beyond f64 is infinite, as in IEEE 754
/// rounding; validation then refuses it).
pub fn float_value(token: &[u8]) -> f64 {
    if let Some(x) = std::str::from_utf8(token)
        .ok()
        .filter(|t| !t.contains('_') && !t.ends_with("nan") && !t.ends_with("inf"))
        .and_then(|t| t.parse().ok())
    {
        return x;
    }
    let clean: String = token.iter().filter(|&&b| b != b'_').map(|&b| char::from(b)).collect();
    match clean.trim_start_matches('+') {
        "inf" => f64::INFINITY,
        "-inf" => f64::NEG_INFINITY,
        "nan" => f64::NAN,
        "-nan" => -f64::NAN,
        number => number.parse().unwrap_or(f64::NAN),
    }
}

/// RFC 3339 as TOML takes it: `YYYY-MM-DD`, `HH:MM[:SS[.frac]]` (seconds optional since
/// TOML 1.1), or the date, `T`, `t` or a space, the time and an optional `Z`, `z` or
/// `+HH:MM` / `-HH:MM`.
fn valid_datetime(token: &[u8]) -> bool {
    fn number(s: &[u8], range: std::ops::RangeInclusive<u32>) -> bool {
        s.iter().all(u8::is_ascii_digit) && range.contains(&s.iter().fold(0u32, |n, &d| n * 10 + u32::from(d - b'0')))
    }
    fn date(s: &[u8]) -> bool {
        s.len() == 10 && s[4] == b'-' && s[7] == b'-' && number(&s[..4], 0..=9999) && number(&s[5..7], 1..=12) && {
            let (year, month) = (
                s[..4].iter().fold(0u32, |n, &d| n * 10 + u32::from(d - b'0')),
                (s[5] - b'0') * 10 + (s[6] - b'0'),
            );
            let leap = year % 4 == 0 && (year % 100 != 0 || year % 400 == 0);
            let days = match month {
                2 if leap => 29,
                2 => 28,
                4 | 6 | 9 | 11 => 30,
                _ => 31,
            };
            number(&s[8..10], 1..=days)
        }
    }
    fn time(s: &[u8]) -> bool {
        s.len() >= 5
            && s[2] == b':'
            && number(&s[..2], 0..=23)
            && number(&s[3..5], 0..=59)
            && (s.len() == 5
                || (s.len() >= 8
                    && s[5] == b':'
                    && number(&s[6..8], 0..=60)
                    && (s.len() == 8 || (s[8] == b'.' && s.len() > 9 && s[9..].iter().all(u8::is_ascii_digit)))))
    }
    if token.len() == 10 && token[4] == b'-' {
        return date(token);
    }
    if token.len() >= 3 && token[2] == b':' {
        return time(token);
    }
    if token.len() < 16 || !matches!(token[10], b'T' | b't' | b' ') || !date(&token[..10]) {
        return false;
    }
    let rest = &token[11..];
    let time_len = rest
        .iter()
        .position(|&b| matches!(b, b'Z' | b'z' | b'+' | b'-'))
        .unwrap_or(rest.len());
    let (clock, offset) = rest.split_at(time_len);
    time(clock)
        && match offset {
            [] | [b'Z'] | [b'z'] => true,
            [b'+' | b'-', h1, h2, b':', m1, m2] => number(&[*h1, *h2], 0..=23) && number(&[*m1, *m2], 0..=59),
            _ => false,
        }
}

/// The error for a value nested deeper than [`MAX_DEPTH`].
pub fn too_deep(at: usize) -> SyntaxError {
    SyntaxError::new(
        at,
        format!("arrays and inline tables nested more than {MAX_DEPTH} deep: expected fewer levels"),
    )
}

/// One step through an array's grammar (`[ value, value, ]`, with blank lines and comments
/// between): the next value's offset, or the offset past the closing `]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ArrayStep {
    Item(usize),
    End(usize),
}

/// The step from `at`: just past the `[` (`first`) or just past a value.
pub fn array_next(text: &[u8], at: usize, first: bool) -> Result<ArrayStep, SyntaxError> {
    let mut at = skip_blank_lines(text, at);
    if !first {
        match text.get(at) {
            Some(b',') => at = skip_blank_lines(text, at + 1),
            Some(b']') => return Ok(ArrayStep::End(at + 1)),
            _ => {
                return Err(SyntaxError::new(
                    at,
                    format!(
                        "expected `,` or `]` after a value of the array, found {}",
                        found(text, at)
                    ),
                ));
            }
        }
    }
    match text.get(at) {
        Some(b']') => Ok(ArrayStep::End(at + 1)),
        None => Err(SyntaxError::new(
            at,
            "this array is not closed: expected a value or `]` before the end of the file",
        )),
        Some(_) => Ok(ArrayStep::Item(at)),
    }
}

/// The offset past the plain value at `at` (a scalar, or an array of plain values), or
/// `None` if the value is or holds an inline table.
pub fn plain_value_end(text: &[u8], at: usize) -> Result<Option<usize>, SyntaxError> {
    plain_end(text, at, 0)
}

/// The deepest nesting of arrays and inline tables the parser follows (the scan before it,
/// `scenario::prescan`, refuses deeper text with a clearer message): bounds its recursion.
pub const MAX_DEPTH: usize = 64;

fn plain_end(text: &[u8], at: usize, depth: usize) -> Result<Option<usize>, SyntaxError> {
    if depth > MAX_DEPTH {
        return Err(too_deep(at));
    }
    match text.get(at) {
        Some(b'{') => Ok(None),
        Some(b'[') => {
            let (mut at, mut first) = (at + 1, true);
            loop {
                match array_next(text, at, first)? {
                    ArrayStep::End(end) => return Ok(Some(end)),
                    ArrayStep::Item(item) => match plain_end(text, item, depth + 1)? {
                        Some(end) => (at, first) = (end, false),
                        None => return Ok(None),
                    },
                }
            }
        }
        _ => scalar_end(text, at).map(|(end, _)| Some(end)),
    }
}

/// The offset past the string (basic, literal, or their multi-line forms) at `at`, if it is
/// well formed: closed, with valid escapes, and a one-line string on one line.
pub fn string_end(text: &[u8], at: usize) -> Result<usize, SyntaxError> {
    let quote = text[at];
    let basic = quote == b'"';
    let multi_line = text.get(at..at + 3).is_some_and(|q| q.iter().all(|&b| b == quote));
    let unclosed = || {
        let q = if multi_line {
            if basic { "\"\"\"" } else { "'''" }
        } else if basic {
            "\""
        } else {
            "'"
        };
        SyntaxError::new(
            at,
            if multi_line {
                format!("this string is not closed: expected {q} before the end of the file")
            } else {
                format!(
                    "this string is not closed on its line: expected {q} (a string over several lines opens with {q}{q}{q})"
                )
            },
        )
    };
    let mut i = at + if multi_line { 3 } else { 1 };
    while i < text.len() {
        let b = text[i];
        if basic && b == b'\\' {
            i = escape_end(text, i, multi_line)?;
            continue;
        }
        if (b == b'\n' || b == b'\r') && !multi_line {
            return Err(unclosed());
        }
        if b == quote {
            if !multi_line {
                return Ok(i + 1);
            }
            if text.get(i..i + 3).is_some_and(|q| q.iter().all(|&c| c == quote)) {
                // Up to two more quotes belong to the content (`"""a"""""` is `a""`).
                let mut end = i + 3;
                while end < text.len() && text[end] == quote && end < i + 5 {
                    end += 1;
                }
                return Ok(end);
            }
        }
        i += 1;
    }
    Err(unclosed())
}

/// The offset past the escape at `at` (a backslash), if it is one TOML knows; in a
/// multi-line basic string a backslash at a line's end joins the lines.
fn escape_end(text: &[u8], at: usize, multi_line: bool) -> Result<usize, SyntaxError> {
    let bad = |message: String| Err(SyntaxError::new(at, message));
    match text.get(at + 1) {
        Some(b'b' | b't' | b'n' | b'f' | b'r' | b'e' | b'"' | b'\\') => Ok(at + 2),
        Some(&u @ (b'x' | b'u' | b'U')) => {
            let len = hex_digits(u);
            let hex = text
                .get(at + 2..at + 2 + len)
                .filter(|h| h.iter().all(u8::is_ascii_hexdigit));
            match hex.and_then(|h| u32::from_str_radix(std::str::from_utf8(h).ok()?, 16).ok()) {
                Some(code) if char::from_u32(code).is_some() => Ok(at + 2 + len),
                Some(code) => bad(format!(
                    "\\{} escape U+{code:X} is not a Unicode scalar value",
                    char::from(u)
                )),
                None => bad(format!(
                    "expected {len} hexadecimal digits after \\{}, e.g. \\xE9, \\u00E9",
                    char::from(u)
                )),
            }
        }
        _ if multi_line => {
            let after = skip_blanks(text, at + 1);
            match line_end(text, after) {
                Some(_) => Ok(skip_blank_lines_only(text, after)),
                None => bad(unknown_escape(text, at)),
            }
        }
        _ => bad(unknown_escape(text, at)),
    }
}

/// How many hexadecimal digits follow `\x` (2, TOML 1.1), `\u` (4) or `\U` (8).
fn hex_digits(letter: u8) -> usize {
    match letter {
        b'x' => 2,
        b'u' => 4,
        _ => 8,
    }
}

/// Past the blanks and line ends from `at` (no comments: this is inside a string).
fn skip_blank_lines_only(text: &[u8], mut at: usize) -> usize {
    loop {
        at = skip_blanks(text, at);
        match line_end(text, at) {
            Some(next) => at = next,
            None => return at,
        }
    }
}

fn unknown_escape(text: &[u8], at: usize) -> String {
    let escaped = std::str::from_utf8(&text[at + 1..]).ok().and_then(|s| s.chars().next());
    format!(
        "unknown escape \\{}: expected \\b \\t \\n \\f \\r \\e \\\" \\\\ \\xHH \\uXXXX or \\UXXXXXXXX (write a backslash as \\\\, \
         or use a 'literal string')",
        escaped.map_or(String::new(), String::from)
    )
}

/// The decoded string at `at` (the parser has checked it): borrowed from the text unless
/// it holds escapes.
pub fn string_value(text: &str, at: usize) -> Cow<'_, str> {
    let bytes = text.as_bytes();
    let Ok(end) = string_end(bytes, at) else {
        return Cow::Borrowed("");
    };
    let quote = bytes[at];
    let multi_line = end - at >= 6 && bytes[at..at + 3].iter().all(|&b| b == quote);
    let (mut start, stop) = if multi_line {
        // The closing triple quote is the last three bytes; up to two quotes before it are content.
        (at + 3, end - 3)
    } else {
        (at + 1, end - 1)
    };
    if multi_line {
        // A line end right after the opening quotes is not content.
        start = line_end(bytes, start).unwrap_or(start);
    }
    let content = &text[start..stop];
    if quote == b'\'' || !content.contains('\\') {
        return Cow::Borrowed(content);
    }
    let content_bytes = content.as_bytes();
    let mut out = String::with_capacity(content.len());
    let mut i = 0;
    while i < content.len() {
        let Some(rel) = content[i..].find('\\') else {
            out.push_str(&content[i..]);
            break;
        };
        out.push_str(&content[i..i + rel]);
        let at = i + rel;
        let next = content_bytes.get(at + 1).copied();
        let (c, len) = match next {
            Some(b'b') => (Some('\u{8}'), 2),
            Some(b't') => (Some('\t'), 2),
            Some(b'n') => (Some('\n'), 2),
            Some(b'f') => (Some('\u{c}'), 2),
            Some(b'r') => (Some('\r'), 2),
            Some(b'e') => (Some('\u{1b}'), 2),
            Some(b'"') => (Some('"'), 2),
            Some(b'\\') => (Some('\\'), 2),
            Some(u @ (b'x' | b'u' | b'U')) => {
                let len = hex_digits(u);
                let code = content
                    .get(at + 2..at + 2 + len)
                    .and_then(|h| u32::from_str_radix(h, 16).ok());
                (code.and_then(char::from_u32), 2 + len)
            }
            _ => (None, skip_blank_lines_only(content_bytes, at + 1) - at),
        };
        out.extend(c);
        i = at + len;
    }
    Cow::Owned(out)
}

/// The text at `at` as the messages quote it: the character there, or "the end of the line"
/// / "the end of the file".
pub fn found(text: &[u8], at: usize) -> String {
    match text.get(at) {
        None => "the end of the file".to_string(),
        Some(b'\n') | Some(b'\r') => "the end of the line".to_string(),
        Some(_) => {
            let c = std::str::from_utf8(&text[at..])
                .ok()
                .and_then(|s| s.chars().next())
                .or_else(|| {
                    String::from_utf8_lossy(&text[at..(at + 4).min(text.len())])
                        .chars()
                        .next()
                })
                .unwrap_or('?');
            format!("`{c}`")
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kind(token: &str) -> Result<ScalarKind, String> {
        scalar_end(token.as_bytes(), 0)
            .map_err(|e| e.message)
            .and_then(|(end, kind)| {
                if end == token.len() {
                    Ok(kind)
                } else {
                    Err(format!("ended at {end}"))
                }
            })
    }

    #[test]
    fn numbers_booleans_and_dates_are_told_apart() {
        for (token, expected) in [
            ("42", ScalarKind::Integer),
            ("-17", ScalarKind::Integer),
            ("1_000", ScalarKind::Integer),
            ("0xDEAD_beef", ScalarKind::Integer),
            ("0o755", ScalarKind::Integer),
            ("0b1101", ScalarKind::Integer),
            ("3.14", ScalarKind::Float),
            ("-2e-3", ScalarKind::Float),
            ("6.626E+34", ScalarKind::Float),
            ("1_0.0_1e1_0", ScalarKind::Float),
            ("-inf", ScalarKind::Float),
            ("nan", ScalarKind::Float),
            ("true", ScalarKind::Boolean),
            ("1979-05-27", ScalarKind::Datetime),
            ("07:32:00.999", ScalarKind::Datetime),
            ("1979-05-27T07:32:00Z", ScalarKind::Datetime),
            ("1979-05-27 07:32:00-07:00", ScalarKind::Datetime),
            ("2000-02-29t00:00:00.5", ScalarKind::Datetime),
            ("1979-05-27T07:32", ScalarKind::Datetime),
            ("07:32", ScalarKind::Datetime),
        ] {
            assert_eq!(kind(token), Ok(expected), "{token}");
        }
        for token in [
            "01",
            "1__0",
            "_1",
            "1_",
            "1.",
            ".5",
            "1e",
            "+0x1",
            "0xG",
            "1.2.3",
            "tru",
            "1979-13-01",
            "1999-02-29",
            "24:00:00",
            "1979-05-27T07",
            "07:3",
            "07:32:0",
            "9223372036854775808",
            "1e_5",
            "nan1",
        ] {
            assert!(kind(token).is_err(), "{token} was accepted");
        }
        assert_eq!(integer_value(b"-9223372036854775808"), Some(i64::MIN));
        assert_eq!(integer_value(b"0xff"), Some(255));
        assert_eq!(float_value(b"1_5.0e-1"), 1.5);
        assert_eq!(float_value(b"1e400"), f64::INFINITY);
    }

    #[test]
    fn strings_are_decoded() {
        let cases = [
            (r#""plain""#, "plain"),
            (r#""tab\tand \"quotes\" \u00E9 \U0001F600""#, "tab\tand \"quotes\" é 😀"),
            (r#""\e[0m \xE9""#, "\u{1b}[0m é"),
            ("'C:\\path'", "C:\\path"),
            ("\"\"\"\nfirst\nsecond\"\"\"", "first\nsecond"),
            ("\"\"\"joined \\\n    here\"\"\"", "joined here"),
            ("\"\"\"two quotes\"\"\"\"\"", "two quotes\"\""),
            ("'''\nraw \\n'''", "raw \\n"),
        ];
        for (token, expected) in cases {
            assert_eq!(kind(token), Ok(ScalarKind::String), "{token}");
            assert_eq!(string_value(token, 0), expected, "{token}");
        }
        for token in [
            "\"open",
            "\"bad \\q\"",
            "\"\\u12\"",
            "\"\\uD800\"",
            "\"two\nlines\"",
            "'''open",
        ] {
            assert!(kind(token).is_err(), "{token} was accepted");
        }
    }
}
