//! Text from files and arguments made safe to print in messages.
//!
//! A message may quote what it found (a token, a joint name, a file name).
//! Printed raw, a control byte from a file would reach the terminal (an
//! ESC sequence recolours it or moves the cursor, a CR overwrites the
//! line), and a token of a corrupt file may be the rest of the file. So
//! quoted text goes through [`shown`]: control characters escaped
//! (`\x1b`, `\u{9b}`), bytes that are not UTF-8 escaped (`\xff`), and at
//! most [`SHOWN_CHARS`] characters, cut with `…`. Every
//! [`crate::Error`] and [`crate::Warning`] escapes control characters in
//! its whole text once more when displayed ([`escape_controls`]), so no
//! message prints a control character whatever built it.

use std::borrow::Cow;
use std::fmt::Write as _;

/// The most characters of a quoted token or name in a message; longer
/// ones are cut and end in `…`.
pub const SHOWN_CHARS: usize = 60;

/// `text` as a message quotes it: control characters escaped, at most
/// [`SHOWN_CHARS`] characters (an escape counts as one), cut with `…`.
///
/// ```
/// use spacetime::message::shown;
/// assert_eq!(shown("Hips\u{1b}[31m"), "Hips\\x1b[31m");
/// assert_eq!(shown(&"a".repeat(100)).chars().count(), 61);
/// ```
#[must_use]
pub fn shown(text: &str) -> String {
    shown_bytes(text.as_bytes())
}

/// [`shown`] of bytes that may not be UTF-8: bytes that are not part of a
/// UTF-8 character are written `\xNN`.
#[must_use]
pub fn shown_bytes(bytes: &[u8]) -> String {
    let mut out = String::new();
    let mut count = 0;
    for chunk in bytes.utf8_chunks() {
        for c in chunk.valid().chars() {
            if count == SHOWN_CHARS {
                out.push('…');
                return out;
            }
            push_escaped(&mut out, c, true);
            count += 1;
        }
        for b in chunk.invalid() {
            if count == SHOWN_CHARS {
                out.push('…');
                return out;
            }
            let _ = write!(out, "\\x{b:02x}");
            count += 1;
        }
    }
    out
}

/// `text` with its control characters escaped (`\x1b`, `\u{9b}`),
/// except newlines and tabs, which messages use themselves; borrowed when
/// there is nothing to escape. Not cut.
#[must_use]
pub fn escape_controls(text: &str) -> Cow<'_, str> {
    if !text.chars().any(|c| needs_escape(c, false)) {
        return Cow::Borrowed(text);
    }
    let mut out = String::with_capacity(text.len() + 8);
    for c in text.chars() {
        push_escaped(&mut out, c, false);
    }
    Cow::Owned(out)
}

/// Whether `c` is escaped: every control character, or (when not
/// `all`) every one but `\n` and `\t`.
fn needs_escape(c: char, all: bool) -> bool {
    c.is_control() && (all || !matches!(c, '\n' | '\t'))
}

fn push_escaped(out: &mut String, c: char, all: bool) {
    if !needs_escape(c, all) {
        out.push(c);
    } else if c.is_ascii() {
        let _ = write!(out, "\\x{:02x}", u32::from(c));
    } else {
        let _ = write!(out, "{}", c.escape_unicode());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn control_bytes_are_escaped_and_long_text_cut() {
        assert_eq!(shown("plain name"), "plain name");
        assert_eq!(shown("a\u{1b}[2Jb"), "a\\x1b[2Jb");
        assert_eq!(shown("cr\rlf\ntab\t"), "cr\\x0dlf\\x0atab\\x09");
        assert_eq!(shown("csi\u{9b}"), "csi\\u{9b}");
        assert_eq!(shown_bytes(b"bad\xff\xfeutf8"), "bad\\xff\\xfeutf8");
        let long = "é".repeat(100);
        let s = shown(&long);
        assert_eq!(s.chars().count(), SHOWN_CHARS + 1);
        assert!(s.ends_with('…'));
        assert_eq!(shown(&"x".repeat(SHOWN_CHARS)), "x".repeat(SHOWN_CHARS));
        assert_eq!(escape_controls("two\nlines\tok"), "two\nlines\tok");
        assert_eq!(escape_controls("esc\u{1b}\r"), "esc\\x1b\\x0d");
        assert!(matches!(escape_controls("clean"), Cow::Borrowed(_)));
    }
}
