//! The coordinator's configuration: one TOML file with every field documented (see
//! `deploy/league.toml`), overridable by environment variables and flags in the `league` command.
//! Every field has a default, so an empty file is a valid configuration.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::matchmaking::{RoleConfig, Weighting};

/// Everything `league serve` needs besides the arena it schedules for.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LeagueConfig {
    /// Address the gRPC services, health and reflection listen on.
    pub listen: String,
    /// SQLite database file (created if missing; migrations applied at start).
    pub db: PathBuf,
    /// Bearer tokens per role. Prefer the environment (`LEAGUE_*_TOKEN`) to a file.
    pub tokens: TokenConfig,
    /// Leases and heartbeats.
    pub leases: LeaseConfig,
    /// The match queue and matchmaking.
    pub scheduler: SchedulerConfig,
    /// Elo and Bradley-Terry.
    pub ratings: RatingsConfig,
    /// Message and upload limits.
    pub limits: LimitsConfig,
    /// Frozen-player evaluations on the workers.
    pub evaluation: EvaluationConfig,
    /// Promotion of published versions by sequential test.
    pub promotion: PromotionConfig,
    /// TLS on the gRPC port (off: plaintext, for loopback or a trusted network).
    pub tls: TlsConfig,
    /// The read-only web dashboard and `/metrics` (off unless `http.listen` is set).
    pub http: HttpConfig,
    /// Log as JSON lines instead of text.
    pub log_json: bool,
}

/// TLS for the coordinator's port: a certificate chain and its private key, both PEM files.
/// Both empty (the default) serves plaintext; clients then use `http://` URLs, and `https://`
/// ones with TLS (trusting the public roots, or the CA in `LEAGUE_TLS_CA`).
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TlsConfig {
    /// The server's certificate chain (PEM), leaf first.
    pub cert_pem: PathBuf,
    /// Its private key (PEM).
    pub key_pem: PathBuf,
    /// CA certificates (PEM) whose client certificates the server requires (mutual TLS);
    /// empty: clients need no certificate, only their token.
    pub client_ca_pem: PathBuf,
}

impl TlsConfig {
    /// Whether TLS is on.
    pub fn enabled(&self) -> bool {
        !self.cert_pem.as_os_str().is_empty()
    }
}

/// The dashboard's HTTP port: read-only pages, their JSON API, server-sent events and the
/// Prometheus `/metrics`, served by [`crate::web`].
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HttpConfig {
    /// Address to serve on; empty (the default) serves no HTTP. Plain HTTP: keep it on
    /// loopback or behind a TLS proxy.
    pub listen: String,
    /// Whether reads need a token: the dashboard token (`tokens.dashboard`, read-only) as
    /// `Authorization: Bearer` or as the cookie its sign-in form sets, or the admin token as
    /// `Authorization: Bearer`. Never in a URL. Off by default, as LeagueService's reads need
    /// none.
    pub reads_need_token: bool,
    /// Host names the dashboard answers to, besides IP literals and `localhost` (which it always
    /// answers): any other `Host` header is refused (421), so a web page cannot reach a
    /// loopback dashboard by rebinding its own DNS name to 127.0.0.1. Empty by default; list
    /// the names a proxy or users reach it by, e.g. `["league.example.org"]`.
    pub allowed_hosts: Vec<String>,
    /// Match replays re-simulated at once; more wait (each takes a core for about a match's
    /// simulated time divided by the arena's speed): 1, so a dashboard never takes a worker's
    /// share of a small coordinator.
    pub replays_concurrent_max: usize,
    /// Replays kept in memory, most recently used first (each a few MB of JSON for a full
    /// match).
    pub replay_cache_matches: usize,
}

impl Default for HttpConfig {
    fn default() -> Self {
        Self {
            listen: String::new(),
            reads_need_token: false,
            allowed_hosts: Vec::new(),
            replays_concurrent_max: 1,
            replay_cache_matches: 8,
        }
    }
}

