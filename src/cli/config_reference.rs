//! `quadtune-gpu config-reference`: every configuration key with its allowed values, default
//! and description, as markdown (docs/configuration.md is its output).

use clap::Args;
use quadtune::config::{reference, Config};

#[derive(Debug, Args)]
pub struct ConfigReferenceArgs {}

pub fn run(_args: ConfigReferenceArgs) -> anyhow::Result<()> {
    let builtin = Config::from_toml_str(quadtune::config::TUNE_DEFAULT, "configs/default.toml")?;
    print!("{}", reference::markdown("configs/default.toml", &builtin));
    Ok(())
}
