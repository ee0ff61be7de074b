//! The coordinator's shared state: the store, the configuration, the arena it schedules for, the
//! event bus, the background Bradley-Terry fit and the learners attached to players. Every gRPC
//! service and the scheduler hold one [`League`].

use std::collections::{BTreeMap, HashMap};
use std::sync::{Arc, RwLock};

use proto::v1;
use storage::Store;
use tokio::sync::{Notify, broadcast};

use crate::auth::Tokens;
use crate::clock::now_ms;
use crate::config::LeagueConfig;
use crate::ratings::{BtConfig, Game, bt_fit};
use crate::routing::Learners;

/// League events buffered per watcher before the slowest one starts missing events.
pub const EVENT_BUFFER: usize = 1_024;

/// The arena every match is scheduled for, as opaque values: the coordinator never reads the
/// config, it hands it to workers and checks versions and hashes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ArenaSpec {
    /// Arena version string; workers of another version are refused.
    pub version: String,
    /// The arena config as TOML (empty: the arena's defaults).
    pub config_toml: String,
    /// The config's hash, as the arena computes it.
    pub config_hash: String,
}

/// Why a Bradley-Terry refit failed (the ratings served stay those of the last fit).
#[derive(Debug, thiserror::Error)]
pub enum FitError {
    /// Reading the log failed.
    #[error(transparent)]
    Store(#[from] storage::StoreError),
    /// The fit's blocking task panicked or was cancelled.
    #[error("the fit task failed: {0}")]
    Task(String),
}

/// A Bradley-Terry fit as GetRatings serves it.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct BtCache {
    /// (player, version) -> its rating and interval.
    pub ratings: HashMap<storage::PlayerVersion, crate::ratings::BtRating>,
    /// When it was computed (Unix ms; 0 = never).
    pub computed_ms: i64,
    /// Matches in the fit.
    pub matches: u64,
}

/// How long a lease that found the queue empty lets later leases answer "empty" without the
/// store (ms): 100. Matches the scheduler queues end it at once; an evaluation's or a
/// promotion's are seen at most this late.
pub const EMPTY_QUEUE_MS: i64 = 100;

/// The shared state.
#[derive(Debug)]
pub struct League {
    /// Storage.
    pub store: Store,
    /// Configuration.
    pub cfg: LeagueConfig,
    /// Bearer tokens.
    pub tokens: Tokens,
    /// The arena.
    pub arena: ArenaSpec,
    /// Evaluation conditions by name, each an arena config derived from the league's.
    pub conditions: BTreeMap<storage::ConditionName, ArenaSpec>,
    /// Code revision recorded with each scheduled match.
    pub code_revision: String,
    /// League events (match finished, rating changed, version published).
    pub events: broadcast::Sender<v1::LeagueEvent>,
    /// The latest Bradley-Terry fit.
    pub bt: RwLock<BtCache>,
    /// Wakes the background fit when results arrive.
    pub results_arrived: Notify,
    /// Learners attached to players, and their trajectory queues.
    pub learners: Arc<Learners>,
    /// Prometheus metrics.
    pub metrics: Arc<crate::metrics::Metrics>,
    /// Turns true when the server shuts down, ending the long-lived streams.
    pub closing: tokio::sync::watch::Sender<bool>,
    /// The open connections of both ports and their limits.
    pub conns: Arc<crate::conns::Conns>,
    /// Until when (league ms) LeaseMatches answers "nothing queued" without the store: set
    /// [`EMPTY_QUEUE_MS`] ahead when a lease finds the queue empty, cleared when the scheduler
    /// queues or requeues matches.
    pub queue_empty_until_ms: std::sync::atomic::AtomicI64,
    /// Workers that leased (a sign of life) while the queue was known empty, with when:
    /// written to the store in one statement by the scheduler's next tick.
    pub seen: std::sync::Mutex<HashMap<String, i64>>,
    /// Whether the store's last write probe succeeded (the server's prober keeps it; `/healthz`
    /// and gRPC health read it, so no request writes).
    pub store_writable: std::sync::atomic::AtomicBool,
    /// Feeds [`League::fresh_id`].
    ids: std::sync::atomic::AtomicU64,
    /// Drawn from the OS at start-up: what makes [`League::fresh_id`] differ across restarts.
    id_nonce: u128,
}