impl HttpConfig {
    /// Whether the dashboard is on.
    pub fn enabled(&self) -> bool {
        !self.listen.is_empty()
    }
}

/// Why a league config was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ConfigError {
    /// The TOML does not parse into the config (a syntax error, an unknown field, a wrong type).
    #[error("{0}")]
    Parse(String),
    /// It parses, but a value is out of range or a required one is missing.
    #[error("{0}")]
    Invalid(String),
}

impl Default for LeagueConfig {
    fn default() -> Self {
        Self {
            listen: "127.0.0.1:50051".into(),
            db: PathBuf::from("league.sqlite"),
            tokens: TokenConfig::default(),
            leases: LeaseConfig::default(),
            scheduler: SchedulerConfig::default(),
            ratings: RatingsConfig::default(),
            limits: LimitsConfig::default(),
            evaluation: EvaluationConfig::default(),
            promotion: PromotionConfig::default(),
            tls: TlsConfig::default(),
            http: HttpConfig::default(),
            log_json: false,
        }
    }
}

impl LeagueConfig {
    /// The defaults on `db` with these worker, learner and admin tokens.
    pub fn with_tokens(db: impl Into<PathBuf>, worker: &str, learner: &str, admin: &str) -> Self {
        Self {
            db: db.into(),
            tokens: TokenConfig {
                worker: worker.into(),
                learner: learner.into(),
                admin: admin.into(),
                dashboard: String::new(),
            },
            ..Self::default()
        }
    }

