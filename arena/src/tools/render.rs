//! `arena render`: top and side views of a rally.
use std::path::Path;

use crate::config::ArenaConfig;
use crate::error::ArenaError;

/// Draws rally `rally`; returns frames written.
pub fn render(_cfg: &ArenaConfig, _seed: u64, _a: &str, _b: &str, _rally: u32, _fps: f64, _out: &Path) -> Result<usize, ArenaError> {
    Err(ArenaError::Config("render is not built yet".into()))
}