/// 128 bits from the OS's random source; if that fails (no entropy source), the clock and the
/// process id, with a warning.
pub fn os_nonce() -> u128 {
    use rand::TryRngCore;
    let mut os = rand::rngs::OsRng;
    match (os.try_next_u64(), os.try_next_u64()) {
        (Ok(a), Ok(b)) => (u128::from(a) << 64) | u128::from(b),
        (Err(e), _) | (_, Err(e)) => {
            tracing::warn!(error = %e, "no OS randomness; ids are salted by the clock and pid");
            let t = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_nanos());
            t ^ (u128::from(std::process::id()) << 96)
        }
    }
}

impl League {
    /// New shared state, offering no evaluation conditions.
    pub fn new(store: Store, cfg: LeagueConfig, arena: ArenaSpec) -> Arc<Self> {
        Self::with_conditions(store, cfg, arena, BTreeMap::new())
    }

    /// New shared state offering these evaluation conditions.
    pub fn with_conditions(
        store: Store,
        cfg: LeagueConfig,
        arena: ArenaSpec,
        conditions: BTreeMap<storage::ConditionName, ArenaSpec>,
    ) -> Arc<Self> {
        let tokens = Tokens {
            worker: cfg.tokens.worker.clone(),
            learner: cfg.tokens.learner.clone(),
            admin: cfg.tokens.admin.clone(),
            dashboard: cfg.tokens.dashboard.clone(),
        };
        let learners = Arc::new(Learners::new(cfg.limits.learner_queue_chunks));
        let metrics = Arc::new(crate::metrics::Metrics::new());
        let observer = Arc::clone(&metrics);
        if !store.observe_batches(Box::new(move |b| observer.observe_batch(b))) {
            tracing::debug!("the store's result batches are already observed");
        }
        Arc::new(Self {
            store,
            tokens,
            arena,
            conditions,
            code_revision: concat!("tt-league ", env!("CARGO_PKG_VERSION")).into(),
            events: broadcast::channel(EVENT_BUFFER).0,
            bt: RwLock::new(BtCache::default()),
            results_arrived: Notify::new(),
            learners,
            metrics,
            closing: tokio::sync::watch::channel(false).0,
            conns: crate::conns::Conns::new(&cfg.limits),
            store_writable: std::sync::atomic::AtomicBool::new(true),
            queue_empty_until_ms: std::sync::atomic::AtomicI64::new(0),
            seen: std::sync::Mutex::new(HashMap::new()),
            ids: std::sync::atomic::AtomicU64::new(0),
            id_nonce: os_nonce(),
            cfg,
        })
    }

    /// A new id `PREFIX-<16 hex>` (matches, workers, leases, learners): unique within this
    /// process through a counter and across restarts through a 128-bit nonce the OS draws for
    /// each process (never the config's seed, which a restart would replay, nor the clock, which
    /// can step back). Two ids collide with
    /// probability about `n^2 / 2^65` for `n` ids ever issued.
    pub fn fresh_id(&self, prefix: &str, salt: &str) -> String {
        let n = self.ids.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let h = storage::Sha256::of(format!("{:032x}/{salt}/{n}", self.id_nonce).as_bytes());
        format!("{prefix}-{}", &h.as_str()[..16])
    }

    /// Whether a lease found the queue empty less than [`EMPTY_QUEUE_MS`] ago (and the
    /// scheduler has queued nothing since).
    pub fn queue_known_empty(&self, now_ms: i64) -> bool {
        now_ms
            < self
                .queue_empty_until_ms
                .load(std::sync::atomic::Ordering::Relaxed)
    }

    /// A lease found the queue empty at `now_ms`.
    pub fn queue_found_empty(&self, now_ms: i64) {
        self.queue_empty_until_ms.store(
            now_ms + EMPTY_QUEUE_MS,
            std::sync::atomic::Ordering::Relaxed,
        );
    }

    /// Matches were queued or requeued: the next lease reads the store.
    pub fn queue_grew(&self) {
        self.queue_empty_until_ms
            .store(0, std::sync::atomic::Ordering::Relaxed);
    }

