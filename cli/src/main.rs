//! `spacetime`: the command-line tool over the `spacetime` library.
//!
//! Thin by design: argument parsing and dispatch, one file per
//! subcommand under `commands/`, no algorithms.

use std::process::ExitCode;

use clap::{CommandFactory, Parser, Subcommand};

mod commands;

/// Hierarchical motion editing of motion-capture (BVH) clips, after Lee &
/// Shin, SIGGRAPH 99.
#[derive(Parser)]
#[command(name = "spacetime", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// Treat warnings (an odd but readable input line, a terrain steeper
    /// than half the character's height, …) as errors: exit 1, write nothing.
    #[arg(long, global = true)]
    strict: bool,
}

#[derive(Subcommand)]
enum Command {
    /// The complete demo on the built-in walk: retarget, terrain with a doorway, pictures.
    Demo(commands::demo::Args),
    /// Write the built-in example: a procedurally generated walk.
    Example(commands::example::Args),
    /// Describe a clip: joints, frames, height, humanoid map, foot contacts.
    Info(commands::info::Args),
    /// World positions of every joint (CSV by default, or JSON).
    Positions(commands::positions::Args),
    /// Rewrite a clip, optionally resampled or cut to a frame range.
    Convert(commands::convert::Args),
    /// The Table 1 benchmark: per-level times and errors, with baselines.
    Bench(commands::bench::Args),
    /// Retarget a clip to a character with other proportions.
    Retarget(commands::retarget::Args),
    /// Walk a clip over rough terrain (and under doorways).
    Terrain(commands::terrain::Args),
    /// Morph the character's proportions over time, keeping the stride.
    Morph(commands::morph::Args),
    /// A transition from one clip into another.
    Transition(commands::transition::Args),
    /// Edit a clip to meet the constraints of a JSON constraint file.
    Edit(commands::edit::Args),
    /// How an edit changed a motion: foot slide and depth, pops, accelerations, bone drift.
    Quality(commands::quality::Args),
    /// Export a clip as glTF 2.0 (.glb or .gltf) for game engines and web viewers.
    Export(commands::export::Args),
    /// Retarget a human clip onto a humanoid robot (URDF): CSV/JSON/NPZ/BVH joint trajectories.
    Robot(commands::robot::Args),
    /// Draw clips (original ghosted under edits) to PNG, SVG or GIF.
    Render(commands::render::Args),
    /// The motion editor in the browser: drag joints, the clip follows.
    Serve(commands::serve::Args),
    /// Print a shell completion script (bash, zsh, fish, elvish, powershell).
    Completions(commands::shell::CompletionsArgs),
    /// Print the manual page (roff), or write one per command with --dir.
    Man(commands::shell::ManArgs),
}

/// The exit status of a process whose reader went away (128 + SIGPIPE),
/// as `yes | head` has.
const BROKEN_PIPE: u8 = 141;

/// The exit status of a usage error (a wrong command line), clap's.
const USAGE_ERROR: u8 = 2;

fn is_broken_pipe(message: &str) -> bool {
    message.contains("Broken pipe (os error 32)") || message.ends_with("Broken pipe")
}

fn main() -> ExitCode {
    // A reader that stops early (`spacetime info - | head`) is not an
    // error to report: printing to the closed pipe ends the run quietly.
    let default_hook = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let text = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        if !(text.starts_with("failed printing to stdout") && is_broken_pipe(text)) {
            default_hook(info);
        }
    }));
    match std::panic::catch_unwind(run) {
        Ok(code) => code,
        Err(payload) => {
            let text = payload
                .downcast_ref::<String>()
                .map(String::as_str)
                .unwrap_or("");
            if is_broken_pipe(text) {
                ExitCode::from(BROKEN_PIPE)
            } else {
                ExitCode::FAILURE
            }
        }
    }
}

fn run() -> ExitCode {
    let cli = Cli::parse();
    commands::set_strict(cli.strict);
    let result = match cli.command {
        Command::Demo(a) => commands::demo::run(a),
        Command::Example(a) => commands::example::run(a),
        Command::Info(a) => commands::info::run(a),
        Command::Positions(a) => commands::positions::run(a),
        Command::Convert(a) => commands::convert::run(a),
        Command::Bench(a) => commands::bench::run(a),
        Command::Retarget(a) => commands::retarget::run(a),
        Command::Terrain(a) => commands::terrain::run(a),
        Command::Morph(a) => commands::morph::run(a),
        Command::Transition(a) => commands::transition::run(a),
        Command::Edit(a) => commands::edit::run(a),
        Command::Quality(a) => commands::quality::run(a),
        Command::Robot(a) => commands::robot::run(a),
        Command::Export(a) => commands::export::run(a),
        Command::Render(a) => commands::render::run(a),
        Command::Serve(a) => commands::serve::run(a),
        Command::Completions(a) => commands::shell::completions(&a, Cli::command()),
        Command::Man(a) => commands::shell::man(&a, Cli::command()),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        // Writing to a reader that went away (standard output closed).
        Err(e) if is_broken_pipe(&e) => ExitCode::from(BROKEN_PIPE),
        Err(e) => match e.strip_prefix(commands::USAGE) {
            // The command line is wrong: clap's status and hint. Whatever
            // built the message, no control character of a file or
            // argument it quotes reaches the terminal.
            Some(msg) => {
                eprintln!(
                    "error: {}

For more information, try '--help'.",
                    spacetime::message::escape_controls(msg)
                );
                ExitCode::from(USAGE_ERROR)
            }
            None => {
                eprintln!("error: {}", spacetime::message::escape_controls(&e));
                ExitCode::FAILURE
            }
        },
    }
}
