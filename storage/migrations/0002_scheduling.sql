-- Scheduling, points and trajectories.

-- Points won and lost over a player version's rated matches.
ALTER TABLE ratings ADD COLUMN points_won INTEGER NOT NULL DEFAULT 0;
ALTER TABLE ratings ADD COLUMN points_lost INTEGER NOT NULL DEFAULT 0;

-- Player ids whose trajectories the worker streams (a JSON array; empty for rated-only matches).
ALTER TABLE matches ADD COLUMN trajectories TEXT NOT NULL DEFAULT '[]';

-- Monotonic league counters (for example leases_expired).
CREATE TABLE counters (
    name  TEXT PRIMARY KEY,
    value INTEGER NOT NULL
);

CREATE INDEX matches_finished ON matches (finished_ms) WHERE status = 'done';
CREATE INDEX workers_last_seen ON workers (gone, last_seen_ms);