    /// Parses and validates TOML (unknown fields are errors, missing ones take their defaults).
    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        let cfg = Self::parse_toml(text)?;
        cfg.validate()?;
        Ok(cfg)
    }

    /// Parses TOML without validating, for callers that override fields (tokens from the
    /// environment) and validate afterwards.
    pub fn parse_toml(text: &str) -> Result<Self, ConfigError> {
        toml::from_str(text).map_err(|e| ConfigError::Parse(e.to_string()))
    }

    /// Checks ranges and that the three tokens are set, differ, are at least
    /// able to hold [`TOKEN_ENTROPY_BITS_MIN`] bits and are not the shipped examples ([`EXAMPLE_TOKENS`]).
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.check().map_err(ConfigError::Invalid)
    }

    fn check(&self) -> Result<(), String> {
        let t = &self.tokens;
        if t.worker.is_empty() || t.learner.is_empty() || t.admin.is_empty() {
            return Err("tokens.worker, tokens.learner and tokens.admin must be set".into());
        }
        if t.worker == t.admin || t.learner == t.admin || t.worker == t.learner {
            return Err("the worker, learner and admin tokens must differ".into());
        }
        let mut named = vec![
            ("worker", &t.worker),
            ("learner", &t.learner),
            ("admin", &t.admin),
        ];
        if !t.dashboard.is_empty() {
            if [&t.worker, &t.learner, &t.admin].contains(&&t.dashboard) {
                return Err("tokens.dashboard must differ from the other tokens".into());
            }
            named.push(("dashboard", &t.dashboard));
        }
        if self.http.reads_need_token && t.dashboard.is_empty() {
            return Err(
                "http.reads_need_token needs tokens.dashboard (LEAGUE_DASHBOARD_TOKEN), the \
                 read-only token the dashboard's readers sign in with"
                    .into(),
            );
        }
        for (name, token) in named {
            if let Some((_, file)) = EXAMPLE_TOKENS.iter().find(|(t, _)| t == token) {
                return Err(format!(
                    "tokens.{name} is the shipped example '{token}' of {file}: set a secret of \
                     your own (LEAGUE_{}_TOKEN, or the config file)",
                    name.to_uppercase()
                ));
            }
            let bits = token_entropy_bits(token);
            if bits < TOKEN_ENTROPY_BITS_MIN {
                return Err(format!(
                    "tokens.{name} holds at most {bits:.0} bits of entropy (its length and \
                     alphabet); tokens need at least {TOKEN_ENTROPY_BITS_MIN:.0}: generate one \
                     with `openssl rand -hex 16`"
                ));
            }
        }
        let h = &self.http;
        if h.replays_concurrent_max == 0 {
            return Err("http.replays_concurrent_max must be > 0".into());
        }
        let l = &self.leases;
        if l.lease_duration_ms == 0 || l.heartbeat_interval_ms == 0 || l.attempts_max == 0 {
            return Err("leases: durations and attempts_max must be > 0".into());
        }
        if l.heartbeat_interval_ms >= l.lease_duration_ms {
            return Err("leases.heartbeat_interval_ms must be below lease_duration_ms".into());
        }
        let s = &self.scheduler;
        if s.queue_per_core == 0 || s.tick_ms == 0 {
            return Err("scheduler.queue_per_core and tick_ms must be > 0".into());
        }
        for (name, share) in [
            ("main", s.main_self_play_share),
            ("exploiter", s.exploiter_self_play_share),
        ] {
            if !(0.0..=1.0).contains(&share) {
                return Err(format!(
                    "scheduler.{name}_self_play_share must be in [0, 1]"
                ));
            }
        }
        if !(self.ratings.elo_k > 0.0 && self.ratings.elo_k.is_finite()) {
            return Err("ratings.elo_k must be > 0".into());
        }
        let e = &self.evaluation;
        if e.serves_default == 0 || e.serves_default > e.serves_max {
            return Err("evaluation: 0 < serves_default <= serves_max".into());
        }
        let p = &self.promotion;
        let rate_ok = |x: f64| x > 0.0 && x < 0.5;
        if !(rate_ok(p.alpha) && rate_ok(p.beta) && p.elo1 > p.elo0 && p.pairs_max > 0) {
            return Err("promotion: alpha and beta in (0, 0.5), elo1 > elo0, pairs_max > 0".into());
        }
        let tls = &self.tls;
        if tls.cert_pem.as_os_str().is_empty() != tls.key_pem.as_os_str().is_empty() {
            return Err("tls.cert_pem and tls.key_pem are set together or not at all".into());
        }
        if !tls.client_ca_pem.as_os_str().is_empty() && !tls.enabled() {
            return Err("tls.client_ca_pem needs tls.cert_pem and tls.key_pem".into());
        }
        let lim = &self.limits;
        for (name, v) in [
            (
                "connection_streams_max",
                u64::from(lim.connection_streams_max),
            ),
            ("connection_calls_max", lim.connection_calls_max as u64),
            ("call_timeout_ms", lim.call_timeout_ms),
            ("keepalive_interval_ms", lim.keepalive_interval_ms),
            ("keepalive_timeout_ms", lim.keepalive_timeout_ms),
            ("connections_max", lim.connections_max as u64),
            (
                "peer_unauthenticated_max",
                lim.peer_unauthenticated_max as u64,
            ),
            ("handshake_timeout_ms", lim.handshake_timeout_ms),
            ("unauthenticated_idle_ms", lim.unauthenticated_idle_ms),
            ("open_call_bytes_max", lim.open_call_bytes_max as u64),
            ("open_bodies_bytes_max", lim.open_bodies_bytes_max as u64),
        ] {
            if v == 0 {
                return Err(format!("limits.{name} must be > 0"));
            }
        }
        if lim.open_bodies_bytes_max < lim.open_call_bytes_max {
            return Err("limits.open_bodies_bytes_max must hold one open_call_bytes_max".into());
        }
        if self.limits.message_bytes_max < 64 * 1024 {
            return Err("limits.message_bytes_max must be at least 64 KiB".into());
        }
        Ok(())
    }
}

/// Least entropy a token must be able to hold (bits): 128, the strength of the keys TLS
/// negotiates and of `openssl rand -hex 16` (32 hex digits).
pub const TOKEN_ENTROPY_BITS_MIN: f64 = 128.0;

