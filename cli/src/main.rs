//! `spacetime`: the command-line tool.
use clap::Parser;

/// Hierarchical motion editing of motion-capture clips.
#[derive(Parser)]
#[command(version, about)]
struct Cli {}

fn main() {
    let _ = Cli::parse();
}
