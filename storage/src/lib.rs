//! The league's storage: sqlx on SQLite (the embedded default), its schema
//! (`storage/migrations/`, applied at open) and every SQL statement the league runs.
//!
//! SQLite runs in WAL mode with foreign keys on and a busy timeout. Reads share a pool; writes go
//! through one writer connection, each write transaction `BEGIN IMMEDIATE`. Writes that belong
//! together run in one transaction; results are group-committed ([`reports`]) and reported as
//! stored only after their transaction commits. Checkpoints are content-addressed by SHA-256 and
//! verified on every read.
//!
//! Tables: players and their versions, checkpoints, workers, matches (spec, status, lease,
//! attempts, result, events summary, arena version and config hash, code revision), ratings
//! (Elo, record, points) and rating history, counters.

use std::path::Path;
use std::str::FromStr;
use std::time::Duration;

use sqlx::Row;
use sqlx::sqlite::{SqliteConnectOptions, SqliteJournalMode, SqlitePool, SqlitePoolOptions};
use thiserror::Error;
pub use vocab::{
    ConditionName, EvaluationId, EvaluationStatus, EventsSummary, LeaseId, MatchId, MatchStatus,
    PlayerId, PlayerRole, PlayerVersion, PromotionId, PromotionStatus, Sha256, UnknownName,
    WorkerId,
};

pub mod evals;
pub mod leases;
pub mod reports;
pub use reports::{BatchCommitted, BatchObserver};

use reports::{Report, ReportQueue};

/// A SQLite statement with its bound arguments.
type SqliteQuery<'q> = sqlx::query::Query<'q, sqlx::Sqlite, sqlx::sqlite::SqliteArguments<'q>>;

/// How long a writer waits for the database lock before failing (SQLite busy timeout).
pub const BUSY_TIMEOUT_MS: u64 = 5_000;
/// Reader connections in the pool (writes use one more, their own).
pub const POOL_CONNECTIONS_MAX: u32 = 8;
/// Largest checkpoint stored (bytes).
pub const CHECKPOINT_BYTES_MAX: usize = 256 * 1024 * 1024;

/// Storage errors, each mappable to a gRPC status at the edge.
#[derive(Debug, Error)]
pub enum StoreError {
    /// The thing asked for does not exist.
    #[error("{0} not found")]
    NotFound(String),
    /// It already exists.
    #[error("{0} already exists")]
    AlreadyExists(String),
    /// The request does not fit the stored state (a stale or foreign lease, a finished match).
    #[error("{0}")]
    FailedPrecondition(String),
    /// The input is malformed.
    #[error("{0}")]
    InvalidArgument(String),
    /// Stored bytes do not match their hash.
    #[error("checkpoint {0} is corrupt: its bytes do not match its hash")]
    Corrupt(String),
    /// The database itself failed.
    #[error("database error: {0}")]
    Database(#[from] sqlx::Error),
    /// A migration failed.
    #[error("migration error: {0}")]
    Migrate(#[from] sqlx::migrate::MigrateError),
    /// The batch a result was stored with failed (nothing of it was stored).
    #[error("result batch failed: {reason}")]
    Batch {
        /// Why.
        reason: String,
        /// Whether it failed for want of space ([`StoreError::is_full`] of the batch's error).
        full: bool,
    },
    /// A stored column does not decode (edited or damaged outside the league); the row is
    /// reported, never read back as a default.
    #[error("{table} {id}: column {column} does not decode: {reason}")]
    CorruptColumn {
        /// Table.
        table: &'static str,
        /// The row's id.
        id: String,
        /// Column.
        column: &'static str,
        /// What is wrong with it.
        reason: String,
    },
}

/// SQLite's result code for a full disk or a full page quota (`SQLITE_FULL`,
/// sqlite.org/rescode.html#full).
const SQLITE_FULL: &str = "13";

impl StoreError {
    /// Whether the database could not write for want of space (a full disk, or the page cap
    /// of [`StoreOptions::page_count_max`]): a condition that passes once space is freed.
    pub fn is_full(&self) -> bool {
        match self {
            Self::Database(sqlx::Error::Database(d)) => d.code().as_deref() == Some(SQLITE_FULL),
            Self::Batch { full, .. } => *full,
            _ => false,
        }
    }
}

/// Decodes a SHA-256 column of row `id` (NULL, or empty text as a report without events left
/// it before hashes were checked, is None), or says which column of which row is not a hash.
fn hash_column(
    table: &'static str,
    id: &str,
    column: &'static str,
    r: &sqlx::sqlite::SqliteRow,
) -> Result<Option<Sha256>, StoreError> {
    match r.try_get::<Option<String>, _>(column)? {
        None => Ok(None),
        Some(text) if text.is_empty() => Ok(None),
        Some(text) => {
            text.parse()
                .map(Some)
                .map_err(|_: vocab::KindError| StoreError::CorruptColumn {
                    table,
                    id: id.to_string(),
                    column,
                    reason: format!("not 64 lowercase hex digits ({} bytes)", text.len()),
                })
        }
    }
}

/// Decodes a JSON column of row `id`, or says which column of which row does not decode.
fn json_column<T: serde::de::DeserializeOwned>(
    table: &'static str,
    id: &str,
    column: &'static str,
    text: &str,
) -> Result<T, StoreError> {
    serde_json::from_str(text).map_err(|e| StoreError::CorruptColumn {
        table,
        id: id.to_string(),
        column,
        reason: e.to_string(),
    })
}

/// A new player and its first version.
#[derive(Debug, Clone, PartialEq)]
pub struct NewPlayer {
    /// Id.
    pub player_id: PlayerId,
    /// Unique name.
    pub name: String,
    /// What the player is for.
    pub role: PlayerRole,
    /// The player kind and parameters as JSON.
    pub kind_json: String,
    /// The first version's checkpoint, for neural players.
    pub checkpoint_sha256: Option<Sha256>,
}

/// A stored player.
#[derive(Debug, Clone, PartialEq)]
pub struct PlayerRow {
    /// Id.
    pub player_id: PlayerId,
    /// Name.
    pub name: String,
    /// What the player is for.
    pub role: PlayerRole,
    /// Kind JSON.
    pub kind_json: String,
    /// The version the league follows.
    pub current_version: u32,
    /// The newest version (above `current_version` while a promotion test runs, or after a
    /// rejected one).
    pub latest_version: u32,
    /// Retired (no new matches; history kept).
    pub retired: bool,
    /// Creation time.
    pub created_ms: i64,
}

/// What a queued match row is for.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum Purpose {
    /// A league match: rated, and listed with the matches.
    #[default]
    Match,
    /// A job of an evaluation: both sides are the evaluated version, which faces `serves`
    /// serves; it reports counts instead of a score, is not rated and is not listed as a match.
    Evaluation {
        /// The evaluation.
        evaluation_id: EvaluationId,
        /// Serves to play.
        serves: u32,
    },
    /// One game of a promotion test's pair (both games of a pair share the seed); rated.
    Promotion {
        /// The test.
        promotion_id: PromotionId,
        /// The pair's index.
        pair: u32,
    },
}

/// A match to schedule.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct NewMatch {
    /// Id.
    pub match_id: MatchId,
    /// Side A.
    pub a: PlayerVersion,
    /// Side B.
    pub b: PlayerVersion,
    /// Arena seed.
    pub seed: u64,
    /// Arena version.
    pub arena_version: String,
    /// Arena config hash.
    pub config_hash: String,
    /// Arena config TOML.
    pub config_toml: String,
    /// Code revision of the coordinator that scheduled it.
    pub code_revision: String,
    /// Players whose trajectories the worker streams (training matches).
    pub trajectories: Vec<PlayerId>,
    /// What it is for.
    pub purpose: Purpose,
}

/// A reported result.
#[derive(Debug, Clone, PartialEq)]
pub struct MatchResult {
    /// Points of A and B.
    pub score: [u32; 2],
    /// 0 = A, 1 = B.
    pub winner: u8,
    /// What the match's events came to.
    pub events: EventsSummary,
    /// Hash of the event stream (None: the report carried no events, as an evaluation job's
    /// does not).
    pub events_sha256: Option<Sha256>,
    /// Simulated duration (s).
    pub sim_duration_s: f64,
    /// An evaluation job's counts as JSON (required for evaluation jobs, refused otherwise);
    /// score and winner are then not stored.
    pub eval_counts_json: Option<String>,
}

