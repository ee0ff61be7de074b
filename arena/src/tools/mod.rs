//! The `arena` command's subcommands as library functions (the binary only parses arguments).

pub mod bench;
pub mod export;
pub mod play;
pub mod render;
#[cfg(feature = "rrd")]
pub mod rrd;
