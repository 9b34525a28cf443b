//! `--batch DIR -o OUTDIR`: one job over every clip of a folder, in
//! parallel, with a progress bar on terminals; a bad file is reported and
//! skipped, the rest still done.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use rayon::prelude::*;

/// What one finished clip reports.
pub(crate) struct Done {
    /// The final max error of its fit, % of height.
    pub(crate) max_error_percent: f64,
    /// Its JSON report (for `--json`).
    pub(crate) json: serde_json::Value,
}

/// Runs `job(input, output)` on every `.bvh` of `dir` (sorted by name),
/// writing into `out_dir` under the same file names; prints one line per
/// clip (or one JSON object with `--json`) and a summary naming `verb`.
/// Errors when any clip failed, after doing all the others.
pub(crate) fn run_batch(
    dir: &Path,
    out_dir: &Path,
    verb: &str,
    as_json: bool,
    job: impl Fn(&Path, &Path) -> Result<Done, String> + Sync,
) -> Result<(), String> {
    let mut inputs: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| format!("{}: {e}", dir.display()))?
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.is_file() && p.extension().is_some_and(|e| e.eq_ignore_ascii_case("bvh")))
        .collect();
    inputs.sort();
    if inputs.is_empty() {
        return Err(format!("{}: no .bvh file in the folder", dir.display()));
    }
    std::fs::create_dir_all(out_dir).map_err(|e| format!("{}: {e}", out_dir.display()))?;
    let bar = indicatif::ProgressBar::with_draw_target(
        Some(inputs.len() as u64),
        if std::io::stderr().is_terminal() {
            indicatif::ProgressDrawTarget::stderr()
        } else {
            indicatif::ProgressDrawTarget::hidden()
        },
    );
    let results: Vec<(PathBuf, PathBuf, Result<Done, String>)> = inputs
        .par_iter()
        .map(|input| {
            let name = input.file_name().map(PathBuf::from).unwrap_or_default();
            let output = out_dir.join(name);
            let r = job(input, &output);
            bar.inc(1);
            (input.clone(), output, r)
        })
        .collect();
    bar.finish_and_clear();
    let failed = results.iter().filter(|(_, _, r)| r.is_err()).count();
    if as_json {
        let items: Vec<serde_json::Value> = results
            .iter()
            .map(|(i, _, r)| match r {
                Ok(done) => done.json.clone(),
                Err(e) => serde_json::json!({"input": i.display().to_string(), "error": e}),
            })
            .collect();
        println!(
            "{}",
            serde_json::json!({"clips": items, "done": results.len() - failed, "failed": failed})
        );
    } else {
        for (i, o, r) in &results {
            if let Ok(done) = r {
                println!(
                    "ok     {} -> {}: max error {:.4} % of height",
                    i.display(),
                    o.display(),
                    done.max_error_percent
                );
            }
        }
    }
    for (i, _, r) in &results {
        if let Err(e) = r {
            eprintln!("failed {}: {e}", i.display());
        }
    }
    eprintln!(
        "{verb} {} of {} clips into {}; {failed} failed",
        results.len() - failed,
        results.len(),
        out_dir.display()
    );
    if failed == 0 {
        Ok(())
    } else {
        Err(format!("{failed} of {} clips failed", results.len()))
    }
}
