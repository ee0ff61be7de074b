//! The league coordinator (tonic gRPC): workers, leases, matchmaking, ratings, checkpoints.
//!
//! Built so far, as pure logic: [`ratings`] (online Elo with a fixed anchor; Bradley-Terry
//! maximum likelihood with a weak prior and bootstrap 95 % intervals) and [`matchmaking`]
//! (prioritized fictitious self-play). The gRPC services, scheduling with leases and the
//! `league` command come next. Its own code never imports the arena or the players.

pub mod matchmaking;
pub mod ratings;
pub mod service;
pub mod workers;
