//! Black-box tests of the arena through its public API.

mod alloc;
mod ball;
mod determinism;
mod floating;
mod humanoid;
mod scenarios;
mod swing;

use arena::obs::Action;
use arena::{Arena, ArenaConfig};

/// Stance actions for both players.
pub fn hold(arena: &Arena) -> [Action; 2] {
    let s = arena.robot().stance();
    [Action::hold(&s), Action::hold(&s)]
}

/// An arena whose first serve launches at once, with idle players pulled back.
pub fn quiet_arena(seed: u64) -> Arena {
    let mut cfg = ArenaConfig::default();
    cfg.serve.first_delay_s = 0.0;
    Arena::new(cfg, seed).unwrap()
}

/// Steps with stance actions until the ball is in play.
pub fn until_in_play(arena: &mut Arena) {
    let a = hold(arena);
    while !arena.referee().in_play() {
        arena.step(&a).unwrap();
    }
}
