//! League workers: lease matches, run arenas on all cores, report results, stream trajectories.
//!
//! Empty for now.
