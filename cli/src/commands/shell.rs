//! `spacetime completions SHELL` and `spacetime man [--dir DIR]`: shell
//! completion scripts and manual pages, generated from the command line's
//! own definition (clap_complete, clap_mangen), so they never drift from
//! the options the binary takes.

use std::path::PathBuf;

/// Arguments of `spacetime completions`.
#[derive(clap::Args)]
pub(crate) struct CompletionsArgs {
    /// The shell: bash, zsh, fish, elvish or powershell.
    shell: clap_complete::Shell,
}

/// Arguments of `spacetime man`.
#[derive(clap::Args)]
pub(crate) struct ManArgs {
    /// Write one page per command (`spacetime.1`, `spacetime-retarget.1`,
    /// …) into this folder instead of printing `spacetime.1`.
    #[arg(long, value_name = "DIR")]
    dir: Option<PathBuf>,
}

/// Prints the completion script for `args.shell` on standard output:
/// `spacetime completions bash > ~/.local/share/bash-completion/completions/spacetime`.
pub(crate) fn completions(args: &CompletionsArgs, mut cmd: clap::Command) -> Result<(), String> {
    let mut out = std::io::stdout().lock();
    clap_complete::generate(args.shell, &mut cmd, "spacetime", &mut out);
    Ok(())
}

/// Prints the manual page (roff) or writes every command's page.
pub(crate) fn man(args: &ManArgs, cmd: clap::Command) -> Result<(), String> {
    match &args.dir {
        Some(dir) => {
            std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
            clap_mangen::generate_to(cmd, dir).map_err(|e| format!("{}: {e}", dir.display()))
        }
        None => {
            let mut out = std::io::stdout().lock();
            clap_mangen::Man::new(cmd)
                .render(&mut out)
                .map_err(|e| e.to_string())
        }
    }
}
