//! `flex`: minimum-vibration motion planning for flexible manipulators (after Pond, 1999).
//!
//! The binary is thin: it parses arguments, calls the library crates, and writes results. It is
//! the only place that talks to the terminal.

mod commands;
mod error;
mod output;
mod plot;
mod trajectory_out;

use clap::{Parser, Subcommand};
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
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}
