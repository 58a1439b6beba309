//! The command line: clap derive, one module per subcommand. Flags are an overlay of
//! `Option`s on the TOML configuration; `--set key=value` reaches any field.

pub mod common;
pub mod simulate;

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
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Simulate one controller on one scenario and print its figures beside the paper's.
    Simulate(simulate::SimulateArgs),
}

/// Runs the command line; returns the process exit code.
pub fn main() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.command {
        Some(Command::Simulate(a)) => simulate::run(a),
        None => {
            anyhow::bail!(
                "no command given; try `quadtune-gpu simulate --config configs/paper-nlpid.toml`"
            )
        }
    }
}
