//! Promotion: when a learner publishes a version, the league keeps following the version it
//! followed (the incumbent) and tests the candidate against it with fishtest's GSPRT on paired
//! matches: each pair is one seed played twice with the seats swapped, so the pair's score
//! cancels side and serve advantages. Each scheduler tick, for each running test, it
//!
//! 1. counts the pairs whose two games are done (pentanomial by the candidate's pair score),
//! 2. computes the log-likelihood ratio of H1 (candidate `elo1` stronger) against H0 (`elo0`),
//! 3. promotes the candidate (it becomes the current version) when the LLR reaches the upper
//!    bound, rejects it at the lower bound, or stops undecided (incumbent kept) once
//!    `pairs_max` pairs are counted or can no longer complete,
//! 4. otherwise keeps `pairs_in_flight_per_core` pairs per live core queued.
//!
//! The decision and the change of current version commit in one transaction; a test that a
//! newer publication superseded changes nothing.

use proto::v1;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use storage::evals::{PromotionRow, PromotionTest};
use storage::{NewMatch, PlayerVersion, PromotionStatus, Purpose, StoreError};

use crate::clock::now_ms;
use crate::core::League;
use crate::stats::{Pentanomial, SprtState, llr, sprt_bounds, sprt_state};

/// The test a new publication starts, from the league's configuration.
pub fn test_of(league: &League, promotion_id: storage::PromotionId) -> PromotionTest {
    let p = &league.cfg.promotion;
    PromotionTest {
        promotion_id,
        elo0: p.elo0,
        elo1: p.elo1,
        alpha: p.alpha,
        beta: p.beta,
        pairs_max: p.pairs_max,
    }
}

/// The candidate's wins (0, 1 or 2) in each pair whose two games are done, in pair order.
fn pair_wins(games: &[storage::evals::PromotionGame]) -> Vec<usize> {
    let mut by_pair: std::collections::BTreeMap<u32, Vec<bool>> = Default::default();
    for g in games {
        by_pair.entry(g.pair).or_default().push(g.candidate_won);
    }
    by_pair
        .values()
        .filter(|w| w.len() == 2)
        .map(|w| w.iter().filter(|won| **won).count())
        .collect()
}

/// The pentanomial of the pairs whose two games are done, in pair order, at most `pairs_max`.
pub fn pentanomial(games: &[storage::evals::PromotionGame], pairs_max: u32) -> (Pentanomial, u32) {
    let mut p: Pentanomial = [0; 5];
    let mut n = 0;
    // Games have no draws: a pair scores 0, 1 or 2 wins, bins 0, 2 and 4 of 0..=2 by halves.
    for k in pair_wins(games).into_iter().take(pairs_max as usize) {
        p[2 * k] += 1;
        n += 1;
    }
    (p, n)
}

/// The LLR after each complete pair, in pair order (at most `pairs_max`): the trace a test
/// followed to its decision.
pub fn llr_trace(
    games: &[storage::evals::PromotionGame],
    pairs_max: u32,
    elo0: f64,
    elo1: f64,
) -> Vec<f64> {
    let mut p: Pentanomial = [0; 5];
    pair_wins(games)
        .into_iter()
        .take(pairs_max as usize)
        .map(|k| {
            p[2 * k] += 1;
            llr(&p, elo0, elo1)
        })
        .collect()
}

/// The protobuf of a stored test.
pub fn promotion_msg(t: &PromotionRow) -> v1::Promotion {
    let [lo, hi] = sprt_bounds(t.test.alpha, t.test.beta);
    v1::Promotion {
        promotion_id: t.test.promotion_id.to_string(),
        player_id: t.player_id.to_string(),
        candidate_version: t.candidate,
        incumbent_version: t.incumbent,
        status: t.status.to_string(),
        llr: t.llr,
        llr_lower: lo,
        llr_upper: hi,
        elo0: t.test.elo0,
        elo1: t.test.elo1,
        pairs: t.pairs,
        pairs_max: t.test.pairs_max,
        pentanomial: t.pentanomial.to_vec(),
        created_ms: t.created_ms,
        finished_ms: t.finished_ms.unwrap_or(0),
    }
}

