//! Frame selections as the command line reads them (`0,10,-1,20..40`,
//! `A..B` end exclusive, negative numbers from the end), and as Python
//! gives them (an `int` sequence, `(start, end)` pairs, `range`s).

use pyo3::prelude::*;
use pyo3::types::{PyRange, PyString};

use spacetime::frames::{frame_index, parse_frame_list, parse_frame_range};

use crate::convert::type_name;

/// A frame selection given to a method: `None` (every frame), the command
/// line's text (`"0,10,-1,20..40"`), a `range` or a sequence of `int`s
/// (negative from the end).
pub(crate) fn frames_of(obj: Option<&Bound<'_, PyAny>>, len: usize) -> PyResult<Vec<usize>> {
    let bad = |m: String| pyo3::exceptions::PyValueError::new_err(format!("frames: {m}"));
    let Some(obj) = obj.filter(|o| !o.is_none()) else {
        return Ok((0..len).collect());
    };
    if let Ok(s) = obj.cast::<PyString>() {
        return parse_frame_list(&s.to_cow()?, len).map_err(|e| bad(e.to_string()));
    }
    if obj.is_instance_of::<PyRange>() {
        // A range is its ints (Python's own stepping and bounds).
        let items: Vec<i64> = obj
            .try_iter()?
            .map(|i| i?.extract())
            .collect::<PyResult<_>>()?;
        return items
            .into_iter()
            .map(|v| frame_index(v, len, true).map_err(|e| bad(e.to_string())))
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
        .map(|v| frame_index(v, len, true).map_err(|e| bad(e.to_string())))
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
        return parse_frame_range(&s, len).map_err(|e| e.to_string());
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
    let start = frame_index(a, len, true).map_err(|e| e.to_string())?;
    let end = frame_index(b, len, false).map_err(|e| e.to_string())?;
    if start >= end {
        return Err(format!("frame range {a}..{b} is empty ({start}..{end})"));
    }
    Ok(start..end)
}