/// Below this many distinct characters a token's alphabet is taken to be just those (a random
/// 32-hex-digit token has fewer than 8 with probability about 4e-8).
pub const TOKEN_DISTINCT_CHARS_MIN: usize = 8;

/// The most entropy `token` can hold: its length times the bits per character of the smallest
/// common alphabet holding all its characters (digits 3.3, hex 4, lower-case letters and digits
/// 5.2, letters and digits 5.95, base64 6, printable ASCII 6.55); a token of fewer than
/// [`TOKEN_DISTINCT_CHARS_MIN`] distinct characters counts only those. An upper bound: a chosen word scores as a random string of its alphabet
/// would, so generate tokens rather than choose them.
pub fn token_entropy_bits(token: &str) -> f64 {
    let all = |f: fn(char) -> bool| token.chars().all(f);
    let alphabet: f64 = if all(|c| c.is_ascii_digit()) {
        10.0
    } else if all(|c| c.is_ascii_hexdigit() && !c.is_ascii_uppercase())
        || all(|c| c.is_ascii_hexdigit() && !c.is_ascii_lowercase())
    {
        16.0
    } else if all(|c| c.is_ascii_lowercase() || c.is_ascii_digit()) {
        36.0
    } else if all(|c| c.is_ascii_alphanumeric()) {
        62.0
    } else if all(|c| c.is_ascii_alphanumeric() || "+/=-_".contains(c)) {
        64.0
    } else {
        95.0
    };
    let mut distinct: Vec<char> = token.chars().collect();
    distinct.sort_unstable();
    distinct.dedup();
    let alphabet = if distinct.len() < TOKEN_DISTINCT_CHARS_MIN {
        distinct.len().max(1) as f64
    } else {
        alphabet
    };
    let per_char = alphabet.log2();
    token.chars().count() as f64 * per_char
}

/// Every token a shipped file holds, with the file: refused so that no example ever guards a
/// real league (a test reads the files and fails when one holds a token not listed here).
pub const EXAMPLE_TOKENS: [(&str, &str); 6] = [
    ("change-me-worker", "deploy/league.toml"),
    ("change-me-learner", "deploy/league.toml"),
    ("change-me-admin", "deploy/league.toml"),
    (
        "replace-with-32-hex-digits-0001",
        "deploy/k8s/secret.example.yaml",
    ),
    (
        "replace-with-32-hex-digits-0002",
        "deploy/k8s/secret.example.yaml",
    ),
    (
        "replace-with-32-hex-digits-0003",
        "deploy/k8s/secret.example.yaml",
    ),
];

/// Bearer tokens per role.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TokenConfig {
    /// Workers (WorkerService).
    pub worker: String,
    /// Learners (LearnerService).
    pub learner: String,
    /// Administrators (LeagueService writes).
    pub admin: String,
    /// Dashboard readers (read-only; only needed with `http.reads_need_token`). Empty: none.
    pub dashboard: String,
}

/// Lease timing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LeaseConfig {
    /// How long a lease lives without a heartbeat (ms). An 11-point match of two planners takes
    /// a few seconds of wall time per core, so 30 s leaves room for slow machines.
    pub lease_duration_ms: u32,
    /// How often workers heartbeat (ms): a third of the lease, so two heartbeats can be lost.
    pub heartbeat_interval_ms: u32,
    /// Leases per match before it is marked failed.
    pub attempts_max: u32,
    /// Most matches one lease call hands out.
    pub matches_per_lease_max: u32,
    /// A worker silent this long (ms) is marked gone: three lost heartbeats.
    pub worker_silent_ms: u32,
    /// The row of a worker gone this long that holds no match is deleted (ms): 86,400,000
    /// (a day), so `league workers` still shows yesterday's fleet but a client registering in a
    /// loop cannot grow the table without bound.
    pub worker_prune_ms: u32,
}