/// One step of every running test; returns the games queued.
pub async fn step(league: &League, rng: &mut ChaCha8Rng, cores: u64) -> Result<u64, StoreError> {
    let store = &league.store;
    let running = store
        .list_promotions(None, Some(PromotionStatus::Testing))
        .await?;
    let per_test =
        ((cores as f64 * league.cfg.promotion.pairs_in_flight_per_core).ceil() as u32).max(1);
    let mut queued = 0;
    for t in running {
        let (games, in_flight) = store.promotion_games(&t).await?;
        let (penta, pairs) = pentanomial(&games, t.test.pairs_max);
        let value = llr(&penta, t.test.elo0, t.test.elo1);
        let bounds = sprt_bounds(t.test.alpha, t.test.beta);
        let exhausted =
            pairs >= t.test.pairs_max || (t.pairs_queued >= t.test.pairs_max && in_flight == 0);
        let decision = match sprt_state(value, bounds) {
            SprtState::H1 => Some(PromotionStatus::Promoted),
            SprtState::H0 => Some(PromotionStatus::Rejected),
            SprtState::Continue if exhausted => Some(PromotionStatus::Undecided),
            SprtState::Continue => None,
        };
        if decision.is_some() || pairs != t.pairs {
            let now = now_ms();
            let changed = store
                .update_promotion(&t, value, pairs, penta, decision, now)
                .await?;
            if let (true, Some(d)) = (changed, decision) {
                tracing::info!(
                    player_id = %t.player_id, candidate = t.candidate, incumbent = t.incumbent,
                    decision = %d, llr = value, pairs, "promotion test decided"
                );
                let mut row = t.clone();
                row.status = d;
                row.llr = value;
                row.pairs = pairs;
                row.pentanomial = penta;
                row.finished_ms = Some(now);
                league.emit(v1::league_event::Event::PromotionDecided(promotion_msg(
                    &row,
                )));
                continue;
            }
        }
        if decision.is_some() {
            continue;
        }
        let pairs_in_flight = in_flight.div_ceil(2) as u32;
        let room = per_test
            .saturating_sub(pairs_in_flight)
            .min(t.test.pairs_max.saturating_sub(t.pairs_queued));
        if room == 0 {
            continue;
        }
        let games = pair_games(league, &t, rng, room);
        let next = t.pairs_queued + room;
        if store
            .queue_promotion_games(&t.test.promotion_id, &games, next, now_ms())
            .await?
        {
            queued += games.len() as u64;
        }
    }
    Ok(queued)
}

/// The next `n` pairs of a test: each seed twice, the candidate on side A then on side B.
fn pair_games(league: &League, t: &PromotionRow, rng: &mut ChaCha8Rng, n: u32) -> Vec<NewMatch> {
    let cand = PlayerVersion::new(t.player_id.clone(), t.candidate);
    let inc = PlayerVersion::new(t.player_id.clone(), t.incumbent);
    let mut out = Vec::with_capacity(2 * n as usize);
    for k in 0..n {
        let pair = t.pairs_queued + k;
        let seed: u64 = rng.random::<u64>() >> 1;
        for (g, (a, b)) in [(cand.clone(), inc.clone()), (inc.clone(), cand.clone())]
            .into_iter()
            .enumerate()
        {
            out.push(NewMatch {
                match_id: format!("{}-{pair:04}{}", t.test.promotion_id, ["a", "b"][g]).into(),
                a,
                b,
                seed,
                arena_version: league.arena.version.clone(),
                config_hash: league.arena.config_hash.clone(),
                config_toml: league.arena.config_toml.clone(),
                code_revision: league.code_revision.clone(),
                trajectories: vec![],
                purpose: Purpose::Promotion {
                    promotion_id: t.test.promotion_id.clone(),
                    pair,
                },
            });
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use storage::evals::PromotionGame;

    #[test]
    fn only_complete_pairs_count_by_the_candidates_wins() {
        let g = |pair, candidate_won| PromotionGame {
            pair,
            candidate_won,
        };
        let games = [
            g(0, true),
            g(0, true),
            g(1, true),
            g(1, false),
            g(2, false),
            g(2, false),
            g(3, true),
        ];
        assert_eq!(pentanomial(&games, 100), ([1, 0, 1, 0, 1], 3));
        assert_eq!(pentanomial(&games, 2), ([0, 0, 1, 0, 1], 2));
        // The trace ends where the test's own LLR is, one point per complete pair.
        let trace = llr_trace(&games, 100, 0.0, 30.0);
        assert_eq!(trace.len(), 3);
        assert_eq!(trace[2], llr(&pentanomial(&games, 100).0, 0.0, 30.0));
        assert_eq!(trace[0], llr(&[0, 0, 0, 0, 1], 0.0, 30.0));
        assert_eq!(llr_trace(&games, 1, 0.0, 30.0).len(), 1);
    }
}
