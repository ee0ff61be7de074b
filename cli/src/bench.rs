//! `league bench` (written below).

/// `league bench` arguments.
#[derive(clap::Args, Debug, Clone)]
pub struct BenchArgs {
    /// Shorter run (same league sizes), within 60 s.
    #[arg(long)]
    pub quick: bool,
    /// Print one JSON object as the last line.
    #[arg(long)]
    pub json: bool,
}

/// Runs the benchmark.
pub async fn run(_a: &BenchArgs) -> anyhow::Result<()> {
    anyhow::bail!("written next")
}