impl Default for LeaseConfig {
    fn default() -> Self {
        Self {
            lease_duration_ms: 30_000,
            heartbeat_interval_ms: 10_000,
            attempts_max: 3,
            matches_per_lease_max: 64,
            worker_silent_ms: 30_000,
            worker_prune_ms: 86_400_000,
        }
    }
}

/// The match queue and matchmaking.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SchedulerConfig {
    /// Schedule matches at all (off: only matches queued by other means are played; leases
    /// still expire and silent workers are still marked gone).
    pub enabled: bool,
    /// Pending matches kept per live worker core: enough that a worker never waits on the
    /// coordinator, few enough that matchmaking follows the ratings closely.
    pub queue_per_core: u32,
    /// How often the scheduler expires leases, marks silent workers and refills the queue (ms).
    pub tick_ms: u32,
    /// Seed of matchmaking and match seeds (a league started twice with one seed schedules the
    /// same matches for the same ratings).
    pub seed: u64,
    /// PFSP weighting of main players (AlphaStar: "hard", `(1-p)^2`).
    pub main_weighting: WeightingName,
    /// Share of a learning main player's matches played latest-vs-latest (AlphaStar: 35 %).
    pub main_self_play_share: f64,
    /// PFSP weighting of exploiters (AlphaStar: "variance", `p(1-p)`).
    pub exploiter_weighting: WeightingName,
    /// Share of an exploiter's self-play (AlphaStar: none).
    pub exploiter_self_play_share: f64,
    /// Learners keep up while their trajectory queue is at most this full (fraction); above it no
    /// new training matches are scheduled for them.
    pub learner_backlog_max: f64,
}

impl Default for SchedulerConfig {
    fn default() -> Self {
        let (main, exploiter) = (RoleConfig::main(), RoleConfig::exploiter());
        Self {
            enabled: true,
            queue_per_core: 2,
            tick_ms: 250,
            seed: 1,
            main_weighting: main.weighting.into(),
            main_self_play_share: main.self_play_share,
            exploiter_weighting: exploiter.weighting.into(),
            exploiter_self_play_share: exploiter.self_play_share,
            learner_backlog_max: 0.5,
        }
    }
}

impl SchedulerConfig {
    /// Matchmaking settings of a role (an exploiter's, or the main players' for every other).
    pub fn role(&self, role: storage::PlayerRole) -> RoleConfig {
        if role == storage::PlayerRole::Exploiter {
            RoleConfig {
                weighting: self.exploiter_weighting.into(),
                self_play_share: self.exploiter_self_play_share,
            }
        } else {
            RoleConfig {
                weighting: self.main_weighting.into(),
                self_play_share: self.main_self_play_share,
            }
        }
    }
}

/// A PFSP weighting by name.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WeightingName {
    /// `(1-p)^2`.
    Hard,
    /// `p(1-p)`.
    Variance,
}

impl From<Weighting> for WeightingName {
    fn from(w: Weighting) -> Self {
        match w {
            Weighting::Hard => Self::Hard,
            Weighting::Variance => Self::Variance,
        }
    }
}

impl From<WeightingName> for Weighting {
    fn from(w: WeightingName) -> Self {
        match w {
            WeightingName::Hard => Self::Hard,
            WeightingName::Variance => Self::Variance,
        }
    }
}

/// Ratings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RatingsConfig {
    /// Elo K factor (FIDE's 16 for established players; chess engines' rating lists use the
    /// same scale).
    pub elo_k: f64,
    /// Elo of a version's first game, and the anchor's fixed rating.
    pub elo_initial: f64,
    /// Bradley-Terry prior: virtual games per player against an anchor-strength opponent.
    pub bt_prior_games: f64,
    /// Bootstrap resamples for the Bradley-Terry 95 % intervals.
    pub bt_bootstrap: usize,
    /// Least time between two background Bradley-Terry fits (ms).
    pub bt_interval_ms: u32,
}

