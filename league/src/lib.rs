//! The league coordinator (tonic gRPC): workers, leases, matchmaking, ratings, checkpoints.
//!
//! Empty for now. Its own code will never import the arena or the players.
