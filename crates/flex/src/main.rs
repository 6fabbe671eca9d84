//! `flex`: minimum-vibration motion planning for flexible manipulators (after Pond, 1999).
//!
//! The binary is thin: it parses arguments, calls the library crates, and writes results. It is
//! the only place that talks to the terminal.

mod commands;
mod error;
mod output;
mod plot;
mod report;
mod trajectory_out;

use clap::{CommandFactory, Parser, Subcommand};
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
    let cli = Cli::parse();
    let result = match cli.command {
        Command::RunExperiment(args) => commands::run_experiment::run(args),
        Command::Identify(args) => commands::identify::run(args),
        Command::Modes(args) => commands::modes::run(args),
        Command::Simulate(args) => commands::simulate::run(args),
        Command::Optimize(args) => commands::optimize::run(args),
        Command::Compare(args) => commands::compare::run(args),
        Command::CouplingMap(args) => commands::coupling_map::run(args),
        Command::Animate(args) => commands::animate::run(args),
        Command::Reproduce(args) => commands::reproduce::run(args),
        Command::Completions { shell } => {
            clap_complete::generate(shell, &mut Cli::command(), "flex", &mut std::io::stdout());
            Ok(())
        }
        Command::Man { out } => man_pages(&out),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}

/// Writes `flex.1` and `flex-<command>.1` for every command into `dir`.
fn man_pages(dir: &std::path::Path) -> error::CliResult {
    output::ensure_dir(dir)?;
    let cmd = Cli::command();
    let render = |c: clap::Command| -> error::CliResult<Vec<u8>> {
        let mut bytes = Vec::new();
        clap_mangen::Man::new(c)
            .render(&mut bytes)
            .map_err(|e| error::CliError::Failed(format!("man page: {e}")))?;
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
