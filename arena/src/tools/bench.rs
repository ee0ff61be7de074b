//! `arena bench`.
use crate::config::ArenaConfig;
use crate::error::ArenaError;

/// Bench report.
#[derive(Debug, serde::Serialize)]
pub struct Report {}

/// Runs the benchmark.
pub fn run(_cfg: &ArenaConfig, _per: usize, _threads: usize, _quick: bool, _progress: bool) -> Result<Report, ArenaError> {
    Err(ArenaError::Config("bench is not built yet".into()))
}