/// A rated player version.
#[derive(Debug, Clone, PartialEq)]
pub struct RatingRow {
    /// Player id.
    pub player_id: PlayerId,
    /// Version.
    pub version: u32,
    /// Player name.
    pub name: String,
    /// Online Elo.
    pub elo: f64,
    /// Games, wins, losses.
    pub record: [u32; 3],
    /// Points won and lost.
    pub points: [u32; 2],
}

impl RatingRow {
    /// The rated player version.
    pub fn player_version(&self) -> PlayerVersion {
        PlayerVersion::new(self.player_id.clone(), self.version)
    }
}

/// One point of a player's rating history: a version's Elo after one of its matches.
#[derive(Debug, Clone, PartialEq)]
pub struct RatingPoint {
    /// Version.
    pub version: u32,
    /// The match after which the Elo was this.
    pub match_id: MatchId,
    /// Online Elo after the match.
    pub elo: f64,
    /// When the result was committed (Unix ms).
    pub time_ms: i64,
}

/// A rated result as the rating history holds it, in the order its Elo was applied.
#[derive(Debug, Clone, PartialEq)]
pub struct RatedResult {
    /// The match.
    pub match_id: MatchId,
    /// Side A's player version.
    pub a: PlayerVersion,
    /// Side B's player version.
    pub b: PlayerVersion,
    /// The winner's side (0 or 1).
    pub winner: u8,
    /// The Elo after the result of each side with a history row, A first.
    pub elo_after: Vec<f64>,
}

/// A worker as the league last saw it.
#[derive(Debug, Clone, PartialEq)]
pub struct WorkerRow {
    /// Worker id.
    pub worker_id: WorkerId,
    /// Host name it registered with.
    pub hostname: String,
    /// Cores it offers.
    pub cores: u32,
    /// Arena version it simulates.
    pub arena_version: String,
    /// Its last register or heartbeat (Unix ms).
    pub last_seen_ms: i64,
    /// Marked gone (silent for longer than the league allows).
    pub gone: bool,
}

/// A version of a player.
#[derive(Debug, Clone, PartialEq)]
pub struct VersionRow {
    /// Player id.
    pub player_id: PlayerId,
    /// Version (from 1).
    pub version: u32,
    /// Checkpoint of neural players.
    pub checkpoint_sha256: Option<Sha256>,
    /// Creation time.
    pub created_ms: i64,
}

/// A match as stored, with its result once done.
#[derive(Debug, Clone, PartialEq)]
pub struct MatchRow {
    /// The spec it was scheduled with.
    pub spec: NewMatch,
    /// Where the match is in its life.
    pub status: MatchStatus,
    /// Points of A and B, once done.
    pub score: Option<[u32; 2]>,
    /// 0 = A, 1 = B, once done.
    pub winner: Option<u8>,
    /// What the match's events came to, once done.
    pub events: Option<EventsSummary>,
    /// Event stream hash, once done.
    pub events_sha256: Option<Sha256>,
    /// Simulated duration (s), once done.
    pub sim_duration_s: Option<f64>,
    /// The worker that holds or held the lease.
    pub worker_id: Option<WorkerId>,
    /// Times leased.
    pub attempts: u32,
    /// Why it failed.
    pub failure: Option<String>,
    /// Queued at.
    pub created_ms: i64,
    /// Finished at.
    pub finished_ms: Option<i64>,
    /// Position for paging ([`Store::list_matches`]).
    pub cursor: i64,
}

/// Counts for the league status.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct StatusCounts {
    /// Workers not marked gone.
    pub workers_alive: u64,
    /// Workers marked gone.
    pub workers_gone: u64,
    /// Cores of the live workers.
    pub cores_alive: u64,
    /// Matches waiting for a lease.
    pub pending: u64,
    /// Matches leased.
    pub leased: u64,
    /// Leases that expired, ever.
    pub leases_expired: u64,
    /// Matches done, ever.
    pub done: u64,
    /// Matches done since the time asked about.
    pub done_since: u64,
    /// Matches failed.
    pub failed: u64,
}

/// An imported match's row of [`Store::import_results`], keyed by its `matches` columns (the
/// import crosses into SQL as a JSON array of these, read with `value ->> 'column'`).
#[derive(Debug, serde::Serialize)]
struct ImportRow<'a> {
    match_id: &'a MatchId,
    player_a: &'a PlayerId,
    version_a: u32,
    player_b: &'a PlayerId,
    version_b: u32,
    seed: i64,
    arena_version: &'a str,
    config_hash: &'a str,
    config_toml: &'a str,
    code_revision: &'a str,
    trajectories: String,
    score_a: u32,
    score_b: u32,
    winner: u8,
    events_json: String,
    events_sha256: Option<&'a Sha256>,
    sim_duration_s: f64,
}

impl<'a> ImportRow<'a> {
    fn of(m: &'a NewMatch, r: &'a MatchResult) -> Self {
        Self {
            match_id: &m.match_id,
            player_a: &m.a.player,
            version_a: m.a.version,
            player_b: &m.b.player,
            version_b: m.b.version,
            seed: m.seed as i64,
            arena_version: &m.arena_version,
            config_hash: &m.config_hash,
            config_toml: &m.config_toml,
            code_revision: &m.code_revision,
            trajectories: serde_json::to_string(&m.trajectories).expect("ids serialise"),
            score_a: r.score[0],
            score_b: r.score[1],
            winner: r.winner,
            events_json: r.events.to_json(),
            events_sha256: r.events_sha256.as_ref(),
            sim_duration_s: r.sim_duration_s,
        }
    }
}

const PLAYER_COLUMNS: &str = "SELECT player_id, name, role, kind_json, current_version, retired, \
    created_ms, (SELECT MAX(version) FROM versions v WHERE v.player_id = players.player_id) \
    AS latest_version FROM players";

const MATCH_COLUMNS: &str = "SELECT match_id, player_a, version_a, player_b, version_b, seed, \
    arena_version, config_hash, config_toml, code_revision, trajectories, status, score_a, \
    score_b, winner, events_json, events_sha256, sim_duration_s, lease_worker, attempts, failure, \
    created_ms, finished_ms, rowid AS cursor, evaluation_id, eval_serves, promotion_id, \
    promotion_pair FROM matches";

/// A page offset as SQLite's `OFFSET` takes it (an offset past `i64::MAX` reads nothing).
pub(crate) fn sql_offset(offset: u64) -> i64 {
    i64::try_from(offset).unwrap_or(i64::MAX)
}

/// A row of `SELECT player_id, version, checkpoint, created_ms FROM versions`, decoded by
/// column name (as every row decoder here: a column added to a query cannot shift the others).
fn version_row(r: &sqlx::sqlite::SqliteRow) -> Result<VersionRow, StoreError> {
    Ok(VersionRow {
        player_id: r.try_get("player_id")?,
        version: r.try_get::<u32, _>("version")?,
        checkpoint_sha256: hash_column("version", r.try_get("player_id")?, "checkpoint", r)?,
        created_ms: r.try_get("created_ms")?,
    })
}

/// A row of [`PLAYER_COLUMNS`].
fn player_row(r: &sqlx::sqlite::SqliteRow) -> Result<PlayerRow, StoreError> {
    Ok(PlayerRow {
        player_id: r.try_get("player_id")?,
        name: r.try_get("name")?,
        role: r.try_get("role")?,
        kind_json: r.try_get("kind_json")?,
        current_version: r.try_get::<u32, _>("current_version")?,
        retired: r.try_get::<bool, _>("retired")?,
        created_ms: r.try_get("created_ms")?,
        latest_version: r.try_get::<u32, _>("latest_version")?,
    })
}

