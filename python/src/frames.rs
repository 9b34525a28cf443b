//! Frame selections as the command line reads them (`0,10,-1,20..40`,
//! `A..B` end exclusive, negative numbers from the end), and as Python
//! gives them (an `int` sequence, `(start, end)` pairs, `range`s).

use pyo3::prelude::*;
use pyo3::types::{PyRange, PyString};

use crate::convert::type_name;

/// Parses a comma-separated list of frame indices and `A..B` ranges
/// against a clip of `len` frames, as `spacetime positions --frames`.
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
            out.push(index_str(part, len, true)?);
        }
    }
    Ok(out)
}

/// Parses one `A..B` range (B exclusive), as `--pin-hands`.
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
        index_str(a, len, true)?
    };
    let end = if b.trim().is_empty() {
        len
    } else {
        index_str(b, len, false)?
    };
    Ok(Some((start, end)))
}

fn index_str(s: &str, len: usize, must_be_frame: bool) -> Result<usize, String> {
    let s = s.trim();
    let v: i64 = s
        .parse()
        .map_err(|_| format!("'{s}' is not a frame number"))?;
    index(v, len, must_be_frame)
}

/// One index, negative from the end; `must_be_frame` excludes `len`
/// itself (allowed as a range's exclusive end).
pub(crate) fn index(v: i64, len: usize, must_be_frame: bool) -> Result<usize, String> {
    let len_i = i64::try_from(len).map_err(|_| "clip too long".to_string())?;
    let abs = if v < 0 { len_i.saturating_add(v) } else { v };
    let limit = if must_be_frame { len_i - 1 } else { len_i };
    if abs < 0 || abs > limit {
        return Err(format!(
            "frame {v} is outside the clip's {len} frames (0..{len}, or -{len}..-1)"
        ));
    }
    usize::try_from(abs).map_err(|_| format!("bad frame {v}"))
}

/// A frame selection given to a method: `None` (every frame), the command
/// line's text (`"0,10,-1,20..40"`), a `range` or a sequence of `int`s
/// (negative from the end).
pub(crate) fn frames_of(obj: Option<&Bound<'_, PyAny>>, len: usize) -> PyResult<Vec<usize>> {
    let bad = |m: String| pyo3::exceptions::PyValueError::new_err(format!("frames: {m}"));
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok((0..len).collect());
    };
    if let Ok(s) = obj.cast::<PyString>() {
        return parse_frame_list(&s.to_cow()?, len).map_err(bad);
    }
    if obj.is_instance_of::<PyRange>() {
        // A range is its ints (Python's own stepping and bounds).
        let items: Vec<i64> = obj
            .try_iter()?
            .map(|i| i?.extract())
            .collect::<PyResult<_>>()?;
        return items
            .into_iter()
            .map(|v| index(v, len, true).map_err(bad))
            .collect();
    }
    let items: Vec<i64> = obj.extract().map_err(|_| {
        pyo3::exceptions::PyTypeError::new_err(format!(
            "frames: expected None, a frame list such as \"0,10,-1,20..40\", a range or a sequence of ints, got {}",
            type_name(obj)
        ))
    })?;
    items
        .into_iter()
        .map(|v| index(v, len, true).map_err(bad))
        .collect()
}

/// A frame range given as the command line's `"A..B"` or a `(start, end)`
/// pair (end exclusive, negative from the end) or a `range` of step 1.
pub(crate) fn range_of(
    obj: &Bound<'_, PyAny>,
    len: usize,
) -> Result<std::ops::Range<usize>, String> {
    if let Ok(s) = obj.cast::<PyString>() {
        let s = s.to_cow().map_err(|e| e.to_string())?;
        return parse_frame_range(&s, len);
    }
    let (a, b): (i64, i64) = if let Ok(r) = obj.cast::<PyRange>() {
        let step: i64 = r
            .getattr("step")
            .and_then(|s| s.extract())
            .map_err(|e| e.to_string())?;
        if step != 1 {
            return Err("a frame range must have step 1".into());
        }
        let get = |name: &str| -> Result<i64, String> {
            r.getattr(name)
                .and_then(|v| v.extract())
                .map_err(|e| e.to_string())
        };
        (get("start")?, get("stop")?)
    } else {
        obj.extract().map_err(|_| {
            format!(
                "expected \"A..B\", a (start, end) pair of frame numbers or a range, got {}",
                obj.repr().map_or_else(
                    |_| type_name(obj),
                    |r| spacetime::message::shown(&r.to_string())
                )
            )
        })?
    };
    let start = index(a, len, true)?;
    let end = index(b, len, false)?;
    if start >= end {
        return Err(format!("frame range {a}..{b} is empty ({start}..{end})"));
    }
    Ok(start..end)
}
