//! One module per subcommand.

/// The prefix that marks a command's error as a usage error: the command
/// line itself is wrong (an option's value or a combination of options),
/// found after clap parsed it. `main` strips it and exits with status 2,
/// as clap does for the errors it finds; every other error exits with 1.
pub(crate) const USAGE: &str = "\u{1}usage\u{1}";

/// Marks `message` as a usage error (exit status 2).
pub(crate) fn usage(message: impl std::fmt::Display) -> String {
    format!("{USAGE}{message}")
}

static STRICT: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Sets `--strict`: warnings become errors.
pub(crate) fn set_strict(on: bool) {
    STRICT.store(on, std::sync::atomic::Ordering::Relaxed);
}

/// A warning: printed on standard error, or with `--strict` an error
/// (exit status 1) that names the option.
pub(crate) fn warn(message: impl std::fmt::Display) -> Result<(), String> {
    let message = message.to_string();
    if STRICT.load(std::sync::atomic::Ordering::Relaxed) {
        Err(format!("{message} (--strict makes warnings errors)"))
    } else if message.contains(": warning: ") {
        // Already located as `file:line:column: warning: …`.
        eprintln!("{message}");
        Ok(())
    } else {
        eprintln!("warning: {message}");
        Ok(())
    }
}

mod batch;
pub(crate) mod bench;
mod bench_editor;
mod bench_robot;
pub(crate) mod convert;
pub(crate) mod demo;
pub(crate) mod edit;
pub(crate) mod example;
pub(crate) mod export;
mod humanoid_arg;
pub(crate) mod info;
pub(crate) mod morph;
mod output;
pub(crate) mod positions;
pub(crate) mod quality;
pub(crate) mod render;
pub(crate) mod retarget;
pub(crate) mod robot;
pub(crate) mod serve;
mod serve_robot;
pub(crate) mod shell;
pub(crate) mod terrain;
pub(crate) mod transition;