/// A row of [`MATCH_COLUMNS`].
fn match_row(r: &sqlx::sqlite::SqliteRow) -> Result<MatchRow, StoreError> {
    let a: Option<u32> = r.try_get("score_a")?;
    let b: Option<u32> = r.try_get("score_b")?;
    let match_id: MatchId = r.try_get("match_id")?;
    let trajectories = r.try_get::<String, _>("trajectories")?;
    let version = |c: &str| r.try_get::<u32, _>(c);
    Ok(MatchRow {
        spec: NewMatch {
            trajectories: json_column("match", match_id.as_str(), "trajectories", &trajectories)?,
            match_id: match_id.clone(),
            a: PlayerVersion::new(r.try_get::<PlayerId, _>("player_a")?, version("version_a")?),
            b: PlayerVersion::new(r.try_get::<PlayerId, _>("player_b")?, version("version_b")?),
            seed: r.try_get::<i64, _>("seed")? as u64,
            arena_version: r.try_get("arena_version")?,
            config_hash: r.try_get("config_hash")?,
            config_toml: r.try_get("config_toml")?,
            code_revision: r.try_get("code_revision")?,
            purpose: match (
                r.try_get::<Option<EvaluationId>, _>("evaluation_id")?,
                r.try_get::<Option<PromotionId>, _>("promotion_id")?,
            ) {
                (Some(evaluation_id), _) => Purpose::Evaluation {
                    evaluation_id,
                    serves: r.try_get::<Option<u32>, _>("eval_serves")?.unwrap_or(0),
                },
                (None, Some(promotion_id)) => Purpose::Promotion {
                    promotion_id,
                    pair: r.try_get::<Option<u32>, _>("promotion_pair")?.unwrap_or(0),
                },
                (None, None) => Purpose::Match,
            },
        },
        status: r.try_get("status")?,
        score: a.zip(b).map(|(a, b)| [a, b]),
        winner: r.try_get::<Option<u8>, _>("winner")?,
        events: match r.try_get::<Option<String>, _>("events_json")? {
            None => None,
            Some(j) => Some(json_column("match", match_id.as_str(), "events_json", &j)?),
        },
        events_sha256: hash_column("match", match_id.as_str(), "events_sha256", r)?,
        sim_duration_s: r.try_get("sim_duration_s")?,
        worker_id: r.try_get("lease_worker")?,
        attempts: r.try_get::<u32, _>("attempts")?,
        failure: r.try_get("failure")?,
        created_ms: r.try_get("created_ms")?,
        finished_ms: r.try_get("finished_ms")?,
        cursor: r.try_get("cursor")?,
    })
}

async fn bump(
    tx: &mut sqlx::Transaction<'_, sqlx::Sqlite>,
    name: &str,
    by: i64,
) -> Result<(), StoreError> {
    sqlx::query(
        "INSERT INTO counters (name, value) VALUES (?1, ?2) \
         ON CONFLICT (name) DO UPDATE SET value = value + excluded.value",
    )
    .bind(name)
    .bind(by)
    .execute(&mut **tx)
    .await?;
    Ok(())
}

/// The columns of a rating row, joined with its player's name.
const RATING_COLUMNS: &str = "SELECT r.player_id AS player_id, r.version AS version, \
     p.name AS name, r.elo AS elo, r.games AS games, r.wins AS wins, r.losses AS losses, \
     r.points_won AS points_won, r.points_lost AS points_lost \
     FROM ratings r JOIN players p ON p.player_id = r.player_id";

/// What a report did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReportOutcome {
    /// Stored now.
    Accepted,
    /// The same match and lease reported before: nothing changed.
    Duplicate,
}

/// The store: readers share a pool; every write goes through one writer connection, so writers
/// queue in the process instead of contending for SQLite's lock, and each write transaction
/// starts `IMMEDIATE` (a second process writing the same file waits for the busy timeout
/// instead of failing on a lock upgrade).
///
/// A failed write never wedges the writer: when SQLite has rolled a transaction back itself (a
/// full disk, an I/O error), sqlx's own ROLLBACK fails and its connection still counts itself
/// inside a transaction, so every later `BEGIN` would fail. The writer pool checks each
/// connection before handing it out (after any rollback still queued on it) and replaces one
/// that is still inside a transaction; [`Store::probe_write`] tells whether the store can write
/// now.
#[derive(Debug, Clone)]
pub struct Store {
    pool: SqlitePool,
    writer: SqlitePool,
    reports: ReportQueue,
    leases: leases::LeaseQueue,
    /// The result writer's observer.
    batch_observer: reports::ObserverSlot,
    /// The page cap applied to every writer connection (0: SQLite's own limit).
    page_count_max: std::sync::Arc<std::sync::atomic::AtomicU32>,
}

/// How a store is opened.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StoreOptions {
    /// Largest database size in pages (SQLite's `max_page_count`; a page is 4 KiB): a quota,
    /// past which writes fail as on a full disk. `None`: SQLite's own limit.
    pub page_count_max: Option<u32>,
}

/// SQLite's own page limit (`SQLITE_MAX_PAGE_COUNT`, sqlite.org/limits.html): what
/// `max_page_count` returns to when a store's cap is lifted.
const SQLITE_PAGE_COUNT_MAX: u32 = 0xFFFF_FFFE;

/// Bytes the write probe inserts and deletes: 64 KiB, 16 SQLite pages, more than any of the
/// league's writes needs except a checkpoint's (a match row with its indexes takes a few
/// pages), so a store too full for those always fails the probe; health then turns NOT_SERVING
/// with up to this much room left. (At one page, a probe could still fit where a match did
/// not.) A checkpoint larger than the room left fails on its own, with the probe passing.
pub const WRITE_PROBE_BYTES: usize = 64 * 1024;

impl Store {
    /// Opens (creating if needed) the SQLite file at `path` and applies the migrations.
    pub async fn open(path: &Path) -> Result<Self, StoreError> {
        Self::open_with(path, StoreOptions::default()).await
    }

    /// [`Store::open`] with options.
    pub async fn open_with(path: &Path, options: StoreOptions) -> Result<Self, StoreError> {
        let url = format!("sqlite://{}", path.display());
        let opts = SqliteConnectOptions::from_str(&url)?
            .create_if_missing(true)
            .journal_mode(SqliteJournalMode::Wal)
            .foreign_keys(true)
            .busy_timeout(Duration::from_millis(BUSY_TIMEOUT_MS));
        let page_count_max = std::sync::Arc::new(std::sync::atomic::AtomicU32::new(
            options.page_count_max.unwrap_or(0),
        ));
        let cap = page_count_max.clone();
        let writer = SqlitePoolOptions::new()
            .max_connections(1)
            .after_connect(move |conn, _| {
                let cap = cap.load(std::sync::atomic::Ordering::Relaxed);
                Box::pin(async move {
                    if cap > 0 {
                        use sqlx::Executor;
                        conn.execute(format!("PRAGMA max_page_count = {cap}").as_str())
                            .await?;
                    }
                    Ok(())
                })
            })
            .before_acquire(|conn, _| {
                Box::pin(async move {
                    use sqlx::Connection;
                    // The ping runs after any ROLLBACK a dropped transaction queued on this
                    // connection; if that ROLLBACK failed, the connection still counts itself
                    // inside a transaction and is replaced.
                    conn.ping().await?;
                    if conn.is_in_transaction() {
                        tracing::warn!("the writer connection was left inside a failed transaction; replacing it");
                        return Ok(false);
                    }
                    Ok(true)
                })
            })
            .connect_with(opts.clone())
            .await?;
        sqlx::migrate!("./migrations").run(&writer).await?;
        let pool = SqlitePoolOptions::new()
            .max_connections(POOL_CONNECTIONS_MAX)
            .connect_with(opts)
            .await?;
        let batch_observer = reports::ObserverSlot::default();
        let reports = ReportQueue::start(writer.clone(), batch_observer.clone());
        let leases = leases::LeaseQueue::start(writer.clone());
        Ok(Self {
            pool,
            writer,
            reports,
            leases,
            batch_observer,
            page_count_max,
        })
    }

