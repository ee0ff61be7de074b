-- Frozen-player evaluations run as jobs on the workers, and promotion tests of published
-- versions.

-- One evaluation of a player version under a named condition. Its jobs are rows of `matches`
-- (both sides the evaluated version) so they share leases, retries and idempotent reports;
-- its counts are the sums of its jobs' counts, and its status follows from theirs.
CREATE TABLE evaluations (
    evaluation_id TEXT PRIMARY KEY,
    player_id     TEXT NOT NULL,
    version       INTEGER NOT NULL,
    condition     TEXT NOT NULL,
    serves        INTEGER NOT NULL CHECK (serves >= 1),
    seed          INTEGER NOT NULL,
    arena_version TEXT NOT NULL,
    config_hash   TEXT NOT NULL,
    jobs          INTEGER NOT NULL CHECK (jobs >= 1),
    created_ms    INTEGER NOT NULL,
    FOREIGN KEY (player_id, version) REFERENCES versions (player_id, version)
);
CREATE INDEX evaluations_player ON evaluations (player_id, version);

-- A published version against the version the league follows, by GSPRT on paired matches.
CREATE TABLE promotions (
    promotion_id TEXT PRIMARY KEY,
    player_id    TEXT NOT NULL REFERENCES players (player_id),
    candidate    INTEGER NOT NULL,
    incumbent    INTEGER NOT NULL,
    status       TEXT NOT NULL
                 CHECK (status IN ('testing', 'promoted', 'rejected', 'undecided', 'superseded')),
    elo0         REAL NOT NULL,
    elo1         REAL NOT NULL,
    alpha        REAL NOT NULL,
    beta         REAL NOT NULL,
    pairs_max    INTEGER NOT NULL,
    -- Pairs queued so far (the next pair's index).
    pairs_queued INTEGER NOT NULL DEFAULT 0,
    -- The latest test state: LLR, pairs counted, pentanomial counts as a JSON array.
    llr          REAL NOT NULL DEFAULT 0,
    pairs        INTEGER NOT NULL DEFAULT 0,
    pentanomial  TEXT NOT NULL DEFAULT '[0,0,0,0,0]',
    created_ms   INTEGER NOT NULL,
    finished_ms  INTEGER
);
CREATE INDEX promotions_player ON promotions (player_id, status);

-- Evaluation jobs: the evaluation, the serves to play, and the counts reported.
ALTER TABLE matches ADD COLUMN evaluation_id TEXT REFERENCES evaluations (evaluation_id);
ALTER TABLE matches ADD COLUMN eval_serves INTEGER;
ALTER TABLE matches ADD COLUMN eval_counts TEXT;
-- Promotion matches: the test and the pair (both games of a pair share the seed).
ALTER TABLE matches ADD COLUMN promotion_id TEXT REFERENCES promotions (promotion_id);
ALTER TABLE matches ADD COLUMN promotion_pair INTEGER;
CREATE INDEX matches_evaluation ON matches (evaluation_id) WHERE evaluation_id IS NOT NULL;
CREATE INDEX matches_promotion ON matches (promotion_id, promotion_pair)
    WHERE promotion_id IS NOT NULL;
