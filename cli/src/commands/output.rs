//! Shared output plumbing: atomic BVH writes that never replace an input.

use std::path::Path;

use spacetime::{Clip, is_same_file, write_bvh_file_atomic};

/// Writes `clip` to `out` atomically; refuses to write onto any of
/// `inputs`, and to replace an existing file unless `force`.
pub(crate) fn write_clip(
    out: &Path,
    clip: &Clip,
    inputs: &[&Path],
    force: bool,
) -> Result<(), String> {
    for input in inputs {
        if is_same_file(input, out) {
            return Err(format!(
                "output {} is the input file; choose another output path",
                out.display()
            ));
        }
    }
    write_bvh_file_atomic(out, clip, force).map_err(|e| {
        let s = e.to_string();
        if out.exists() && !force {
            format!("{s} (pass --force to replace it)")
        } else {
            s
        }
    })
}

/// Reads a clip, printing the reader's warnings to stderr.
pub(crate) fn read_clip(path: &Path) -> Result<Clip, String> {
    let read = spacetime::read_bvh_file(path).map_err(|e| e.to_string())?;
    for w in &read.warnings {
        eprintln!("warning: {w}");
    }
    Ok(read.clip)
}