    /// Has the result writer call `observe` after every batch (its size and commit time).
    /// Only the first observer set is kept; returns whether this one was.
    pub fn observe_batches(&self, observe: reports::BatchObserver) -> bool {
        self.batch_observer.set(observe)
    }

    /// Changes the page cap of [`StoreOptions::page_count_max`] (`None`: SQLite's own limit) on
    /// the writer and on every writer connection opened later.
    pub async fn set_page_count_max(&self, pages: Option<u32>) -> Result<(), StoreError> {
        let cap = pages.unwrap_or(0);
        self.page_count_max
            .store(cap, std::sync::atomic::Ordering::Relaxed);
        let pragma = if cap > 0 { cap } else { SQLITE_PAGE_COUNT_MAX };
        sqlx::query(&format!("PRAGMA max_page_count = {pragma}"))
            .execute(&self.writer)
            .await?;
        Ok(())
    }

    /// Whether the store can write now: one write transaction that stores and deletes
    /// [`WRITE_PROBE_BYTES`] (so a full disk or a full quota fails it), rolled back by SQLite or
    /// committed with no change left.
    pub async fn probe_write(&self) -> Result<(), StoreError> {
        let mut tx = self.write_tx().await?;
        sqlx::query("INSERT INTO write_probe (b) VALUES (zeroblob(?1))")
            .bind(WRITE_PROBE_BYTES as i64)
            .execute(&mut *tx)
            .await?;
        sqlx::query("DELETE FROM write_probe")
            .execute(&mut *tx)
            .await?;
        tx.commit().await?;
        Ok(())
    }

