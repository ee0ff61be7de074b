//! `arena export`: one rally as CSV or JSON lines.
use std::path::Path;

use crate::config::ArenaConfig;
use crate::error::ArenaError;

/// Writes rally `rally` of a match; returns rows written.
pub fn export(_cfg: &ArenaConfig, _seed: u64, _a: &str, _b: &str, _rally: u32, _out: &Path) -> Result<usize, ArenaError> {
    Err(ArenaError::Config("export is not built yet".into()))
}
