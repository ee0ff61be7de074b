//! The scheduler: every `scheduler.tick_ms` it puts expired leases back in the queue, marks
//! silent workers gone, steps the promotion tests, and refills the queue of pending matches to `queue_per_core` per live
//! worker core, choosing each match by prioritized fictitious self-play from the current Elo.
//!
//! Who plays: a focal player is drawn uniformly from the active players; its opponent is drawn
//! by PFSP ([`crate::matchmaking::pick`]) over every other rated entity of the league (active
//! players' current versions and the frozen earlier versions of players that publish new ones).
//! Latest-vs-latest self-play is only scheduled for a player whose learner is attached (scripted
//! players gain nothing from meeting themselves), and such matches are not rated. A match streams
//! its focal player's trajectories only while that player's learner keeps up; such a training
//! match plays the learner's newest version, which may still be under a promotion test
//! ([`crate::promotion`], whose pairs each tick queues first). Seats are drawn at random, and the
//! arena derives the first server from the seed, so neither seat nor serve order carries a bias.

use std::collections::HashMap;
use std::sync::Arc;
use std::time::Duration;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use storage::{NewMatch, PlayerId, PlayerRole, PlayerVersion, Purpose, StoreError};

use crate::clock::now_ms;
use crate::core::League;
use crate::matchmaking::{Pick, pick};

/// Most matches queued in one tick.
pub const MATCHES_PER_TICK_MAX: u64 = 512;

/// A player version the scheduler can seat.
#[derive(Debug, Clone, PartialEq)]
struct Entity {
    player_id: PlayerId,
    version: u32,
    role: PlayerRole,
    /// The version the league follows for this player.
    current: bool,
    /// The player's newest version (its learner's; differs from `current` during promotion).
    latest: bool,
    elo: f64,
}

/// The scheduler's random stream for a store that already holds `matches_stored` matches: the
/// config's seed on a fresh store (a league run from scratch is reproducible), and a different
/// stream after every restart that finds more matches stored, so a restarted coordinator does not
/// draw the match seeds it drew before. Match ids never come from this stream
/// ([`League::fresh_id`]).
pub fn scheduler_rng(seed: u64, matches_stored: u64) -> ChaCha8Rng {
    if matches_stored == 0 {
        return ChaCha8Rng::seed_from_u64(seed);
    }
    // SplitMix64's increment and finaliser: nearby counts give unrelated seeds.
    let mut z = seed ^ matches_stored.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    ChaCha8Rng::seed_from_u64(z ^ (z >> 31))
}

/// Runs ticks until the process stops.
pub async fn run(league: Arc<League>) {
    let stored = match league.store.status(0).await {
        Ok(c) => c.pending + c.leased + c.done + c.failed,
        Err(e) => {
            tracing::warn!(error = %e, "scheduler: cannot count the stored matches; seeding from the OS");
            crate::core::os_nonce() as u64
        }
    };
    let mut rng = scheduler_rng(league.cfg.scheduler.seed, stored);
    let every = Duration::from_millis(league.cfg.scheduler.tick_ms as u64);
    let mut ticker = tokio::time::interval(every);
    ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        ticker.tick().await;
        if let Err(e) = tick(&league, &mut rng).await {
            tracing::warn!(error = %e, "scheduler tick failed");
        }
    }
}

/// One scheduling step; returns the matches queued.
pub async fn tick(league: &League, rng: &mut ChaCha8Rng) -> Result<u64, StoreError> {
    let now = now_ms();
    let (requeued, failed) = league
        .store
        .expire_leases(now, league.cfg.leases.attempts_max)
        .await?;
    if requeued + failed > 0 {
        tracing::info!(requeued, failed, "leases expired");
    }
    if requeued > 0 {
        league.queue_grew();
    }
    // Signs of life noted without the store (leases while the queue was known empty), before
    // silent workers are marked gone.
    league.store.mark_seen(&league.take_seen()).await?;
    let gone = league
        .store
        .mark_gone_workers(now - league.cfg.leases.worker_silent_ms as i64)
        .await?;
    if gone > 0 {
        tracing::info!(workers = gone, "silent workers marked gone");
    }
    let pruned = league
        .store
        .prune_workers(now - i64::from(league.cfg.leases.worker_prune_ms))
        .await?;
    if pruned > 0 {
        tracing::info!(
            workers = pruned,
            "rows of long-gone workers that hold no match deleted"
        );
    }
    if !league.cfg.scheduler.enabled {
        return Ok(0);
    }
    let (cores, pending) = league.store.queue_state().await?;
    // Promotion tests' pairs first: they decide which version the league follows.
    let promotions = crate::promotion::step(league, rng, cores).await?;
    if promotions > 0 {
        league.queue_grew();
    }
    let pending = pending + promotions;
    let target = cores * league.cfg.scheduler.queue_per_core as u64;
    if pending >= target {
        return Ok(promotions);
    }
    let want = (target - pending).min(MATCHES_PER_TICK_MAX);
    let matches = plan(league, rng, want as usize).await?;
    if matches.is_empty() {
        return Ok(promotions);
    }
    league.store.insert_matches(&matches, now).await?;
    league.queue_grew();
    tracing::debug!(queued = matches.len(), "matches queued");
    Ok(promotions + matches.len() as u64)
}

