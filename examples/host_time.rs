//! The host's time per generation (everything but the evaluator) for each optimiser at a
//! few populations, on the built-in configuration: `cargo run --release --example host_time`.
//! `QT_POPULATIONS=4096,65536` and `QT_GENERATIONS=5` shrink or grow it.

use quadtune::config::Config;

fn main() -> anyhow::Result<()> {
    let base = Config::from_toml_str(
        include_str!("../configs/default.toml"),
        "configs/default.toml",
    )?;
    let pops: Vec<usize> = std::env::var("QT_POPULATIONS")
        .unwrap_or_else(|_| "4096,65536".into())
        .split(',')
        .map(|s| s.trim().parse())
        .collect::<Result<_, _>>()?;
    let gens: u64 = std::env::var("QT_GENERATIONS").map_or(Ok(5), |s| s.parse())?;
    println!("| optimiser | population | host time per generation (ms) |");
    println!("|---|---:|---:|");
    for opt in ["ga", "cmaes"] {
        let cfg = base.with_overrides(&[format!("tune.optimizer=\"{opt}\"")])?;
        for &p in &pops {
            let t = quadtune::tuning::host_time_per_generation(&cfg, p, gens)?;
            println!("| {opt} | {p} | {:.1} |", t.as_secs_f64() * 1e3);
        }
    }
    Ok(())
}
