//! Seeded mutations of bytes, for the robustness tests of every parser that reads what a user
//! or a peer hands the system (configs, robot specs, URDFs, checkpoints, player kinds): each
//! mutated input must give a clear error or a valid value, never a panic.
//!
//! A mutation is one of: flipped bits, a truncation, inserted random bytes, a span overwritten
//! with random bytes, a span repeated, a token spliced in that parsers of numbers and
//! structures tend to mishandle (`nan`, `inf`, `-1`, `1e309`, an unbalanced bracket or quote),
//! or all random bytes. The cases are a pure function of the seed.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Cases per target when `FUZZ_CASES` is not set (what CI runs).
pub const CASES_DEFAULT: usize = 300;

/// Cases per target: `FUZZ_CASES` from the environment (a longer run on demand), else
/// [`CASES_DEFAULT`].
pub fn cases() -> usize {
    std::env::var("FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(CASES_DEFAULT)
}

/// Tokens spliced into text inputs.
const TOKENS: [&[u8]; 14] = [
    b"nan",
    b"inf",
    b"-inf",
    b"-1",
    b"0",
    b"1e309",
    b"-0.0",
    b"18446744073709551616",
    b"[",
    b"]",
    b"\"",
    b"{",
    b"=",
    b"\n[x]\n",
];

/// A seeded source of mutated inputs.
#[derive(Debug, Clone)]
pub struct Mutator {
    rng: ChaCha8Rng,
}

impl Mutator {
    /// Mutations drawn from `seed`.
    pub fn new(seed: u64) -> Self {
        Self {
            rng: ChaCha8Rng::seed_from_u64(seed),
        }
    }

    /// One mutation of `input` (one to three of the edits above applied in turn).
    pub fn mutate(&mut self, input: &[u8]) -> Vec<u8> {
        let mut out = input.to_vec();
        for _ in 0..self.rng.random_range(1..=3) {
            self.edit(&mut out);
        }
        out
    }

    fn edit(&mut self, out: &mut Vec<u8>) {
        let r = &mut self.rng;
        let at = |r: &mut ChaCha8Rng, len: usize| r.random_range(0..=len);
        match r.random_range(0..7) {
            0 if !out.is_empty() => {
                for _ in 0..r.random_range(1..=8) {
                    let i = r.random_range(0..out.len());
                    out[i] ^= 1 << r.random_range(0..8);
                }
            }
            1 => {
                let n = at(r, out.len());
                out.truncate(n);
            }
            2 => {
                let i = at(r, out.len());
                let bytes: Vec<u8> = (0..r.random_range(1..=16)).map(|_| r.random()).collect();
                out.splice(i..i, bytes);
            }
            3 if !out.is_empty() => {
                let i = r.random_range(0..out.len());
                let n = r.random_range(1..=16).min(out.len() - i);
                for b in &mut out[i..i + n] {
                    *b = r.random();
                }
            }
            4 if !out.is_empty() => {
                let i = r.random_range(0..out.len());
                let n = r.random_range(1..=64).min(out.len() - i);
                let span = out[i..i + n].to_vec();
                out.splice(i..i, span);
            }
            5 => {
                let i = at(r, out.len());
                let t = TOKENS[r.random_range(0..TOKENS.len())];
                out.splice(i..i, t.iter().copied());
            }
            _ => {
                let n = r.random_range(0..=256);
                *out = (0..n).map(|_| r.random()).collect();
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mutations_are_seeded_and_change_the_input() {
        let input = b"[serve]\nspeed_mps = [5.0, 6.0]\n".to_vec();
        let (mut a, mut b) = (Mutator::new(7), Mutator::new(7));
        let mut changed = 0;
        for _ in 0..200 {
            let m = a.mutate(&input);
            assert_eq!(m, b.mutate(&input));
            changed += usize::from(m != input);
        }
        assert!(changed > 190, "{changed} of 200 changed");
    }
}
