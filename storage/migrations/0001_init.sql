-- The league's schema. Times are Unix milliseconds; checkpoint hashes lowercase hex SHA-256.

CREATE TABLE players (
    player_id       TEXT PRIMARY KEY,
    name            TEXT NOT NULL UNIQUE,
    role            TEXT NOT NULL CHECK (role IN ('main', 'exploiter', 'anchor', 'frozen')),
    -- The player kind and its parameters as JSON (idle, tracker, planner, policy).
    kind_json       TEXT NOT NULL,
    current_version INTEGER NOT NULL DEFAULT 1,
    retired         INTEGER NOT NULL DEFAULT 0 CHECK (retired IN (0, 1)),
    created_ms      INTEGER NOT NULL
);

CREATE TABLE checkpoints (
    sha256     TEXT PRIMARY KEY CHECK (length(sha256) = 64),
    bytes      BLOB NOT NULL,
    created_ms INTEGER NOT NULL
);

CREATE TABLE versions (
    player_id  TEXT NOT NULL REFERENCES players (player_id),
    version    INTEGER NOT NULL CHECK (version >= 1),
    checkpoint TEXT REFERENCES checkpoints (sha256),
    created_ms INTEGER NOT NULL,
    PRIMARY KEY (player_id, version)
);

CREATE TABLE workers (
    worker_id     TEXT PRIMARY KEY,
    hostname      TEXT NOT NULL,
    cores         INTEGER NOT NULL CHECK (cores >= 1),
    arena_version TEXT NOT NULL,
    last_seen_ms  INTEGER NOT NULL,
    gone          INTEGER NOT NULL DEFAULT 0 CHECK (gone IN (0, 1))
);

CREATE TABLE matches (
    match_id         TEXT PRIMARY KEY,
    player_a         TEXT NOT NULL,
    version_a        INTEGER NOT NULL,
    player_b         TEXT NOT NULL,
    version_b        INTEGER NOT NULL,
    seed             INTEGER NOT NULL,
    arena_version    TEXT NOT NULL,
    config_hash      TEXT NOT NULL,
    config_toml      TEXT NOT NULL,
    code_revision    TEXT NOT NULL,
    status           TEXT NOT NULL CHECK (status IN ('pending', 'leased', 'done', 'failed')),
    lease_id         TEXT,
    lease_worker     TEXT REFERENCES workers (worker_id),
    lease_expires_ms INTEGER,
    attempts         INTEGER NOT NULL DEFAULT 0,
    failure          TEXT,
    score_a          INTEGER,
    score_b          INTEGER,
    winner           INTEGER CHECK (winner IN (0, 1)),
    events_json      TEXT,
    events_sha256    TEXT,
    sim_duration_s   REAL,
    result_lease_id  TEXT,
    created_ms       INTEGER NOT NULL,
    finished_ms      INTEGER,
    FOREIGN KEY (player_a, version_a) REFERENCES versions (player_id, version),
    FOREIGN KEY (player_b, version_b) REFERENCES versions (player_id, version)
);
CREATE INDEX matches_status ON matches (status, created_ms);
CREATE INDEX matches_player_a ON matches (player_a);
CREATE INDEX matches_player_b ON matches (player_b);

CREATE TABLE ratings (
    player_id TEXT NOT NULL,
    version   INTEGER NOT NULL,
    elo       REAL NOT NULL,
    games     INTEGER NOT NULL DEFAULT 0,
    wins      INTEGER NOT NULL DEFAULT 0,
    losses    INTEGER NOT NULL DEFAULT 0,
    PRIMARY KEY (player_id, version),
    FOREIGN KEY (player_id, version) REFERENCES versions (player_id, version)
);

CREATE TABLE rating_history (
    id        INTEGER PRIMARY KEY AUTOINCREMENT,
    player_id TEXT NOT NULL,
    version   INTEGER NOT NULL,
    match_id  TEXT NOT NULL REFERENCES matches (match_id),
    elo       REAL NOT NULL,
    time_ms   INTEGER NOT NULL
);
