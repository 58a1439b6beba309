//! The command line: clap derive, one module per subcommand. Flags are an overlay of
//! `Option`s on the TOML configuration; `--set key=value` reaches any field.

pub mod bench;
pub mod check;
pub mod common;
pub mod config_reference;
pub mod export;
pub mod info;
pub mod report;
pub mod simulate;
pub mod tune;

use clap::{Parser, Subcommand};

/// Tune NLPID controllers for the 6-DOF quadrotor of Najm & Ibraheem, on a GPU or the CPU.
#[derive(Debug, Parser)]
#[command(
    name = "quadtune-gpu",
    version,
    about,
    args_conflicts_with_subcommands = true
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Option<Command>,
    /// With no subcommand: `tune` (`quadtune-gpu --population 4096` = `quadtune-gpu tune
    /// --population 4096`).
    #[command(flatten)]
    pub tune: tune::TuneArgs,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Simulate one controller on one scenario and print its figures beside the paper's.
    Simulate(simulate::SimulateArgs),
    /// Tune the controllers with the GA (the default command).
    Tune(Box<tune::TuneArgs>),
    /// Run the step test and the circle, helix and square cases; write figures, report.md
    /// and report.json.
    Report(report::ReportArgs),
    /// Theorem 1 (Routh-Hurwitz over the gain sectors) per loop; exit 1 when a loop fails.
    Check(check::CheckArgs),
    /// Write the tuned controller as C99 source (a header and a source file) for the vehicle.
    Export(export::ExportArgs),
    /// The GPU adapters, the backend `--backend auto` picks, and the limits that matter.
    Info(info::InfoArgs),
    /// Throughput of every backend present: evaluations/s and instance-steps/s by population
    /// size and update mode, with the machine, CPU features and adapter.
    Bench(bench::BenchArgs),
    /// Every configuration key with its allowed values, default and description (markdown;
    /// docs/configuration.md).
    ConfigReference(config_reference::ConfigReferenceArgs),
}

/// Runs the command line; returns the process exit code.
pub fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Some(Command::Simulate(a)) => simulate::run(a),
        Some(Command::Tune(a)) => tune::run(*a),
        Some(Command::Report(a)) => report::run(a),
        Some(Command::Check(a)) => check::run(a),
        Some(Command::Export(a)) => export::run(a),
        Some(Command::Info(a)) => info::run(a),
        Some(Command::Bench(a)) => bench::run(a),
        Some(Command::ConfigReference(a)) => config_reference::run(a),
        None => tune::run(cli.tune),
    }
}