    /// Runs a read on the pool and decodes every row it returns with `decode`.
    async fn fetch_rows<'q, T>(
        &self,
        query: SqliteQuery<'q>,
        decode: fn(&sqlx::sqlite::SqliteRow) -> Result<T, StoreError>,
    ) -> Result<Vec<T>, StoreError> {
        let rows = query.fetch_all(&self.pool).await?;
        rows.iter().map(decode).collect()
    }

    async fn write_tx(&self) -> Result<sqlx::Transaction<'static, sqlx::Sqlite>, sqlx::Error> {
        self.writer.begin_with("BEGIN IMMEDIATE").await
    }

    /// Adds a player with its first version (and, for neural players, a checkpoint already
    /// stored), in one transaction.
    pub async fn add_player(&self, p: &NewPlayer, now_ms: i64) -> Result<(), StoreError> {
        let mut tx = self.write_tx().await?;
        let inserted = sqlx::query(
            "INSERT INTO players (player_id, name, role, kind_json, created_ms) \
             VALUES (?1, ?2, ?3, ?4, ?5) ON CONFLICT DO NOTHING",
        )
        .bind(&p.player_id)
        .bind(&p.name)
        .bind(p.role)
        .bind(&p.kind_json)
        .bind(now_ms)
        .execute(&mut *tx)
        .await?;
        if inserted.rows_affected() == 0 {
            return Err(StoreError::AlreadyExists(format!("player '{}'", p.name)));
        }
        if let Some(sha) = &p.checkpoint_sha256 {
            let known = sqlx::query("SELECT 1 FROM checkpoints WHERE sha256 = ?1")
                .bind(sha)
                .fetch_optional(&mut *tx)
                .await?;
            if known.is_none() {
                return Err(StoreError::NotFound(format!("checkpoint {sha}")));
            }
        }
        sqlx::query(
            "INSERT INTO versions (player_id, version, checkpoint, created_ms) VALUES (?1, 1, ?2, ?3)",
        )
        .bind(&p.player_id)
        .bind(&p.checkpoint_sha256)
        .bind(now_ms)
        .execute(&mut *tx)
        .await?;
        tx.commit().await?;
        Ok(())
    }

    /// Every player, by creation time.
    pub async fn list_players(&self) -> Result<Vec<PlayerRow>, StoreError> {
        let sql = format!("{PLAYER_COLUMNS} ORDER BY created_ms, player_id");
        let query = sqlx::query(&sql);
        self.fetch_rows(query, player_row).await
    }

    /// Up to `limit` players from `offset`, in [`Store::list_players`]' order (retired ones only
    /// with `include_retired`), read by SQL.
    pub async fn players_page(
        &self,
        include_retired: bool,
        offset: u64,
        limit: u32,
    ) -> Result<Vec<PlayerRow>, StoreError> {
        let sql = format!(
            "{PLAYER_COLUMNS} WHERE ?1 OR retired = 0 ORDER BY created_ms, player_id \
             LIMIT ?2 OFFSET ?3"
        );
        let query = sqlx::query(&sql)
            .bind(include_retired)
            .bind(i64::from(limit))
            .bind(sql_offset(offset));
        self.fetch_rows(query, player_row).await
    }

    /// Every version of the players `ids`, by player and version.
    pub async fn versions_of(&self, ids: &[&PlayerId]) -> Result<Vec<VersionRow>, StoreError> {
        let query = sqlx::query(
            "SELECT player_id, version, checkpoint, created_ms FROM versions \
             WHERE player_id IN (SELECT value FROM json_each(?1)) ORDER BY player_id, version",
        )
        .bind(serde_json::json!(ids).to_string());
        self.fetch_rows(query, version_row).await
    }

    /// Retires a player: no new matches, history kept.
    pub async fn retire_player(&self, player_id: &PlayerId) -> Result<(), StoreError> {
        let r = sqlx::query("UPDATE players SET retired = 1 WHERE player_id = ?1")
            .bind(player_id)
            .execute(&self.writer)
            .await?;
        if r.rows_affected() == 0 {
            return Err(StoreError::NotFound(format!("player '{player_id}'")));
        }
        Ok(())
    }

    /// Stores checkpoint bytes under their SHA-256 (idempotent); returns the hash.
    pub async fn put_checkpoint(&self, bytes: &[u8], now_ms: i64) -> Result<Sha256, StoreError> {
        if bytes.len() > CHECKPOINT_BYTES_MAX {
            return Err(StoreError::InvalidArgument(format!(
                "checkpoint of {} bytes exceeds {CHECKPOINT_BYTES_MAX}",
                bytes.len()
            )));
        }
        let sha = Sha256::of(bytes);
        sqlx::query(
            "INSERT INTO checkpoints (sha256, bytes, created_ms) VALUES (?1, ?2, ?3) \
             ON CONFLICT (sha256) DO NOTHING",
        )
        .bind(&sha)
        .bind(bytes)
        .bind(now_ms)
        .execute(&self.writer)
        .await?;
        Ok(sha)
    }

    /// Reads a checkpoint, verifying its hash.
    pub async fn get_checkpoint(&self, sha256: &Sha256) -> Result<Vec<u8>, StoreError> {
        let row = sqlx::query("SELECT bytes FROM checkpoints WHERE sha256 = ?1")
            .bind(sha256)
            .fetch_optional(&self.pool)
            .await?
            .ok_or_else(|| StoreError::NotFound(format!("checkpoint {sha256}")))?;
        let bytes: Vec<u8> = row.try_get("bytes")?;
        if Sha256::of(&bytes) != *sha256 {
            return Err(StoreError::Corrupt(sha256.to_string()));
        }
        Ok(bytes)
    }

    /// Queues a match.
    pub async fn insert_match(&self, m: &NewMatch, now_ms: i64) -> Result<(), StoreError> {
        self.insert_matches(std::slice::from_ref(m), now_ms).await
    }

    /// Leases up to `max` pending matches (oldest first) to a worker until `expires_ms`;
    /// returns their ids. `lease_id` names this lease.
    pub async fn lease_matches(
        &self,
        worker_id: &WorkerId,
        lease_id: &LeaseId,
        max: u32,
        expires_ms: i64,
    ) -> Result<Vec<MatchId>, StoreError> {
        let rows = self
            .lease_seen(worker_id, lease_id, max, expires_ms, None)
            .await?;
        Ok(rows.into_iter().map(|m| m.spec.match_id).collect())
    }

    /// [`Store::lease_matches`], returning the leased matches as stored and marking the worker
    /// seen at `seen_ms` if given. An unregistered worker is NOT_FOUND.
    pub async fn lease_seen(
        &self,
        worker_id: &WorkerId,
        lease_id: &LeaseId,
        max: u32,
        expires_ms: i64,
        seen_ms: Option<i64>,
    ) -> Result<Vec<MatchRow>, StoreError> {
        // Group-committed with the other lease calls waiting (`leases`).
        self.leases
            .submit(leases::LeaseCall {
                worker_id: worker_id.clone(),
                lease_id: lease_id.clone(),
                max,
                expires_ms,
                seen_ms,
            })
            .await
    }

    /// The players with these ids (unknown ids are skipped).
    pub async fn players_by_id(&self, ids: &[&PlayerId]) -> Result<Vec<PlayerRow>, StoreError> {
        let sql = format!("{PLAYER_COLUMNS} WHERE player_id IN (SELECT value FROM json_each(?1))");
        let query = sqlx::query(&sql).bind(serde_json::json!(ids).to_string());
        self.fetch_rows(query, player_row).await
    }

    /// Registers (or refreshes) a worker.
    pub async fn upsert_worker(
        &self,
        worker_id: &WorkerId,
        hostname: &str,
        cores: u32,
        arena_version: &str,
        now_ms: i64,
    ) -> Result<(), StoreError> {
        sqlx::query(
            "INSERT INTO workers (worker_id, hostname, cores, arena_version, last_seen_ms) \
             VALUES (?1, ?2, ?3, ?4, ?5) ON CONFLICT (worker_id) DO UPDATE SET \
             last_seen_ms = excluded.last_seen_ms, gone = 0",
        )
        .bind(worker_id)
        .bind(hostname)
        .bind(cores as i64)
        .bind(arena_version)
        .bind(now_ms)
        .execute(&self.writer)
        .await?;
        Ok(())
    }

    /// Stores a result for a leased match, once: the same match and lease again is a duplicate
    /// (nothing changes); any other lease, or a match not leased, is refused. Returns after the
    /// result's transaction has committed (see [`reports`] for the group commit), so the caller
    /// may acknowledge it.
    pub async fn report_result(
        &self,
        match_id: &MatchId,
        lease_id: &LeaseId,
        r: &MatchResult,
        now_ms: i64,
    ) -> Result<ReportOutcome, StoreError> {
        self.reports
            .submit(Report {
                match_id: match_id.clone(),
                lease_id: lease_id.clone(),
                result: r.clone(),
                now_ms,
                rating: None,
            })
            .await
    }

    /// [`Store::report_result`] that also updates both sides' ratings in the same transaction:
    /// `rate` gets the current ratings of A and B (`initial` for a first game), which sides are
    /// anchors, and the winner, and returns their new ratings; each changes exactly once per
    /// accepted result, and the new values join the rating history. A match of a version
    /// against itself changes no rating.
    pub async fn report_result_rated(
        &self,
        match_id: &MatchId,
        lease_id: &LeaseId,
        r: &MatchResult,
        now_ms: i64,
        initial: f64,
        rate: impl FnOnce([f64; 2], [bool; 2], u8) -> [f64; 2] + Send + 'static,
    ) -> Result<ReportOutcome, StoreError> {
        self.reports
            .submit(Report {
                match_id: match_id.clone(),
                lease_id: lease_id.clone(),
                result: r.clone(),
                now_ms,
                rating: Some((initial, Box::new(rate))),
            })
            .await
    }

    /// A player version's Elo rating and record (games, wins, losses), if rated.
    pub async fn rating(
        &self,
        player_id: &PlayerId,
        version: u32,
    ) -> Result<Option<(f64, [u32; 3])>, StoreError> {
        let row = sqlx::query(
            "SELECT elo, games, wins, losses FROM ratings WHERE player_id = ?1 AND version = ?2",
        )
        .bind(player_id)
        .bind(version as i64)
        .fetch_optional(&self.pool)
        .await?;
        row.map(|r| {
            let count = |c: &str| r.try_get::<u32, _>(c);
            Ok((
                r.try_get("elo")?,
                [count("games")?, count("wins")?, count("losses")?],
            ))
        })
        .transpose()
    }

    /// Rows of the rating history of a player version, oldest first: (match id, Elo after it).
    pub async fn rating_history(
        &self,
        player_id: &PlayerId,
        version: u32,
    ) -> Result<Vec<(String, f64)>, StoreError> {
        let rows = sqlx::query(
            "SELECT match_id, elo FROM rating_history WHERE player_id = ?1 AND version = ?2 ORDER BY id",
        )
        .bind(player_id)
        .bind(version as i64)
        .fetch_all(&self.pool)
        .await?;
        rows.into_iter()
            .map(|r| Ok((r.try_get("match_id")?, r.try_get("elo")?)))
            .collect()
    }

    /// A player's rating history over every version, oldest first, thinned to at most
    /// `per_version_max` evenly spaced points per version (the newest point always kept).
    pub async fn player_rating_history(
        &self,
        player_id: &PlayerId,
        per_version_max: usize,
    ) -> Result<Vec<RatingPoint>, StoreError> {
        let rows = sqlx::query(
            "SELECT version, match_id, elo, time_ms FROM rating_history WHERE player_id = ?1 \
             ORDER BY version, id",
        )
        .bind(player_id)
        .fetch_all(&self.pool)
        .await?;
        let mut all = Vec::with_capacity(rows.len());
        for r in rows {
            all.push(RatingPoint {
                version: r.try_get::<u32, _>("version")?,
                match_id: r.try_get("match_id")?,
                elo: r.try_get("elo")?,
                time_ms: r.try_get("time_ms")?,
            });
        }
        Ok(thin_per_version(all, per_version_max.max(1)))
    }

    /// Every rated result in the order its Elo was applied (the rating history's order), with
    /// each side's Elo after it: what a recomputation of the ratings replays.
    pub async fn rated_results(&self) -> Result<Vec<RatedResult>, StoreError> {
        let rows = sqlx::query(
            "SELECT h.match_id, m.player_a, m.version_a, m.player_b, m.version_b, m.winner, \
             h.player_id, h.version, h.elo FROM rating_history h \
             JOIN matches m ON m.match_id = h.match_id ORDER BY h.id",
        )
        .fetch_all(&self.pool)
        .await?;
        let mut out: Vec<RatedResult> = Vec::new();
        for r in rows {
            let match_id: MatchId = r.try_get("match_id")?;
            let version = |c: &str| r.try_get::<u32, _>(c);
            let elo: f64 = r.try_get("elo")?;
            if out.last().is_none_or(|l| l.match_id != match_id) {
                out.push(RatedResult {
                    match_id,
                    a: PlayerVersion::new(
                        r.try_get::<PlayerId, _>("player_a")?,
                        version("version_a")?,
                    ),
                    b: PlayerVersion::new(
                        r.try_get::<PlayerId, _>("player_b")?,
                        version("version_b")?,
                    ),
                    winner: r.try_get::<u8, _>("winner")?,
                    elo_after: Vec::with_capacity(2),
                });
            }
            if let Some(last) = out.last_mut() {
                last.elo_after.push(elo);
            }
        }
        Ok(out)
    }

    /// Every worker that ever registered, live ones first, most recently seen first.
    pub async fn list_workers(&self) -> Result<Vec<WorkerRow>, StoreError> {
        let rows = sqlx::query(
            "SELECT worker_id, hostname, cores, arena_version, last_seen_ms, gone FROM workers \
             ORDER BY gone, last_seen_ms DESC",
        )
        .fetch_all(&self.pool)
        .await?;
        rows.into_iter()
            .map(|r| {
                Ok(WorkerRow {
                    worker_id: r.try_get("worker_id")?,
                    hostname: r.try_get("hostname")?,
                    cores: r.try_get::<u32, _>("cores")?,
                    arena_version: r.try_get("arena_version")?,
                    last_seen_ms: r.try_get("last_seen_ms")?,
                    gone: r.try_get::<bool, _>("gone")?,
                })
            })
            .collect()
    }

    /// Every rated player version: (player id, version, name, Elo, [games, wins, losses]),
    /// best Elo first.
    pub async fn list_ratings(&self) -> Result<Vec<RatingRow>, StoreError> {
        let rows = sqlx::query(&format!(
            "{RATING_COLUMNS} ORDER BY r.elo DESC, r.player_id, r.version"
        ))
        .fetch_all(&self.pool)
        .await?;
        Self::rating_rows(rows)
    }

    /// The rating rows of these player versions only (those rated), by index lookups: what a
    /// finished match's announcement reads, instead of every rating.
    pub async fn ratings_of(
        &self,
        versions: &[PlayerVersion],
    ) -> Result<Vec<RatingRow>, StoreError> {
        let mut rows = Vec::new();
        for v in versions {
            rows.extend(
                sqlx::query(&format!(
                    "{RATING_COLUMNS} WHERE r.player_id = ?1 AND r.version = ?2"
                ))
                .bind(&v.player)
                .bind(v.version)
                .fetch_all(&self.pool)
                .await?,
            );
        }
        Self::rating_rows(rows)
    }

    fn rating_rows(rows: Vec<sqlx::sqlite::SqliteRow>) -> Result<Vec<RatingRow>, StoreError> {
        rows.into_iter()
            .map(|r| {
                let count = |c: &str| r.try_get::<u32, _>(c);
                Ok(RatingRow {
                    player_id: r.try_get("player_id")?,
                    version: count("version")?,
                    name: r.try_get("name")?,
                    elo: r.try_get("elo")?,
                    record: [count("games")?, count("wins")?, count("losses")?],
                    points: [count("points_won")?, count("points_lost")?],
                })
            })
            .collect()
    }

    /// The finished-match log for rating fits: ((player A, version), (player B, version), winner).
    /// Training matches (a side streaming trajectories to its learner, so playing with
    /// exploration noise) are left out: they rate the noisy policy, not the version (fishtest
    /// and Leela keep such games out of their ratings too).
    pub async fn results_log(&self) -> Result<Vec<(PlayerVersion, PlayerVersion, u8)>, StoreError> {
        let rows = sqlx::query(
            "SELECT player_a, version_a, player_b, version_b, winner FROM matches \
             WHERE status = 'done' AND evaluation_id IS NULL \
             AND json_array_length(trajectories) = 0 ORDER BY finished_ms, match_id",
        )
        .fetch_all(&self.pool)
        .await?;
        rows.into_iter()
            .map(|r| {
                let version = |c: &str| r.try_get::<u32, _>(c);
                Ok((
                    PlayerVersion::new(
                        r.try_get::<PlayerId, _>("player_a")?,
                        version("version_a")?,
                    ),
                    PlayerVersion::new(
                        r.try_get::<PlayerId, _>("player_b")?,
                        version("version_b")?,
                    ),
                    r.try_get::<u8, _>("winner")?,
                ))
            })
            .collect()
    }

    /// A match's status and result (status, score if done).
    pub async fn match_status(
        &self,
        match_id: &MatchId,
    ) -> Result<(MatchStatus, Option<[u32; 2]>), StoreError> {
        let m = self.get_match(match_id).await?;
        Ok((m.status, m.score))
    }

    /// Whether `lease_id` is the live lease of `match_id` (leased under it, not yet reported,
    /// expired or handed on).
    pub async fn lease_live(
        &self,
        match_id: &MatchId,
        lease_id: &LeaseId,
    ) -> Result<bool, StoreError> {
        let row = sqlx::query(
            "SELECT 1 FROM matches WHERE match_id = ?1 AND lease_id = ?2 AND status = 'leased'",
        )
        .bind(match_id)
        .bind(lease_id)
        .fetch_optional(&self.pool)
        .await?;
        Ok(row.is_some())
    }

    /// A queued match's spec.
    pub async fn match_spec(&self, match_id: &MatchId) -> Result<NewMatch, StoreError> {
        Ok(self.get_match(match_id).await?.spec)
    }

    /// Extends the worker's live leases among `lease_ids` to `expires_ms` and marks the worker
    /// seen; returns the leases extended (the others are gone).
    pub async fn heartbeat(
        &self,
        worker_id: &WorkerId,
        lease_ids: &[LeaseId],
        expires_ms: i64,
        now_ms: i64,
    ) -> Result<Vec<LeaseId>, StoreError> {
        let mut tx = self.write_tx().await?;
        let seen =
            sqlx::query("UPDATE workers SET last_seen_ms = ?1, gone = 0 WHERE worker_id = ?2")
                .bind(now_ms)
                .bind(worker_id)
                .execute(&mut *tx)
                .await?;
        if seen.rows_affected() == 0 {
            return Err(StoreError::NotFound(format!("worker {worker_id}")));
        }
        let mut extended = Vec::new();
        for id in lease_ids {
            let r = sqlx::query(
                "UPDATE matches SET lease_expires_ms = ?1 \
                 WHERE lease_id = ?2 AND lease_worker = ?3 AND status = 'leased'",
            )
            .bind(expires_ms)
            .bind(id)
            .bind(worker_id)
            .execute(&mut *tx)
            .await?;
            if r.rows_affected() > 0 {
                extended.push(id.clone());
            }
        }
        tx.commit().await?;
        Ok(extended)
    }

    /// Gives every live lease until at least `expires_ms`: what a coordinator does when it
    /// starts, so that leases whose workers could not heartbeat while it was down do not expire
    /// before they can. Returns the leases extended.
    pub async fn extend_leases(&self, expires_ms: i64) -> Result<u64, StoreError> {
        let r = sqlx::query(
            "UPDATE matches SET lease_expires_ms = ?1 \
             WHERE status = 'leased' AND lease_expires_ms < ?1",
        )
        .bind(expires_ms)
        .execute(&self.writer)
        .await?;
        Ok(r.rows_affected())
    }

    /// Deletes the rows of workers gone and last seen before `seen_before_ms` that hold no
    /// match (every registration makes a row: without this a client registering in a loop
    /// grows the table for ever). Returns the rows deleted.
    pub async fn prune_workers(&self, seen_before_ms: i64) -> Result<u64, StoreError> {
        let r = sqlx::query(
            "DELETE FROM workers WHERE gone = 1 AND last_seen_ms < ?1 \
             AND NOT EXISTS (SELECT 1 FROM matches WHERE lease_worker = workers.worker_id)",
        )
        .bind(seen_before_ms)
        .execute(&self.writer)
        .await?;
        Ok(r.rows_affected())
    }

    /// Puts matches whose lease expired before `now_ms` back in the queue (attempts kept; the
    /// lease's id kept until the match is leased again); a match leased `attempts_max` times
    /// is marked failed with the reason. Returns (requeued, failed).
    pub async fn expire_leases(
        &self,
        now_ms: i64,
        attempts_max: u32,
    ) -> Result<(u64, u64), StoreError> {
        let mut tx = self.write_tx().await?;
        let failed = sqlx::query(
            "UPDATE matches SET status = 'failed', lease_id = NULL, lease_worker = NULL, \
             failure = 'lease expired ' || attempts || ' times' \
             WHERE status = 'leased' AND lease_expires_ms < ?1 AND attempts >= ?2",
        )
        .bind(now_ms)
        .bind(attempts_max as i64)
        .execute(&mut *tx)
        .await?
        .rows_affected();
        // The expired lease's id stays with the match until it is leased again, so that
        // lease's result is still accepted if it arrives first (see `reports::judge`).
        let requeued = sqlx::query(
            "UPDATE matches SET status = 'pending', lease_expires_ms = NULL \
             WHERE status = 'leased' AND lease_expires_ms < ?1",
        )
        .bind(now_ms)
        .execute(&mut *tx)
        .await?
        .rows_affected();
        if requeued + failed > 0 {
            bump(&mut tx, "leases_expired", (requeued + failed) as i64).await?;
        }
        tx.commit().await?;
        Ok((requeued, failed))
    }

    /// Marks a match failed at once because the worker holding its live lease could not play
    /// it (`reason`: why, as the worker says). Fenced like a result: only under the match's
    /// live lease; the same lease reporting again is a duplicate; any other lease is
    /// FAILED_PRECONDITION, an unknown match NOT_FOUND.
    pub async fn fail_leased(
        &self,
        match_id: &MatchId,
        lease_id: &LeaseId,
        reason: &str,
        now_ms: i64,
    ) -> Result<ReportOutcome, StoreError> {
        let mut tx = self.write_tx().await?;
        let failed = sqlx::query(
            "UPDATE matches SET status = 'failed', failure = ?3, result_lease_id = ?2, \
             finished_ms = ?4 WHERE match_id = ?1 AND lease_id = ?2 AND status = 'leased'",
        )
        .bind(match_id)
        .bind(lease_id)
        .bind(format!("worker: {reason}"))
        .bind(now_ms)
        .execute(&mut *tx)
        .await?
        .rows_affected();
        if failed > 0 {
            tx.commit().await?;
            return Ok(ReportOutcome::Accepted);
        }
        let row = sqlx::query("SELECT status, result_lease_id FROM matches WHERE match_id = ?1")
            .bind(match_id)
            .fetch_optional(&mut *tx)
            .await?;
        tx.commit().await?;
        let Some(row) = row else {
            return Err(StoreError::NotFound(format!("match {match_id}")));
        };
        let (status, by): (MatchStatus, Option<LeaseId>) =
            (row.try_get("status")?, row.try_get("result_lease_id")?);
        if status == MatchStatus::Failed && by.as_ref() == Some(lease_id) {
            return Ok(ReportOutcome::Duplicate);
        }
        Err(StoreError::FailedPrecondition(format!(
            "lease {lease_id} of match {match_id} is not live (the match is {status})"
        )))
    }

    /// Queues many matches in one transaction (all or none).
    pub async fn insert_matches(&self, ms: &[NewMatch], now_ms: i64) -> Result<(), StoreError> {
        let mut tx = self.write_tx().await?;
        insert_match_rows(&mut tx, ms, now_ms).await?;
        tx.commit().await?;
        Ok(())
    }

    /// Imports finished matches with their results in one transaction (all or none), counting
    /// each in both sides' records and points; Elo is left to the online updates (a version
    /// first rated here starts at `elo_initial`). For seeding a league from another league's
    /// log, and for benchmarks. Rows travel as one JSON array
    /// per statement, so a large import costs a few statements, not a few per match.
    pub async fn import_results(
        &self,
        done: &[(NewMatch, MatchResult)],
        elo_initial: f64,
        now_ms: i64,
    ) -> Result<(), StoreError> {
        let rows: Vec<ImportRow<'_>> = done.iter().map(|(m, r)| ImportRow::of(m, r)).collect();
        let rows = reports::json_rows(&rows);
        let mut tx = self.write_tx().await?;
        sqlx::query(
            "INSERT INTO matches (match_id, player_a, version_a, player_b, version_b, seed, \
             arena_version, config_hash, config_toml, code_revision, status, created_ms, \
             trajectories, score_a, score_b, winner, events_json, events_sha256, sim_duration_s, \
             finished_ms, attempts) \
             SELECT value ->> 'match_id', value ->> 'player_a', value ->> 'version_a', \
             value ->> 'player_b', value ->> 'version_b', value ->> 'seed', \
             value ->> 'arena_version', value ->> 'config_hash', value ->> 'config_toml', \
             value ->> 'code_revision', 'done', ?2, value ->> 'trajectories', \
             value ->> 'score_a', value ->> 'score_b', value ->> 'winner', \
             value ->> 'events_json', value ->> 'events_sha256', value ->> 'sim_duration_s', ?2, 1 \
             FROM json_each(?1)",
        )
        .bind(&rows)
        .bind(now_ms)
        .execute(&mut *tx)
        .await
        .map_err(|e| match &e {
            sqlx::Error::Database(d) if d.is_foreign_key_violation() => {
                StoreError::NotFound("a player version of an imported match".into())
            }
            sqlx::Error::Database(d) if d.is_unique_violation() => {
                StoreError::AlreadyExists("an imported match id".into())
            }
            _ => StoreError::Database(e),
        })?;
        sqlx::query(
            "INSERT INTO ratings (player_id, version, elo, games, wins, losses, points_won, \
             points_lost) \
             SELECT p, v, ?2, COUNT(*), SUM(won), SUM(1 - won), SUM(pw), SUM(pl) FROM ( \
               SELECT value ->> 'player_a' AS p, value ->> 'version_a' AS v, \
                      (value ->> 'winner') = 0 AS won, value ->> 'score_a' AS pw, \
                      value ->> 'score_b' AS pl FROM json_each(?1) \
               UNION ALL \
               SELECT value ->> 'player_b', value ->> 'version_b', (value ->> 'winner') = 1, \
                      value ->> 'score_b', value ->> 'score_a' FROM json_each(?1)) \
             WHERE true GROUP BY p, v \
             ON CONFLICT (player_id, version) DO UPDATE SET games = games + excluded.games, \
             wins = wins + excluded.wins, losses = losses + excluded.losses, \
             points_won = points_won + excluded.points_won, \
             points_lost = points_lost + excluded.points_lost",
        )
        .bind(&rows)
        .bind(elo_initial)
        .execute(&mut *tx)
        .await?;
        tx.commit().await?;
        Ok(())
    }

    /// Every version of every player, by player then version.
    pub async fn list_versions(&self) -> Result<Vec<VersionRow>, StoreError> {
        let query = sqlx::query(
            "SELECT player_id, version, checkpoint, created_ms FROM versions \
             ORDER BY player_id, version",
        );
        self.fetch_rows(query, version_row).await
    }

    /// Makes a stored checkpoint the player's next version (numbered after its newest); the
    /// earlier versions stay. Without a test it becomes the current version at once; with one,
    /// the current version stays and a promotion test of the new version against it starts
    /// (superseding a test still running for that player, whose queued games are dropped).
    /// Returns the new version number and the test's id.
    pub async fn publish_version(
        &self,
        player_id: &PlayerId,
        checkpoint_sha256: &Sha256,
        now_ms: i64,
        test: Option<&evals::PromotionTest>,
    ) -> Result<(u32, Option<PromotionId>), StoreError> {
        let mut tx = self.write_tx().await?;
        let known = sqlx::query("SELECT 1 FROM checkpoints WHERE sha256 = ?1")
            .bind(checkpoint_sha256)
            .fetch_optional(&mut *tx)
            .await?;
        if known.is_none() {
            return Err(StoreError::NotFound(format!(
                "checkpoint {checkpoint_sha256}"
            )));
        }
        let current: Option<i64> = sqlx::query_scalar(
            "SELECT current_version FROM players WHERE player_id = ?1 AND retired = 0",
        )
        .bind(player_id)
        .fetch_optional(&mut *tx)
        .await?;
        let Some(current) = current else {
            return Err(StoreError::NotFound(format!("active player '{player_id}'")));
        };
        let next: i64 =
            sqlx::query_scalar("SELECT MAX(version) + 1 FROM versions WHERE player_id = ?1")
                .bind(player_id)
                .fetch_one(&mut *tx)
                .await?;
        sqlx::query(
            "INSERT INTO versions (player_id, version, checkpoint, created_ms) VALUES (?1, ?2, ?3, ?4)",
        )
        .bind(player_id)
        .bind(next)
        .bind(checkpoint_sha256)
        .bind(now_ms)
        .execute(&mut *tx)
        .await?;
        let promotion = match test {
            None => {
                sqlx::query("UPDATE players SET current_version = ?1 WHERE player_id = ?2")
                    .bind(next)
                    .bind(player_id)
                    .execute(&mut *tx)
                    .await?;
                None
            }
            Some(t) => {
                evals::start_promotion(&mut tx, player_id, next as u32, current as u32, t, now_ms)
                    .await?;
                Some(t.promotion_id.clone())
            }
        };
        tx.commit().await?;
        Ok((next as u32, promotion))
    }

    /// A match as stored.
    pub async fn get_match(&self, match_id: &MatchId) -> Result<MatchRow, StoreError> {
        let sql = format!("{MATCH_COLUMNS} WHERE match_id = ?1");
        let r = sqlx::query(&sql)
            .bind(match_id)
            .fetch_optional(&self.pool)
            .await?
            .ok_or_else(|| StoreError::NotFound(format!("match {match_id}")))?;
        match_row(&r)
    }

    /// Matches newest first, optionally only those `player_id` played, after the cursor `before`
    /// (a value of [`MatchRow::cursor`]); at most `limit`.
    pub async fn list_matches(
        &self,
        player_id: Option<&PlayerId>,
        before: Option<i64>,
        limit: u32,
    ) -> Result<Vec<MatchRow>, StoreError> {
        let sql = format!(
            "{MATCH_COLUMNS} WHERE (?1 IS NULL OR player_a = ?1 OR player_b = ?1) \
             AND (?2 IS NULL OR rowid < ?2) AND evaluation_id IS NULL \
             ORDER BY rowid DESC LIMIT ?3"
        );
        let query = sqlx::query(&sql)
            .bind(player_id)
            .bind(before)
            .bind(limit as i64);
        self.fetch_rows(query, match_row).await
    }

    /// Records signs of life (worker id, when) in one statement; unknown ids are skipped, and
    /// no worker's last sighting moves back.
    pub async fn mark_seen(&self, seen: &[(String, i64)]) -> Result<(), StoreError> {
        if seen.is_empty() {
            return Ok(());
        }
        let rows: Vec<serde_json::Value> = seen
            .iter()
            .map(|(w, t)| serde_json::json!({"worker_id": w, "seen_ms": t}))
            .collect();
        sqlx::query(
            "UPDATE workers SET last_seen_ms = max(last_seen_ms, j.value ->> 'seen_ms'), gone = 0 \
             FROM json_each(?1) AS j WHERE workers.worker_id = j.value ->> 'worker_id'",
        )
        .bind(serde_json::Value::Array(rows).to_string())
        .execute(&self.writer)
        .await?;
        Ok(())
    }

    /// Marks workers not seen since `seen_before_ms` gone; returns how many changed.
    pub async fn mark_gone_workers(&self, seen_before_ms: i64) -> Result<u64, StoreError> {
        let r = sqlx::query("UPDATE workers SET gone = 1 WHERE gone = 0 AND last_seen_ms < ?1")
            .bind(seen_before_ms)
            .execute(&self.writer)
            .await?;
        Ok(r.rows_affected())
    }

    /// Counts for the league status and the scheduler.
    pub async fn status(&self, since_ms: i64) -> Result<StatusCounts, StoreError> {
        let r = sqlx::query(
            "SELECT \
             (SELECT COUNT(*) FROM workers WHERE gone = 0) AS workers_alive, \
             (SELECT COUNT(*) FROM workers WHERE gone = 1) AS workers_gone, \
             (SELECT COALESCE(SUM(cores), 0) FROM workers WHERE gone = 0) AS cores_alive, \
             (SELECT COUNT(*) FROM matches WHERE status = 'pending') AS pending, \
             (SELECT COUNT(*) FROM matches WHERE status = 'leased') AS leased, \
             (SELECT COALESCE(MAX(value), 0) FROM counters WHERE name = 'leases_expired') \
             AS leases_expired, \
             (SELECT COUNT(*) FROM matches WHERE status = 'done') AS done, \
             (SELECT COUNT(*) FROM matches WHERE status = 'done' AND finished_ms >= ?1) \
             AS done_since, \
             (SELECT COUNT(*) FROM matches WHERE status = 'failed') AS failed",
        )
        .bind(since_ms)
        .fetch_one(&self.pool)
        .await?;
        let u = |c: &str| r.try_get::<u64, _>(c);
        Ok(StatusCounts {
            workers_alive: u("workers_alive")?,
            workers_gone: u("workers_gone")?,
            cores_alive: u("cores_alive")?,
            pending: u("pending")?,
            leased: u("leased")?,
            leases_expired: u("leases_expired")?,
            done: u("done")?,
            done_since: u("done_since")?,
            failed: u("failed")?,
        })
    }

    /// What the scheduler needs each tick: the live workers' cores and the pending matches.
    pub async fn queue_state(&self) -> Result<(u64, u64), StoreError> {
        let r = sqlx::query(
            "SELECT (SELECT COALESCE(SUM(cores), 0) FROM workers WHERE gone = 0) AS cores, \
             (SELECT COUNT(*) FROM matches WHERE status = 'pending') AS pending",
        )
        .fetch_one(&self.pool)
        .await?;
        Ok((
            r.try_get::<u64, _>("cores")?,
            r.try_get::<u64, _>("pending")?,
        ))
    }

    /// Pending and leased matches whose trajectories go to `player_id`.
    pub async fn training_in_flight(&self, player_id: &PlayerId) -> Result<u64, StoreError> {
        let n: i64 = sqlx::query_scalar(
            "SELECT COUNT(*) FROM matches WHERE status IN ('pending', 'leased') \
             AND trajectories != '[]' AND EXISTS \
             (SELECT 1 FROM json_each(matches.trajectories) WHERE value = ?1)",
        )
        .bind(player_id)
        .fetch_one(&self.pool)
        .await?;
        Ok(n as u64)
    }

    /// Closes the pool (all writes are durable once their transactions committed).
    pub async fn close(&self) {
        self.pool.close().await;
        self.writer.close().await;
    }
}