async fn entities(league: &League) -> Result<Vec<Entity>, StoreError> {
    let players = league.store.list_players().await?;
    let versions = league.store.list_versions().await?;
    let elo: HashMap<PlayerVersion, f64> = league
        .store
        .list_ratings()
        .await?
        .into_iter()
        .map(|r| (r.player_version(), r.elo))
        .collect();
    let active: HashMap<&str, (PlayerRole, u32, u32)> = players
        .iter()
        .filter(|p| !p.retired)
        .map(|p| {
            let ids = (p.role, p.current_version, p.latest_version);
            (p.player_id.as_str(), ids)
        })
        .collect();
    Ok(versions
        .into_iter()
        .filter_map(|v| {
            let (role, current, latest) = *active.get(v.player_id.as_str())?;
            let key = PlayerVersion::new(v.player_id.clone(), v.version);
            Some(Entity {
                elo: elo
                    .get(&key)
                    .copied()
                    .unwrap_or(league.cfg.ratings.elo_initial),
                role,
                current: v.version == current,
                latest: v.version == latest,
                player_id: v.player_id,
                version: v.version,
            })
        })
        .collect())
}

/// Chooses `n` matches (without queueing them).
pub async fn plan(
    league: &League,
    rng: &mut ChaCha8Rng,
    n: usize,
) -> Result<Vec<NewMatch>, StoreError> {
    let all = entities(league).await?;
    let focal: Vec<&Entity> = all
        .iter()
        .filter(|e| e.current && e.role != PlayerRole::Frozen)
        .collect();
    if focal.is_empty() || all.len() < 2 {
        return Ok(vec![]);
    }
    let sched = &league.cfg.scheduler;
    let mut out = Vec::with_capacity(n);
    let mut training_budget: HashMap<&str, bool> = HashMap::new();
    for _ in 0..n {
        let mut me = focal[rng.random_range(0..focal.len())];
        let learning = *training_budget
            .entry(me.player_id.as_str())
            .or_insert_with(|| {
                league
                    .learners
                    .keeping_up(&me.player_id, sched.learner_backlog_max)
            });
        if learning {
            // Training matches play the learner's newest version, promoted or not.
            me = all
                .iter()
                .find(|e| e.player_id == me.player_id && e.latest)
                .unwrap_or(me);
        }
        let pool: Vec<&Entity> = all.iter().filter(|e| *e != me).collect();
        let ratings: Vec<f64> = pool.iter().map(|e| e.elo).collect();
        let mut role = sched.role(me.role);
        if !learning {
            role.self_play_share = 0.0;
        }
        let other = match pick(me.elo, &ratings, &role, rng) {
            Pick::SelfPlay => me,
            Pick::Opponent(i) => pool[i],
        };
        let (a, b) = if rng.random::<bool>() {
            (me, other)
        } else {
            (other, me)
        };
        let seed: u64 = rng.random::<u64>() >> 1;
        out.push(NewMatch {
            match_id: league.fresh_id("m", "match").into(),
            a: PlayerVersion::new(a.player_id.clone(), a.version),
            b: PlayerVersion::new(b.player_id.clone(), b.version),
            seed,
            arena_version: league.arena.version.clone(),
            config_hash: league.arena.config_hash.clone(),
            config_toml: league.arena.config_toml.clone(),
            code_revision: league.code_revision.clone(),
            trajectories: if learning {
                vec![me.player_id.clone()]
            } else {
                vec![]
            },
            purpose: Purpose::Match,
        });
    }
    Ok(out)
}
