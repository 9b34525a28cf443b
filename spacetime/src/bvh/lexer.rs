//! A streaming, line-aware tokenizer for BVH text.
//!
//! Reads one line at a time from a [`BufRead`] into one reusable buffer, so
//! the whole file is never held in memory. Tokens are runs of non-whitespace
//! bytes (any ASCII whitespace separates them: spaces, tabs, `\r`), and each
//! carries its 1-based line and column for error messages.

use std::io::BufRead;
use std::path::PathBuf;

use super::limits::{MAX_BVH_LINE_BYTES, MAX_BVH_VALUE};
use crate::Error;
use crate::message::shown_bytes;

/// A token of the current line: its byte range in the line buffer and its
/// position in the file.
#[derive(Clone, Copy, Debug)]
pub(super) struct Token {
    /// 1-based line.
    pub(super) line: usize,
    /// 1-based column (bytes; a tab counts as one).
    pub(super) column: usize,
    start: usize,
    end: usize,
}

/// The tokenizer. Holds the current line only.
pub(super) struct Lexer<R> {
    reader: R,
    file: String,
    buf: Vec<u8>,
    /// The 1-based number of the line in `buf` (0 before the first read).
    line: usize,
    /// The cursor: a byte offset into `buf`.
    pos: usize,
    eof: bool,
    /// The length of the last line read and whether a `\n` ended it.
    last_len: usize,
    last_newline: bool,
}

impl<R: BufRead> Lexer<R> {
    pub(super) fn new(reader: R, file: &str) -> Self {
        Self {
            reader,
            file: file.to_owned(),
            buf: Vec::with_capacity(4096),
            line: 0,
            pos: 0,
            eof: false,
            last_len: 0,
            last_newline: false,
        }
    }

    /// The file name used in messages.
    pub(super) fn file(&self) -> &str {
        &self.file
    }

    /// The number of the current line (0 before the first).
    pub(super) fn line(&self) -> usize {
        self.line
    }

    /// A parse error at `line`, `column`.
    pub(super) fn error_at(&self, line: usize, column: usize, what: impl Into<String>) -> Error {
        Error::Parse {
            file: self.file.clone(),
            line,
            column,
            what: what.into(),
        }
    }

    /// A parse error at the token.
    pub(super) fn error(&self, tok: Token, what: impl Into<String>) -> Error {
        self.error_at(tok.line, tok.column, what)
    }

    /// A parse error at the end of the input: the start of the line after
    /// the last newline, or one past the last byte of an unterminated last
    /// line.
    pub(super) fn error_at_eof(&self, what: impl Into<String>) -> Error {
        if self.line == 0 {
            self.error_at(1, 1, what)
        } else if self.last_newline {
            self.error_at(self.line + 1, 1, what)
        } else {
            self.error_at(self.line, self.last_len + 1, what)
        }
    }

    /// Reads the next line into the buffer (without its `\n` and a trailing
    /// `\r`) and puts the cursor at its start. `Ok(false)` at end of input.
    ///
    /// # Errors
    /// [`Error::Parse`] at the line's first byte past
    /// [`MAX_BVH_LINE_BYTES`] when the line is longer (nothing more of it is
    /// read); [`Error::Io`] when reading fails.
    pub(super) fn next_line(&mut self) -> Result<bool, Error> {
        self.buf.clear();
        self.pos = 0;
        if self.eof {
            return Ok(false);
        }
        // `read_until` with a cap: a line of gigabytes must not be held.
        let mut newline = false;
        let mut too_long = false;
        loop {
            let available = match self.reader.fill_buf() {
                Ok(b) => b,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(source) => {
                    return Err(Error::Io {
                        path: PathBuf::from(&self.file),
                        source,
                    });
                }
            };
            if available.is_empty() {
                break;
            }
            let (take, found) = match available.iter().position(|&b| b == b'\n') {
                Some(i) => (i + 1, true),
                None => (available.len(), false),
            };
            // The line's own bytes, without its `\n`.
            if self.buf.len() + take - usize::from(found) > MAX_BVH_LINE_BYTES {
                too_long = true;
                break;
            }
            self.buf.extend_from_slice(&available[..take]);
            self.reader.consume(take);
            if found {
                newline = true;
                break;
            }
        }
        if too_long {
            self.buf.clear();
            self.eof = true;
            return Err(self.error_at(
                self.line + 1,
                MAX_BVH_LINE_BYTES + 1,
                format!(
                    "line {} is longer than {MAX_BVH_LINE_BYTES} bytes, the longest line read \
                     (a BVH line holds one keyword or one frame)",
                    self.line + 1
                ),
            ));
        }
        if self.buf.is_empty() {
            self.eof = true;
            return Ok(false);
        }
        self.line += 1;
        self.last_newline = newline;
        self.last_len = self.buf.len() - usize::from(self.last_newline);
        if self.last_newline {
            self.buf.pop();
        }
        if self.buf.last() == Some(&b'\r') {
            self.buf.pop();
        }
        if self.line == 1 && self.buf.starts_with(b"\xEF\xBB\xBF") {
            // A UTF-8 byte-order mark: skip it but keep columns honest.
            self.pos = 3;
        }
        Ok(true)
    }

