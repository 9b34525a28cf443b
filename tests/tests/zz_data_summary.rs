//! The closing word of a test run on the real clips: how many tests read
//! them, or that they were skipped, and why.
//!
//! Named to sort last: cargo runs the `tests` package's test binaries last
//! and in name order, so this one runs after every data test of the run
//! (only the doc-tests follow). It writes straight to the standard error
//! stream, which libtest does not capture (it captures the `print!` and
//! `eprint!` macros), so the line shows in a passing run.

use std::io::Write as _;

#[test]
fn real_data_summary() {
    let line = tests::data_test_summary();
    // Under CI=true missing data fails here too, after the summary.
    let missing = !tests::mocap_location().0.is_dir();
    let _ = std::io::stderr().write_all(format!("\n{line}\n\n").as_bytes());
    assert!(
        !(missing && tests::is_ci()),
        "{line}: under CI=true the real-data tests must run"
    );
}