impl Default for RatingsConfig {
    fn default() -> Self {
        let elo = crate::ratings::EloConfig::default();
        let bt = crate::ratings::BtConfig::default();
        Self {
            elo_k: elo.k,
            elo_initial: elo.initial,
            bt_prior_games: bt.prior_games,
            bt_bootstrap: bt.bootstrap,
            bt_interval_ms: 1_000,
        }
    }
}

/// Message and upload limits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LimitsConfig {
    /// Largest gRPC message any service decodes or encodes (bytes). Checkpoints travel in
    /// chunks of [`crate::workers::CHECKPOINT_CHUNK_BYTES`], so 4 MiB (gRPC's usual default) fits.
    pub message_bytes_max: usize,
    /// Steps in one trajectory chunk.
    pub trajectory_chunk_steps_max: u32,
    /// Chunks in one UploadTrajectories stream.
    pub upload_chunks_max: u32,
    /// Trajectory chunks queued per learner before uploads are refused (RESOURCE_EXHAUSTED).
    pub learner_queue_chunks: usize,
    /// Most cores one worker may register (the scheduler queues `queue_per_core` matches per
    /// core, so an absurd count would flood the queue). 1,024: above the hardware threads of
    /// today's largest two-socket servers.
    pub worker_cores_max: u32,
    /// Most lease ids one Heartbeat may name (each is one UPDATE inside the writer's
    /// transaction). 1,024: a worker holds at most one lease per match slot.
    pub heartbeat_leases_max: usize,
    /// Most concurrent HTTP/2 streams (calls) one connection may open: 100, the smallest value
    /// RFC 9113 (section 6.5.2) recommends a peer allow.
    pub connection_streams_max: u32,
    /// Most calls of one connection handled at once (more wait): 64. A worker runs one call
    /// at a time per loop and a learner a handful; 64 leaves a dashboard or script room.
    pub connection_calls_max: usize,
    /// Longest a call may take before the server answers DEADLINE_EXCEEDED (ms), counted until
    /// its response starts, so a client stream's upload is within it and a server stream's
    /// reply is not: 60,000, enough for a 64 MiB AddPlayer over a 10 Mbit/s link.
    pub call_timeout_ms: u64,
    /// Interval of the HTTP/2 pings that find dead peers on idle connections (ms): 20,000, as
    /// gRPC's keepalive guidance (gRFC A8) suggests for servers that want to notice them.
    pub keepalive_interval_ms: u64,
    /// How long a ping may go unanswered before the connection is dropped (ms): 20,000 (gRPC's
    /// default keepalive timeout).
    pub keepalive_timeout_ms: u64,
    /// Most connections open at once on both ports together (gRPC and the dashboard): 16,384.
    /// Lowered at start to the open-file limit less `file_descriptors_reserved` (the soft
    /// limit is first raised to the hard one), so accept never runs out of descriptors.
    pub connections_max: usize,
    /// Most unauthenticated connections (no valid token seen yet) from one IP address: 256.
    /// A new one past it closes that address's longest-idle unauthenticated connection.
    pub peer_unauthenticated_max: usize,
    /// File descriptors kept free of connections for the store, logs and replays: 128.
    pub file_descriptors_reserved: usize,
    /// A connection that has not begun a call this long after opening is closed (ms): 10,000,
    /// nginx's `client_header_timeout` is 60 s; a gRPC client sends its first call within
    /// milliseconds of connecting.
    pub handshake_timeout_ms: u64,
    /// An unauthenticated connection with no call in flight for this long is closed (ms):
    /// 60,000. Authenticated ones (workers, learners, admins) are kept (keepalive finds dead
    /// peers among them).
    pub unauthenticated_idle_ms: u64,
    /// Largest body a call that needs no token may send (bytes): 64 KiB. LeagueService's reads,
    /// health and reflection requests are a few hundred bytes.
    pub open_call_bytes_max: usize,
    /// Bytes of bodies of calls without a token held at once, across every connection: 32 MiB
    /// (512 calls at `open_call_bytes_max`). Past it such calls fail with RESOURCE_EXHAUSTED;
    /// calls with a token are not counted.
    pub open_bodies_bytes_max: usize,
}

