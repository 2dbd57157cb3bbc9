//! `brace`: the command-line window into the brace controller library.

mod bench;
mod fmu;
mod inspect;
mod plots;
mod robot_args;
mod simulate;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// Brace: torque-minimising control of redundant arms under large external forces.
#[derive(Parser)]
#[command(name = "brace", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Print a robot model and its kinematics and dynamics at a state.
    Inspect(inspect::InspectArgs),
    /// Time the library's kernels and print the median nanoseconds per call.
    Bench(bench::BenchArgs),
    /// Run one controller on a scenario: timeseries.csv, summary.json and plots.
    Simulate(simulate::SimulateArgs),
    /// Run every controller on a scenario: a table, comparison.json and the paper's plots.
    Compare(simulate::CompareArgs),
    /// Pack the controller as an FMI 2.0 Co-Simulation FMU, with cross-check files beside it.
    Fmu(fmu::FmuArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Inspect(args) => inspect::run(&args),
        Command::Bench(args) => bench::run(&args),
        Command::Simulate(args) => simulate::run_simulate(&args),
        Command::Compare(args) => simulate::run_compare(&args),
        Command::Fmu(args) => fmu::run(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(message) => {
            eprintln!("error: {message}");
            ExitCode::FAILURE
        }
    }
}
