//! `flex`: minimum-vibration motion planning for flexible manipulators (after Pond, 1999).
//!
//! The binary is thin: it parses arguments, calls the library crates, and writes results. It is
//! the only place that talks to the terminal.

mod cancel;
mod commands;
mod error;
mod output;
mod plot;
mod progress;
mod report;
mod trajectory_out;

use cancel::Cancel;
use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};
use error::{CliError, CliResult};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "flex",
    version,
    about = "Minimum-vibration motion planning for flexible manipulators"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run a trajectory (or a vibration test) on the emulated testbed under the PD controller.
    RunExperiment(commands::run_experiment::Args),
    /// Natural frequencies and damping from vibration records; fit a model's free parameters.
    Identify(commands::identify::Args),
    /// Natural frequencies (Hz) of a model with its joints locked at a configuration.
    Modes(commands::modes::Args),
    /// Simulate a task along the quintic or a knot file; write trajectory, costs and figures.
    Simulate(commands::simulate::Args),
    /// Minimum-vibration trajectory of a task by the PMP optimiser (thesis ch. 3).
    Optimize(commands::optimize::Args),
    /// Polynomial, Constrained and Optimal side by side (thesis tables 4.5/4.7, fig. 4.13).
    Compare(commands::compare::Args),
    /// The Coupling Map of two joints (thesis §3.3): CSV, SVG figure, optional planned path.
    CouplingMap(commands::coupling_map::Args),
    /// The arm moving along a result's trajectory: an HTML animation and a strip of snapshots.
    Animate(commands::animate::Args),
    /// Every thesis experiment of chapters 3–4 that flex covers, in one report (HTML and Markdown).
    Reproduce(commands::reproduce::Args),
    /// Shell completions on stdout: `flex completions bash > flex.bash`, then source it.
    Completions {
        /// The shell.
        #[arg(value_enum)]
        shell: clap_complete::Shell,
    },
    /// Man pages (roff): flex.1 and one flex-COMMAND.1 per command, written into --out.
    Man {
        /// Output directory (created if needed).
        #[arg(long)]
        out: PathBuf,
    },
}

fn main() -> ExitCode {
    // First of all, so that an interrupt at any moment stops the run cleanly (crate::cancel).
    let cancel = Cancel::install();
    // A panic is a bug: one line on stderr and exit 1, after the unwinding has removed any
    // staging directory (crate::output).
    std::panic::set_hook(Box::new(|info| eprintln!("{}", panic_line(info))));
    // Every option value may be a negative number (`--tol -1` is the value -1, not a flag), so
    // that a wrong sign gets the option's own message.
    let command = Cli::command().mut_subcommands(|sub| {
        sub.mut_args(|a| {
            if a.get_action().takes_values() {
                a.allow_negative_numbers(true)
            } else {
                a
            }
        })
    });
    let cli = match Cli::from_arg_matches(&command.get_matches()) {
        Ok(cli) => cli,
        Err(e) => e.exit(),
    };
    let Some(result) = without_panics(|| run(cli, &cancel)) else {
        // The panic hook has printed its line.
        return ExitCode::FAILURE;
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // A computation stopped by an interrupt fails in its own words: it was the interrupt.
            let e = match e {
                CliError::Interrupted(_) => e,
                _ if cancel.is_set() => {
                    CliError::Interrupted("interrupted; nothing was written".into())
                }
                _ => e,
            };
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}

/// The one line a panic prints: what and where.
fn panic_line(info: &std::panic::PanicHookInfo) -> String {
    let payload = info.payload();
    let what = payload
        .downcast_ref::<&str>()
        .map(|s| (*s).to_owned())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".to_owned());
    let at = info
        .location()
        .map(|l| format!(" at {}:{}", l.file(), l.line()))
        .unwrap_or_default();
    format!(
        "error: internal error (a bug in flex): {}{at}",
        what.replace('\n', " ")
    )
}

/// Runs `f`, catching a panic: None after one (the files of a result being written are
/// removed as the panic unwinds).
fn without_panics(f: impl FnOnce() -> CliResult) -> Option<CliResult> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).ok()
}

fn run(cli: Cli, cancel: &Cancel) -> CliResult {
    match cli.command {
        Command::RunExperiment(args) => commands::run_experiment::run(args, cancel),
        Command::Identify(args) => commands::identify::run(args, cancel),
        Command::Modes(args) => commands::modes::run(args, cancel),
        Command::Simulate(args) => commands::simulate::run(args, cancel),
        Command::Optimize(args) => commands::optimize::run(args, cancel),
        Command::Compare(args) => commands::compare::run(args, cancel),
        Command::CouplingMap(args) => commands::coupling_map::run(args, cancel),
        Command::Animate(args) => commands::animate::run(args, cancel),
        Command::Reproduce(args) => commands::reproduce::run(args, cancel),
        Command::Completions { shell } => {
            clap_complete::generate(shell, &mut Cli::command(), "flex", &mut std::io::stdout());
            Ok(())
        }
        Command::Man { out } => man_pages(&out),
    }
}

/// Writes `flex.1` and `flex-<command>.1` for every command into `dir` (each page atomically).
fn man_pages(dir: &std::path::Path) -> CliResult {
    std::fs::create_dir_all(dir)
        .map_err(|e| CliError::Failed(format!("cannot create {}: {e}", dir.display())))?;
    let cmd = Cli::command();
    let render = |c: clap::Command| -> CliResult<Vec<u8>> {
        let mut bytes = Vec::new();
        clap_mangen::Man::new(c)
            .render(&mut bytes)
            .map_err(|e| CliError::Failed(format!("man page: {e}")))?;
        Ok(bytes)
    };
    output::write_atomic(&dir.join("flex.1"), &render(cmd.clone())?)?;
    for sub in cmd.get_subcommands() {
        let name = format!("flex-{}", sub.get_name());
        let page = sub.clone().name(name.clone());
        output::write_atomic(&dir.join(format!("{name}.1")), &render(page)?)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A panic inside a command is caught (main then exits 1), and the result directory it was
    /// writing is removed as it unwinds: no staging directory, no lock file, no `--out`.
    #[test]
    fn a_panic_is_caught_and_leaves_nothing_behind() {
        let dir = std::env::temp_dir().join(format!("flex-panic-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let out = dir.join("run");
        let caught = without_panics(|| {
            let r = output::ResultDir::create(&out, false, "test")?;
            output::write_file(&r.join("half.csv"), b"t\n")?;
            panic!("deliberate");
        });
        assert!(caught.is_none());
        assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 0);
        assert!(matches!(without_panics(|| Ok(())), Some(Ok(()))));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
