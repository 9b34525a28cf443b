//! Shared output plumbing: atomic BVH writes that never replace an input.

use std::path::Path;

use spacetime::{Clip, is_same_file, write_bvh_file_atomic};

/// Writes `clip` to `out` atomically (BVH, or glTF when `out` ends in
/// `.glb` or `.gltf`); refuses to write onto any of `inputs`, and to
/// replace an existing file unless `force`.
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
    // An output named .glb or .gltf is written as glTF (the clip's unit
    // guessed from its height, as `spacetime export` does by default).
    let written = match spacetime::gltf::Container::from_path(out) {
        Some(c) => c
            .encode(clip, &spacetime::gltf::GltfOptions::default())
            .and_then(|bytes| spacetime::write_file_atomic(out, &bytes, force)),
        None => write_bvh_file_atomic(out, clip, force),
    };
    written.map_err(|e| {
        let s = e.to_string();
        if spacetime::would_replace(out) && !force {
            format!("{s} (pass --force to replace it)")
        } else {
            s
        }
    })
}

/// Standard output carries one thing: refuses `--json` with an output of
/// `-` (or `/dev/stdout`), which would interleave the report with the clip.
pub(crate) fn one_stdout(out: &Path, json: bool) -> Result<(), String> {
    if json && (out == Path::new("-") || out == Path::new("/dev/stdout")) {
        return Err(super::usage(format!(
            "-o {} and --json both write to standard output; write the clip to a file, or drop --json (the report goes to standard error)",
            out.display()
        )));
    }
    Ok(())
}

/// The value of `--levels`: a number of fitting levels, 1 to 30 (clap
/// names the flag in its error).
pub(crate) fn parse_levels(s: &str) -> Result<usize, String> {
    match s.parse::<usize>() {
        Ok(n) if (1..=30).contains(&n) => Ok(n),
        _ => Err(format!("'{s}' is not a number of levels from 1 to 30")),
    }
}

/// Reads a clip (`-`: standard input), printing the reader's warnings to
/// stderr.
pub(crate) fn read_clip(path: &Path) -> Result<Clip, String> {
    let read = if path == Path::new("-") {
        spacetime::read_bvh(std::io::stdin().lock(), "<standard input>")
    } else {
        spacetime::read_bvh_file(path)
    }
    .map_err(|e| e.to_string())?;
    for w in &read.warnings {
        super::warn(w)?;
    }
    Ok(read.clip)
}

/// Prints the per-level table of a fit (the paper's Table 1 columns, the IK
/// iterations, and the frame of each level's largest error) on standard
/// output: `bench`'s result.
pub(crate) fn print_levels(levels: &[spacetime::LevelReport]) {
    print!("{}", levels_table(levels));
}

/// The same table on standard error: an edit command's report is a
/// message (standard output carries only data: `--json`, or the clip when
/// the output is `-`).
pub(crate) fn eprint_levels(levels: &[spacetime::LevelReport]) {
    eprint!("{}", levels_table(levels));
}

fn levels_table(levels: &[spacetime::LevelReport]) -> String {
    use std::fmt::Write as _;
    let mut s = String::from(
        "  level  frames/knot  time (ms)  IK iter.  max error (%)  at frame  mean error (%)  max orient. (deg)  at frame\n",
    );
    let frame = |f: Option<usize>| f.map_or_else(|| "-".to_owned(), |f| f.to_string());
    for (k, l) in levels.iter().enumerate() {
        let _ = writeln!(
            s,
            "  {:>5}  {:>11}  {:>9.3}  {:>8}  {:>13.4}  {:>8}  {:>14.4}  {:>17.3}  {:>8}",
            k + 1,
            l.frames_per_knot,
            1e3 * l.seconds,
            l.ik_iterations,
            l.max_error_percent,
            frame(l.max_error_frame),
            l.mean_error_percent,
            l.max_orientation_error_degrees,
            frame(l.max_orientation_error_frame),
        );
    }
    s
}

/// A fit's constraint count, initial error and per-level table.
pub(crate) fn print_fit(report: &spacetime::FitReport) {
    eprintln!(
        "  {} constraints on {} frames; error before level 1 {:.4} % of height {:.3}{}",
        report.constraints,
        report.constrained_frames,
        report.initial_max_error_percent,
        report.height,
        report
            .initial_max_error_frame
            .map_or_else(String::new, |f| format!(" (at frame {f})"))
    );
    eprint_levels(&report.levels);
}
