//! Frame selections as text, the command line's (and the Python
//! package's) way to name frames: `0,10,-1,20..40`. An index counts from
//! 0, a negative one from the end (`-1` is the last frame); `A..B` is a
//! range with `B` exclusive, either side may be left out (`..10`,
//! `100..`).

use crate::Error;

fn syntax(text: &str, what: String) -> Error {
    Error::Syntax {
        text: text.to_owned(),
        what,
    }
}

/// The frames of a comma-separated list of indices and `A..B` ranges on a
/// clip of `len` frames, in the order given.
///
/// # Errors
/// [`Error::Syntax`] naming the bad item: not a number, an empty item, a
/// reversed range, a frame outside the clip.
pub fn parse_frame_list(spec: &str, len: usize) -> Result<Vec<usize>, Error> {
    let mut out = Vec::new();
    for part in spec.split(',') {
        let part = part.trim();
        if part.is_empty() {
            return Err(syntax(spec, format!("empty item in frame list '{spec}'")));
        }
        if let Some((start, end)) = bounds(part, len)? {
            if start > end {
                return Err(syntax(
                    part,
                    format!("range '{part}' is reversed ({start} > {end})"),
                ));
            }
            out.extend(start..end);
        } else {
            out.push(parse_index(part, len, true)?);
        }
    }
    Ok(out)
}

/// One `A..B` range (`B` exclusive, not empty) on a clip of `len` frames.
///
/// # Errors
/// [`Error::Syntax`]: not of the form `A..B`, empty, or outside the clip.
pub fn parse_frame_range(spec: &str, len: usize) -> Result<std::ops::Range<usize>, Error> {
    let Some((start, end)) = bounds(spec, len)? else {
        return Err(syntax(
            spec,
            format!("frame range '{spec}' is not of the form A..B"),
        ));
    };
    if start >= end {
        return Err(syntax(
            spec,
            format!("frame range '{spec}' is empty ({start}..{end})"),
        ));
    }
    Ok(start..end)
}

/// The frame `v` names on a clip of `len` frames (negative from the end).
/// `must_be_frame` excludes `len` itself, which a range's exclusive end
/// may be.
///
/// # Errors
/// [`Error::Syntax`] when `v` is outside the clip.
pub fn frame_index(v: i64, len: usize, must_be_frame: bool) -> Result<usize, Error> {
    let outside = || {
        syntax(
            &v.to_string(),
            format!("frame {v} is outside the clip's {len} frames (0..{len}, or -{len}..-1)"),
        )
    };
    let len_i = i64::try_from(len).map_err(|_| outside())?;
    let abs = if v < 0 { len_i.saturating_add(v) } else { v };
    let limit = if must_be_frame { len_i - 1 } else { len_i };
    if abs < 0 || abs > limit {
        return Err(outside());
    }
    usize::try_from(abs).map_err(|_| outside())
}

/// The bounds of an `A..B` item (either side may be empty), or `None` when
/// `spec` is not a range.
fn bounds(spec: &str, len: usize) -> Result<Option<(usize, usize)>, Error> {
    let Some((a, b)) = spec.split_once("..") else {
        return Ok(None);
    };
    let start = if a.trim().is_empty() {
        0
    } else {
        parse_index(a, len, true)?
    };
    let end = if b.trim().is_empty() {
        len
    } else {
        parse_index(b, len, false)?
    };
    Ok(Some((start, end)))
}

fn parse_index(s: &str, len: usize, must_be_frame: bool) -> Result<usize, Error> {
    let s = s.trim();
    let v: i64 = s
        .parse()
        .map_err(|_| syntax(s, format!("'{s}' is not a frame number")))?;
    frame_index(v, len, must_be_frame)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn lists_ranges_and_negatives() {
        assert_eq!(parse_frame_list("0,2,-1", 10).unwrap(), vec![0, 2, 9]);
        assert_eq!(parse_frame_list("3..6", 10).unwrap(), vec![3, 4, 5]);
        assert_eq!(parse_frame_list("-3..", 10).unwrap(), vec![7, 8, 9]);
        assert_eq!(parse_frame_list("..2,-1", 10).unwrap(), vec![0, 1, 9]);
        assert_eq!(parse_frame_range("2..-2", 10).unwrap(), 2..8);
        assert_eq!(frame_index(-10, 10, true).unwrap(), 0);
        assert_eq!(frame_index(10, 10, false).unwrap(), 10);
    }

    #[test]
    fn errors_name_the_bad_item() {
        let e = |r: Result<Vec<usize>, Error>| r.unwrap_err().to_string();
        let m = e(parse_frame_list("0,10", 10));
        assert!(m.contains("frame 10") && m.contains("10 frames"), "{m}");
        assert!(e(parse_frame_list("-11", 10)).contains("-11"));
        assert!(e(parse_frame_list("a", 10)).contains("'a'"));
        assert!(e(parse_frame_list("1,,2", 10)).contains("empty"));
        assert!(e(parse_frame_list("5..3", 10)).contains("reversed"));
        let r = parse_frame_range("3..3", 10).unwrap_err().to_string();
        assert!(r.contains("empty"), "{r}");
        assert!(parse_frame_range("0..11", 10).is_err());
        assert!(frame_index(i64::MIN, 10, true).is_err());
        assert!(frame_index(10, 10, true).is_err());
    }
}
