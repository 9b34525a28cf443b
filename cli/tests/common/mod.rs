//! Helpers shared by the binary's integration tests (each test file
//! includes this module and uses a part of it).
#![allow(dead_code, clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The `spacetime` binary under test.
pub(crate) fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_spacetime"))
}

/// Runs the binary with `args` to completion.
pub(crate) fn run(args: &[&str]) -> Output {
    bin().args(args).output().unwrap()
}

/// Output bytes as text.
pub(crate) fn text(o: &[u8]) -> String {
    String::from_utf8_lossy(o).into_owned()
}

/// Starts the binary with `args` and kills it after `delay_ms` (to catch
/// it in the middle of a write).
pub(crate) fn kill_after(args: &[&str], delay_ms: u64) {
    let mut child = bin()
        .args(args)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(delay_ms));
    let _ = child.kill();
    let _ = child.wait();
}

/// A fresh, empty folder for one test.
pub(crate) fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("spacetime-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A path as `&str` (the test folders are ASCII).
pub(crate) fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Asserts the command was refused as a usage error: exit code 2 (a wrong
/// command line, as clap's own errors), no panic, and an `error:` line
/// that contains every one of `needles`.
pub(crate) fn assert_usage_error(o: &Output, what: &str, needles: &[&str]) {
    assert_failure(o, 2, what, needles);
}

/// Asserts the command failed the way a user error should: exit code 1
/// (not a panic's 101, not a signal), no panic message, and an `error:`
/// line that contains every one of `needles`.
pub(crate) fn assert_clean_failure(o: &Output, what: &str, needles: &[&str]) {
    assert_failure(o, 1, what, needles);
}

fn assert_failure(o: &Output, code: i32, what: &str, needles: &[&str]) {
    let err = text(&o.stderr);
    assert_eq!(
        o.status.code(),
        Some(code),
        "{what}: exit status {:?}, stderr:\n{err}",
        o.status
    );
    assert!(!err.contains("panicked"), "{what} panicked:\n{err}");
    assert!(
        err.lines()
            .any(|l| l.starts_with("error:") && needles.iter().all(|n| l.contains(n))),
        "{what}: no error line naming {needles:?}:\n{err}"
    );
}

/// Asserts the command succeeded, showing its stderr otherwise.
pub(crate) fn assert_ok(o: &Output, what: &str) {
    assert!(
        o.status.success(),
        "{what}: {:?}\n{}",
        o.status,
        text(&o.stderr)
    );
}

/// The names in a folder, sorted.
pub(crate) fn listing(d: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// Runs a system tool quietly; whether it succeeded.
pub(crate) fn tool(program: &str, args: &[&str]) -> bool {
    Command::new(program)
        .args(args)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// Whether this process runs as root (from `/proc`; false when unknown).
pub(crate) fn is_root() -> bool {
    std::fs::read_to_string("/proc/self/status")
        .unwrap_or_default()
        .lines()
        .find_map(|l| l.strip_prefix("Uid:"))
        .and_then(|l| l.split_whitespace().nth(1).map(|u| u == "0"))
        .unwrap_or(false)
}

/// The folder of real clips, or `None` (printed) outside CI when missing.
pub(crate) fn mocap_dir() -> Option<PathBuf> {
    tests::mocap_dir()
}