impl Default for LimitsConfig {
    fn default() -> Self {
        Self {
            message_bytes_max: 4 * 1024 * 1024,
            trajectory_chunk_steps_max: 4_096,
            upload_chunks_max: 1_024,
            learner_queue_chunks: 256,
            worker_cores_max: 1_024,
            heartbeat_leases_max: 1_024,
            connection_streams_max: 100,
            connection_calls_max: 64,
            call_timeout_ms: 60_000,
            keepalive_interval_ms: 20_000,
            keepalive_timeout_ms: 20_000,
            connections_max: 16_384,
            peer_unauthenticated_max: 256,
            file_descriptors_reserved: 128,
            handshake_timeout_ms: 10_000,
            unauthenticated_idle_ms: 60_000,
            open_call_bytes_max: 64 * 1024,
            open_bodies_bytes_max: 32 * 1024 * 1024,
        }
    }
}

/// Frozen-player evaluations (`Evaluate`): jobs of the serve machine on the workers.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EvaluationConfig {
    /// Serves when a request gives none: 1,000, as the k1_tt report's frozen evaluations
    /// (section 4.5) and `league eval` use.
    pub serves_default: u32,
    /// Most serves one evaluation may ask for.
    pub serves_max: u32,
    /// Seed of the serve stream when a request gives none (the same as `league eval`'s, so a
    /// league evaluation and a local one of the same player agree).
    pub seed_default: u64,
}

impl Default for EvaluationConfig {
    fn default() -> Self {
        Self {
            serves_default: 1_000,
            serves_max: 100_000,
            seed_default: 20_261_215,
        }
    }
}

/// Promotion: a version a learner publishes replaces the version the league follows only when
/// fishtest's GSPRT on paired matches (each seed twice, seats swapped) accepts H1. Off, a
/// published version becomes current at once.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PromotionConfig {
    /// Test before promoting.
    pub enabled: bool,
    /// H0: the candidate is at most this much stronger (Elo). 0, as fishtest's gainer tests.
    pub elo0: f64,
    /// H1: the candidate is at least this much stronger (Elo). Fishtest's [0, 2] is tuned to
    /// tiny engine changes at tens of thousands of games; policy versions differ by far more,
    /// and a league cannot spend that many games per version, so 30.
    pub elo1: f64,
    /// False-promotion rate (fishtest: 0.05).
    pub alpha: f64,
    /// False-rejection rate (fishtest: 0.05).
    pub beta: f64,
    /// Pairs after which an undecided test stops and the incumbent stays.
    pub pairs_max: u32,
    /// Pairs of a test queued or in play at once, per live worker core (keeps the rest of the
    /// queue for the league's other matches).
    pub pairs_in_flight_per_core: f64,
}