    /// Notes that `worker_id` was alive at `now_ms` (see [`League::seen`]).
    pub fn note_seen(&self, worker_id: &str, now_ms: i64) {
        if let Ok(mut seen) = self.seen.lock() {
            seen.insert(worker_id.to_string(), now_ms);
        }
    }

    /// Takes the signs of life noted since the last call.
    pub fn take_seen(&self) -> Vec<(String, i64)> {
        self.seen
            .lock()
            .map(|mut s| s.drain().collect())
            .unwrap_or_default()
    }

    /// Ends the long-lived streams (event watchers, trajectory subscriptions) so a graceful
    /// shutdown does not wait on them.
    pub fn close_streams(&self) {
        let _ = self.closing.send(true);
        self.learners.detach_all();
    }

    /// Publishes an event to the watchers (none listening is fine).
    pub fn emit(&self, event: v1::league_event::Event) {
        let _ = self.events.send(v1::LeagueEvent {
            time_ms: now_ms(),
            event: Some(event),
        });
    }

    /// Refits Bradley-Terry over the whole log now (the fit runs on a blocking thread).
    pub async fn refit_bt(&self) -> Result<(), FitError> {
        let rows = self.store.list_ratings().await?;
        let log = self.store.results_log().await?;
        let players = self.store.list_players().await?;
        let keys: Vec<storage::PlayerVersion> = rows.iter().map(|r| r.player_version()).collect();
        let index: HashMap<&storage::PlayerVersion, usize> =
            keys.iter().enumerate().map(|(i, k)| (k, i)).collect();
        let games: Vec<Game> = log
            .iter()
            .filter(|(a, b, _)| a != b)
            .filter_map(|(a, b, w)| {
                let (ia, ib) = (*index.get(a)?, *index.get(b)?);
                Some(if *w == 0 { (ia, ib) } else { (ib, ia) })
            })
            .collect();
        let anchor = players
            .iter()
            .find(|p| p.role == storage::PlayerRole::Anchor)
            .and_then(|p| {
                index
                    .get(&storage::PlayerVersion::new(
                        p.player_id.clone(),
                        p.current_version,
                    ))
                    .copied()
            });
        let r = &self.cfg.ratings;
        let cfg = BtConfig {
            prior_games: r.bt_prior_games,
            bootstrap: r.bt_bootstrap,
            ..BtConfig::default()
        };
        let initial = r.elo_initial;
        let n = keys.len();
        let matches = games.len() as u64;
        let fit = tokio::task::spawn_blocking(move || bt_fit(n, &games, &cfg, anchor, initial))
            .await
            .map_err(|e| FitError::Task(e.to_string()))?;
        let ratings = keys
            .into_iter()
            .enumerate()
            .map(|(i, k)| (k, fit.of(i)))
            .collect();
        let cache = BtCache {
            ratings,
            computed_ms: now_ms(),
            matches,
        };
        if let Ok(mut bt) = self.bt.write() {
            *bt = cache;
        }
        Ok(())
    }

    /// The background fit: after results arrive, at most once per `bt_interval_ms` and never
    /// more than a fifth of one core.
    pub async fn bt_loop(self: Arc<Self>) {
        let every = std::time::Duration::from_millis(self.cfg.ratings.bt_interval_ms as u64);
        loop {
            self.results_arrived.notified().await;
            let started = std::time::Instant::now();
            if let Err(e) = self.refit_bt().await {
                tracing::warn!(error = %e, "Bradley-Terry fit failed");
            }
            self.metrics
                .bt_fit_seconds
                .observe(started.elapsed().as_secs_f64());
            let matches = self.bt.read().map(|b| b.matches).unwrap_or(0);
            tracing::info!(
                matches,
                ms = started.elapsed().as_millis() as u64,
                "Bradley-Terry refit"
            );
            // At least bt_interval_ms between fits, and at least four fits' time, so the fit
            // takes at most a fifth of one core however large the log grows.
            let pause = every.max(started.elapsed() * 4);
            tokio::time::sleep(pause.saturating_sub(started.elapsed())).await;
        }
    }
}