    /// The bytes of the current line.
    pub(super) fn line_bytes(&self) -> &[u8] {
        &self.buf[self.pos.min(self.buf.len())..]
    }

    /// The byte offset of the cursor in the current line.
    pub(super) fn cursor(&self) -> usize {
        self.pos
    }

    /// The next token of the current line, without reading further lines.
    pub(super) fn next_in_line(&mut self) -> Option<Token> {
        let buf = &self.buf;
        let mut i = self.pos;
        while i < buf.len() && buf[i].is_ascii_whitespace() {
            i += 1;
        }
        if i >= buf.len() {
            self.pos = buf.len();
            return None;
        }
        let start = i;
        while i < buf.len() && !buf[i].is_ascii_whitespace() {
            i += 1;
        }
        self.pos = i;
        Some(Token {
            line: self.line,
            column: start + 1,
            start,
            end: i,
        })
    }

    /// The next token, reading lines as needed; `None` at end of input.
    pub(super) fn next_token(&mut self) -> Result<Option<Token>, Error> {
        loop {
            if self.line > 0 {
                if let Some(t) = self.next_in_line() {
                    return Ok(Some(t));
                }
            }
            if !self.next_line()? {
                return Ok(None);
            }
        }
    }

    /// The next token, or an error naming what was `expected` at the end of
    /// input.
    pub(super) fn expect_token(&mut self, expected: &str) -> Result<Token, Error> {
        match self.next_token()? {
            Some(t) => Ok(t),
            None => Err(self.error_at_eof(format!("unexpected end of file: expected {expected}"))),
        }
    }

    /// The text of a token of the current line.
    pub(super) fn text(&self, tok: Token) -> &[u8] {
        &self.buf[tok.start..tok.end]
    }

    /// The token's text for messages: [`shown_bytes`] (control bytes
    /// escaped, at most [`crate::message::SHOWN_CHARS`] characters).
    pub(super) fn show(&self, tok: Token) -> String {
        shown_bytes(self.text(tok))
    }

    /// The rest of the current line from the cursor, trimmed, as a token
    /// (`None` when only whitespace is left). The cursor moves to the end of
    /// the line.
    pub(super) fn rest_of_line(&mut self) -> Option<Token> {
        let first = self.next_in_line()?;
        let mut last = first;
        while let Some(t) = self.next_in_line() {
            last = t;
        }
        Some(Token {
            line: first.line,
            column: first.column,
            start: first.start,
            end: last.end,
        })
    }

    /// A token covering `tok` minus its last `n` bytes.
    pub(super) fn shorten(tok: Token, n: usize) -> Token {
        Token {
            end: tok.end - n.min(tok.end - tok.start),
            ..tok
        }
    }

    /// A token covering `tok` minus its first `n` bytes.
    pub(super) fn skip_prefix(tok: Token, n: usize) -> Token {
        let n = n.min(tok.end - tok.start);
        Token {
            start: tok.start + n,
            column: tok.column + n,
            ..tok
        }
    }

    /// Whether a token is empty.
    pub(super) fn is_empty(tok: Token) -> bool {
        tok.start == tok.end
    }

