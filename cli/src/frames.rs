//! Parsing frame selections: `--frames 0,10,-1,20..40`.

/// Parses a comma-separated list of frame indices and `A..B` ranges (`B`
/// exclusive) against a clip of `len` frames. Negative numbers count from
/// the end (`-1` is the last frame); either side of a range may be
/// omitted (`..10`, `100..`).
pub(crate) fn parse_frame_list(spec: &str, len: usize) -> Result<Vec<usize>, String> {
    let mut out = Vec::new();
    for part in spec.split(',') {
        let part = part.trim();
        if part.is_empty() {
            return Err(format!("empty item in frame list '{spec}'"));
        }
        if let Some((start, end)) = bounds(part, len)? {
            if start > end {
                return Err(format!("range '{part}' is reversed ({start} > {end})"));
            }
            out.extend(start..end);
        } else {
            out.push(index(part, len, true)?);
        }
    }
    Ok(out)
}

/// Parses one `A..B` range (B exclusive) against `len` frames.
pub(crate) fn parse_frame_range(spec: &str, len: usize) -> Result<std::ops::Range<usize>, String> {
    let Some((start, end)) = bounds(spec, len)? else {
        return Err(format!("frame range '{spec}' is not of the form A..B"));
    };
    if start >= end {
        return Err(format!("frame range '{spec}' is empty ({start}..{end})"));
    }
    Ok(start..end)
}

/// The bounds of an `A..B` item (either side may be empty), or `None` when
/// `spec` is not a range.
fn bounds(spec: &str, len: usize) -> Result<Option<(usize, usize)>, String> {
    let Some((a, b)) = spec.split_once("..") else {
        return Ok(None);
    };
    let start = if a.trim().is_empty() {
        0
    } else {
        index(a, len, true)?
    };
    let end = if b.trim().is_empty() {
        len
    } else {
        index(b, len, false)?
    };
    Ok(Some((start, end)))
}

/// One index; `must_be_frame` excludes `len` itself (allowed as a range's
/// exclusive end).
fn index(s: &str, len: usize, must_be_frame: bool) -> Result<usize, String> {
    let s = s.trim();
    let v: i64 = s
        .parse()
        .map_err(|_| format!("'{s}' is not a frame number"))?;
    let len_i = i64::try_from(len).map_err(|_| "clip too long".to_string())?;
    let abs = if v < 0 { len_i + v } else { v };
    let limit = if must_be_frame { len_i - 1 } else { len_i };
    if abs < 0 || abs > limit {
        return Err(format!(
            "frame {v} is outside the clip's {len} frames (0..{len}, or -{len}..-1)"
        ));
    }
    usize::try_from(abs).map_err(|_| format!("bad frame {v}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_ranges_and_negatives() {
        assert_eq!(parse_frame_list("0,2,-1", 10).unwrap(), vec![0, 2, 9]);
        assert_eq!(parse_frame_list("3..6", 10).unwrap(), vec![3, 4, 5]);
        assert_eq!(parse_frame_list("-3..", 10).unwrap(), vec![7, 8, 9]);
        assert_eq!(parse_frame_list("..2,-1", 10).unwrap(), vec![0, 1, 9]);
        assert_eq!(parse_frame_range("2..-2", 10).unwrap(), 2..8);
    }

    #[test]
    fn errors_name_the_bad_item() {
        let e = parse_frame_list("0,10", 10).unwrap_err();
        assert!(e.contains("frame 10") && e.contains("10 frames"), "{e}");
        assert!(parse_frame_list("-11", 10).unwrap_err().contains("-11"));
        assert!(parse_frame_list("a", 10).unwrap_err().contains("'a'"));
        assert!(parse_frame_list("1,,2", 10).unwrap_err().contains("empty"));
        assert!(
            parse_frame_list("5..3", 10)
                .unwrap_err()
                .contains("reversed")
        );
        assert!(parse_frame_range("3..3", 10).unwrap_err().contains("empty"));
        assert!(parse_frame_range("0..11", 10).is_err());
    }
}
