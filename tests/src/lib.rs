//! Shared helpers for the cross-crate integration tests in `tests/tests/`.
//!
//! The real motion-capture clips are not part of this repository. They are
//! found through `$SPACETIME_MOCAP_DIR`, else in `../shared/data/mocap/`
//! beside the project root (located from `CARGO_MANIFEST_DIR`, never the
//! working directory). Where they are missing a test prints that it was
//! skipped and why; under `CI=true` missing data is a failure.

use std::path::PathBuf;

/// The folder of real BVH clips, or `None` (after printing why) when it is
/// missing outside CI.
///
/// # Panics
/// Under `CI=true` when the folder is missing: CI must have the data.
#[must_use]
pub fn mocap_dir() -> Option<PathBuf> {
    let (dir, source) = match std::env::var_os("SPACETIME_MOCAP_DIR") {
        Some(d) => (PathBuf::from(d), "$SPACETIME_MOCAP_DIR"),
        None => (
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/mocap"),
            "../shared/data/mocap beside the project root",
        ),
    };
    if dir.is_dir() {
        return Some(dir);
    }
    let msg = format!(
        "real mocap clips not found at {} ({source}); set SPACETIME_MOCAP_DIR",
        dir.display()
    );
    if std::env::var("CI").is_ok_and(|v| v == "true") {
        panic!("{msg}: under CI=true the real-data tests must run");
    }
    eprintln!("SKIPPED: {msg}");
    None
}

/// Every `.bvh` file in the mocap folder, sorted by name (found by listing
/// the folder, not from a fixed list). Empty when the folder is missing
/// outside CI.
///
/// # Panics
/// Under `CI=true` when the folder is missing or holds no clip.
#[must_use]
pub fn mocap_clips() -> Vec<PathBuf> {
    let Some(dir) = mocap_dir() else {
        return Vec::new();
    };
    let mut clips: Vec<PathBuf> = std::fs::read_dir(&dir)
        .map(|rd| {
            rd.filter_map(Result::ok)
                .map(|e| e.path())
                .filter(|p| p.extension().is_some_and(|e| e.eq_ignore_ascii_case("bvh")))
                .collect()
        })
        .unwrap_or_default();
    clips.sort();
    assert!(
        !clips.is_empty() || !std::env::var("CI").is_ok_and(|v| v == "true"),
        "no .bvh clip in {}",
        dir.display()
    );
    clips
}

/// One named clip from the mocap folder, or `None` when the folder is
/// missing outside CI.
///
/// # Panics
/// When the folder exists but the clip is not in it.
#[must_use]
pub fn mocap_clip(name: &str) -> Option<PathBuf> {
    let p = mocap_dir()?.join(name);
    assert!(
        p.is_file(),
        "clip {} missing from the mocap folder",
        p.display()
    );
    Some(p)
}
