//! Runs numbered fuzz cases on every core, catching panics, and reports
//! the failures with their inputs (shared by `fuzz_bvh.rs` and
//! `fuzz_edit.rs`).
//!
//! `SPACETIME_FUZZ_CASES` sets the number of cases (default: the test's
//! own), `SPACETIME_FUZZ_FIRST` the first case number (default 0).

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Mutex;
use std::time::Instant;

use tests::fuzz::Verdict;

/// What a run did (it panics on any failure, so only successful runs
/// return).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Run {
    /// Cases run.
    pub(crate) cases: u64,
    /// Inputs the reader accepted.
    pub(crate) accepted: u64,
    /// Inputs the reader rejected.
    pub(crate) rejected: u64,
}

impl Run {
    /// The harness is only useful if it reaches both outcomes often: with
    /// at least 1000 cases, each of accepted and rejected is more than a
    /// `1/parts` share.
    ///
    /// # Panics
    /// When one outcome is rarer than that.
    pub(crate) fn assert_two_sided(&self, parts: u64) {
        let Self {
            cases,
            accepted,
            rejected,
        } = *self;
        if cases >= 1000 {
            assert!(
                accepted * parts > cases && rejected * parts > cases,
                "{accepted} accepted and {rejected} rejected of {cases}: the inputs are too one-sided"
            );
        }
    }
}

fn env_u64(name: &str, default: u64) -> u64 {
    match std::env::var(name) {
        Ok(v) => v
            .trim()
            .replace('_', "")
            .parse()
            .unwrap_or_else(|_| panic!("{name}={v} is not a whole number")),
        Err(_) => default,
    }
}

fn message(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_owned()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "(a panic without a message)".into()
    }
}

/// Runs cases `first .. first + count` (see the module docs): `make(k)`
/// builds case `k`'s input and `check(k, input)` checks it, panicking on a
/// broken property. Failing inputs are written to
/// `CARGO_TARGET_TMPDIR/fuzz-{name}-{k}.{ext}`.
///
/// # Panics
/// When any case fails, listing the first failures.
pub(crate) fn run_cases(
    name: &str,
    ext: &str,
    default_cases: u64,
    make: impl Fn(u64) -> Vec<u8> + Sync,
    check: impl Fn(u64, &[u8]) -> Verdict + Sync,
) -> Run {
    let first = env_u64("SPACETIME_FUZZ_FIRST", 0);
    let count = env_u64("SPACETIME_FUZZ_CASES", default_cases);
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get()) as u64;
    let failures: Mutex<Vec<(u64, String, String)>> = Mutex::new(Vec::new());
    let start = Instant::now();
    let totals: Vec<(u64, u64)> = std::thread::scope(|s| {
        let workers: Vec<_> = (0..threads)
            .map(|t| {
                let (make, check, failures) = (&make, &check, &failures);
                s.spawn(move || {
                    let (mut accepted, mut rejected) = (0u64, 0u64);
                    let mut k = first + t;
                    while k < first + count {
                        let input = make(k);
                        match catch_unwind(AssertUnwindSafe(|| check(k, &input))) {
                            Ok(Verdict::Accepted) => accepted += 1,
                            Ok(Verdict::Rejected) => rejected += 1,
                            Err(payload) => {
                                let path = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"))
                                    .join(format!("fuzz-{name}-{k}.{ext}"));
                                let saved = match std::fs::write(&path, &input) {
                                    Ok(()) => path.display().to_string(),
                                    Err(e) => format!("(not saved: {e})"),
                                };
                                let mut f = failures.lock().unwrap();
                                f.push((k, message(payload.as_ref()), saved));
                                if f.len() >= 20 {
                                    break;
                                }
                            }
                        }
                        k += threads;
                    }
                    (accepted, rejected)
                })
            })
            .collect();
        workers.into_iter().map(|w| w.join().unwrap()).collect()
    });
    let accepted: u64 = totals.iter().map(|t| t.0).sum();
    let rejected: u64 = totals.iter().map(|t| t.1).sum();
    let seconds = start.elapsed().as_secs_f64();
    let mut failures = failures.into_inner().unwrap();
    failures.sort();
    eprintln!(
        "fuzz {name}: cases {first}..{} on {threads} threads: {accepted} accepted, {rejected} \
         rejected, {} failed, {seconds:.1} s",
        first + count,
        failures.len()
    );
    if !failures.is_empty() {
        let mut report = format!("{} fuzz case(s) of '{name}' failed:\n", failures.len());
        for (k, msg, saved) in failures.iter().take(10) {
            report.push_str(&format!(
                "\ncase {k} (input {saved}; rerun with SPACETIME_FUZZ_FIRST={k} \
                 SPACETIME_FUZZ_CASES=1):\n{msg}\n"
            ));
        }
        panic!("{report}");
    }
    Run {
        cases: accepted + rejected,
        accepted,
        rejected,
    }
}