/// Inserts queued match rows inside a transaction.
pub(crate) async fn insert_match_rows(
    tx: &mut sqlx::Transaction<'_, sqlx::Sqlite>,
    ms: &[NewMatch],
    now_ms: i64,
) -> Result<(), StoreError> {
    for m in ms {
        let (evaluation, serves, promotion, pair) = match &m.purpose {
            Purpose::Match => (None, None, None, None),
            Purpose::Evaluation {
                evaluation_id,
                serves,
            } => (Some(evaluation_id), Some(i64::from(*serves)), None, None),
            Purpose::Promotion { promotion_id, pair } => {
                (None, None, Some(promotion_id), Some(i64::from(*pair)))
            }
        };
        sqlx::query(
            "INSERT INTO matches (match_id, player_a, version_a, player_b, version_b, seed, \
             arena_version, config_hash, config_toml, code_revision, status, created_ms, \
             trajectories, evaluation_id, eval_serves, promotion_id, promotion_pair) \
             VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7, ?8, ?9, ?10, 'pending', ?11, ?12, ?13, ?14, ?15, ?16)",
        )
        .bind(&m.match_id)
        .bind(&m.a.player)
        .bind(m.a.version as i64)
        .bind(&m.b.player)
        .bind(m.b.version as i64)
        .bind(m.seed as i64)
        .bind(&m.arena_version)
        .bind(&m.config_hash)
        .bind(&m.config_toml)
        .bind(&m.code_revision)
        .bind(now_ms)
        .bind(serde_json::to_string(&m.trajectories).unwrap_or_else(|_| "[]".into()))
        .bind(evaluation)
        .bind(serves)
        .bind(promotion)
        .bind(pair)
        .execute(&mut **tx)
        .await
        .map_err(|e| match &e {
            sqlx::Error::Database(d) if d.is_foreign_key_violation() => {
                StoreError::NotFound("a player version of this match".into())
            }
            sqlx::Error::Database(d) if d.is_unique_violation() => {
                StoreError::AlreadyExists(format!("match {}", m.match_id))
            }
            _ => StoreError::Database(e),
        })?;
    }
    Ok(())
}

/// At most `max` points per version, evenly spaced, keeping each version's last point.
fn thin_per_version(points: Vec<RatingPoint>, max: usize) -> Vec<RatingPoint> {
    let mut out = Vec::new();
    let mut start = 0;
    while start < points.len() {
        let v = points[start].version;
        let end = start
            + points[start..]
                .iter()
                .take_while(|p| p.version == v)
                .count();
        let n = end - start;
        if n <= max {
            out.extend_from_slice(&points[start..end]);
        } else if max == 1 {
            out.push(points[end - 1].clone());
        } else {
            // Indices round(i * (n - 1) / (max - 1)): the first and the last always.
            let last = max - 1;
            for i in 0..max {
                out.push(points[start + (i * (n - 1) + last / 2) / last].clone());
            }
        }
        start = end;
    }
    out
}