impl Default for PromotionConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            elo0: 0.0,
            elo1: 30.0,
            alpha: 0.05,
            beta: 0.05,
            pairs_max: 400,
            pairs_in_flight_per_core: 0.5,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_documented_example_parses_and_bad_values_are_refused() {
        let text = include_str!("../../deploy/league.toml");
        let mut cfg = LeagueConfig::parse_toml(text).expect("deploy/league.toml parses");
        assert_eq!(cfg.leases, LeaseConfig::default());
        // Its example tokens are refused until replaced.
        let e = cfg.validate().unwrap_err().to_string();
        assert!(
            e.contains("shipped example") && e.contains("LEAGUE_WORKER_TOKEN"),
            "{e}"
        );
        cfg.tokens.worker = "0123456789abcdef-worker".into();
        cfg.tokens.learner = "0123456789abcdef-learner".into();
        cfg.tokens.admin = "0123456789abcdef-admin".into();
        cfg.validate().unwrap();
        cfg.tokens.admin = "short-admin".into();
        assert!(
            cfg.validate()
                .unwrap_err()
                .to_string()
                .contains("at least 128")
        );
        // Long but guessable: one letter repeated, a dictionary phrase of lower-case letters.
        for weak in [
            "a".repeat(64),
            "test-worker-token".into(),
            "0123456789".repeat(3),
        ] {
            cfg.tokens.admin = weak.clone();
            assert!(cfg.validate().is_err(), "{weak} accepted");
        }
        // What `openssl rand -hex 16` prints passes.
        cfg.tokens.admin = "9f86d081884c7d659a2feaa0c55ad015".into();
        cfg.validate().unwrap();
        // The dashboard token is checked like the others, and reads_need_token needs it.
        cfg.http.reads_need_token = true;
        assert!(
            cfg.validate()
                .unwrap_err()
                .to_string()
                .contains("tokens.dashboard")
        );
        cfg.tokens.dashboard = cfg.tokens.admin.clone();
        assert!(cfg.validate().unwrap_err().to_string().contains("differ"));
        cfg.tokens.dashboard = "dashboard".into();
        assert!(cfg.validate().unwrap_err().to_string().contains("entropy"));
        cfg.tokens.dashboard = "3b5d5c3712955042212316173ccf37be".into();
        cfg.validate().unwrap();
        assert!(matches!(
            LeagueConfig::from_toml("bogus = 1"),
            Err(ConfigError::Parse(_))
        ));
        let same = "[tokens]\nworker = \"x\"\nlearner = \"x\"\nadmin = \"y\"";
        assert!(
            LeagueConfig::from_toml(same)
                .unwrap_err()
                .to_string()
                .contains("differ")
        );
        let slow = "[tokens]\nworker = \"w\"\nlearner = \"l\"\nadmin = \"a\"\n\
                    [leases]\nheartbeat_interval_ms = 40000";
        assert!(LeagueConfig::from_toml(slow).is_err());
    }

    /// Every token in a shipped file is listed with that file, and a league given it is
    /// refused with a message naming the file.
    #[test]
    fn the_example_tokens_of_every_shipped_file_are_refused() {
        let files = [
            (
                "deploy/league.toml",
                include_str!("../../deploy/league.toml"),
            ),
            (
                "deploy/k8s/secret.example.yaml",
                include_str!("../../deploy/k8s/secret.example.yaml"),
            ),
        ];
        for (file, text) in files {
            // Token values: `worker = "..."` (TOML) or `worker: ...` (YAML stringData).
            let mut found = 0;
            for line in text.lines().map(str::trim) {
                for role in ["worker", "learner", "admin"] {
                    let value = line
                        .strip_prefix(&format!("{role} = "))
                        .or_else(|| line.strip_prefix(&format!("{role}: ")));
                    let Some(value) = value else { continue };
                    let token = value.trim().trim_matches('"');
                    assert!(
                        EXAMPLE_TOKENS.contains(&(token, file)),
                        "{file} holds the token {token:?}, not in EXAMPLE_TOKENS"
                    );
                    let mut cfg = LeagueConfig::default();
                    cfg.tokens.worker = "0123456789abcdef-worker".into();
                    cfg.tokens.learner = "0123456789abcdef-learner".into();
                    cfg.tokens.admin = "0123456789abcdef-admin".into();
                    match role {
                        "worker" => cfg.tokens.worker = token.into(),
                        "learner" => cfg.tokens.learner = token.into(),
                        _ => cfg.tokens.admin = token.into(),
                    }
                    let e = cfg.validate().unwrap_err().to_string();
                    assert!(e.contains("shipped example") && e.contains(file), "{e}");
                    found += 1;
                }
            }
            assert_eq!(found, 3, "{file}: three tokens");
        }
    }
}