    /// Parses a token as a finite number within `±MAX_BVH_VALUE`.
    pub(super) fn number(&self, tok: Token, what: &str) -> Result<f64, Error> {
        let text = self.text(tok);
        let v = parse_simple_decimal(text)
            .or_else(|| std::str::from_utf8(text).ok()?.parse::<f64>().ok())
            .ok_or_else(|| {
                self.error(
                    tok,
                    format!("expected a number ({what}), found '{}'", self.show(tok)),
                )
            })?;
        if !v.is_finite() {
            return Err(self.error(
                tok,
                format!(
                    "expected a finite number ({what}), found '{}'",
                    self.show(tok)
                ),
            ));
        }
        if v.abs() > MAX_BVH_VALUE {
            return Err(self.error(
                tok,
                format!(
                    "value '{}' ({what}) is out of range: |value| must be at most {MAX_BVH_VALUE:e}",
                    self.show(tok)
                ),
            ));
        }
        Ok(v)
    }
}

/// Exact powers of ten, all representable in `f64`.
const POW10: [f64; 16] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15,
];

/// The fast path for the common plain decimals of BVH files (`-12.345`,
/// `.5`, `7`): at most 15 digits (leading zeros included), no exponent. The digits form
/// an integer `m < 10¹⁵ < 2⁵³` and the result is `m / 10ᵏ`, one correctly
/// rounded division of two exact values, so it equals what
/// `str::parse::<f64>` gives (Clinger's fast path). `None` for anything
/// else, which then goes to `str::parse`.
fn parse_simple_decimal(text: &[u8]) -> Option<f64> {
    let (negative, digits) = match text.first()? {
        b'-' => (true, &text[1..]),
        b'+' => (false, &text[1..]),
        _ => (false, text),
    };
    // At most 15 digits (leading zeros included) and one point: m < 10¹⁵.
    if digits.is_empty() || digits.len() > 16 {
        return None;
    }
    let mut m: u64 = 0;
    let mut point: Option<usize> = None;
    for (i, &b) in digits.iter().enumerate() {
        let d = b.wrapping_sub(b'0');
        if d < 10 {
            m = m * 10 + u64::from(d);
        } else if b == b'.' && point.is_none() {
            point = Some(i);
        } else {
            return None;
        }
    }
    let frac_digits = match point {
        Some(p) => {
            if digits.len() == 1 {
                return None; // "." alone.
            }
            digits.len() - p - 1
        }
        None if digits.len() > 15 => return None,
        None => 0,
    };
    let v = m as f64 / POW10[frac_digits];
    Some(if negative { -v } else { v })
}

#[cfg(test)]
mod tests {
    use super::parse_simple_decimal;

    #[test]
    fn the_fast_path_agrees_with_str_parse() {
        let cases = [
            "0",
            "-0",
            "-0.0000",
            "5",
            ".0083333",
            "0.0083333",
            "0.00833333",
            "-12.345678",
            "123456789012345",
            "0.00000000000001",
            "99.999999",
            "-395.123456",
            "1.",
            "+3.25",
            "007.5",
            "0.1",
            "0.2",
            "0.3",
            "17.4562",
            "-0.726466",
            "93.3139",
        ];
        for c in cases {
            let want: f64 = c.parse().unwrap();
            let got = parse_simple_decimal(c.as_bytes()).unwrap();
            assert_eq!(got.to_bits(), want.to_bits(), "{c}: {got} vs {want}");
        }
        for c in [
            "",
            "-",
            ".",
            "-.",
            "1e5",
            "1.2.3",
            "nan",
            "inf",
            "1234567890123456",
            "--1",
            "1-",
            "0.0000000000000001",
        ] {
            assert!(parse_simple_decimal(c.as_bytes()).is_none(), "{c}");
        }
        // A deterministic sweep of random decimals.
        let mut x: u64 = 0x1234_5678_9ABC_DEF1;
        for _ in 0..200_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let int = (x >> 40) % 100_000;
            let frac = (x >> 8) % 1_000_000_000;
            let places = (x % 10) as usize;
            let frac = frac % 10u64.pow(places as u32);
            let s = if places == 0 {
                format!("-{int}")
            } else {
                format!("{int}.{frac:0places$}")
            };
            let want: f64 = s.parse().unwrap();
            let got = parse_simple_decimal(s.as_bytes()).unwrap();
            assert_eq!(got.to_bits(), want.to_bits(), "{s}");
        }
    }
}
